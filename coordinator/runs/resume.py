"""``shoal run --resume RUN_DIR``: finish an interrupted or killed ``shoal run``, then analyse it.

Each run of the directory's plan (``runs.json``) is looked at in turn: one whose record
(``run.json``) says it completed is kept as it is; one that never started runs now; any other (its
record says running, interrupted or failed, or there is none) continues from the last window for
which its log holds the checkpoint of every vehicle (``coordinator.recording.resume``), or from
the start if it holds none. Its log and record move to ``RUN_DIR/interrupted/`` first (nothing
the interrupted run wrote is lost), and the new log begins with the interrupted one's part before
that window. Then ``shoal analyze`` writes metrics, comparison and figures of the whole directory.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from coordinator.engines.dispatch import run_engine
from coordinator.engines.options import EngineOptions
from coordinator.engines.results import Progress
from coordinator.errors import ScenarioError
from coordinator.plots.style import FigureStyle
from coordinator.recording.resume import Resume, last_checkpoint
from coordinator.recording.run_record import COMPLETED, record_path
from coordinator.runs.analyze import analyze, read_plan
from coordinator.runs.formation import scenario_variants, variant_runs
from coordinator.runs.observers import observer_runs
from coordinator.runs.progress import Say, say_stderr
from coordinator.runs.recorded import logged_run, run_record
from coordinator.scenario.spec import Scenario

INTERRUPTED = "interrupted"


def planned_runs(run_dir: Path) -> dict[str, tuple[Scenario, str, str]]:
    """The runs ``shoal run`` planned in ``run_dir``: {name: (scenario, observer, log name)}."""
    plan = read_plan(run_dir)
    names = list(plan.logs)
    if plan.kind == "formation":
        runs = variant_runs(scenario_variants(plan.scenario, names[1:]))
    else:
        runs = observer_runs(plan.scenario)
    if {n: log for n, (_, _, log) in runs.items()} != plan.logs:
        raise ScenarioError(f"{run_dir}: runs.json names runs {names} that scenario.toml does not make")
    return runs


def _status(log_path: Path) -> str | None:
    """The status in the record of the run logged in ``log_path``; None without a readable one."""
    try:
        record = run_record(log_path)
    except ValueError:
        return None
    return None if record is None else str(record.get("status"))


def _set_aside(run_dir: Path, log: str) -> Path:
    """Move ``<log>.mcap`` and its record into ``RUN_DIR/interrupted/`` under the next free
    number; delete the vehicles' setup files of the run (they hold nothing the log lacks)."""
    aside = run_dir / INTERRUPTED
    aside.mkdir(exist_ok=True)
    n = 1
    while (aside / f"{log}.{n}.mcap").exists():
        n += 1
    source = aside / f"{log}.{n}.mcap"
    (run_dir / f"{log}.mcap").rename(source)
    record = record_path(run_dir / f"{log}.mcap")
    if record.is_file():
        record.rename(aside / f"{log}.{n}.run.json")
    for setup in (run_dir / "vehicles").glob(f"{log}-*.setup"):
        setup.unlink()
    return source


def _interrupted(source: Path) -> tuple[Scenario, str, Resume]:
    """The scenario, observer and resume point of the interrupted log at ``source``."""
    run = logged_run(source, "resume from this run log")
    point = last_checkpoint(run.log, len(run.scenario.vehicles))
    return run.scenario, run.observer, Resume(point, run.log.header, source)


def resume_run_dir(
    run_dir: Path,
    options: Callable[[str], EngineOptions],
    progress: Callable[[str], Progress | None] = lambda name: None,
    say: Say = say_stderr,
    style: FigureStyle | None = None,
) -> dict[str, Any]:
    """Finish every run of ``run_dir`` (module docstring) and analyse it; returns the summary.
    ``options(engine)``: the engine options, given the engine the interrupted run used."""
    for name, (sc, observer, log) in planned_runs(run_dir).items():
        log_path = run_dir / f"{log}.mcap"
        status = _status(log_path)
        if status in COMPLETED:
            say(f"shoal: {name}: completed ({status}), kept as it is")
            continue
        resume = None
        if log_path.is_file():
            source = _set_aside(run_dir, log)
            sc, observer, resume = _interrupted(source)
            at = "the start" if resume.point is None else f"t = {resume.point.k0 / sc.run.rate:g} s"
            say(
                f"shoal: {name}: resuming from {at} (window {resume.window}); the interrupted log is {source}"
            )
        else:
            say(f"shoal: {name}: never started; running it now")
        engine = str(resume.header.get("engine", sc.run.engine)) if resume else sc.run.engine
        run_engine(sc, observer, options(engine), run_dir, log, progress(name), resume)
    return analyze(run_dir, say, style)
