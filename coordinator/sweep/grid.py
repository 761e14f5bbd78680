"""Parameter sweeps: ``shoal sweep SWEEP.toml`` (docs/design.md §7).

A sweep is a grid over any scenario keys (loss probability × delay × burst length × comm period ×
seeds, …). Every grid point is one formation run of the base scenario with the ``[set]`` overrides
and that point's values; the runs go to an executor (``coordinator.engines.pool``: spawned processes
of this machine by default, or with ``--scheduler`` the workers of a Dask cluster,
``coordinator.engines.cluster``), each returning one small row of metrics computed after
``settle_s`` (no trajectories).

SWEEP.toml::

    base = "case2"                  # scenario file (relative to this file, or to the working
                                    # directory) or built-in name, as ``shoal run`` takes it
    description = "..."             # optional
    [set]                           # fixed overrides, applied to every run (TOML values)
    "run.duration" = 60
    "channel.model" = "acoustic"
    [grid]                          # swept keys, each a non-empty array of values; the runs are
    "channel.drop_prob" = [0.0, 0.2, 0.4]   # the Cartesian product, first key slowest
    "run.seed" = [0, 1]             # the seed key: figures show means and bands over it
    [analysis]
    settle_s = 40.0                 # statistics over t >= settle_s (default 40 s)
    engine = "inprocess"            # or "distributed": one `shoal run`-like run per point

Keys are dotted scenario key paths exactly as ``--set`` takes them (``vehicles.1.comm_period``);
TOML sub-tables (``[grid.channel] drop_prob = [...]``) are the same keys. Everything is checked
before anything runs: unknown sweep keys, empty grids, a key both set and swept, and every grid
point's scenario is built, so a value that makes an invalid scenario fails the sweep up front,
naming the key, and nothing is written.

OUT (``-o``, refused if not empty): ``results.csv`` (one row per run: ``run``, the swept values,
then the metrics of ``METRIC_DOC``; the columns are fixed before any run, ``columns``), ``sweep.toml``
(the resolved sweep: ``base = "base.toml"``, every default filled in; ``shoal sweep OUT/sweep.toml``
repeats the sweep), ``base.toml`` (the base scenario file as read), ``aoi_samples.npz`` (per run,
the followers' age of information after ``settle_s``, at most ``AOI_SAMPLES_MAX`` samples),
``figures/`` (``coordinator.plots.sweep``) and, for the distributed engine, ``runs/<run>/`` with
each run's log. A row lands in results.csv as its run finishes (``coordinator.sweep.results``);
``shoal sweep --resume OUT`` keeps the finished rows of an interrupted sweep and runs the others.
"""

from __future__ import annotations

import copy
import io
import itertools
import json
import math
import os
import sys
import time
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from channel.emulation import DELIVERED, DROP_COLLISION, DROP_HALF_DUPLEX, DROPPED, SUPERSEDED, WAITED
from coordinator.engines.cluster import LOCAL, DaskCluster, dask_distributed
from coordinator.engines.dispatch import run_engine
from coordinator.engines.options import EngineOptions
from coordinator.engines.pool import Executor, LocalPool, run_parallel
from coordinator.engines.results import FormationResult
from coordinator.plots.style import FigureStyle
from coordinator.plots.workers import FigureWorkers
from coordinator.reports.formation import pair_label, path_error, phase_at, target_distances
from coordinator.reports.observers import T_EPS
from coordinator.scenario.size import check, sweep_size
from coordinator.scenario.spec import Scenario, ScenarioError, apply_override, from_dict, toml_value
from coordinator.sweep.results import RESULTS, ResultsFile, appending, finish, read_finished

SEED_KEY = "run.seed"
MEDIUM_LOSSES = (DROP_COLLISION, DROP_HALF_DUPLEX)
ENGINES = ("inprocess", "distributed")
DEFAULT_SETTLE_S = 40.0
#: Most age-of-information samples kept per run for the histograms.
AOI_SAMPLES_MAX = 4000
TOP_KEYS = ("base", "description", "set", "grid", "analysis", "provenance")
ANALYSIS_KEYS = ("settle_s", "engine")

