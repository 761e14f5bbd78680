"""Single-vehicle runs (the paper's Case 1): one run per observer, compared in one invocation.

Writes into RUN_DIR: ``trajectories/<observer>.npz`` (every recorded array, so nothing is lost
if plotting fails), ``metrics.json``, ``comparison.md`` and ``figures/*.png``.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from coordinator.engines.options import EngineOptions, run_many
from coordinator.engines.pool import NamedProgress
from coordinator.engines.results import FormationResult, RunFailed, RunResult
from coordinator.plots.style import FigureStyle
from coordinator.plots.workers import FigureWorkers
from coordinator.recording.view import write_view
from coordinator.runs.phases import run_then_analyse
from coordinator.runs.progress import Say, say_stderr
from coordinator.scenario.spec import Scenario
from coordinator.studies.observers import report as analysis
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
    """Save the trajectories, write metrics.json and comparison.md while ``workers`` draw the
    figures; returns a short summary. The same for a fresh run and for ``shoal analyze``."""
    from coordinator.studies.observers import figures as plots

    say(f"shoal: analysing {len(results)} run(s): trajectories, metrics and figures into {run_dir}")
    save_trajectories(results, run_dir)
    drawing = workers.draw(
        plots.observer_figures(run_dir / "figures"), {n: r.traj for n, r in results.items()}
    )
    views = [
        workers.draw([(write_view, ({}, sc.run.rate, run_dir / f"view-{n}.mcap"))], {r.vehicle: r.traj})[0]
        for n, r in results.items()
    ]
    summary = _write_metrics(sc, results, run_dir, engine)
    say(f"shoal: wrote {run_dir}/metrics.json and comparison.md; drawing {len(drawing)} figures")
    figures = [f.result() for f in drawing]
    say(f"shoal: wrote {len(figures)} figures into {run_dir / 'figures'} and "
        f"{', '.join(f.result().name for f in views)} for Foxglove")  # fmt: skip
    return {**summary, "figures": [str(f) for f in figures], "views": [str(f.result()) for f in views]}


def _write_metrics(sc: Scenario, results: dict[str, RunResult], run_dir: Path, engine: str) -> dict[str, Any]:
    """metrics.json and comparison.md of a Case 1 run; returns the summary's run_dir and wall_s."""
    metrics: dict[str, Any] = {
        "scenario": sc.name,
        "duration_s": sc.run.duration,
        "dt_s": sc.run.dt,
        "observers": {n: analysis.observer_run_metrics(r.traj, r.tau_abs_max) for n, r in results.items()},
        "wall_s": {n: round(r.wall_s, 3) for n, r in results.items()},
        "engine": engine,
    }
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    (run_dir / "comparison.md").write_text(
        analysis.comparison_markdown(metrics["observers"]), encoding="utf-8"
    )
    return {"run_dir": str(run_dir), "wall_s": metrics["wall_s"]}
