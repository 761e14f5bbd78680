"""Metrics of single-vehicle observer runs and the check of the paper's claims (docs/math.md §8, §10, §13.1).

``observer_report`` gives metrics.json and comparison.md of a Case 1 run. Each part has one entry
point, in the module that defines it: ``observer_metrics`` (one run's metrics as a typed record,
``coordinator.studies.observers.metrics``), ``paper_claims`` (the claims checked,
``coordinator.studies.observers.claims``), ``comparison_markdown`` (comparison.md,
``coordinator.studies.observers.markdown``) and ``observer_figures`` (the figures,
``coordinator.studies.observers.figures``). Pure functions on numpy arrays and records: no files,
no clock, no plotting.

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
* The estimation error is G − Ĝ. Its statistics use t > ``OBSERVER_T_START_S`` (the start-up
  transient is excluded, docs/math.md §13.1). The disturbance schedule of docs/math.md §8 jumps at
  the times ``DISTURBANCE_JUMPS``, which puts an unavoidable error, equal to the jump of G, into the
  first samples after each jump j; the intervals [j, j + ``JUMP_EXCL_S``) are therefore reported
  both included (``all``) and excluded (``excluding_jumps``). Every key says which. These
  constants (``coordinator.studies.observers.metrics``) and the thresholds of the claims
  (``ObserverThresholds``) are the only source of the numbers that comparison.md's sentences quote.
* All returned numbers are plain Python floats (or ``None``), so the metrics dict can be written
  with ``json.dumps``. A diverged run gives NaN/inf values, which are reported, not hidden.
* Verdict words of the claims: ``coordinator.studies.claims``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from coordinator.engines.results import RunResult
from coordinator.scenario.spec import Scenario
from coordinator.studies.observers.markdown import comparison_markdown
from coordinator.studies.observers.metrics import observer_metrics


@dataclass(frozen=True)
class ObserverReport:
    """The analysis of a Case 1 run: ``metrics`` is the JSON of metrics.json, ``comparison`` the
    text of comparison.md."""

    metrics: dict[str, Any]
    comparison: str


def observer_report(sc: Scenario, results: Mapping[str, RunResult], engine: str) -> ObserverReport:
    """metrics.json and comparison.md of the observer runs ``results`` of ``sc`` (one per observer,
    in run order) made by ``engine``: ``scenario``, ``duration_s`` and ``dt_s`` (s), ``observers``
    (``{observer: observer_metrics(...).as_dict()}``), ``wall_s`` (per observer, s, to the
    millisecond) and ``engine``."""
    records = {n: observer_metrics(r.traj, r.tau_abs_max) for n, r in results.items()}
    metrics: dict[str, Any] = {
        "scenario": sc.name,
        "duration_s": sc.run.duration,
        "dt_s": sc.run.dt,
        "observers": {n: m.as_dict() for n, m in records.items()},
        "wall_s": {n: round(r.wall_s, 3) for n, r in results.items()},
        "engine": engine,
    }
    return ObserverReport(metrics, comparison_markdown(records))
