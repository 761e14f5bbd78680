"""The grid of a sweep: every run's scenario (the base, the ``[set]`` overrides, the point's values
and the replication), built and validated before anything runs, and the columns of results.csv
(docs/outputs.md §4).

Grid point i runs ``replications`` times, replication k with ``run.replication = k``: the base's
``[vary]`` draws of replication k and the seed ``run.seed + k`` (``coordinator.scenario.vary``).
The replication, not the point, picks the draws, so every point runs the same situations (common
random numbers). Labels: ``r003`` (point 3) with one replication, ``r003-07`` (point 3,
replication 7) with more.
"""

from __future__ import annotations

import copy
import itertools
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from coordinator.scenario.spec import Scenario, ScenarioError, apply_override, from_dict, toml_value
from coordinator.sweep.metrics import metric_columns
from coordinator.sweep.spec import REPLICATION_KEY, SweepError, SweepSpec

RUN_COLUMNS = ("replication", "seed")  # after the swept keys: the run's replication k and run.seed


@dataclass(frozen=True)
class Point:
    """One run of the sweep: a grid point's replication."""

    label: str  # r000, r001, … in grid order; r000-00, r000-01, … with replications
    values: tuple[tuple[str, Any], ...]  # (key, value) per swept key
    scenario: Scenario
    replication: int = 0

    @property
    def cells(self) -> dict[str, Any]:
        """The cells of its row that say which run it is: the swept values, then ``RUN_COLUMNS``."""
        return {**dict(self.values), "replication": self.replication, "seed": self.scenario.run.seed}


def columns(keys: Sequence[str], pts: Sequence[Point]) -> list[str]:
    """The columns of results.csv, fixed before any run: ``run``, the swept ``keys``,
    ``replication``, ``seed``, the metric columns of every point (in grid order, each once),
    ``wall_s``, ``error``."""
    cols = dict.fromkeys(["run", *keys, *RUN_COLUMNS])
    for p in pts:
        cols.update(dict.fromkeys(metric_columns(p.scenario)))
    return [*cols, "wall_s", "error"]


def _apply(raw: dict[str, Any], key: str, value: Any, where: str) -> None:
    try:
        apply_override(raw, key.split("."), copy.deepcopy(value))
    except ScenarioError as exc:
        msg = str(exc).removeprefix("--set ")
        raise SweepError(f"{where}.{key}: {msg.removeprefix(key + ': ')}") from None


def _describe(values: Sequence[tuple[str, Any]]) -> str:
    return ", ".join(f"{k} = {toml_value(v)}" for k, v in values)


def label(i: int, k: int, spec: SweepSpec) -> str:
    """Run ``k`` of grid point ``i``: ``r003`` with one replication, ``r003-07`` with more."""
    point = f"r{i:0{max(3, len(str(spec.size - 1)))}d}"
    return point if spec.replications == 1 else f"{point}-{k:0{max(2, len(str(spec.replications - 1)))}d}"


def points(spec: SweepSpec) -> list[Point]:
    """Every run's scenario (grid point by grid point, its replications in order), built and
    validated; the first invalid one is a ``SweepError``."""
    src = spec.source
    try:
        base_raw = tomllib.loads(spec.base_text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{src}: base: {spec.base.name}: not valid TOML: {exc}") from None
    for key, value in spec.fixed:
        _apply(base_raw, key, value, f"{src}: set")
    out: list[Point] = []
    failures: list[str] = []
    for i, combo in enumerate(itertools.product(*(vals for _, vals in spec.grid))):
        values = tuple(zip(spec.keys, combo, strict=True))
        for k in range(spec.replications):
            where = f"{src}: grid point {i + 1} of {spec.size} ({_describe(values)})"
            where += f", replication {k}" if spec.replications > 1 else ""
            raw = copy.deepcopy(base_raw)
            try:
                for key, value in [*values, (REPLICATION_KEY, k)]:
                    _apply(raw, key, value, where + ": grid")
                sc = from_dict(raw, spec.base.name)
                _check_point(sc, spec)
            except ScenarioError as exc:
                msg = str(exc)
                failures.append(msg if msg.startswith(where) else f"{where}: {msg}")
                continue
            out.append(Point(label(i, k, spec), values, sc, k))
    if failures:
        more = f"\n(and {len(failures) - 1} more run(s) fail)" if len(failures) > 1 else ""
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
