"""Metrics of formation runs and the check of the paper's claims (docs/math.md §7, §9, §10, §13.2).

The entry points of the formation comparison: ``formation_metrics`` (one variant's metrics.json
entry), ``formation_claims`` and ``formation_comparison_markdown`` (comparison.md), and the
geometry the sweep and the figures share (``pair_label``, ``path_error``, ``phase_at``,
``target_distances``, ``fit_circle``). Pure functions on numpy arrays and dicts: no files, no
clock, no plotting. The typed records are in ``coordinator.studies.formation.metrics``, the claims
in ``coordinator.studies.formation.claims``, the table in ``coordinator.studies.formation.markdown``.

Input is one *trajectory* per vehicle, as produced by ``coordinator.engines.inprocess.run_formation``:
``{vehicle name: traj}`` ordered leader first, then the followers. Each ``traj`` is a
``dict[str, np.ndarray]`` of 1-D float arrays of one length N, sampled every 10 ms at the step
times t_k (values before the step), with the keys of ``coordinator.studies.observers.report`` plus:

========================  =====================================================================
``t``                     time, s (the same samples for every vehicle)
``x, y, z``               position in the inertial NED frame, m
``xe, ye, ze``            path-frame position error of the vehicle on its own reference path, m
                          (docs/math.md §2.3, §7.4)
``u``                     surge speed, m/s
``s_tilde``               coordination error s̃ = ŝ_l − s_f, rad of path parameter (docs/math.md
                          §7.2); 0 for the leader
``aoi``                   age of the follower's information on s_l, s
``G_c, Gh_c``             lumped term and its estimate, channel c ∈ {u, q, r}: m/s² (u), rad/s²
                          (q, r) (docs/math.md §1.3, §4)
========================  =====================================================================

The formation vectors ``iotas`` are ``{vehicle name: (ι phase 0, ι phase 1, ...)}``, each ι a
3-vector in the path frame, m (docs/math.md §2.6, §9); phase 0 applies up to the switch time, phase 1
after it.

Conventions (as ``coordinator.studies.observers.report``)
-------------------------------------------------
* Every window is half-open, [a, b) in s, edges snapped by ``T_EPS``. A window that holds no sample
  is **omitted**; a window the run covers only partly is kept under its nominal label.
* The path error of a vehicle is max(|x_e|, |y_e|, |z_e|) per sample, m (docs/math.md §13.2).
* The switch applies from the first step with t > switch_time (docs/math.md §9), so a sample at
  exactly the switch time still has the phase-0 targets.
* All returned numbers are plain Python floats, so the metrics dict can be written with
  ``json.dumps``. A diverged run gives NaN/inf values, which are reported, not hidden.
* Verdict words of the claims: ``coordinator.studies.claims``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from coordinator.studies.claims import Verdict
from coordinator.studies.formation.claims import (
    LAW_CLAIMS,
    VARIANT_CLAIMS,
    FormationThresholds,
    LawComparison,
    pair_variants,
)
from coordinator.studies.formation.geometry import (
    Traj,
    Vec3,
    fit_circle,
    pair_label,
    path_error,
    phase_at,
    target_distances,
)
from coordinator.studies.formation.markdown import formation_comparison
from coordinator.studies.formation.metrics import (
    CIRCLE_WINDOW,
    DISTANCE_WINDOWS,
    PATH_ERROR_WINDOWS,
    S_TILDE_WINDOWS,
    SURGE_RANGE_WINDOW,
    SURGE_WINDOWS,
    SWITCH_OBSERVER_S,
    SWITCH_WINDOW_S,
    FormationMetrics,
    formation_record,
)
from coordinator.studies.statistics import OBSERVER_CHANNELS

__all__ = [
    "CIRCLE_WINDOW",
    "DISTANCE_WINDOWS",
    "PATH_ERROR_WINDOWS",
    "S_TILDE_WINDOWS",
    "SURGE_RANGE_WINDOW",
    "SURGE_WINDOWS",
    "SWITCH_OBSERVER_S",
    "SWITCH_WINDOW_S",
    "Metrics",
    "Traj",
    "Vec3",
    "fit_circle",
    "formation_claims",
    "formation_comparison_markdown",
    "formation_metrics",
    "pair_label",
    "path_error",
    "phase_at",
    "target_distances",
]

#: A metrics dict as written to metrics.json (``FormationMetrics.as_dict`` and the runs' own keys).
Metrics = dict[str, Any]


def formation_metrics(
    trajs: Mapping[str, Traj],
    iotas: Mapping[str, Sequence[Vec3]],
    switch_time: float | None = 150.0,
    *,
    channels: Sequence[str] = OBSERVER_CHANNELS,
    sample_period: float | None = None,
) -> Metrics:
    """Metrics of one formation run (docs/math.md §9 scenario, §13.2 magnitudes).

    Parameters
    ----------
    trajs : dict of trajectories
        ``{vehicle name: traj}``, leader first (see the module docstring for keys and units). All
        vehicles must be sampled at the same times.
    iotas : dict
        ``{vehicle name: (ι phase 0, ι phase 1, ...)}``, m (path frame). Only phase 0 is needed
        if ``switch_time`` is None.
    switch_time : float or None
        Time of the path and formation switch, s (150 in the paper's scenario); None for a run
        without switch (the switch windows are then omitted and every target is that of phase 0).
    channels : sequence of str
        Observer channels (G_c / Gh_c keys).
    sample_period : float or None
        If given, s: use only the samples at multiples of this period (0.1 reproduces the
        sampling of docs/math.md §13). The default uses every sample. The peaks right after the
        switch depend on it: x_e of a follower steps by about 5 m when its formation vector changes
        and decays by a third within 0.1 s, and the q-channel observer error peaks in the first
        10 ms.

    Returns
    -------
    dict
        ``FormationMetrics.as_dict()``, JSON-serialisable (plain floats). Windows the run does not
        cover are omitted; every entry keyed by a follower is absent for the leader. With L the
        leader, F the followers, V every vehicle, P every pair ``"a-b"``::

            s_tilde:     {F: {"20-75"|"75-150"|"230-300": {"max": |s̃| max, "rms": .}}}  rad
            path_error:  {V: {"0-20"|"<sw-20>-<sw>"|"<sw>-<sw+20>"|"230-300": {"max", "rms"}}}  m
                  path error = max(|x_e|, |y_e|, |z_e|); the window before the switch is there
                  to show the rise at the switch
            path_error_components: {V: {same windows: {"x_e"|"y_e"|"z_e": max |.|}}}  m
            switch_peak: {F: max path error in [sw, sw + 20)}                          m
            distances:   {P: {"100-150"|"230-300": {"min", "max", "target"},
                              "at_end": {"t": s, "value", "target", "error": value − target}}}  m
            targets:     {"0"|"1": {P: target distance}}                              m, per phase
            mean_surge:  {V: {"20-75"|"75-150"|"230-300": mean u}}                  m/s
            surge_range: {F: {"75-150": {"min", "max"}}}                             m/s
            circle_radius: {V: {"230-300": radius of the vehicle's (x, y) about the circle
                  centre fitted to the leader's reference path}}                    m
            observer_error_rms: {V: {"230-300": {c: RMS of G_c − Ĝ_c}}}
            max_observer_error_after_switch: {V: {c: max |G_c − Ĝ_c| in [sw, sw + 1)}}
            aoi:         {F: {"mean", "max"}}                                         s, all samples
                  (with ``sample_period`` equal to the exchange period the samples all fall at
                  the same phase of the sawtooth, so mean = max)
            run:         {"t_first", "t_last", "n_samples", "dt", "switch_time", "vehicles",
                          "sample_period"}   (dt is the period of the samples used)

        Observer-error units: m/s² for u, rad/s² for q and r.
    """
    record = formation_record(trajs, iotas, switch_time, channels=channels, sample_period=sample_period)
    return record.as_dict()


def _records(metrics_by_variant: Mapping[str, Metrics | FormationMetrics]) -> dict[str, FormationMetrics]:
    """The metrics as records (dicts as written by ``formation_metrics`` are read back)."""
    return {
        k: m if isinstance(m, FormationMetrics) else FormationMetrics.from_dict(m)
        for k, m in metrics_by_variant.items()
    }


def _verdicts(
    variants: Mapping[str, FormationMetrics], th: FormationThresholds
) -> list[tuple[str, str, str, Verdict]]:
    """(id, statement, variant, verdict): every claim of ``VARIANT_CLAIMS`` on every variant, then
    every claim of ``LAW_CLAIMS`` on the law-B / law-A pair (variant ``""`` if there is none)."""
    out = [(c.id, c.statement(m, th), v, c.check(m, th)) for c in VARIANT_CLAIMS for v, m in variants.items()]
    pair = pair_variants(list(variants))
    cmp = None if pair is None else LawComparison(pair[0], pair[1], variants[pair[0]], variants[pair[1]])
    label = "" if cmp is None else cmp.label
    out += [(c.id, c.statement(cmp, th), label, c.check(cmp, th)) for c in LAW_CLAIMS]
    return out


def formation_claims(
    metrics_by_variant: Mapping[str, Metrics | FormationMetrics],
    *,
    distance_tol: float = 0.25,
    initial_ratio: float = 1.2,
    rise_ratio: float = 1.5,
    common_abs: float = 0.1,
    common_rel: float = 0.5,
    settled_m: float = 1.0,
    observer_good: float = 0.02,
    observer_loss_ratio: float = 3.0,
    steady_ratio: float = 3.0,
) -> list[dict[str, str]]:
    """Check the paper's qualitative formation claims (docs/math.md §10, §13.2) against the metrics.

    Every verdict is computed from the numbers; nothing is hard-coded. Claims (a)-(f) are judged
    per variant; claim (g) compares a law-B with a law-A variant. A claim whose windows the run
    does not cover, or whose variants are absent, is ``"skipped"``.

    Parameters
    ----------
    metrics_by_variant : dict
        ``{variant name: formation_metrics(...)}``, e.g. ``"B-tanh"``, ``"A-tanh"``, ``"B-arctan"``.
    distance_tol, initial_ratio, rise_ratio, common_abs, common_rel, settled_m, observer_good,
    observer_loss_ratio, steady_ratio : float
        Thresholds, see ``FormationThresholds`` (fractions, factors, m).

    Returns
    -------
    list of dict
        ``{"id", "claim", "variant", "verdict", "detail"}``, verdict one of ``"reproduced"``,
        ``"not reproduced"``, ``"skipped"`` (``coordinator.studies.claims``) and the reason as
        detail; ``variant`` is ``""`` for claim (g) if there is no law-B / law-A pair.
    """
    th = FormationThresholds(
        distance_tol,
        initial_ratio,
        rise_ratio,
        common_abs,
        common_rel,
        settled_m,
        observer_good,
        observer_loss_ratio,
        steady_ratio,
    )
    return [
        {"id": cid, "claim": statement, "variant": variant, "verdict": v.outcome.value, "detail": v.reason}
        for cid, statement, variant, v in _verdicts(_records(metrics_by_variant), th)
    ]


def formation_comparison_markdown(
    metrics_by_variant: Mapping[str, Metrics | FormationMetrics], **claim_options: Any
) -> str:
    """Markdown comparison of formation variants and the check of the paper's claims (comparison.md).

    One column per variant (in the order of ``metrics_by_variant``, e.g. ``B-tanh``, ``A-tanh``,
    ``B-arctan``), rows as docs/math.md §13.2: max |s̃| per window (rad), path error at the start, at
    the switch and on the settled circle (m), inter-vehicle distances against their targets (m),
    mean surge per window and the followers' surge range (m/s), track radius on the circle (m),
    observer errors (m/s², rad/s²) and the age of information (s). Then "Paper claims" from
    ``formation_claims`` (docs/math.md §10, §13.2), each with its verdict computed from the metrics;
    ``claim_options`` are its thresholds (``FormationThresholds``).
    """
    records = _records(metrics_by_variant)
    return formation_comparison(records, _verdicts(records, FormationThresholds(**claim_options)))
