"""Formation runs (the paper's Case 2): the scenario as given plus optional speed-law variants.

A variant is named ``LAW-SHAPE`` (``B-tanh``, ``A-tanh``, ``B-arctan``, …, docs/math.md §7.3); the
scenario's own law is always run first. Variants run in parallel processes. RUN_DIR gets
``trajectories/<variant>/<vehicle>.npz``, ``metrics.json`` (``variants.<name>``: formation
metrics, ``channel``: delivery counts), ``comparison.md`` and ``figures/`` (the first variant at the
top level, the others in ``figures/<variant>/``).

A run that lost vehicles (``run.on_vehicle_loss = "continue"``) keeps every trajectory as far as
it goes; ``vehicle_loss`` in the metrics says who was lost when and why, and which part of the run
the formation metrics and figures cover (``analysed_span``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from concurrent.futures import Future
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from channel.events import DROPPED, MEDIUM_LOSSES, Outcome
from coordinator.engines.options import EngineOptions, run_many
from coordinator.engines.pool import NamedProgress
from coordinator.engines.results import FormationResult, Loss
from coordinator.plots.style import FigureStyle
from coordinator.plots.workers import FigureWorkers
from coordinator.recording.view import write_view
from coordinator.runs.phases import run_then_analyse
from coordinator.runs.progress import Say, say_stderr
from coordinator.scenario.spec import Scenario, ScenarioError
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


def link_metrics(
    res: FormationResult, names: Sequence[str], shared: bool = False
) -> dict[str, dict[str, Any]]:
    """Per directed link "src->dst", from the receiver's channel events: messages decided,
    delivered, superseded, dropped by reason (on a ``shared`` medium also collisions and
    half-duplex losses), delay mean and p95 of the delivered ones (s), and — for links from the
    leader, whose parameter the followers use — the age of information mean and p95 (s) of the
    follower's estimate."""
    reasons = [o for o in (Outcome.SUPERSEDED, *DROPPED) if shared or o not in MEDIUM_LOSSES]
    out: dict[str, dict[str, Any]] = {}
    for dst, dname in enumerate(names):
        ev = res.events[dname]
        for src, sname in enumerate(names):
            rows = ev[ev["src"] == src]
            if src == dst or not len(rows):
                continue
            codes = rows["outcome"]
            delivered = rows[codes == Outcome.DELIVERED]["delay"]
            m: dict[str, Any] = {
                "sent": int(len(rows)),
                "delivered": int((codes == Outcome.DELIVERED).sum()),
                "dropped": {o.label: int((codes == o).sum()) for o in reasons},
                "delay_mean_s": float(delivered.mean()) if len(delivered) else None,
                "delay_p95_s": float(np.percentile(delivered, 95)) if len(delivered) else None,
            }
            aoi = res.vehicles[dname].traj["aoi"]
            if src == 0 and len(aoi):
                m["aoi_mean_s"], m["aoi_p95_s"] = float(aoi.mean()), float(np.percentile(aoi, 95))
            out[f"{sname}->{dname}"] = m
    return out


def transmission_metrics(res: FormationResult, names: Sequence[str], duration_s: float) -> dict[str, Any]:
    """Per vehicle: messages sent and per second, the inter-event times (mean, min, p95, s) of the
    messages the others' channel layers decided (those still in flight at the end are not), and
    how long due messages waited for their transmit opportunity (count, mean, max, s; from its own
    events: ``vehicle.trigger``, ``channel.medium``)."""
    out: dict[str, Any] = {}
    for src, name in enumerate(names):
        seen = [ev[ev["src"] == src] for dst, ev in res.events.items() if dst != name and len(ev)]
        t = np.unique(np.concatenate([rows["t_sent"] for rows in seen])) if seen else np.zeros(0)
        own = res.events[name]
        waited = own[(own["src"] == src) & (own["outcome"] == Outcome.WAITED)]["delay"]
        gaps = np.diff(t)
        sent = res.sent.get(name, len(t))
        out[name] = {
            "sent": int(sent), "per_s": float(sent / duration_s),
            "inter_event_mean_s": float(gaps.mean()) if len(gaps) else None,
            "inter_event_min_s": float(gaps.min()) if len(gaps) else None,
            "inter_event_p95_s": float(np.percentile(gaps, 95)) if len(gaps) else None,
            "waited": int(len(waited)), "waited_mean_s": float(waited.mean()) if len(waited) else None,
            "waited_max_s": float(waited.max()) if len(waited) else None,
        }  # fmt: skip
    return out


