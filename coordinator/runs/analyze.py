"""A run directory's analysis rebuilt from what it recorded: ``shoal analyze RUN_DIR``.

``shoal run`` writes ``RUN_DIR/runs.json`` before it starts (the kind of run and, per observer or
speed-law variant, the name of its run log), and each run leaves its log (``<log>.mcap``) and its
record (``run.json`` or ``<log>.run.json``: losses, wall time, what the coordinator refused). From
these alone this module rebuilds the result of every run exactly as the engine returned it
(``coordinator.engines.readback``), and the analysis writes ``trajectories/``, ``metrics.json``,
``comparison.md`` and ``figures/`` as after the run. So an analysis interrupted by Ctrl-C, or one
that failed, loses nothing the run recorded.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from channel import keys, wire
from coordinator.engines.lockstep import LockstepOutcome
from coordinator.engines.readback import read_back
from coordinator.engines.results import FormationResult, Loss
from coordinator.errors import ScenarioError
from coordinator.plots.style import FigureStyle
from coordinator.plots.workers import FigureWorkers
from coordinator.recording.run_record import COMPLETED, read_record, record_path
from coordinator.recording.runlog import RunLog
from coordinator.runs.formation import analyse_formation, draw_formation_figures
from coordinator.runs.observers import analyse_observers, observer_result
from coordinator.runs.progress import Say, say_nothing, say_stderr
from coordinator.runs.recorded import logged_run, run_directory, run_record
from coordinator.scenario.spec import Scenario, load

PLAN = "runs.json"
KINDS = ("observers", "formation")


def write_plan(run_dir: Path, kind: str, logs: dict[str, str]) -> None:
    """``RUN_DIR/runs.json``: the kind of run and ``{observer or variant: log name}``, in run order."""
    (run_dir / PLAN).write_text(json.dumps({"kind": kind, "runs": logs}, indent=2) + "\n", encoding="utf-8")


@dataclass(frozen=True)
class RunPlan:
    """What ``shoal run`` planned in a run directory: the kind of run (``KINDS``), ``{observer or
    variant: log name}`` in run order, and the scenario as given (``scenario.toml``)."""

    kind: str
    logs: dict[str, str]
    scenario: Scenario


def read_plan(run_dir: Path) -> RunPlan:
    """The plan of ``run_dir``; a ``ScenarioError`` if it is no run directory of ``shoal run``."""
    path = run_directory(run_dir) / PLAN
    try:
        plan = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(
            f"{run_dir}: no {PLAN} here; shoal analyze needs a run directory of shoal run"
        ) from None
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"{path}: not a run plan ({exc})") from None
    runs = plan.get("runs") if isinstance(plan, dict) else None
    if not isinstance(runs, dict) or not runs or plan.get("kind") not in KINDS:
        raise ScenarioError(f"{path}: not a run plan (needs kind in {list(KINDS)} and a map of runs)")
    return RunPlan(plan["kind"], {str(k): str(v) for k, v in runs.items()}, load(run_dir / "scenario.toml"))


def _last_acks(log: RunLog, n: int, lost: dict[int, Loss]) -> dict[int, wire.Ack]:
    """Each vehicle's ack of the last window the lockstep loop took from it: the highest window
    acked, below the window a lost vehicle did not complete."""
    acks: dict[int, wire.Ack] = {}
    for i in range(n):
        until = lost[i].window if i in lost else math.inf
        for e in log.iter_entries(keys.ack(log.run_id, i)):
            try:
                a = wire.decode_runtime(e.data)
            except wire.WireError:
                continue
            if isinstance(a, wire.Ack) and a.src == i and a.w < until and (i not in acks or a.w > acks[i].w):
                acks[i] = a
    return acks


def recorded_result(log_path: Path) -> tuple[Scenario, str, FormationResult]:
    """(scenario, engine, result) of the run recorded in ``log_path`` and its run record."""
    run = logged_run(log_path, "analyse this run")
    try:
        record = read_record(record_path(log_path))
    except ValueError as exc:
        raise ScenarioError(f"{log_path}: cannot analyse this run: {exc}") from None
    if record.get("status") not in COMPLETED:
        raise ScenarioError(
            f"{log_path}: the run did not complete (status {record.get('status')!r}); nothing to analyse"
        )
    lost = {x.index: x for x in (Loss(**d) for d in record.get("lost", []))}
    acks = _last_acks(run.log, len(run.scenario.vehicles), lost)
    outcome = LockstepOutcome(acks, tuple(lost.values()), math.nan, float(record["wall_s"]))
    engine = str(run.log.header.get("engine", "distributed"))
    rejected = dict(record.get("rejected", {}))
    return run.scenario, engine, read_back(run.scenario, run.observer, run.log, outcome, rejected)


def analyze(run_dir: Path, say: Say = say_stderr, style: FigureStyle | None = None) -> dict[str, Any]:
    """Rebuild the analysis of ``run_dir`` (module docstring); returns the summary ``shoal run`` prints."""
    plan = read_plan(run_dir)
    say(f"shoal: reading back {len(plan.logs)} run log(s) of {run_dir}")
    recorded = {name: recorded_result(run_dir / f"{log}.mcap") for name, log in plan.logs.items()}
    results = {name: res for name, (_, _, res) in recorded.items()}
    engine = next(iter(recorded.values()))[1]
    with FigureWorkers(style=style) as workers:
        if plan.kind == "formation":
            summary = analyse_formation(plan.scenario, results, run_dir, engine, workers, say)
        else:
            singles = {name: observer_result(res) for name, res in results.items()}
            summary = analyse_observers(plan.scenario, singles, run_dir, engine, workers, say)
    add_realtime_figures(run_dir, plan.logs)
    return summary


def redraw_figures(run_dir: Path, fig_dir: Path, style: FigureStyle | None = None) -> list[Path]:
    """The figures of ``run_dir`` drawn again from its run logs into ``fig_dir``, by the figure
    functions ``analyze`` uses (the first variant's at the top, the others' in ``<variant>/``);
    nothing else is written. Returns the figure files."""
    from coordinator.studies.formation.report import analyse_variant
    from coordinator.studies.observers.figures import observer_figures

    plan = read_plan(run_dir)
    recorded = {name: recorded_result(run_dir / f"{log}.mcap") for name, log in plan.logs.items()}
    engine = next(iter(recorded.values()))[1]
    fig_dir.mkdir(parents=True, exist_ok=True)
    with FigureWorkers(style=style) as workers:
        if plan.kind == "formation":
            variants = {
                name: analyse_variant(plan.scenario, res, engine) for name, (_, _, res) in recorded.items()
            }
            drawing = draw_formation_figures(plan.scenario, variants, fig_dir, workers, say_nothing)
        else:
            trajs = {name: observer_result(res).traj for name, (_, _, res) in recorded.items()}
            drawing = workers.draw_figures(observer_figures(fig_dir), trajs)
        return [f.result() for f in drawing]


def add_realtime_figures(run_dir: Path, logs: dict[str, str]) -> None:
    """Copy the real-time clock's lag figures of each run (its ``run.json``) into ``metrics.json``
    as ``realtime.<observer or variant>``: ``lag_max_s``, ``lag_final_s`` (wall seconds behind the
    schedule of ``--speed``), ``late_windows``, ``behind`` (lag over ``lag_warn_s``). Nothing if
    no run was paced by the real-time clock."""
    figures = {}
    for name, log in logs.items():
        record = run_record(run_dir / f"{log}.mcap")
        if record is not None and "realtime" in record:
            figures[name] = record["realtime"]
    if figures:
        path = run_dir / "metrics.json"
        metrics = json.loads(path.read_text(encoding="utf-8"))
        metrics["realtime"] = figures
        path.write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
