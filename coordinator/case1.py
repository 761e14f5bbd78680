"""Single-vehicle runs (the paper's Case 1): one run per observer, compared in one invocation.

Writes into RUN_DIR: ``trajectories/<observer>.npz`` (every recorded array, so nothing is lost
if plotting fails), ``metrics.json``, ``comparison.md`` and ``figures/*.png``.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import queue
import sys
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import numpy as np

from coordinator import analysis
from coordinator.engine import RunResult, run_single
from coordinator.scenario import Scenario


NamedProgress = Callable[[str, float, float], None]  # (run name, simulated s done, total)


def _worker(sc: Scenario, observer: str, q: Any) -> RunResult:
    return run_single(sc, observer, progress=lambda done, total: q.put((observer, done, total)))


def _bound(progress: NamedProgress | None, name: str) -> Callable[[float, float], None] | None:
    return None if progress is None else lambda done, total: progress(name, done, total)


def run_observers(sc: Scenario, progress: NamedProgress | None = None, jobs: int | None = None) -> dict[str, RunResult]:
    """Run every observer of ``sc.run.observers``, in parallel processes when there are several."""
    names = list(sc.run.observers)
    jobs = min(jobs or os.cpu_count() or 1, len(names))
    if jobs <= 1:
        return {n: run_single(sc, n, progress=_bound(progress, n)) for n in names}
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        q = manager.Queue()
        futs: dict[Future[RunResult], str] = {pool.submit(_worker, sc, n, q): n for n in names}
        pending = set(futs)
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(q, progress)
            for f in done:
                f.result()  # re-raise a worker's error as soon as it happens
        _drain(q, progress)
        return {futs[f]: f.result() for f in futs}


def _drain(q: Any, progress: NamedProgress | None) -> None:
    while True:
        try:
            name, done, total = q.get_nowait()
        except queue.Empty:
            return
        if progress is not None:
            progress(name, done, total)


def save_trajectories(results: dict[str, RunResult], run_dir: Path) -> None:
    d = run_dir / "trajectories"
    d.mkdir(exist_ok=True)
    for name, r in results.items():
        np.savez(d / f"{name}.npz", **r.traj)


def run_case1(sc: Scenario, run_dir: Path, progress: NamedProgress | None = None) -> dict[str, Any]:
    """Run, save, analyse and plot; returns a short summary (also in metrics.json)."""
    from coordinator import plots

    results = run_observers(sc, progress)
    save_trajectories(results, run_dir)
    metrics: dict[str, Any] = {
        "scenario": sc.name,
        "duration_s": sc.run.duration,
        "dt_s": sc.run.dt,
        "observers": {n: analysis.case1_metrics(r.traj, r.tau_abs_max) for n, r in results.items()},
        "wall_s": {n: round(r.wall_s, 3) for n, r in results.items()},
    }
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    (run_dir / "comparison.md").write_text(analysis.comparison_markdown(metrics["observers"]), encoding="utf-8")
    figures = plots.plot_case1({n: r.traj for n, r in results.items()}, run_dir / "figures")
    print(f"shoal: wrote {run_dir}/metrics.json, comparison.md and {len(figures)} figures", file=sys.stderr)
    return {
        "run_dir": str(run_dir),
        "figures": [str(f) for f in figures],
        "wall_s": metrics["wall_s"],
    }
