"""The report of a formation run: metrics.json and comparison.md (docs/outputs.md §3).

``analyse_variant`` gives one variant's metrics.json entry (the formation metrics of
``formation_record`` over the analysed span, the channel metrics of ``links`` over the whole run,
which its ``window`` states, and the run's own keys) with the trajectories the figures use;
``formation_report`` the whole metrics.json, ``comparison_text`` comparison.md. No files, no clock,
no plotting.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from coordinator.engines.results import FormationResult, Loss
from coordinator.scenario.spec import Scenario
from coordinator.scenario.vehicles import path_plan
from coordinator.studies.formation.coordination import CoordinationStats, coordination_samples
from coordinator.studies.formation.geometry import Traj, Vec3, analysis_pairs
from coordinator.studies.formation.links import (
    RunSteps,
    link_metrics,
    modem_metrics,
    sent_seqs,
    traffic,
    transmission_metrics,
)
from coordinator.studies.formation.markdown import formation_comparison_markdown
from coordinator.studies.formation.metrics import Metrics, formation_record

Trajs = dict[str, Traj]


def analysed_span(trajs: Trajs, lost: Sequence[Loss]) -> tuple[Trajs, dict[str, Any]]:
    """The trajectories the formation metrics and figures use after vehicles were lost, and the
    ``vehicle_loss`` metrics: ``lost`` (who, when, why), ``analysed_span`` and, for the followers,
    the age of information of their estimate of the leader's s at the end (it grows once the
    leader is gone: they extrapolate its last message), s.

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


@dataclass(frozen=True)
class VariantAnalysis:
    """One variant analysed: its metrics.json entry, the trajectories of the analysed span (leader
    first), the formation vectors of those vehicles (m) and the vehicle pairs analysed."""

    metrics: Metrics
    trajs: Mapping[str, Traj]
    iotas: Mapping[str, Sequence[Vec3]]
    pairs: Sequence[tuple[str, str]]

    @property
    def samples(self) -> int:
        """Samples of the analysed span (0 if no vehicle is left)."""
        return min((len(t["t"]) for t in self.trajs.values()), default=0)


def _span(sc: Scenario, res: FormationResult) -> tuple[Trajs, dict[str, Any] | None]:
    """The analysed span of ``res`` and its ``vehicle_loss`` entry (None without a loss); a run
    with errors (a trajectory cut short where the log lacks telemetry) is cut to the common span."""
    trajs: Trajs = {n: r.traj for n, r in res.vehicles.items()}
    loss = None
    if res.lost:
        trajs, loss = analysed_span(trajs, res.lost)
    rows = min(len(t["t"]) for t in trajs.values())
    if res.errors:
        trajs = {n: {k: col[:rows] for k, col in t.items()} for n, t in trajs.items()}
    return trajs, loss


def analyse_variant(sc: Scenario, res: FormationResult, engine: str) -> VariantAnalysis:
    """One variant's metrics.json entry (docs/outputs.md §3) and what its figures need."""
    names = [v.name for v in sc.vehicles]
    switch = None if sc.switch is None else sc.switch.time
    trajs, loss = _span(sc, res)
    iotas = {v.name: v.iota for v in sc.vehicles if v.name in trajs}
    pairs = analysis_pairs(iotas, sc.analysis.pairs)
    rows = min(len(t["t"]) for t in trajs.values())
    m = (
        formation_record(trajs, iotas, switch, pairs=pairs).as_dict() if rows else {}
    )  # {}: nothing to analyse
    if rows:
        every = np.ones(rows, dtype=bool)
        coord = coordination_samples(trajs, iotas, path_plan(sc), sc.run.rate, every)
        m["coordination"] = {f: CoordinationStats.of(e).as_dict() for f, e in coord.items()}
    m["tau_max"] = {n: r.tau_abs_max for n, r in res.vehicles.items()}
    m["channel"] = res.channel
    shared = sc.channel.medium.shared
    aoi = {n: r.traj["aoi"] for n, r in res.vehicles.items()}
    steps = RunSteps(sc.run.rate, sc.run.steps)
    m["links"] = link_metrics(res.events, aoi, names, steps, shared, pairs=pairs)
    seqs = sent_seqs(res.events, res.sent, names)
    traffics = traffic(seqs, sc.channel.link_model(), sc.run.duration)
    m["traffic"] = {n: x.as_dict() for n, x in traffics.items()}
    m["modem"] = modem_metrics(res.events, names, traffics, sc.run.duration)
    m["window"] = {"settle_s": 0.0, "until_s": sc.run.duration}  # coordination, links, traffic
    if shared or sc.trigger.rule != "periodic":
        m["transmissions"] = transmission_metrics(res.events, res.sent, names, sc.run.duration)
    m["engine"] = engine
    m["rejected"] = res.rejected
    if loss is not None:
        m["vehicle_loss"] = loss
    m["errors"] = list(res.errors) + [
        f"vehicle {x.vehicle} lost at t = {x.t_s:.3f} s: {x.reason}" for x in res.lost
    ]
    m["wall_s"] = round(res.wall_s, 3)
    return VariantAnalysis(m, trajs, iotas, pairs)


def formation_report(sc: Scenario, variants: Mapping[str, VariantAnalysis]) -> Metrics:
    """The whole metrics.json: the scenario's name, duration and step (s), then every variant."""
    return {
        "scenario": sc.name,
        "duration_s": sc.run.duration,
        "dt_s": sc.run.dt,
        "variants": {name: v.metrics for name, v in variants.items()},
    }


def comparison_text(report: Metrics) -> str:
    """comparison.md of ``formation_report``'s metrics: the variants that have formation metrics."""
    analysed = {n: m for n, m in report["variants"].items() if "distances" in m}
    if not analysed:
        return "No formation metrics: every variant lost its leader before the first sample.\n"
    return formation_comparison_markdown(analysed)
