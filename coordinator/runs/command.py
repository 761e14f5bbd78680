"""``shoal run SCENARIO``: the steps of a fresh run, shared by the command line and ``import shoal``.

``plan_run`` validates what to run (the scenario's observers, or its speed-law variants with
``--compare``), ``check_fits`` refuses a run estimated beyond the machine, ``prepare_run_dir``
makes RUN_DIR, and ``start_run`` writes ``scenario.toml`` and ``runs.json``, runs, analyses and
adds the real-time figures: metrics.json, comparison.md, figures and trajectories
(``coordinator.runs.formation``, ``coordinator.runs.observers``). What a caller does around them
(signals, how a failed or interrupted run is reported) stays the caller's.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coordinator.engines.options import EngineOptions
from coordinator.engines.pool import NamedProgress
from coordinator.errors import ScenarioError
from coordinator.plots.style import FigureStyle
from coordinator.runs.analyze import add_realtime_figures, write_plan
from coordinator.runs.formation import run_formation_variants, scenario_variants, variant_runs
from coordinator.runs.observers import observer_runs, run_observer_comparison
from coordinator.runs.progress import Say
from coordinator.scenario.spec import Scenario, to_toml


@dataclass(frozen=True)
class PlannedRun:
    """A validated ``shoal run``: the scenario, the ``--compare`` variants, whether it is a
    formation run (more than one vehicle) and its runs ``{observer or variant: (scenario,
    observer, log name)}`` in run order."""

    scenario: Scenario
    compare: tuple[str, ...]
    formation: bool
    runs: dict[str, tuple[Scenario, str, str]]

    @property
    def logs(self) -> dict[str, str]:
        """``{observer or variant: log name}``, in run order (``runs.json``)."""
        return {name: log for name, (_, _, log) in self.runs.items()}


def plan_run(sc: Scenario, compare: Sequence[str] = ()) -> PlannedRun:
    """What ``shoal run`` runs of ``sc``; a ``ScenarioError`` for a bad ``--compare``."""
    formation = len(sc.vehicles) > 1  # a formation scenario has exactly one observer (Scenario checks)
    if formation:
        runs = variant_runs(scenario_variants(sc, compare))  # validates --compare first
    elif compare:
        raise ScenarioError("--compare: speed-law variants need a formation scenario (more than one vehicle)")
    else:
        runs = observer_runs(sc)
    return PlannedRun(sc, tuple(compare), formation, runs)


def check_fits(plan: PlannedRun, opts: EngineOptions, output: Path | None, allow_large: bool) -> None:
    """Refuse, before anything is written, a run estimated beyond the machine (unless
    ``allow_large``) and ``--live`` for more than one run or without the viewer's SDK."""
    if not allow_large:
        from coordinator.scenario.size import check, estimate

        check(plan.scenario, estimate(plan.scenario, opts.engine, len(plan.runs)), output or Path("runs"))
    if opts.live is not None:
        if len(plan.runs) > 1:
            raise ScenarioError(
                f"--live shows one run, this command makes {len(plan.runs)}: {list(plan.runs)}; "
                "choose one observer, or leave out --compare"
            )
        from coordinator.recording.live import require_sdk

        try:
            require_sdk()
        except ImportError as exc:
            raise ScenarioError(str(exc)) from None


def prepare_run_dir(out: Path | None, sc: Scenario) -> Path:
    """Create RUN_DIR (default ``runs/<name>-<time>``); refuse a non-empty one, so no earlier
    result is overwritten."""
    if out is None:
        out = Path("runs") / f"{sc.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    if out.exists() and not out.is_dir():
        raise ScenarioError(f"{out}: exists and is not a directory; -o needs a new or empty directory")
    if out.exists() and any(out.iterdir()):
        raise ScenarioError(f"{out}: run directory exists and is not empty; choose another -o")
    (out / "figures").mkdir(parents=True, exist_ok=True)
    return out


def start_run(
    plan: PlannedRun,
    run_dir: Path,
    opts: EngineOptions,
    progress: NamedProgress,
    say: Say,
    style: FigureStyle,
) -> dict[str, Any]:
    """Write ``scenario.toml`` and ``runs.json`` into the prepared ``run_dir``, run every run of
    ``plan`` and analyse them; returns the summary ``shoal run`` prints. A failed run raises
    ``RunFailed``, Ctrl-C ``KeyboardInterrupt`` (``AnalysisInterrupted`` once every run log is
    complete)."""
    sc = plan.scenario
    (run_dir / "scenario.toml").write_text(to_toml(sc), encoding="utf-8")
    write_plan(run_dir, "formation" if plan.formation else "observers", plan.logs)
    say(f"shoal: {sc.name}: {len(sc.vehicles)} vehicle(s), {sc.run.duration:g} s at dt = {sc.run.dt:g} s, "
        f"{opts.engine} engine, runs {list(plan.runs)} -> {run_dir}")  # fmt: skip
    if plan.formation:
        summary = run_formation_variants(sc, run_dir, plan.compare, progress, opts, say, style)
    else:
        summary = run_observer_comparison(sc, run_dir, progress, opts, say, style)
    add_realtime_figures(run_dir, plan.logs)
    return summary
