"""A replication's draws: the scenario's ``[vary]`` section (docs/design.md §9.1).

``[vary]`` states distributions; replication k of the scenario (``run.replication = k``, default
0) is one draw from each, written into the resolved scenario as concrete values:

* ``pose_sd = [x, y, z, ψ]`` (m, m, m, rad): every vehicle's initial x, y, z and heading ψ get
  an offset ~ N(0, sd²) each (the pitch θ is left as it is);
* ``s_sd``: every vehicle's ``initial_s`` gets an offset ~ N(0, s_sd²) (path-parameter units);
* ``disturbance_phase_s = [lo, hi]`` (s) and ``disturbance_amplitude = [lo, hi]``: one φ ~ U[lo,
  hi] and one a ~ U[lo, hi] per replication, and every disturbance expression τ(t) becomes
  a·τ(t + φ) (each phase's expression; the phases' ``start`` times stay);
* ``current_sd = [x, y, z]`` (m/s): the ocean current gets an offset ~ N(0, sd²) per component;
* ``seed`` (int ≥ 0): the seed of the draws; left out, the scenario's ``run.seed``.

A key left out is not varied; no ``[vary]`` section (and replication 0) is the scenario as
written, unchanged. Replication k also runs the channel on the seed ``run.seed + k``, so
replication k of a scenario is the same situation whoever asks for it (a sweep's common random
numbers). Each draw comes from its own stream ``SeedSequence(seed, spawn_key=(VARY_STREAM, k,
what, vehicle))``, apart from the channel's streams (whose first spawn-key entry is a vehicle
index < 2**32): adding a key or a vehicle leaves the other draws as they were.
"""

from __future__ import annotations

import ast
import copy
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from coordinator.errors import ScenarioError
from vehicle.expressions import check_expression
from vehicle.model import CHANNELS

VARY_STREAM = 2**33  # first spawn-key entry of every draw; the channel's are vehicle indices < 2**32
POSE, S, PHASE, AMPLITUDE, CURRENT = range(5)  # second-to-last spawn-key entry: what is drawn
POSE_AXES = (0, 1, 2, 4)  # x, y, z, ψ of initial_pose = [x, y, z, θ, ψ]


@dataclass(frozen=True, slots=True)
class VarySpec:
    """The distributions of ``[vary]`` (module docstring); ``None``: not varied."""

    seed: int | None = None
    pose_sd: tuple[float, float, float, float] | None = None  # m, m, m, rad
    s_sd: float | None = None
    disturbance_phase_s: tuple[float, float] | None = None  # s, uniform [lo, hi]
    disturbance_amplitude: tuple[float, float] | None = None  # factor, uniform [lo, hi]
    current_sd: tuple[float, float, float] | None = None  # m/s

    def __post_init__(self) -> None:
        if self.seed is not None and self.seed < 0:
            raise ValueError(f"seed: must be >= 0, got {self.seed}")
        for key, unit in (("pose_sd", "[x m, y m, z m, psi rad]"), ("current_sd", "[x, y, z] m/s")):
            sd = getattr(self, key)
            if sd is not None and min(sd) < 0:
                raise ValueError(f"{key}: every standard deviation {unit} must be >= 0, got {list(sd)}")
        if self.s_sd is not None and self.s_sd < 0:
            raise ValueError(f"s_sd: must be a standard deviation >= 0, got {self.s_sd}")
        for key, floor in (("disturbance_phase_s", -math.inf), ("disturbance_amplitude", 0.0)):
            span = getattr(self, key)
            if span is not None and not floor <= span[0] <= span[1]:
                low = "" if floor == -math.inf else f"{floor:g} <= "
                raise ValueError(f"{key}: must be [lo, hi] with {low}lo <= hi, got {list(span)}")

    def describe(self) -> str:
        """The stated distributions, as the provenance of a drawn scenario records them."""
        given = [(f.name, getattr(self, f.name)) for f in fields(self) if getattr(self, f.name) is not None]
        return ", ".join(f"{k} = {list(v) if isinstance(v, tuple) else v}" for k, v in given)