#: The metric columns of results.csv (``<f>`` a follower, ``<v>`` any vehicle, ``<a-b>`` a pair).
#: Everything is over t >= settle_s (messages: sent at t >= settle_s) unless said otherwise.
METRIC_DOC: Mapping[str, str] = {
    "s_tilde_rms": "RMS of the coordination error s̃ over every follower's samples, rad",
    "s_tilde_max": "max |s̃| over the followers, rad",
    "dist_err_rms": "RMS over every vehicle pair of |p_a − p_b| − |ι_a − ι_b| (phase target), m",
    "dist_err_max": "max |distance error| over the pairs, m",
    "path_err_rms": "RMS over the vehicles of max(|x_e|, |y_e|, |z_e|), m",
    "delivery": "delivered / (delivered + dropped) over every receiver",
    "delivery_whole_run": "the same over every message of the run",
    "delivered": "messages delivered, all receivers",
    "dropped": "messages dropped by the channel (range, loss, outage, topology) that would have "
    "arrived before the end of the run (a message still under way at the end is neither), all receivers",
    "superseded": "messages that arrived after a newer one of the same sender, all receivers",
    "delay_mean_s": "mean channel delay of the delivered messages, s",
    "aoi_mean_s": "mean age of information of the followers (pooled), s",
    "aoi_p95_s": "95th percentile of the followers' age of information, s",
    "aoi_max_s": "largest age of information of a follower, s",
    "msgs_per_s": "coordination messages sent per vehicle and second over the whole run (mean over vehicles)",
    "leader_msgs_per_s": "the leader's messages per second over the whole run",
    "inter_event_p05_s": "5th percentile of the time between two of the leader's messages (whole run), s",
    "inter_event_p50_s": "median time between two of the leader's messages, s",
    "inter_event_p95_s": "95th percentile of the time between two of the leader's messages, s",
    "lost_on_medium": "messages lost to a collision or to half-duplex on a shared medium, all receivers",
    "waited_mean_s": "mean wait of a due message for its transmit opportunity (event trigger under "
    "TDMA), every vehicle, s",
    "s_tilde_rms_<f>": "RMS s̃ of follower f, rad",
    "s_tilde_max_<f>": "max |s̃| of follower f, rad",
    "dist_err_rms_<a-b>": "RMS distance error of the pair a-b, m",
    "delivery_<v>": "delivery ratio at receiver v",
    "wall_s": "wall-clock time of the run (for the distributed engine including start-up), s",
    "error": "empty, or why the run failed (its metrics are then empty)",
}


class SweepError(ScenarioError):
    """A sweep file is invalid; the message names the key."""


@dataclass(frozen=True)
class SweepSpec:
    """A validated SWEEP.toml (keys and values as given; the scenarios are built by ``points``)."""

    source: str  # the sweep file's name, for messages
    base: Path  # the base scenario file
    base_text: str
    fixed: tuple[tuple[str, Any], ...]  # [set], in file order
    grid: tuple[tuple[str, tuple[Any, ...]], ...]  # [grid], in file order
    settle_s: float = DEFAULT_SETTLE_S
    engine: str = "inprocess"
    description: str = ""

    @property
    def keys(self) -> list[str]:
        return [k for k, _ in self.grid]

    @property
    def size(self) -> int:
        return math.prod(len(v) for _, v in self.grid)


@dataclass(frozen=True)
class Point:
    label: str  # r000, r001, … in grid order
    values: tuple[tuple[str, Any], ...]  # (key, value) per swept key
    scenario: Scenario


@dataclass(frozen=True)
class PointResult:
    row: dict[str, Any]  # metrics (see METRIC_DOC), wall_s, error
    aoi: np.ndarray  # followers' age of information after settle_s, s (float32, downsampled)


#: The metrics of every run, before the per-vehicle ones (``metric_columns``).
SWEEP_METRICS = tuple(k for k in METRIC_DOC if "<" not in k and k not in ("wall_s", "error"))


def metric_columns(sc: Scenario) -> list[str]:
    """The metric columns of a run of ``sc``, in the order ``point_metrics`` gives them: the sweep
    metrics, then per follower RMS and max s̃, per pair RMS distance error, per vehicle delivery."""
    names = [v.name for v in sc.vehicles]
    per_follower = [f"{m}_{f}" for f in names[1:] for m in ("s_tilde_rms", "s_tilde_max")]
    pairs = [f"dist_err_rms_{pair_label(a, b)}" for a, b in itertools.combinations(names, 2)]
    return [*SWEEP_METRICS, *per_follower, *pairs, *(f"delivery_{n}" for n in names)]


def columns(keys: Sequence[str], pts: Sequence[Point]) -> list[str]:
    """The columns of results.csv, fixed before any run: ``run``, the swept ``keys``, the metric
    columns of every point (in grid order, each once), ``wall_s``, ``error``."""
    cols = dict.fromkeys(["run", *keys])
    for p in pts:
        cols.update(dict.fromkeys(metric_columns(p.scenario)))
    return [*cols, "wall_s", "error"]


