"""Runs: ``run`` makes one as ``shoal run`` does, ``open_run`` reads one ``shoal run`` made, and
``Run`` is a run directory read as tables.

A ``Run`` reads its directory when asked: ``trajectories/`` (one ``.npz`` per vehicle and
variant), ``metrics.json``, and the channel events of its run logs (``run*.mcap``); nothing is
held in memory but the events once read. What is in the directory: docs/outputs.md.
"""

from __future__ import annotations

import functools
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from coordinator.errors import ScenarioError
from coordinator.scenario.spec import Scenario
from shoal.errors import as_the_command_line_says
from shoal.scenarios import Overrides, override_texts, scenario_of
from shoal.tables import events_frame, trajectory_frame

if TYPE_CHECKING:
    import pandas as pd

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


@dataclass(frozen=True)
class Run:
    """A run directory of ``shoal run``, read as tables.

    ``kind`` is ``"formation"`` (Case 2: ``variants`` are the speed-law variants run, the
    scenario's own first, e.g. ``("B-tanh",)``) or ``"observers"`` (Case 1: one single-vehicle
    run per observer, ``variants`` are the observers, e.g. ``("fosmo", "smo", "ndo")``).
    ``vehicles``: the vehicles' names, the leader first. ``scenario``: the scenario as run.
    """

    run_dir: Path
    kind: str
    scenario: Scenario = field(repr=False)
    variants: tuple[str, ...]
    logs: dict[str, str] = field(repr=False)  # {variant: run log name}
    # the temporary directory that holds run_dir, removed with this Run (``run(out=None)``)
    keep_alive: tempfile.TemporaryDirectory[str] | None = field(default=None, repr=False, compare=False)

    @property
    def vehicles(self) -> tuple[str, ...]:
        """The vehicles' names in scenario order: the leader first."""
        return tuple(v.name for v in self.scenario.vehicles)

    def trajectory(self, vehicle: str, variant: str | None = None) -> pd.DataFrame:
        """The recorded trajectory of ``vehicle`` in ``variant`` (default: the first of
        ``variants``; in Case 1 an observer, ``trajectory("auv0", "smo")``): a DataFrame indexed
        by the simulated time ``t`` (s), one column per recorded field (``vehicle.fields``;
        Case 2 adds ``s_hat_l``, ``s_tilde`` and ``aoi``), with ``attrs["units"]`` and
        ``attrs["descriptions"]`` for every field. A vehicle lost mid-run has its rows up to
        its loss. An unknown vehicle or variant raises ``ScenarioError``."""
        variant = self._variant(variant)
        if vehicle not in self.vehicles:
            raise ScenarioError(f"{self.run_dir}: no vehicle {vehicle!r} (vehicles: {list(self.vehicles)})")
        d = self.run_dir / "trajectories"
        path = d / variant / f"{vehicle}.npz" if self.kind == "formation" else d / f"{variant}.npz"
        with np.load(path) as z:
            return trajectory_frame({k: z[k] for k in z.files})

    @property
    def events(self) -> pd.DataFrame:
        """Every channel event of every variant, one row each (``shoal.tables.EVENT_COLUMNS``):
        ``variant``, ``receiver`` and ``src`` (names), ``src_index``, ``seq``, ``t_sent`` (s),
        ``step``, ``outcome`` (the ``channel.events.Outcome`` label: ``delivered``, ``loss``,
        …) and ``delay`` (s); units and descriptions in ``attrs``. A Case 1 run has none."""
        return self._event_table.copy()

    @functools.cached_property
    def _event_table(self) -> pd.DataFrame:
        """The events, read from the run logs once."""
        from shoal.logs import channel_events

        logs = {v: channel_events(self.run_dir / f"{self.logs[v]}.mcap") for v in self.variants}
        return events_frame(logs, self.vehicles)

    @property
    def metrics(self) -> dict[str, Any]:
        """``metrics.json`` as a dict (docs/outputs.md §2 for Case 1, §3 for Case 2)."""
        loaded: dict[str, Any] = json.loads((self.run_dir / "metrics.json").read_text(encoding="utf-8"))
        return loaded

    def figures(self, out: str | os.PathLike[str] | None = None) -> list[Path]:
        """The figure files of the run (``figures/``, sorted); with ``out``, the figures drawn
        again from the run logs into the directory ``out`` (made if missing) by the figure
        functions ``shoal analyze`` uses, and those files."""
        if out is None:
            return sorted(p for p in (self.run_dir / "figures").rglob("*") if p.suffix in FIGURE_SUFFIXES)
        from coordinator.runs.analyze import redraw_figures

        return redraw_figures(self.run_dir, Path(out))

    def _variant(self, variant: str | None) -> str:
        if variant is None:
            return self.variants[0]
        if variant not in self.variants:
            raise ScenarioError(f"{self.run_dir}: no variant {variant!r} (variants: {list(self.variants)})")
        return variant