def take_replication(raw: dict[str, Any]) -> tuple[dict[str, Any], Any, int]:
    """``raw`` without its ``[vary]`` table and ``run.replication`` (copied, not changed in
    place), that table as given (None if there is none) and the replication (default 0)."""
    raw = dict(raw)
    table = raw.pop("vary", None)
    run = raw.get("run")
    if not isinstance(run, dict) or "replication" not in run:
        return raw, table, 0
    run = raw["run"] = dict(run)
    k = run.pop("replication")
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise ScenarioError(
            f"run.replication: must be an integer >= 0 (which replication's [vary] draws and seed "
            f"run.seed + k the run takes), got {k!r}"
        )
    return raw, table, k


def _stream(seed: int, k: int, what: int, index: int = 0) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(VARY_STREAM, k, what, index)))


def drawn(resolved: dict[str, Any], vary: VarySpec | None, k: int) -> dict[str, Any]:
    """Replication ``k`` of a resolved scenario (``coordinator.scenario.spec.to_dict``, every key
    present): its seed ``run.seed + k`` and, with ``vary``, every draw (module docstring) added to
    the values as resolved. ``resolved`` is not changed."""
    d = copy.deepcopy(resolved)
    base_seed = d["run"]["seed"]
    d["run"]["seed"] = base_seed + k
    if vary is None:
        return d
    seed = base_seed if vary.seed is None else vary.seed
    for i, v in enumerate(d["vehicles"]):
        if vary.pose_sd is not None:
            offsets = _stream(seed, k, POSE, i).standard_normal(len(POSE_AXES)) * vary.pose_sd
            for axis, dx in zip(POSE_AXES, offsets, strict=True):
                v["initial_pose"][axis] = v["initial_pose"][axis] + float(dx)
        if vary.s_sd is not None:
            v["initial_s"] = v["initial_s"] + float(_stream(seed, k, S, i).standard_normal()) * vary.s_sd
    if vary.current_sd is not None:
        offsets = _stream(seed, k, CURRENT).standard_normal(3) * vary.current_sd
        d["current"] = [c + float(dc) for c, dc in zip(d["current"], offsets, strict=True)]
    phase = amplitude = None
    if vary.disturbance_phase_s is not None:
        phase = float(_stream(seed, k, PHASE).uniform(*vary.disturbance_phase_s))
    if vary.disturbance_amplitude is not None:
        amplitude = float(_stream(seed, k, AMPLITUDE).uniform(*vary.disturbance_amplitude))
    if phase is not None or amplitude is not None:
        for ph in d["disturbance"]:
            for ch in CHANNELS:
                ph[f"tau_{ch}"] = shifted(ph[f"tau_{ch}"], phase, amplitude)
    return d


class _Shift(ast.NodeTransformer):
    """Every ``t`` of an expression → ``(t + φ)`` (``(t - |φ|)`` for φ < 0: the same float)."""

    def __init__(self, phase: float) -> None:
        self.phase = phase

    def visit_Name(self, node: ast.Name) -> ast.AST:
        if node.id != "t":
            return node
        op: ast.operator = ast.Sub() if self.phase < 0 else ast.Add()
        return ast.BinOp(ast.Name("t", ast.Load()), op, ast.Constant(abs(self.phase)))


def shifted(text: str, phase: float | None, amplitude: float | None) -> str:
    """The disturbance expression ``text`` = τ(t) rewritten as a·τ(t + φ) (φ = ``phase`` s, a =
    ``amplitude``; None: that part left as it is), on the syntax tree of ``check_expression``, so
    the result is the same arithmetic in the same order: it evaluates to exactly the float
    a·τ(t + φ) (``vehicle.expressions``). A zero constant stays ``0``."""
    tree = check_expression(text, "disturbance")
    body = tree.body
    if isinstance(body, ast.Constant) and body.value == 0:
        return text
    if phase is not None:
        body = _Shift(phase).visit(body)
    if amplitude is not None:
        body = ast.BinOp(ast.Constant(amplitude), ast.Mult(), body)
    return ast.unparse(ast.fix_missing_locations(ast.Expression(body)))