# --- the sweep file ------------------------------------------------------------------------------


def _flatten(table: Mapping[str, Any], where: str, prefix: str = "") -> list[tuple[str, Any]]:
    """``{"channel": {"drop_prob": x}, "run.seed": y}`` → ``[("channel.drop_prob", x), ("run.seed", y)]``."""
    out: list[tuple[str, Any]] = []
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out += _flatten(v, where, key + ".")
        else:
            parts = key.split(".")
            if not all(p.strip() == p and p for p in parts):
                raise SweepError(f"{where}.{key}: not a dotted key path like channel.drop_prob")
            out.append((key, v))
    seen: set[str] = set()
    for k, _ in out:
        if k in seen:
            raise SweepError(f"{where}.{k}: given twice")
        seen.add(k)
    return out


def _same(a: Any, b: Any) -> bool:
    """Equal values (0 and 0.0 are the same value; true and 1 are not)."""
    return bool(a == b) and isinstance(a, bool) == isinstance(b, bool)


def _resolve_base(text: str, sweep_dir: Path) -> Path:
    from coordinator.scenario.builtin import resolve_scenario_path

    local = sweep_dir / text
    if local.is_file():
        return local
    return resolve_scenario_path(text)


def parse_sweep(raw: Mapping[str, Any], source: str = "sweep", sweep_dir: Path = Path(".")) -> SweepSpec:
    """Validate a parsed SWEEP.toml table (the scenarios are built and checked by ``points``)."""
    if extra := sorted(set(raw) - set(TOP_KEYS)):
        raise SweepError(f"{source}: top level: unknown keys {extra}; allowed {list(TOP_KEYS)}")
    base_arg = raw.get("base")
    if not isinstance(base_arg, str) or not base_arg:
        raise SweepError(f"{source}: base: a scenario file or built-in name is required, got {base_arg!r}")
    try:
        base = _resolve_base(base_arg, sweep_dir)
    except ScenarioError as exc:
        raise SweepError(f"{source}: base: {exc}") from None
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise SweepError(f"{source}: description: must be a string, got {description!r}")
    for section in ("set", "grid", "analysis"):
        if section in raw and not isinstance(raw[section], dict):
            raise SweepError(f"{source}: {section}: must be a table, got {raw[section]!r}")
    fixed = _flatten(raw.get("set", {}), "set")
    grid_items = _flatten(raw.get("grid", {}), "grid")
    if not grid_items:
        raise SweepError(f'{source}: grid: no swept keys; give at least one, e.g. "run.seed" = [0, 1]')
    grid: list[tuple[str, tuple[Any, ...]]] = []
    for key, values in grid_items:
        if not isinstance(values, list):
            raise SweepError(
                f"{source}: grid.{key}: must be an array of values, got {values!r} "
                "(a fixed value goes in [set])"
            )
        if not values:
            raise SweepError(f"{source}: grid.{key}: empty array; give at least one value")
        for i, v in enumerate(values):
            if any(_same(v, w) for w in values[:i]):
                raise SweepError(f"{source}: grid.{key}: value {v!r} listed twice")
        if any(key == k for k, _ in fixed):
            raise SweepError(f"{source}: grid.{key}: also in [set]; a key is either fixed or swept")
        grid.append((key, tuple(values)))
    analysis = raw.get("analysis", {})
    if extra := sorted(set(analysis) - set(ANALYSIS_KEYS)):
        raise SweepError(f"{source}: analysis: unknown keys {extra}; allowed {list(ANALYSIS_KEYS)}")
    settle = analysis.get("settle_s", DEFAULT_SETTLE_S)
    if isinstance(settle, bool) or not isinstance(settle, int | float) or not (0 <= settle < math.inf):
        raise SweepError(
            f"{source}: analysis.settle_s: must be a finite number of seconds >= 0, got {settle!r}"
        )
    engine = analysis.get("engine", "inprocess")
    if engine not in ENGINES:
        raise SweepError(f"{source}: analysis.engine: must be one of {list(ENGINES)}, got {engine!r}")
    try:
        base_text = base.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepError(f"{source}: base: cannot read {base}: {exc}") from None
    return SweepSpec(source, base, base_text, tuple(fixed), tuple(grid), float(settle), engine, description)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (``path``, or the name of a built-in one)."""
    p = Path(path)
    if not p.is_file():
        from coordinator.scenario.builtin import builtin_dir

        builtin = builtin_dir() / f"{str(path).removesuffix('.toml')}.toml"
        if not builtin.is_file():
            raise SweepError(f"{path}: no such sweep file")
        p = builtin
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{p.name}: not valid TOML: {exc}") from None
    return parse_sweep(raw, p.name, p.parent)


def _apply(raw: dict[str, Any], key: str, value: Any, where: str) -> None:
    try:
        apply_override(raw, key.split("."), copy.deepcopy(value))
    except ScenarioError as exc:
        msg = str(exc).removeprefix("--set ")
        raise SweepError(f"{where}.{key}: {msg.removeprefix(key + ': ')}") from None


def _describe(values: Sequence[tuple[str, Any]]) -> str:
    return ", ".join(f"{k} = {toml_value(v)}" for k, v in values)


def points(spec: SweepSpec) -> list[Point]:
    """Every grid point's scenario, built and validated; the first invalid one is a ``SweepError``."""
    src = spec.source
    try:
        base_raw = tomllib.loads(spec.base_text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{src}: base: {spec.base.name}: not valid TOML: {exc}") from None
    for key, value in spec.fixed:
        _apply(base_raw, key, value, f"{src}: set")
    width = max(3, len(str(spec.size - 1)))
    out: list[Point] = []
    failures: list[str] = []
    for i, combo in enumerate(itertools.product(*(vals for _, vals in spec.grid))):
        values = tuple(zip(spec.keys, combo, strict=True))
        where = f"{src}: grid point {i + 1} of {spec.size} ({_describe(values)})"
        raw = copy.deepcopy(base_raw)
        try:
            for key, value in values:
                _apply(raw, key, value, where + ": grid")
            sc = from_dict(raw, spec.base.name)
            _check_point(sc, spec)
        except ScenarioError as exc:
            msg = str(exc)
            failures.append(msg if msg.startswith(where) else f"{where}: {msg}")
            continue
        out.append(Point(f"r{i:0{width}d}", values, sc))
    if failures:
        more = f"\n(and {len(failures) - 1} more grid point(s) fail)" if len(failures) > 1 else ""
        raise SweepError(failures[0] + more + "\nnothing was run")
    return out


def _check_point(sc: Scenario, spec: SweepSpec) -> None:
    if len(sc.vehicles) < 2:
        raise ScenarioError("vehicles: a sweep needs a formation scenario (a leader and followers)")
    if len(sc.run.observers) != 1:
        raise ScenarioError(
            f"run.observers: a formation run uses one observer on every vehicle, got {list(sc.run.observers)}"
        )
    if spec.settle_s >= sc.run.duration:
        raise ScenarioError(
            f"analysis.settle_s: {spec.settle_s:g} s leaves no samples in a run of run.duration = "
            f"{sc.run.duration:g} s"
        )


def sweep_toml(spec: SweepSpec, provenance: Mapping[str, str] = {}) -> str:  # noqa: B006 (read only)
    """The resolved sweep (base = "base.toml" next to it, defaults filled in) as TOML."""

    def q(key: str) -> str:
        return toml_value(key)

    lines = ["# shoal sweep, resolved: `shoal sweep sweep.toml` in this directory repeats it", ""]
    lines.append('base = "base.toml"')
    if spec.description:
        lines.append(f"description = {toml_value(spec.description)}")
    lines += ["", "[set]"] + [f"{q(k)} = {toml_value(v)}" for k, v in spec.fixed]
    lines += ["", "[grid]"] + [f"{q(k)} = {toml_value(list(v))}" for k, v in spec.grid]
    lines += ["", "[analysis]", f"settle_s = {spec.settle_s!r}", f"engine = {toml_value(spec.engine)}"]
    if provenance:
        lines += ["", "[provenance]"] + [f"{k} = {toml_value(v)}" for k, v in provenance.items()]
    return "\n".join(lines) + "\n"


# --- one run -------------------------------------------------------------------------------------


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan


def _max_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else math.nan


def _ratio(a: int, b: int) -> float:
    return a / (a + b) if a + b else math.nan


def point_metrics(sc: Scenario, res: FormationResult, settle_s: float) -> PointResult:
    """The metrics of one run over t >= ``settle_s`` (``METRIC_DOC``), and the AoI samples kept."""
    names = [v.name for v in sc.vehicles]
    followers = names[1:]
    trajs = {n: res.vehicles[n].traj for n in names}
    t = np.asarray(trajs[names[0]]["t"], dtype=float)
    keep = t >= settle_s - T_EPS

    def arr(n: str, key: str) -> np.ndarray:
        return np.asarray(trajs[n][key], dtype=float)[keep]

    per: dict[str, float] = {}
    st = {f: arr(f, "s_tilde") for f in followers}
    for f in followers:
        per[f"s_tilde_rms_{f}"] = _rms(st[f])
        per[f"s_tilde_max_{f}"] = _max_abs(st[f])
    st_all = np.concatenate(list(st.values()))

    switch = None if sc.switch is None else sc.switch.time
    iotas = {v.name: v.iota for v in sc.vehicles}
    targets = [target_distances(iotas, p) for p in range(1 if switch is None else 2)]
    phase = phase_at(t[keep], switch)
    pos = {n: np.stack([arr(n, k) for k in ("x", "y", "z")]) for n in names}
    errs = []
    for a, b in itertools.combinations(names, 2):
        p = pair_label(a, b)
        tgt = np.array([tg[p] for tg in targets])[phase]
        e = np.linalg.norm(pos[a] - pos[b], axis=0) - tgt
        per[f"dist_err_rms_{p}"] = _rms(e)
        errs.append(e)
    dist_all = np.concatenate(errs)
    path_all = np.concatenate([path_error(trajs[n])[keep] for n in names])

    delivered = dropped = superseded = all_delivered = all_dropped = 0
    delays: list[np.ndarray] = []
    for n in names:
        ev = res.events[n]
        outcome = ev[:, 4]
        after = ev[:, 2] >= settle_s - T_EPS
        # a drop is decided soon after sending, a delivery only on arrival: count a dropped message
        # only if it would have arrived within the run, so a long delay does not bias the ratio
        arrive = np.ceil((ev[:, 2] + ev[:, 5]) * sc.run.rate - 1e-9)
        dropped_in_run = np.isin(outcome, DROPPED) & (arrive <= sc.run.steps - 1)
        d = int(np.count_nonzero(after & (outcome == DELIVERED)))
        x = int(np.count_nonzero(after & dropped_in_run))
        per[f"delivery_{n}"] = _ratio(d, x)
        delivered, dropped = delivered + d, dropped + x
        superseded += int(np.count_nonzero(after & (outcome == SUPERSEDED)))
        all_delivered += int(np.count_nonzero(outcome == DELIVERED))
        all_dropped += int(np.count_nonzero(dropped_in_run))
        delays.append(ev[after & (outcome == DELIVERED), 5])
    delay = np.concatenate(delays)

    lost_on_medium = sum(
        int(np.count_nonzero((ev[:, 2] >= settle_s - T_EPS) & np.isin(ev[:, 4], MEDIUM_LOSSES)))
        for ev in (res.events[n] for n in names)
    )
    waits = np.concatenate([ev[(ev[:, 4] == WAITED) & (ev[:, 0] == i), 5] for i, ev in
                            enumerate(res.events[n] for n in names)])  # fmt: skip
    leader_t = np.unique(
        np.concatenate([ev[ev[:, 0] == 0, 2] for n, ev in res.events.items() if n != names[0]])
    )
    gaps = np.diff(leader_t)
    sent = [res.sent.get(n, 0) for n in names]
    quant = (lambda q: float(np.percentile(gaps, q))) if gaps.size else (lambda q: math.nan)
    aoi = np.concatenate([arr(f, "aoi") for f in followers])
    row: dict[str, Any] = {
        "s_tilde_rms": _rms(st_all),
        "s_tilde_max": _max_abs(st_all),
        "dist_err_rms": _rms(dist_all),
        "dist_err_max": _max_abs(dist_all),
        "path_err_rms": _rms(path_all),
        "delivery": _ratio(delivered, dropped),
        "delivery_whole_run": _ratio(all_delivered, all_dropped),
        "delivered": delivered,
        "dropped": dropped,
        "superseded": superseded,
        "delay_mean_s": float(np.mean(delay)) if delay.size else math.nan,
        "aoi_mean_s": float(np.mean(aoi)) if aoi.size else math.nan,
        "aoi_p95_s": float(np.percentile(aoi, 95)) if aoi.size else math.nan,
        "aoi_max_s": _max_abs(aoi),
        "msgs_per_s": float(np.mean(sent)) / sc.run.duration,
        "leader_msgs_per_s": sent[0] / sc.run.duration,
        "inter_event_p05_s": quant(5),
        "inter_event_p50_s": quant(50),
        "inter_event_p95_s": quant(95),
        "lost_on_medium": lost_on_medium,
        "waited_mean_s": float(np.mean(waits)) if waits.size else math.nan,
        **per,
    }
    stride = max(1, math.ceil(aoi.size / AOI_SAMPLES_MAX))
    return PointResult(row, aoi[::stride].astype(np.float32))


def run_point(
    sc: Scenario,
    settle_s: float,
    opts: EngineOptions,
    run_dir: str | None = None,
    *,
    progress: Any = None,
) -> PointResult:
    """One grid point: run ``sc`` on the engine of ``opts`` and reduce it to a row (a worker returns
    this, not trajectories); ``run_dir``: where a distributed run puts its log and processes' logs.

    A run that raises gives a row with only ``wall_s`` and ``error``, so one failed point does not
    lose the others.
    """
    t0 = time.perf_counter()
    try:
        res = run_engine(
            sc, sc.run.observers[0], opts, None if run_dir is None else Path(run_dir), "run", progress
        )
        out = point_metrics(sc, res, settle_s)
        error = "; ".join(res.errors)
    except Exception as exc:  # a failed point is reported in its row, the sweep goes on
        out, error = PointResult({}, np.zeros(0, np.float32)), f"{type(exc).__name__}: {exc}"
    if progress is not None:  # the engines' last report may fall short of the end
        progress(sc.run.duration, sc.run.duration)
    out.row["wall_s"] = round(time.perf_counter() - t0, 3)
    out.row["error"] = error
    return out


# --- the whole sweep -----------------------------------------------------------------------------


class SweepProgress:
    """One status line for the whole sweep: runs finished of N, simulated seconds per wall second, ETA.

    Called as ``progress(run, done, total)``. On a terminal the line is redrawn in place; in a log a
    line is written when a run finishes (at most about 20 lines per sweep).
    """

    def __init__(self, labels: Sequence[str], stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.frac = dict.fromkeys(labels, 0.0)
        self.sim = dict.fromkeys(labels, 0.0)
        self.t0 = time.perf_counter()
        self.tty = self.stream.isatty()
        self._printed = -1

    def __call__(self, name: str, done: float, total: float) -> None:
        self.frac[name] = min(1.0, done / total) if total > 0 else 1.0
        self.sim[name] = done
        n = len(self.frac)
        finished = sum(f >= 1.0 for f in self.frac.values())
        step = max(1, n // 20)
        if not self.tty and (finished == self._printed or (finished % step and finished != n)):
            return
        self._printed = finished
        wall = time.perf_counter() - self.t0
        frac = sum(self.frac.values()) / n
        eta = f"ETA {wall * (1 - frac) / frac:5.0f} s" if 0.05 <= frac < 1 else " " * 9
        bar = "#" * int(25 * frac) + "." * (25 - int(25 * frac))
        rate = sum(self.sim.values()) / wall if wall > 0 else 0.0
        line = f"[{bar}] {finished}/{n} runs  {rate:6.1f} sim-s per wall-s  {wall:6.1f} s  {eta}"
        end = "\n" if finished == n or not self.tty else "\r"
        print(line, end=end, file=self.stream, flush=True)


def failed_point(label: str, exc: Exception) -> PointResult:
    """The row of a run whose worker was lost or whose task was cancelled (``run_point`` itself
    turns what a run raises into its row): only ``error``; ``wall_s`` is not known."""
    return PointResult({"wall_s": None, "error": f"{type(exc).__name__}: {exc}"}, np.zeros(0, np.float32))


def run_sweep(
    pts: Sequence[Point],
    settle_s: float,
    out: Path,
    opts: EngineOptions,
    executor: Executor | None = None,
    progress: Any = None,
    on_done: Callable[[str, PointResult], None] | None = None,
) -> dict[str, PointResult]:
    """Run every point on the engine of ``opts`` and ``executor`` (default: in-process runs on
    every core, distributed ones one at a time, each in ``out/runs/<run>``); ``on_done(run,
    result)`` as each run finishes. A run lost with its worker is a row with its error."""
    distributed = opts.engine == "distributed"
    tasks = {
        p.label: (p.scenario, settle_s, opts, str(out / "runs" / p.label) if distributed else None)
        for p in pts
    }
    executor = executor or LocalPool(1 if distributed else None)
    return run_parallel(run_point, tasks, progress, executor, on_done=on_done, failed=failed_point)


def prepare_out_dir(out: Path | None, spec: SweepSpec) -> Path:
    """Create OUT; refuse a non-empty one, so no earlier result is overwritten."""
    if out is None:
        out = Path("runs") / f"sweep-{Path(spec.source).stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise SweepError(f"{out}: output directory exists and is not empty; choose another -o")
    (out / "figures").mkdir(parents=True, exist_ok=True)
    return out


@dataclass(frozen=True)
class Placement:
    """Where a sweep's runs go: the ``executor``, how many run at once (``jobs``, for the size
    estimate; 1 for a remote scheduler, whose workers this machine does not see) and the words for
    the status line."""

    executor: Executor
    jobs: int
    words: str


def placement(scheduler: str | None, jobs: int | None, engine: str, runs: int) -> Placement:
    """The executor of ``runs`` runs: the local pool (``jobs`` processes, default every core
    in-process and one at a time distributed), or with ``scheduler`` a Dask cluster (``local``:
    one of ``jobs`` workers on this machine, default every core; else the scheduler's address)."""
    if jobs is not None and jobs < 1:
        raise SweepError(f"--jobs: must be >= 1, got {jobs}")
    if scheduler is None:
        n = max(1, min(jobs or (1 if engine == "distributed" else os.cpu_count() or 1), runs))
        return Placement(LocalPool(n), n, f"{n} job(s)")
    if engine == "distributed":
        raise SweepError(
            "--scheduler: Dask workers run the in-process engine (a distributed-engine run already "
            "uses every core of its machine); drop --scheduler or use --engine inprocess"
        )
    dask_distributed()  # not installed: the one-line error, before anything is written
    if scheduler == LOCAL:
        n = max(1, min(jobs or os.cpu_count() or 1, runs))
        return Placement(DaskCluster(LOCAL, n), n, f"a local Dask cluster of {n} worker(s)")
    if jobs is not None:
        raise SweepError(
            f"--jobs: the workers of the scheduler at {scheduler} run the sweep; -j is for the local "
            "pool and --scheduler local"
        )
    cluster = DaskCluster(scheduler)
    cluster.probe()
    return Placement(cluster, 1, f"the Dask scheduler at {scheduler}")


def resumed_sweep(out: Path) -> Path:
    """The sweep.toml of the sweep output directory ``out`` (``--resume``); a one-line error if
    there is none."""
    if not out.is_dir():
        raise SweepError(f"--resume {out}: no such directory")
    if not (out / "sweep.toml").is_file():
        raise SweepError(
            f"--resume {out}: no sweep.toml here; --resume needs the output directory of a shoal sweep"
        )
    return out / "sweep.toml"


def _sweep_spec(
    path: str | Path | None, resume: Path | None, engine: str | None, options: EngineOptions | None
) -> tuple[SweepSpec, EngineOptions]:
    """The sweep to run (the file ``path``, or the sweep.toml of ``resume``) with ``engine`` if
    given, and the engine options of its runs."""
    from dataclasses import replace

    if resume is not None and path is not None:
        raise SweepError("shoal sweep --resume: SWEEP cannot be given: the output directory says what runs")
    if resume is None and path is None:
        raise SweepError("shoal sweep: give a SWEEP file, or --resume OUT")
    spec = load_sweep(resumed_sweep(resume) if resume is not None else str(path))
    if engine is not None:
        if engine not in ENGINES:
            raise SweepError(f"--engine: must be one of {list(ENGINES)}, got {engine!r}")
        spec = replace(spec, engine=engine)
    try:
        return spec, replace(options or EngineOptions(), engine=spec.engine)
    except ValueError as exc:
        raise SweepError(f"shoal sweep: {exc}") from None


def _start_out(out: Path | None, spec: SweepSpec, pts: Sequence[Point]) -> Path:
    """A new OUT holding base.toml and the resolved sweep.toml."""
    from coordinator.scenario.provenance import with_provenance

    out = prepare_out_dir(out, spec)
    provenance = dict(with_provenance(pts[0].scenario).provenance)
    (out / "base.toml").write_text(spec.base_text, encoding="utf-8")
    (out / "sweep.toml").write_text(sweep_toml(spec, provenance), encoding="utf-8")
    return out


def _run_into(
    table: ResultsFile,
    todo: Sequence[Point],
    spec: SweepSpec,
    opts: EngineOptions,
    where: Placement,
    progress: SweepProgress,
    rows: dict[str, dict[str, Any]],
    aoi: dict[str, np.ndarray],
) -> None:
    """Run ``todo``; each run's row and AoI samples land in ``table``, ``rows`` and ``aoi`` as it
    finishes."""
    by_label = {p.label: p for p in todo}

    def landed(label: str, res: PointResult) -> None:
        rows[label] = {"run": label, **dict(by_label[label].values), **res.row}
        aoi[label] = res.aoi
        table.add(label, rows[label], res.aoi)
        duration = by_label[label].scenario.run.duration
        progress(label, duration, duration)  # a run lost with its worker has ended too

    run_sweep(todo, spec.settle_s, table.out, opts, where.executor, progress, landed)


def sweep_command(
    path: str | Path | None,
    out: Path | None = None,
    jobs: int | None = None,
    engine: str | None = None,
    stream: TextIO | None = None,
    options: EngineOptions | None = None,
    style: FigureStyle | None = None,
    quiet: bool = False,
    allow_large: bool = False,
    scheduler: str | None = None,
    resume: Path | None = None,
) -> int:
    """``shoal sweep``: validate everything, run, write OUT; 0 if every run succeeded, else 1.
    ``engine`` overrides ``[analysis] engine``; ``options``: the other engine options (router,
    clock, hang timeout), for every run of the sweep; ``scheduler``: run on Dask (``placement``);
    ``resume``: the output directory of an interrupted sweep (then no ``path``, no ``out``), whose
    finished runs are kept and the others run; a sweep estimated beyond the machine
    (``coordinator.scenario.size``) is refused unless ``allow_large``."""
    from coordinator.plots import sweep as sweep_plots

    err = stream if stream is not None else sys.stderr
    if resume is not None and out is not None:
        raise SweepError("shoal sweep --resume: -o cannot be given: the results go back into the directory")
    spec, opts = _sweep_spec(path, resume, engine, options)
    pts = points(spec)  # every scenario checked before anything is written or run
    cols = columns(spec.keys, pts)
    kept = {} if resume is None else read_finished(resume, cols, {p.label: dict(p.values) for p in pts})
    todo = [p for p in pts if p.label not in kept]
    where = placement(scheduler, jobs, spec.engine, len(todo))
    if todo and not allow_large:
        size = sweep_size([p.scenario for p in todo], spec.engine, where.jobs)
        check(todo[0].scenario, size, resume or out or Path("runs"), sweep=True)
    out = resume if resume is not None else _start_out(out, spec, pts)
    info = io.StringIO() if quiet else err  # --quiet: failures and the summary only
    again = "" if resume is None else f" (resumed: {len(kept)} finished run(s) kept)"
    print(
        f"shoal: sweep {spec.source}: {len(todo)} runs of {spec.base.name} over {spec.keys}{again}, "
        f"{spec.engine} engine, {where.words}, statistics after {spec.settle_s:g} s -> {out}",
        file=info,
    )
    rows = {label: row for label, (row, _) in kept.items()}
    aoi = {label: samples for label, (_, samples) in kept.items()}
    t0 = time.perf_counter()
    with FigureWorkers(style=style) as workers:  # started now: their matplotlib import overlaps the runs
        with appending(out, cols, [rows[p.label] for p in pts if p.label in rows]) as table:
            try:
                progress = SweepProgress([p.label for p in todo], info)
                _run_into(table, todo, spec, opts, where, progress, rows, aoi)
            except KeyboardInterrupt:
                print(f"shoal: sweep interrupted: {len(rows)} of {len(pts)} runs are in {out / RESULTS}; "
                      f"`shoal sweep --resume {out}` runs the others", file=err)  # fmt: skip
                raise
        wall = time.perf_counter() - t0
        grid_rows = [rows[p.label] for p in pts]
        samples = {p.label: aoi[p.label] for p in pts}
        finish(out, grid_rows, cols, samples)
        drawing = workers.submit(
            sweep_plots.sweep_figures(grid_rows, spec.grid, samples, out / "figures", SEED_KEY)
        )
        figures = [f.result() for f in drawing]
    failed = {r["run"]: r["error"] for r in grid_rows if r["error"]}
    for label, msg in failed.items():
        print(f"shoal: run {label} failed: {msg}", file=err)
    print(
        f"shoal: wrote {out / RESULTS} ({len(grid_rows)} rows) and {len(figures)} figures in {wall:.1f} s",
        file=info,
    )
    summary = {
        "out": str(out), "runs": len(grid_rows), "columns": cols, "wall_s": round(wall, 1),
        "results": str(out / RESULTS), "figures": [str(f) for f in figures], "failed": failed,
    }  # fmt: skip
    print(json.dumps(summary, indent=2))
    return 1 if failed else 0
