"""Formation runs (the paper's Case 2): the scenario as given plus optional speed-law variants.

A variant is named ``LAW-SHAPE`` (``B-tanh``, ``A-tanh``, ``B-arctan``, …, docs/math.md §7.3); the
scenario's own law is always run first. Variants run in parallel processes. RUN_DIR gets
``trajectories/<variant>/<vehicle>.npz``, ``metrics.json`` (``variants.<name>``: formation
metrics, ``channel``: delivery counts), ``comparison.md`` and ``figures/`` (the first variant at the
top level, the others in ``figures/<variant>/``).

This module orchestrates: it runs the variants, saves their trajectories, and hands them to the
formation study (``coordinator.studies.formation.report``: metrics.json and comparison.md) and
its figures to the figure workers. A run that lost vehicles (``run.on_vehicle_loss =
"continue"``) keeps every trajectory as far as it goes; ``vehicle_loss`` in the metrics says who
was lost when and why, and which part of the run the formation metrics and figures cover.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from concurrent.futures import Future
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from coordinator.engines.dispatch import run_many
from coordinator.engines.options import EngineOptions
from coordinator.engines.pool import NamedProgress
from coordinator.engines.results import FormationResult
from coordinator.plots.style import FigureStyle
from coordinator.plots.workers import FigureWorkers
from coordinator.recording.view import write_view
from coordinator.runs.phases import run_then_analyse
from coordinator.runs.progress import Say, say_stderr
from coordinator.scenario.spec import Scenario, ScenarioError
from coordinator.studies.formation.report import (
    VariantAnalysis,
    analyse_variant,
    comparison_text,
    formation_report,
)
from vehicle.formation import FormationGains


def variant_name(g: FormationGains) -> str:
    return f"{g.law}-{g.shape}"


def parse_variant(text: str, base: FormationGains) -> FormationGains:
    """``A-tanh`` → the base gains with law A and shape tanh; a clear error otherwise."""
    law, _, shape = text.partition("-")
    try:
        return replace(base, law=law, shape=shape or base.shape)  # type: ignore[arg-type]
    except ValueError as exc:
        raise ScenarioError(
            f"--compare {text!r}: expected LAW-SHAPE with LAW in A, B and SHAPE in tanh, arctan ({exc})"
        ) from None


def scenario_variants(sc: Scenario, compare: Sequence[str]) -> dict[str, Scenario]:
    out = {variant_name(sc.formation): sc}
    for text in compare:
        g = parse_variant(text, sc.formation)
        out.setdefault(variant_name(g), replace(sc, formation=g))
    return out


def variant_runs(variants: dict[str, Scenario]) -> dict[str, tuple[Scenario, str, str]]:
    """Every variant as its own run: (scenario, observer, log name ``run`` or ``run-<variant>``)."""
    one = len(variants) == 1
    return {n: (sc, sc.run.observers[0], "run" if one else f"run-{n}") for n, sc in variants.items()}


def run_variants(
    variants: dict[str, Scenario], run_dir: Path, opts: EngineOptions, progress: NamedProgress | None = None
) -> dict[str, FormationResult]:
    """Every variant, each its own run logged as ``run.mcap`` (one variant) or ``run-<variant>.mcap``."""
    return run_many(variant_runs(variants), opts, run_dir, progress)


def run_formation_variants(
    sc: Scenario,
    run_dir: Path,
    compare: Sequence[str] = (),
    progress: NamedProgress | None = None,
    opts: EngineOptions | None = None,
    say: Say = say_stderr,
    style: FigureStyle | None = None,
) -> dict[str, Any]:
    """Run the variants, then ``analyse_formation``; returns a short summary. ``style``: how the
    figures are written (default PNG)."""
    o = opts or EngineOptions(engine=sc.run.engine)
    variants = scenario_variants(sc, compare)
    return run_then_analyse(
        run_dir, style, lambda: run_variants(variants, run_dir, o, progress),
        lambda results, workers: analyse_formation(sc, results, run_dir, o.engine, workers, say),
    )  # fmt: skip


def analyse_formation(
    sc: Scenario,
    results: dict[str, FormationResult],
    run_dir: Path,
    engine: str,
    workers: FigureWorkers,
    say: Say = say_stderr,
) -> dict[str, Any]:
    """Save the variants' trajectories, write metrics.json and comparison.md while ``workers`` draw
    the figures; returns a short summary. The same for a fresh run and for ``shoal analyze``."""
    say(f"shoal: analysing {len(results)} variant(s): trajectories, metrics and figures into {run_dir}")
    views = [
        workers.draw([(write_view, (res.events, sc.run.rate, run_dir / view_name(name, len(results))))],
                     {v: r.traj for v, r in res.vehicles.items()})[0]
        for name, res in results.items()
    ]  # fmt: skip
    metrics, drawing, errors = _analyse(sc, results, run_dir, engine, workers, say)
    _write_metrics(metrics, run_dir)
    say(f"shoal: wrote {run_dir}/metrics.json and comparison.md; drawing {len(drawing)} figures")
    figures = [f.result() for f in drawing]
    say(f"shoal: wrote {len(figures)} figures into {run_dir / 'figures'} and "
        f"{', '.join(f.result().name for f in views)} for Foxglove")  # fmt: skip
    return {"run_dir": str(run_dir), "variants": list(results), "figures": [str(f) for f in figures],
            "views": [str(f.result()) for f in views], "errors": errors}  # fmt: skip


def view_name(run: str, runs: int) -> str:
    """``view.mcap`` when a command made one run, ``view-<run>.mcap`` when it made several."""
    return "view.mcap" if runs == 1 else f"view-{run}.mcap"


def _save_trajectories(results: dict[str, FormationResult], run_dir: Path) -> None:
    """``trajectories/<variant>/<vehicle>.npz`` of every variant."""
    for name, res in results.items():
        tdir = run_dir / "trajectories" / name
        tdir.mkdir(parents=True, exist_ok=True)
        for vname, r in res.vehicles.items():
            np.savez(tdir / f"{vname}.npz", **r.traj)  # type: ignore[arg-type]  # numpy's stub: **kwds as bool


def _analyse(
    sc: Scenario,
    results: dict[str, FormationResult],
    run_dir: Path,
    engine: str,
    workers: FigureWorkers,
    say: Say,
) -> tuple[dict[str, Any], list[Future[Path]], list[str]]:
    """Trajectories saved, the study's metrics of every variant, figures handed to ``workers``;
    returns (metrics.json, the figures' futures, the run's errors)."""
    _save_trajectories(results, run_dir)
    variants = {name: analyse_variant(sc, res, engine) for name, res in results.items()}
    figures = draw_formation_figures(sc, variants, run_dir / "figures", workers, say)
    errors = [f"{name}: {e}" for name, v in variants.items() for e in v.metrics["errors"]]
    return formation_report(sc, variants), figures, errors


def draw_formation_figures(
    sc: Scenario, variants: dict[str, VariantAnalysis], fig_dir: Path, workers: FigureWorkers, say: Say
) -> list[Future[Path]]:
    """Hand the figures of every analysed variant to ``workers``: the first variant's into
    ``fig_dir``, the others' into ``fig_dir/<variant>``; a variant with fewer than two vehicles
    or samples in its analysed span has none (said with ``say``)."""
    from coordinator.studies.formation.figures import formation_figures

    figures: list[Future[Path]] = []
    for i, (name, v) in enumerate(variants.items()):
        if len(v.trajs) >= 2 and v.samples >= 2:
            switch = None if sc.switch is None else sc.switch.time
            out = fig_dir if i == 0 else fig_dir / name
            figures += workers.draw_figures(formation_figures(v.iotas, v.pairs, switch, out), dict(v.trajs))
        else:
            say(f"shoal: {name}: no formation figures: the analysed span has {len(v.trajs)} vehicle(s) "
                f"and {v.samples} sample(s)")  # fmt: skip
    return figures


def _write_metrics(metrics: dict[str, Any], run_dir: Path) -> None:
    """metrics.json and comparison.md of a Case 2 run."""
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    (run_dir / "comparison.md").write_text(comparison_text(metrics), encoding="utf-8")