def open_run(run_dir: str | os.PathLike[str]) -> Run:
    """The run directory ``run_dir`` that ``shoal run`` (or ``shoal.run``) made. A directory that
    is none, or whose analysis did not finish (no ``metrics.json``: ``shoal analyze RUN_DIR``
    makes it), raises ``ScenarioError``."""
    from coordinator.runs.analyze import read_plan

    d = Path(run_dir)
    with as_the_command_line_says():
        plan = read_plan(d)
    if not (d / "metrics.json").is_file():
        raise ScenarioError(
            f"{d}: no metrics.json: the analysis did not finish; `shoal analyze {d}` makes it"
        )
    return Run(d, plan.kind, plan.scenario, tuple(plan.logs), dict(plan.logs))


def run(
    scenario: Scenario | str | os.PathLike[str],
    *,
    engine: str = "inprocess",
    out: str | os.PathLike[str] | None = None,
    progress: bool = False,
    set: Overrides | None = None,
) -> Run:
    """Run ``scenario`` exactly as ``shoal run SCENARIO --engine ENGINE -o OUT --set …`` does: a
    formation scenario (Case 2) as one run of its speed law, a single-vehicle one (Case 1) as one
    run per observer of ``run.observers``; then the same analysis: trajectories, metrics.json,
    comparison.md and figures in the run directory.

    ``scenario``: a ``Scenario`` (``load_scenario``), or a built-in name or TOML path loaded as
    ``load_scenario`` does. ``engine``: ``"inprocess"`` (one process) or ``"distributed"`` (one
    OS process per vehicle over Zenoh, lockstep clock). ``out``: the run directory, new or empty
    (it is refused otherwise); None: a fresh temporary directory, removed when the returned
    ``Run`` is garbage-collected (copy what you keep, or give ``out``). ``progress``: the status
    lines and the progress line on stderr, as the command line shows them; none by default.
    ``set``: overrides on top of the scenario, ``{"run.duration": 5.0}`` (s).

    Bad input raises ``ScenarioError`` with the line the command line prints, before anything
    is written; a run that fails raises ``coordinator.engines.results.RunFailed`` (a
    ``RuntimeError``; what was recorded stays in ``out``, a temporary one goes with it). A run
    that finishes with errors (a vehicle lost mid-run) returns its ``Run``: ``metrics["errors"]``
    (Case 2: per variant) says what happened."""
    from coordinator.engines.options import EngineOptions
    from coordinator.plots.style import FigureStyle
    from coordinator.runs.command import check_fits, plan_run, prepare_run_dir, start_run
    from coordinator.runs.progress import ProgressLine, say_nothing, say_stderr
    from coordinator.scenario.provenance import with_provenance

    with as_the_command_line_says():
        sc = with_provenance(scenario_of(scenario, [*override_texts(set), f"run.engine='{engine}'"]))
        opts = EngineOptions(engine=sc.run.engine, quiet=not progress)
        plan = plan_run(sc)
        tmp = None
        if out is None:
            tmp = tempfile.TemporaryDirectory(prefix=f"shoal-{sc.name}-")
            out = tmp.name
        run_dir = Path(out)
        check_fits(plan, opts, run_dir, allow_large=False)
        prepare_run_dir(run_dir, sc)
    say = say_stderr if progress else say_nothing
    start_run(plan, run_dir, opts, ProgressLine(list(plan.runs), quiet=not progress), say, FigureStyle())
    return Run(run_dir, "formation" if plan.formation else "observers", sc, tuple(plan.runs), plan.logs, tmp)
