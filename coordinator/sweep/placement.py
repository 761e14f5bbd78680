"""Where a sweep's runs go: the local process pool or a Dask cluster (``coordinator.engines.pool``,
``coordinator.engines.cluster``), and running every point there (docs/outputs.md §4)."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coordinator.engines.cluster import LOCAL, DaskCluster, dask_distributed
from coordinator.engines.options import EngineOptions
from coordinator.engines.pool import Executor, LocalPool, run_parallel
from coordinator.sweep.grid import Point
from coordinator.sweep.metrics import PointResult, failed_point, run_point
from coordinator.sweep.spec import SweepError
from coordinator.sweep.window import AnalysisWindow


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


def run_sweep(
    pts: Sequence[Point],
    window: AnalysisWindow,
    out: Path,
    opts: EngineOptions,
    executor: Executor | None = None,
    progress: Any = None,
    on_done: Callable[[str, PointResult], None] | None = None,
) -> dict[str, PointResult]:
    """Run every point, its row over ``window``, on the engine of ``opts`` and ``executor``
    (default: in-process runs on every core, distributed ones one at a time, each in
    ``out/runs/<run>``); ``on_done(run, result)`` as each run finishes. A run lost with its worker
    is a row with its error."""
    distributed = opts.engine == "distributed"
    tasks = {
        p.label: (p.scenario, window, opts, str(out / "runs" / p.label) if distributed else None) for p in pts
    }
    executor = executor or LocalPool(1 if distributed else None)
    return run_parallel(run_point, tasks, progress, executor, on_done=on_done, failed=failed_point)
