"""Metrics of single-vehicle observer runs and the check of the paper's claims (docs/math.md §8, §10, §13.1).

The entry points of the observer comparison: ``observer_report`` (metrics.json and comparison.md of a
Case 1 run), ``observer_run_metrics`` (one run's metrics.json entry), ``paper_claims`` and
``comparison_markdown`` (comparison.md). Pure functions on numpy arrays, records and dicts: no
files, no clock, no plotting. The typed records are in
``coordinator.studies.observers.metrics``, the claims in ``coordinator.studies.observers.claims``,
the tables in ``coordinator.studies.observers.markdown``.

Input is a helix-run *trajectory* as produced by ``coordinator.engines.inprocess``: a
``dict[str, np.ndarray]`` of 1-D float arrays of one length N, sampled every 10 ms at the step
times t_k (values before the step). The keys used here and their units:

========================  =====================================================================
``t``                     time, s
``xe, ye, ze``            path-frame position error e = (x_e, y_e, z_e), m (docs/math.md §2.3)
``u, u_d``                surge speed and its reference, m/s
``alpha_hat, beta_hat``   adaptive attack and drift angle estimates, rad (docs/math.md §3.3)
``G_c, Gh_c``             true lumped term G = v̇_r − M⁻¹τ and its estimate Ĝ for channel
                          c ∈ {u, q, r}: m/s² (u), rad/s² (q, r) (docs/math.md §1.3, §4)
========================  =====================================================================

Conventions
-----------
* Every window is half-open, [a, b) in s, edges snapped by ``T_EPS``
  (``coordinator.studies.statistics``).
* A window that holds no sample (it starts after the last sample) is **omitted** from the output,
  never filled with NaN. A window the run covers only partly is kept, under its nominal label.
* The estimation error is G − Ĝ. Its statistics use t > 5 s (the start-up transient is excluded,
  docs/math.md §13.1). The disturbance schedule of docs/math.md §8 jumps at 50 s and 100 s, which puts an
  unavoidable error, equal to the jump of G, into the first samples after each jump; the seconds
  [50, 51) and [100, 101) are therefore reported both included (``all``) and excluded
  (``excluding_jumps``). Every key says which.
* All returned numbers are plain Python floats (or ``None``), so the metrics dict can be written
  with ``json.dumps``. A diverged run gives NaN/inf values, which are reported, not hidden.
* Verdict words of the claims: ``coordinator.studies.claims``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from coordinator.engines.results import RunResult
from coordinator.scenario.spec import Scenario
from coordinator.studies.claims import Verdict
from coordinator.studies.markdown import fmt
from coordinator.studies.observers.claims import PAPER_CLAIMS, ObserverRuns, ObserverThresholds
from coordinator.studies.observers.markdown import observer_comparison
from coordinator.studies.observers.metrics import (
    DISTURBANCE_JUMPS,
    OBSERVER_WINDOWS,
    ObserverMetrics,
    observer_metrics,
    surge_settling_time,
)
from coordinator.studies.statistics import (
    OBSERVER_CHANNELS,
    PATH_ERROR_KEYS,
    T_EPS,
    Window,
    check_traj,
    window_label,
    window_stats,
)

__all__ = [
    "DISTURBANCE_JUMPS",
    "OBSERVER_WINDOWS",
    "OBSERVER_CHANNELS",
    "PATH_ERROR_KEYS",
    "T_EPS",
    "Metrics",
    "Window",
    "ObserverReport",
    "observer_report",
    "observer_run_metrics",
    "check_traj",
    "comparison_markdown",
    "fmt",
    "paper_claims",
    "surge_settling_time",
    "window_label",
    "window_stats",
]

#: A metrics dict as written to metrics.json (``ObserverMetrics.as_dict``).
Metrics = dict[str, Any]


def observer_run_metrics(
    traj: Mapping[str, np.ndarray],
    tau_abs_max: Mapping[str, float],
    jumps: Sequence[float] = DISTURBANCE_JUMPS,
    jump_excl: float = 1.0,
    *,
    windows: Sequence[Window] = OBSERVER_WINDOWS,
    t_obs_start: float = 5.0,
    settle_tol: float = 0.02,
    channels: Sequence[str] = OBSERVER_CHANNELS,
) -> Metrics:
    """Metrics of one helix observer run (docs/math.md §8 scenario, §13.1 magnitudes).

    Parameters
    ----------
    traj : dict of (N,) arrays
        Trajectory sampled at t_k (see the module docstring for keys and units).
    tau_abs_max : dict
        ``{"tau_X": N, "tau_M": N·m, "tau_N": N·m}``: max |τ| over every step of the run.
    jumps : sequence of float
        Disturbance jump times, s (50 and 100).
    jump_excl : float
        Length, s, of the interval [j, j + jump_excl) excluded after each jump.
    windows : sequence of (a, b)
        Path-error windows [a, b), s (0-20, 20-50, 50-100, 100-150, 150-200).
    t_obs_start : float
        Estimation-error statistics use t > t_obs_start, s.
    settle_tol : float
        Relative surge band of ``surge_settling_s`` (0.02 = 2 %).
    channels : sequence of str
        Observer channels (G_c / Gh_c keys).

    Returns
    -------
    dict
        ``ObserverMetrics.as_dict()``, JSON-serialisable (plain floats, ``None``)::

            path_error:  {window: {"x_e"|"y_e"|"z_e": {"max": m, "rms": m}}}  windows with data only
            surge_error: {window: {"max": m/s, "rms": m/s}}                   of u − u_d
            observer_error_rms: {c: {"all": ., "excluding_jumps": .}}         t > t_obs_start
            observer_error_max_excluding_jumps: {c: .}
            observer_error_rms_segments: {c: {"5-50": ., "51-100": ., "101-200": .}}
                  RMS between the jumps, jump seconds excluded; segments with data only
            final: {"t": s, "alpha_hat": rad, "beta_hat": rad, "u": m/s}      last sample
            tau_max: {"tau_X": N, "tau_M": N·m, "tau_N": N·m}                 as given
            surge_settling_s: s or None
            run: {"t_first": s, "t_last": s, "n_samples": int, "dt": s, "jumps": [s],
                  "jump_excl_s": s, "observer_t_start": s}

        Error units: m/s² for u, rad/s² for q and r.
    """
    return observer_metrics(
        traj,
        tau_abs_max,
        jumps,
        jump_excl,
        windows=windows,
        t_obs_start=t_obs_start,
        settle_tol=settle_tol,
        channels=channels,
    ).as_dict()


def _records(metrics_by_observer: Mapping[str, Metrics | ObserverMetrics]) -> dict[str, ObserverMetrics]:
    """The metrics as records (dicts as written by ``observer_run_metrics`` are read back)."""
    return {
        k: m if isinstance(m, ObserverMetrics) else ObserverMetrics.from_dict(m)
        for k, m in metrics_by_observer.items()
    }


def _verdicts(runs: ObserverRuns, th: ObserverThresholds) -> list[tuple[str, str, Verdict]]:
    """(id, statement, verdict) of every claim of ``PAPER_CLAIMS``."""
    return [(c.id, c.statement(runs, th), c.check(runs, th)) for c in PAPER_CLAIMS]


def paper_claims(
    metrics_by_observer: Mapping[str, Metrics | ObserverMetrics],
    *,
    after_s: float = 20.0,
    agree_abs: float = 0.05,
    agree_rel: float = 0.10,
    converged_m: float = 1.0,
) -> list[dict[str, str]]:
    """Check the paper's qualitative observer claims (docs/math.md §10, §13.1) against the metrics.

    Each verdict is computed from the numbers; nothing is hard-coded. Claims that need an
    observer that is absent are ``"skipped"``.

    Parameters
    ----------
    metrics_by_observer : dict
        ``{name: observer_run_metrics(...)}``; names matched case-insensitively to fosmo, smo, ndo.
    after_s, agree_abs, agree_rel, converged_m : float
        Thresholds, see ``ObserverThresholds`` (s, m, fraction, m).

    Returns
    -------
    list of dict
        ``{"id", "claim", "verdict", "detail"}`` in the order of ``PAPER_CLAIMS``, with verdict one
        of ``"reproduced"``, ``"partly reproduced"``, ``"not reproduced"``, ``"skipped"``
        (``coordinator.studies.claims``) and the reason as detail.
    """
    runs = ObserverRuns.of(_records(metrics_by_observer))
    th = ObserverThresholds(after_s, agree_abs, agree_rel, converged_m)
    return [
        {"id": cid, "claim": statement, "verdict": v.outcome.value, "detail": v.reason}
        for cid, statement, v in _verdicts(runs, th)
    ]


def comparison_markdown(metrics_by_observer: Mapping[str, Metrics | ObserverMetrics]) -> str:
    """Markdown comparison of observer runs and the check of the paper's claims (comparison.md).

    Rows are the observers in the order of ``metrics_by_observer`` (e.g. fosmo, smo, ndo). Tables:
    path error y_e and z_e (max / RMS per window, m), estimation error G − Ĝ (RMS with and without
    the jump seconds, max without them, RMS per inter-jump segment; m/s² for u, rad/s² for q, r),
    surge settling time, τ maxima and final α̂, β̂, u. Then "Paper claims" from ``paper_claims``
    (docs/math.md §10, §13.1), each with its verdict computed from the metrics.
    """
    records = _records(metrics_by_observer)
    return observer_comparison(records, _verdicts(ObserverRuns.of(records), ObserverThresholds()))


@dataclass(frozen=True)
class ObserverReport:
    """The analysis of a Case 1 run: ``metrics`` is the JSON of metrics.json, ``comparison`` the
    text of comparison.md."""

    metrics: dict[str, Any]
    comparison: str


def observer_report(sc: Scenario, results: Mapping[str, RunResult], engine: str) -> ObserverReport:
    """metrics.json and comparison.md of the observer runs ``results`` of ``sc`` (one per observer,
    in run order) made by ``engine``: ``scenario``, ``duration_s`` and ``dt_s`` (s), ``observers``
    (``{observer: observer_run_metrics}``), ``wall_s`` (per observer, s, to the millisecond) and
    ``engine``."""
    metrics: dict[str, Any] = {
        "scenario": sc.name,
        "duration_s": sc.run.duration,
        "dt_s": sc.run.dt,
        "observers": {n: observer_run_metrics(r.traj, r.tau_abs_max) for n, r in results.items()},
        "wall_s": {n: round(r.wall_s, 3) for n, r in results.items()},
        "engine": engine,
    }
    return ObserverReport(metrics, comparison_markdown(metrics["observers"]))
