"""One sweep point: its run reduced to a row of results.csv (``METRIC_DOC``) and the AoI samples kept.

The numbers are the formation study's (``coordinator.studies.formation.settled`` for the
trajectories, ``coordinator.studies.formation.links`` for the channel) over the sweep's analysis
window [``settle_s``, ``until_s``) (``coordinator.sweep.window``), the same functions metrics.json
uses over the whole run: samples at times in it, messages sent in it, rates per second of it. A
worker runs ``run_point`` and returns the ``PointResult``, not the trajectories (docs/outputs.md §4).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coordinator.engines.dispatch import run_engine
from coordinator.engines.options import EngineOptions
from coordinator.engines.results import FormationResult
from coordinator.scenario.spec import Scenario
from coordinator.scenario.vehicles import path_plan
from coordinator.studies.formation.geometry import analysis_pairs, pair_label
from coordinator.studies.formation.links import (
    RunSteps,
    Tally,
    ratio,
    receiver_tallies,
    sender_stats,
    sent_seqs,
    traffic,
)
from coordinator.studies.formation.settled import SettledMetrics, settled_metrics
from coordinator.sweep.window import AnalysisWindow

#: Most age-of-information samples kept per run for the histograms.
AOI_SAMPLES_MAX = 4000

#: The metric columns of results.csv (``<f>`` a follower, ``<v>`` any vehicle, ``<a-b>`` a pair).
#: Everything is over the analysis window settle_s <= t < until_s (messages: sent in it; rates: per
#: second of it) unless said otherwise.
METRIC_DOC: Mapping[str, str] = {
    "s_tilde_rms": "RMS of the believed coordination error s̃ = ŝ_l − s_f over every follower's samples, rad",
    "s_tilde_max": "max |s̃| (believed) over the followers, rad",
    "coord_err_rms": "RMS of the true coordination error e_c = s_l − s_f over every follower's samples, rad",
    "coord_err_p95": "95th percentile of |e_c| over the followers, rad",
    "coord_err_max": "max |e_c| over the followers, rad",
    "coord_err_m_rms": "RMS of ρ_0(s_l)·e_c (e_c as a length along the leader's path), m",
    "along_track_rms": "RMS of the followers' along-track error to their slot p_l + R_SF(s_l) ι "
    "(ahead > 0), m",
    "along_track_max": "max |along-track slot error| over the followers, m",
    "cross_track_rms": "RMS of the followers' cross-track (starboard > 0) error to their slot, m",
    "cross_track_max": "max |cross-track slot error| over the followers, m",
    "dist_err_rms": "RMS over the analysed vehicle pairs (scenario [analysis] pairs) of |p_a − p_b| − "
    "|ι_a − ι_b| (phase target), m",
    "dist_err_max": "max |distance error| over the pairs, m",
    "path_err_rms": "RMS over the vehicles of max(|x_e|, |y_e|, |z_e|), m",
    "delivery": "delivered / (delivered + dropped) over every receiver",
    "delivery_whole_run": "the same over every message of the run",
    "delivered": "messages delivered, all receivers",
    "dropped": "messages dropped by the channel or the medium (range, loss, outage, topology, collision, "
    "half-duplex, interference) that would have arrived before the end of the run (a message still "
    "under way at the end is neither), all receivers",
    "superseded": "messages that arrived after a newer one of the same sender, all receivers",
    "delay_mean_s": "mean channel delay of the delivered messages, s",
    "aoi_mean_s": "mean age of information of the followers (pooled), s",
    "aoi_median_s": "median age of information of the followers (pooled), s",
    "aoi_p95_s": "95th percentile of the followers' age of information, s",
    "aoi_max_s": "largest age of information of a follower, s",
    "msgs_per_s": "coordination messages sent per vehicle and second (mean over vehicles)",
    "leader_msgs_per_s": "the leader's messages per second",
    "airtime_per_s": "on-air time of the coordination messages per vehicle and second "
    "(mean over vehicles; preamble + frame at the channel-wide bitrate, 0 on the ideal channel), s/s",
    "inter_event_p05_s": "5th percentile of the time between two of the leader's messages, s",
    "inter_event_p50_s": "median time between two of the leader's messages, s",
    "inter_event_p95_s": "95th percentile of the time between two of the leader's messages, s",
    "lost_on_medium": "messages lost to a collision, half-duplex or interference on a shared medium, "
    "all receivers",
    "waited_mean_s": "mean wait of a due message for its transmit opportunity (event trigger under "
    "TDMA), every vehicle, s",
    "s_tilde_rms_<f>": "RMS believed s̃ of follower f, rad",
    "s_tilde_max_<f>": "max |s̃| (believed) of follower f, rad",
    "coord_err_rms_<f>": "RMS true coordination error e_c of follower f, rad",
    "dist_err_rms_<a-b>": "RMS distance error of the pair a-b, m",
    "delivery_<v>": "delivery ratio at receiver v",
    "wall_s": "wall-clock time of the run (for the distributed engine including start-up), s",
    "error": "empty, or why the run failed (its metrics are then empty)",
}


@dataclass(frozen=True)
class PointResult:
    row: dict[str, Any]  # metrics (see METRIC_DOC), wall_s, error
    aoi: np.ndarray  # followers' age of information in the analysis window, s (float32, downsampled)


#: The metrics of every run, before the per-vehicle ones (``metric_columns``).
SWEEP_METRICS = tuple(k for k in METRIC_DOC if "<" not in k and k not in ("wall_s", "error"))


def metric_columns(sc: Scenario) -> list[str]:
    """The metric columns of a run of ``sc``, in the order ``point_metrics`` gives them: the sweep
    metrics, then per follower RMS and max s̃ and RMS e_c, per pair RMS distance error, per vehicle
    delivery."""
    names = [v.name for v in sc.vehicles]
    per_follower = [f"{m}_{f}" for f in names[1:] for m in ("s_tilde_rms", "s_tilde_max", "coord_err_rms")]
    pairs = [
        f"dist_err_rms_{pair_label(a, b)}"
        for a, b in analysis_pairs({v.name: v.iota for v in sc.vehicles}, sc.analysis.pairs)
    ]
    return [*SWEEP_METRICS, *per_follower, *pairs, *(f"delivery_{n}" for n in names)]


def _quantile(x: np.ndarray, q: float) -> float:
    """The q-th percentile of x, NaN for an empty array."""
    return float(np.percentile(x, q)) if x.size else math.nan


def _mean(x: np.ndarray) -> float:
    """The mean of x, NaN for an empty array."""
    return float(np.mean(x)) if x.size else math.nan


def _formation_columns(st: SettledMetrics) -> dict[str, float]:
    """The trajectory columns of ``METRIC_DOC`` from the study's settled statistics."""
    aoi, c = st.aoi, st.coordination_all
    return {
        "s_tilde_rms": st.s_tilde_all.rms, "s_tilde_max": st.s_tilde_all.max,
        "coord_err_rms": c.true_rms, "coord_err_p95": c.true_p95, "coord_err_max": c.true_max,
        "coord_err_m_rms": c.true_m_rms,
        "along_track_rms": c.along_track_rms, "along_track_max": c.along_track_max,
        "cross_track_rms": c.cross_track_rms, "cross_track_max": c.cross_track_max,
        "dist_err_rms": st.distance_error_all.rms, "dist_err_max": st.distance_error_all.max,
        "path_err_rms": st.path_error_all.rms,
        "aoi_mean_s": _mean(aoi), "aoi_median_s": _quantile(aoi, 50), "aoi_p95_s": _quantile(aoi, 95),
        "aoi_max_s": float(np.max(np.abs(aoi))) if aoi.size else math.nan,
        **{f"s_tilde_{k}_{f}": getattr(m, k) for f, m in st.s_tilde.items() for k in ("rms", "max")},
        **{f"coord_err_rms_{f}": m.true_rms for f, m in st.coordination.items()},
        **{f"dist_err_rms_{p}": m.rms for p, m in st.distance_error.items()},
    }  # fmt: skip