def analysed_span(
    trajs: dict[str, dict[str, np.ndarray]], lost: Sequence[Loss]
) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, Any]]:
    """The trajectories the formation metrics and figures use after vehicles were lost, and the
    ``vehicle_loss`` metrics: ``lost`` (who, when, why), ``analysed_span`` and, for the followers,
    the age of information of their estimate of the leader's s at the end (it grows once the
    leader is gone: they extrapolate its last message).

    With the leader alive: the vehicles that completed the run, over the whole run. With the
    leader lost: every vehicle, up to the earliest loss (the formation has no reference after it).
    """
    names = list(trajs)
    gone = {x.vehicle for x in lost}
    if names[0] not in gone:
        use = {n: t for n, t in trajs.items() if n not in gone}
    else:
        rows = min(len(t["t"]) for t in trajs.values())
        use = {n: {k: col[:rows] for k, col in t.items()} for n, t in trajs.items()}
    ends = [float(t["t"][-1]) for t in use.values() if len(t["t"])]
    aoi = {n: t["aoi"] for n, t in trajs.items() if n != names[0] and n not in gone and len(t["aoi"])}
    info = {
        "lost": [x.as_dict() for x in lost],
        "analysed_span": {"vehicles": list(use), "until_s": min(ends) if ends else 0.0},
        "leader_aoi_at_end_s": {n: float(a[-1]) for n, a in aoi.items()},
        "leader_aoi_max_s": {n: float(a.max()) for n, a in aoi.items()},
    }
    return use, info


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


def _analyse(
    sc: Scenario,
    results: dict[str, FormationResult],
    run_dir: Path,
    engine: str,
    workers: FigureWorkers,
    say: Say,
) -> tuple[dict[str, Any], list[Future[Path]], list[str]]:
    """Trajectories saved, metrics per variant, figures handed to ``workers``; returns (metrics,
    the figures' futures, the run's errors)."""
    from coordinator.studies.formation import figures as formation_plots
    from coordinator.studies.formation import report as formation_analysis

    names = [v.name for v in sc.vehicles]
    switch = None if sc.switch is None else sc.switch.time
    metrics: dict[str, Any] = {
        "scenario": sc.name,
        "duration_s": sc.run.duration,
        "dt_s": sc.run.dt,
        "variants": {},
    }
    figures: list[Future[Path]] = []
    errors: list[str] = []
    for i, (name, res) in enumerate(results.items()):
        tdir = run_dir / "trajectories" / name
        tdir.mkdir(parents=True, exist_ok=True)
        for vname, r in res.vehicles.items():
            np.savez(tdir / f"{vname}.npz", **r.traj)  # type: ignore[arg-type]  # numpy's stub: **kwds as bool
        trajs = {vname: dict(r.traj) for vname, r in res.vehicles.items()}
        loss: dict[str, Any] | None = None
        if res.lost:
            trajs, loss = analysed_span(trajs, res.lost)
        iotas = {vname: v.iota for vname, v in zip(names, sc.vehicles, strict=True) if vname in trajs}
        rows = min(len(t["t"]) for t in trajs.values())
        if res.errors:  # a trajectory cut short where the log lacks telemetry: the common span only
            trajs = {vname: {k: col[:rows] for k, col in t.items()} for vname, t in trajs.items()}
        m = (
            formation_analysis.formation_metrics(trajs, iotas, switch) if rows else {}
        )  # {}: nothing to analyse
        m["tau_max"] = {vname: r.tau_abs_max for vname, r in res.vehicles.items()}
        m["channel"] = res.channel
        shared = sc.channel.medium.shared
        m["links"] = link_metrics(res, names, shared)
        if shared or sc.trigger.rule != "periodic":
            m["transmissions"] = transmission_metrics(res, names, sc.run.duration)
        m["engine"] = engine
        m["rejected"] = res.rejected
        if loss is not None:
            m["vehicle_loss"] = loss
        m["errors"] = list(res.errors) + [
            f"vehicle {x.vehicle} lost at t = {x.t_s:.3f} s: {x.reason}" for x in res.lost
        ]
        errors += [f"{name}: {e}" for e in m["errors"]]
        m["wall_s"] = round(res.wall_s, 3)
        metrics["variants"][name] = m
        fig_dir = run_dir / "figures" if i == 0 else run_dir / "figures" / name
        if len(trajs) >= 2 and rows >= 2:
            figures += workers.draw(formation_plots.formation_figures(iotas, switch, fig_dir), trajs)
        else:
            say(f"shoal: {name}: no formation figures: the analysed span has {len(trajs)} vehicle(s) "
                f"and {rows} sample(s)")  # fmt: skip
    return metrics, figures, errors


def _write_metrics(metrics: dict[str, Any], run_dir: Path) -> None:
    """metrics.json and comparison.md of a Case 2 run."""
    from coordinator.studies.formation import report as formation_analysis

    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    analysed = {n: m for n, m in metrics["variants"].items() if "distances" in m}
    (run_dir / "comparison.md").write_text(
        formation_analysis.formation_comparison_markdown(analysed) if analysed
        else "No formation metrics: every variant lost its leader before the first sample.\n",
        encoding="utf-8",
    )  # fmt: skip
