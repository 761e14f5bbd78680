"""Single-vehicle runs (the paper's Case 1): one run per observer, compared in one invocation.

Writes into RUN_DIR: ``trajectories/<observer>.npz`` (every recorded array, so nothing is lost
if plotting fails), ``metrics.json``, ``comparison.md``, ``figures/*.png`` and ``view-<observer>.mcap``.
This module only runs the observers and writes files; what metrics.json, comparison.md and the
figures hold is the observer study's (``coordinator.studies.observers``, docs/outputs.md §2).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from coordinator.engines.dispatch import run_many
from coordinator.engines.options import EngineOptions
from coordinator.engines.pool import NamedProgress
from coordinator.engines.results import FormationResult, RunFailed, RunResult
from coordinator.plots.style import FigureStyle
from coordinator.plots.workers import FigureWorkers
from coordinator.recording.view import write_view
from coordinator.runs.phases import run_then_analyse
from coordinator.runs.progress import Say, say_stderr
from coordinator.scenario.spec import Scenario
from coordinator.studies.observers.report import ObserverReport, observer_report
from vehicle.fields import FIELDS


def observer_runs(sc: Scenario) -> dict[str, tuple[Scenario, str, str]]:
    """Every observer of ``sc.run.observers`` as its own run: (scenario, observer, log name)."""
    return {n: (replace(sc, run=replace(sc.run, observers=(n,))), n, f"run-{n}") for n in sc.run.observers}


def observer_result(res: FormationResult) -> RunResult:
    """The one vehicle of a single-vehicle run, with the single-vehicle fields."""
    if res.errors:  # (losing its only vehicle fails the run)
        raise RunFailed("; ".join(res.errors))
    (r,) = res.vehicles.values()
    return replace(r, traj=r.traj.select(FIELDS), wall_s=res.wall_s)


def run_observers(
    sc: Scenario, run_dir: Path, opts: EngineOptions, progress: NamedProgress | None = None
) -> dict[str, RunResult]:
    """Every observer of ``sc.run.observers``, each its own run logged as ``run-<observer>.mcap``."""
    return {
        n: observer_result(res) for n, res in run_many(observer_runs(sc), opts, run_dir, progress).items()
    }


def save_trajectories(results: dict[str, RunResult], run_dir: Path) -> None:
    """``RUN_DIR/trajectories/<observer>.npz``: every recorded array of each run, by name."""
    d = run_dir / "trajectories"
    d.mkdir(exist_ok=True)
    for name, r in results.items():
        np.savez(d / f"{name}.npz", **r.traj)  # type: ignore[arg-type]  # numpy's stub types **kwds as bool


def run_observer_comparison(
    sc: Scenario,
    run_dir: Path,
    progress: NamedProgress | None = None,
    opts: EngineOptions | None = None,
    say: Say = say_stderr,
    style: FigureStyle | None = None,
) -> dict[str, Any]:
    """Run, save, analyse and plot; returns a short summary (also in metrics.json). ``style``: how
    the figures are written (default PNG)."""
    o = opts or EngineOptions(engine=sc.run.engine)
    return run_then_analyse(
        run_dir, style, lambda: run_observers(sc, run_dir, o, progress),
        lambda results, workers: analyse_observers(sc, results, run_dir, o.engine, workers, say),
    )  # fmt: skip


def analyse_observers(
    sc: Scenario,
    results: dict[str, RunResult],
    run_dir: Path,
    engine: str,
    workers: FigureWorkers,
    say: Say = say_stderr,
) -> dict[str, Any]:
    """Save the trajectories, write metrics.json and comparison.md (``observer_report``) while
    ``workers`` draw the figures; returns a short summary. The same for a fresh run and for
    ``shoal analyze``."""
    from coordinator.studies.observers.figures import observer_figures

    say(f"shoal: analysing {len(results)} run(s): trajectories, metrics and figures into {run_dir}")
    save_trajectories(results, run_dir)
    drawing = workers.draw_figures(
        observer_figures(run_dir / "figures"), {n: r.traj for n, r in results.items()}
    )
    views = [
        workers.draw([(write_view, ({}, sc.run.rate, run_dir / f"view-{n}.mcap"))], {r.vehicle: r.traj})[0]
        for n, r in results.items()
    ]
    report = observer_report(sc, results, engine)
    write_report(report, run_dir)
    say(f"shoal: wrote {run_dir}/metrics.json and comparison.md; drawing {len(drawing)} figures")
    figures = [f.result() for f in drawing]
    say(f"shoal: wrote {len(figures)} figures into {run_dir / 'figures'} and "
        f"{', '.join(f.result().name for f in views)} for Foxglove")  # fmt: skip
    return {"run_dir": str(run_dir), "wall_s": report.metrics["wall_s"], "figures": [str(f) for f in figures],
            "views": [str(f.result()) for f in views]}  # fmt: skip


def write_report(report: ObserverReport, run_dir: Path) -> None:
    """``RUN_DIR/metrics.json`` and ``RUN_DIR/comparison.md`` of a Case 1 run."""
    (run_dir / "metrics.json").write_text(json.dumps(report.metrics, indent=2) + "\n", encoding="utf-8")
    (run_dir / "comparison.md").write_text(report.comparison, encoding="utf-8")