def _channel_columns(sc: Scenario, res: FormationResult, span: AnalysisWindow) -> dict[str, Any]:
    """The channel columns of ``METRIC_DOC`` from the study's tallies (``studies.formation.links``)
    over the window ``span``."""
    names = [v.name for v in sc.vehicles]
    steps = RunSteps(sc.run.rate, sc.run.steps)
    a, b = span.bounds(sc)
    window = receiver_tallies(res.events, names, steps, a, b)
    whole = receiver_tallies(res.events, names, steps)
    senders = sender_stats(res.events, names, a, b)
    gaps = senders[names[0]].gaps
    seqs = sent_seqs(res.events, res.sent, names, a, math.inf if span.reaches_end(sc) else b)
    sent = [len(x) for x in seqs.values()]
    air = traffic(seqs, sc.channel.link_model(), b - a)
    waits = np.concatenate([w.waits for w in senders.values()])

    def total(tallies: Mapping[str, Tally], count: str) -> int:
        return sum(getattr(x, count) for x in tallies.values())

    return {
        "delivery": ratio(total(window, "delivered"), total(window, "dropped_total")),
        "delivery_whole_run": ratio(total(whole, "delivered"), total(whole, "dropped_total")),
        "delivered": total(window, "delivered"), "dropped": total(window, "dropped_total"),
        "superseded": total(window, "superseded"),
        "delay_mean_s": _mean(np.concatenate([x.delays for x in window.values()])),
        "msgs_per_s": float(np.mean(sent)) / (b - a), "leader_msgs_per_s": sent[0] / (b - a),
        "airtime_per_s": float(np.mean([x.airtime_per_s for x in air.values()])),
        "inter_event_p05_s": _quantile(gaps, 5), "inter_event_p50_s": _quantile(gaps, 50),
        "inter_event_p95_s": _quantile(gaps, 95),
        "lost_on_medium": total(window, "lost_on_medium"), "waited_mean_s": _mean(waits),
        **{f"delivery_{n}": x.delivery for n, x in window.items()},
    }  # fmt: skip


