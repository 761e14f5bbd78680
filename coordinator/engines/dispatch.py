"""The one place an engine is chosen for a run (docs/design.md §7).

Single-vehicle runs, formation runs and sweeps all run through ``run_engine`` with an
``coordinator.engines.options.EngineOptions``; ``run_many`` runs a set of them, in parallel worker
processes when they are in-process runs. This module sits above both engines and imports them.
"""

from __future__ import annotations

from pathlib import Path

from coordinator.engines.distributed import run_distributed
from coordinator.engines.inprocess import run_formation
from coordinator.engines.lockstep import Supervision
from coordinator.engines.options import EngineOptions
from coordinator.engines.pool import NamedProgress, bind, run_parallel
from coordinator.engines.results import FormationResult, Progress
from coordinator.recording.resume import Resume
from coordinator.scenario.spec import Scenario


def run_engine(
    sc: Scenario,
    observer: str,
    opts: EngineOptions,
    run_dir: Path | None = None,
    log_name: str = "run",
    progress: Progress | None = None,
    resume: Resume | None = None,
) -> FormationResult:
    """Run ``sc`` with ``observer`` on the engine of ``opts``. With a ``run_dir`` the run log is
    ``RUN_DIR/<log_name>.mcap`` (the distributed engine needs one, and writes its processes' logs
    and ``run.json`` there too); without, an in-process run writes a scratch log, deleted once read
    back. ``resume``: continue the interrupted run it names (``coordinator.recording.resume``)."""
    if opts.engine == "inprocess":
        policy = Supervision(sc.run.on_vehicle_loss, opts.hang_timeout)
        log = None if run_dir is None else run_dir / f"{log_name}.mcap"
        return run_formation(sc, observer, progress, log, policy, opts.live, opts.checkpoint_every, resume)
    if run_dir is None:
        raise ValueError("the distributed engine needs a run directory")
    return run_distributed(sc, observer, run_dir, opts, log_name, progress, resume)


def run_many(
    runs: dict[str, tuple[Scenario, str, str]],
    opts: EngineOptions,
    run_dir: Path | None,
    progress: NamedProgress | None = None,
) -> dict[str, FormationResult]:
    """``{name: run_engine(sc, observer, opts, run_dir, log_name)}`` for ``runs = {name: (sc,
    observer, log_name)}``: in-process runs in parallel worker processes (one per core), distributed
    ones one after the other (each already uses every core)."""
    tasks = {name: (sc, obs, opts, run_dir, log) for name, (sc, obs, log) in runs.items()}
    if opts.engine == "inprocess":
        return run_parallel(run_engine, tasks, progress)
    return {name: run_engine(*args, progress=bind(progress, name)) for name, args in tasks.items()}