def point_metrics(sc: Scenario, res: FormationResult, span: AnalysisWindow) -> PointResult:
    """The metrics of one run (``METRIC_DOC``): the formation study's statistics over the window
    ``span`` (``studies.formation.settled``, ``studies.formation.links``), and the AoI samples kept."""
    names = [v.name for v in sc.vehicles]
    iotas = {v.name: v.iota for v in sc.vehicles}
    trajs = {n: res.vehicles[n].traj for n in names}
    pairs = analysis_pairs(iotas, sc.analysis.pairs)
    st = settled_metrics(trajs, iotas, pairs, path_plan(sc), sc.run.rate, *span.bounds(sc))
    row = {**_formation_columns(st), **_channel_columns(sc, res, span)}
    row = {k: row[k] for k in metric_columns(sc)}  # results.csv's column order
    stride = max(1, math.ceil(st.aoi.size / AOI_SAMPLES_MAX))
    return PointResult(row, st.aoi[::stride].astype(np.float32))


def run_point(
    sc: Scenario,
    span: AnalysisWindow,
    opts: EngineOptions,
    run_dir: str | None = None,
    *,
    progress: Any = None,
) -> PointResult:
    """One grid point: run ``sc`` on the engine of ``opts`` and reduce it to a row (a worker returns
    this, not trajectories) over the analysis window ``span``; ``run_dir``: where a distributed run
    puts its log and processes' logs.

    A run that raises gives a row with only ``wall_s`` and ``error``, so one failed point does not
    lose the others.
    """
    t0 = time.perf_counter()
    try:
        res = run_engine(
            sc, sc.run.observers[0], opts, None if run_dir is None else Path(run_dir), "run", progress
        )
        out = point_metrics(sc, res, span)
        error = "; ".join(res.errors)
    except Exception as exc:  # a failed point is reported in its row, the sweep goes on
        out, error = PointResult({}, np.zeros(0, np.float32)), f"{type(exc).__name__}: {exc}"
    if progress is not None:  # the engines' last report may fall short of the end
        progress(sc.run.duration, sc.run.duration)
    out.row["wall_s"] = round(time.perf_counter() - t0, 3)
    out.row["error"] = error
    return out


def failed_point(label: str, exc: Exception) -> PointResult:
    """The row of a run whose worker was lost or whose task was cancelled (``run_point`` itself
    turns what a run raises into its row): only ``error``; ``wall_s`` is not known."""
    return PointResult({"wall_s": None, "error": f"{type(exc).__name__}: {exc}"}, np.zeros(0, np.float32))
