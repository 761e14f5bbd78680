"""Metrics of Case 1 runs and the check of the paper's claims (docs/math.md §8, §10, §13.1).

Pure functions on numpy arrays: no files, no clock, no plotting.

Input is a Case 1 *trajectory* as produced by ``coordinator.engines.inprocess``: a ``dict[str, np.ndarray]``
of 1-D float arrays of one length N, sampled every 10 ms at the step times t_k (values before the
step). The keys used here and their units:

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
* Every window is half-open, [a, b) in s. A sample whose time lies within ``T_EPS`` below a
  window edge is treated as lying on the edge, so t_k = k·dt rounding never moves a sample
  across a boundary.
* A window that holds no sample (it starts after the last sample) is **omitted** from the output,
  never filled with NaN. A window the run covers only partly is kept, under its nominal label.
* The estimation error is G − Ĝ. Its statistics use t > 5 s (the start-up transient is excluded,
  docs/math.md §13.1). The disturbance schedule of docs/math.md §8 jumps at 50 s and 100 s, which puts an
  unavoidable error, equal to the jump of G, into the first samples after each jump; the seconds
  [50, 51) and [100, 101) are therefore reported both included (``all``) and excluded
  (``excluding_jumps``). Every key says which.
* All returned numbers are plain Python floats (or ``None``), so the metrics dict can be written
  with ``json.dumps``. A diverged run gives NaN/inf values, which are reported, not hidden.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

#: Case 1 path-error windows, s (docs/math.md §13.1).
CASE1_WINDOWS: tuple[tuple[float, float], ...] = (
    (0.0, 20.0),
    (20.0, 50.0),
    (50.0, 100.0),
    (100.0, 150.0),
    (150.0, 200.0),
)
#: Times of the disturbance jumps of Case 1, s (docs/math.md §8).
CASE1_JUMPS: tuple[float, ...] = (50.0, 100.0)
#: Observer channels the paper compares (u, q, r).
OBSERVER_CHANNELS: tuple[str, ...] = ("u", "q", "r")
#: Path-error components: metric name -> trajectory key.
PATH_ERROR_KEYS: dict[str, str] = {"x_e": "xe", "y_e": "ye", "z_e": "ze"}
#: Tolerance, s, for placing samples on window edges.
T_EPS = 1e-9

Window = tuple[float, float]
Metrics = dict[str, Any]


def window_label(a: float, b: float) -> str:
    """Label of the window [a, b) in s, e.g. ``"20-50"``."""
    return f"{a:g}-{b:g}"


def _in_window(t: np.ndarray, a: float, b: float) -> np.ndarray:
    """Boolean mask of the samples t (s) in [a, b), with edges snapped by ``T_EPS``."""
    return (t >= a - T_EPS) & (t < b - T_EPS)


def _max_rms(x: np.ndarray) -> dict[str, float]:
    """max |x| and RMS sqrt(mean(x²)) of a non-empty array, in the units of x."""
    return {"max": float(np.max(np.abs(x))), "rms": float(np.sqrt(np.mean(np.square(x))))}


def window_stats(t: np.ndarray, x: np.ndarray, windows: Sequence[Window]) -> dict[str, dict[str, float]]:
    """max |x| and RMS of x over half-open time windows.

    Parameters
    ----------
    t : (N,) array
        Sample times, s, increasing.
    x : (N,) array
        Signal, any unit.
    windows : sequence of (a, b)
        Windows [a, b) in s.

    Returns
    -------
    dict
        ``{window_label(a, b): {"max": max|x|, "rms": sqrt(mean(x²))}}`` in the units of x, in the
        order of ``windows``. Windows that hold no sample are omitted (docs/math.md §13.1 tables use
        the same per-window statistics).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError(f"window_stats: t and x must be 1-D of one length, got {t.shape} and {x.shape}")
    out: dict[str, dict[str, float]] = {}
    for a, b in windows:
        if not b > a:
            raise ValueError(f"window_stats: empty window [{a}, {b})")
        m = _in_window(t, a, b)
        if m.any():
            out[window_label(a, b)] = _max_rms(x[m])
    return out


def _jump_mask(t: np.ndarray, jumps: Sequence[float], jump_excl: float) -> np.ndarray:
    """True for the samples in any of the jump seconds [j, j + jump_excl)."""
    m = np.zeros(t.shape, dtype=bool)
    for j in jumps:
        m |= _in_window(t, j, j + jump_excl)
    return m


def _segments(
    t_obs_start: float, jumps: Sequence[float], jump_excl: float, t_end_label: float
) -> list[tuple[str, float, float]]:
    """Inter-jump segments (label, a, b) of the estimation-error statistics, s.

    Segment 0 is (t_obs_start, j_1), segment i is [j_i + jump_excl, j_{i+1}), the last one ends at
    ``t_end_label`` (only used in its label; it runs to the end of the data).
    """
    starts = [t_obs_start] + [j + jump_excl for j in jumps]
    ends = list(jumps) + [math.inf]
    labels = [window_label(a, b) for a, b in zip(starts, list(jumps) + [t_end_label], strict=True)]
    return list(zip(labels, starts, ends, strict=True))


def check_traj(traj: Mapping[str, np.ndarray], keys: Sequence[str], who: str = "case1_metrics") -> np.ndarray:
    """Validate a trajectory (present keys, 1-D, one length, increasing t); return t.

    ``who`` starts every error message (e.g. ``"formation_metrics: f1"``).
    """
    missing = [k for k in keys if k not in traj]
    if missing:
        raise KeyError(f"{who}: trajectory lacks keys {missing}")
    t = np.asarray(traj["t"], dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"{who}: t must be a non-empty 1-D array, got shape {t.shape}")
    bad = [k for k in keys if np.shape(traj[k]) != t.shape]
    if bad:
        raise ValueError(f"{who}: arrays {bad} do not have the shape {t.shape} of t")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ValueError(f"{who}: t must be strictly increasing")
    return t


def surge_settling_time(t: np.ndarray, u: np.ndarray, u_d: np.ndarray, tol: float = 0.02) -> float | None:
    """First sample time after which |u − u_d| ≤ tol·|u_d| for the rest of the run.

    docs/math.md §13.1 ("Surge: within 2 % of 2.55 m/s after 5.5 s").

    Parameters
    ----------
    t : (N,) array
        Sample times, s.
    u, u_d : (N,) arrays
        Surge speed and its reference, m/s.
    tol : float
        Relative band (0.02 = 2 %).

    Returns
    -------
    float or None
        Time t_k, s, of the first sample of the final run of in-band samples (resolution: the
        sample period); ``t[0]`` if every sample is in band; ``None`` if the last sample is out
        of band (the surge has not settled by the end of the run).
    """
    ok = np.abs(np.asarray(u, float) - np.asarray(u_d, float)) <= tol * np.abs(np.asarray(u_d, float))
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(t[0]) if bad.size == 0 else float(t[bad[-1] + 1])


def case1_metrics(
    traj: Mapping[str, np.ndarray],
    tau_abs_max: Mapping[str, float],
    jumps: Sequence[float] = CASE1_JUMPS,
    jump_excl: float = 1.0,
    *,
    windows: Sequence[Window] = CASE1_WINDOWS,
    t_obs_start: float = 5.0,
    settle_tol: float = 0.02,
    channels: Sequence[str] = OBSERVER_CHANNELS,
) -> Metrics:
    """Metrics of one Case 1 observer run (docs/math.md §8 scenario, §13.1 magnitudes).

    Parameters
    ----------
    traj : dict of (N,) arrays
        Trajectory sampled at t_k (see the module docstring for keys and units).
    tau_abs_max : dict
        ``{"tau_X": N, "tau_M": N·m, "tau_N": N·m}``: max |τ| over every step of the run.
    jumps : sequence of float
        Disturbance jump times, s (Case 1: 50 and 100).
    jump_excl : float
        Length, s, of the interval [j, j + jump_excl) excluded after each jump.
    windows : sequence of (a, b)
        Path-error windows [a, b), s (Case 1: 0-20, 20-50, 50-100, 100-150, 150-200).
    t_obs_start : float
        Estimation-error statistics use t > t_obs_start, s.
    settle_tol : float
        Relative surge band of ``surge_settling_s`` (0.02 = 2 %).
    channels : sequence of str
        Observer channels (G_c / Gh_c keys).

    Returns
    -------
    dict
        JSON-serialisable (plain floats, ``None``)::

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
    keys = ["t", *PATH_ERROR_KEYS.values(), "u", "u_d", "alpha_hat", "beta_hat"]
    keys += [f"G_{c}" for c in channels] + [f"Gh_{c}" for c in channels]
    t = check_traj(traj, keys)
    if not jump_excl > 0:
        raise ValueError(f"case1_metrics: jump_excl must be > 0 s, got {jump_excl}")
    missing_tau = {"tau_X", "tau_M", "tau_N"} - set(tau_abs_max)
    if missing_tau:
        raise KeyError(f"case1_metrics: tau_abs_max lacks {sorted(missing_tau)}")
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0

    path_error: dict[str, dict[str, dict[str, float]]] = {}
    for name, key in PATH_ERROR_KEYS.items():
        for w, st in window_stats(t, np.asarray(traj[key], float), windows).items():
            path_error.setdefault(w, {})[name] = st
    surge_error = window_stats(t, np.asarray(traj["u"], float) - np.asarray(traj["u_d"], float), windows)

    # Label of the end of the last inter-jump segment: the nominal run end if the data lie within
    # the last window (200 s for Case 1), else the time just after the last sample.
    last_end = float(windows[-1][1]) if windows else math.inf
    t_end_label = last_end if t[-1] < last_end else round(float(t[-1]) + dt, 6)
    obs = t > t_obs_start + T_EPS
    keep = obs & ~_jump_mask(t, jumps, jump_excl)
    segs = _segments(t_obs_start, jumps, jump_excl, t_end_label)

    err_rms: dict[str, dict[str, float | None]] = {}
    err_max: dict[str, float | None] = {}
    err_seg: dict[str, dict[str, float]] = {}
    for c in channels:
        e = np.asarray(traj[f"G_{c}"], float) - np.asarray(traj[f"Gh_{c}"], float)
        err_rms[c] = {
            "all": _max_rms(e[obs])["rms"] if obs.any() else None,
            "excluding_jumps": _max_rms(e[keep])["rms"] if keep.any() else None,
        }
        err_max[c] = _max_rms(e[keep])["max"] if keep.any() else None
        err_seg[c] = {}
        for label, a, b in segs:
            m = keep & (t >= a - T_EPS) & (t < b - T_EPS)
            if m.any():
                err_seg[c][label] = _max_rms(e[m])["rms"]

    return {
        "path_error": path_error,
        "surge_error": surge_error,
        "observer_error_rms": err_rms,
        "observer_error_max_excluding_jumps": err_max,
        "observer_error_rms_segments": err_seg,
        "final": {
            "t": float(t[-1]),
            "alpha_hat": float(traj["alpha_hat"][-1]),
            "beta_hat": float(traj["beta_hat"][-1]),
            "u": float(traj["u"][-1]),
        },
        "tau_max": {k: float(tau_abs_max[k]) for k in ("tau_X", "tau_M", "tau_N")},
        "surge_settling_s": surge_settling_time(t, traj["u"], traj["u_d"], settle_tol),
        "run": {
            "t_first": float(t[0]),
            "t_last": float(t[-1]),
            "n_samples": int(t.size),
            "dt": dt,
            "jumps": [float(j) for j in jumps],
            "jump_excl_s": float(jump_excl),
            "observer_t_start": float(t_obs_start),
        },
    }


# ----------------------------------------------------------------------------------------------
# The paper's claims (docs/math.md §10, §13.1), checked from the metrics


def fmt(x: float | None) -> str:
    """Number for a Markdown cell: 3 significant digits, no exponent above 100."""
    if x is None:
        return "—"
    if not math.isfinite(x):
        return str(x)
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.3g}"


def _find(metrics_by_observer: Mapping[str, Metrics], name: str) -> str | None:
    """Key of the observer ``name`` (case-insensitive), or None."""
    for k in metrics_by_observer:
        if k.lower() == name:
            return k
    return None


def _window_start(label: str) -> float:
    """Start, s, of a window label ``"a-b"``."""
    return float(label.split("-", 1)[0])


def paper_claims(
    metrics_by_observer: Mapping[str, Metrics],
    *,
    after_s: float = 20.0,
    agree_abs: float = 0.05,
    agree_rel: float = 0.10,
    converged_m: float = 1.0,
) -> list[dict[str, str]]:
    """Check the paper's qualitative Case 1 claims (docs/math.md §10, §13.1) against the metrics.

    Each verdict is computed from the numbers; nothing is hard-coded. Claims that need an
    observer that is absent are reported as ``"skipped"``.

    Parameters
    ----------
    metrics_by_observer : dict
        ``{name: case1_metrics(...)}``; names matched case-insensitively to fosmo, smo, ndo.
    after_s : float
        Claims about position and speed errors use the windows that start at or after this time, s
        (the 0-20 s window is dominated by the initial offset).
    agree_abs, agree_rel : float
        Two path-error maxima agree if their spread is ≤ max(agree_abs m, agree_rel · largest).
    converged_m : float
        Claim (d): every |path error| in the last window is below this, m.

    Returns
    -------
    list of dict
        ``{"id", "claim", "verdict", "detail"}`` with verdict one of ``"reproduced"``,
        ``"partly reproduced"``, ``"not reproduced"``, ``"skipped"``.
    """
    f, s, n = (_find(metrics_by_observer, k) for k in ("fosmo", "smo", "ndo"))
    ordered = [k for k in (f, s, n) if k is not None]
    out: list[dict[str, str]] = []

    def add(cid: str, claim: str, verdict: str, detail: str) -> None:
        out.append({"id": cid, "claim": claim, "verdict": verdict, "detail": detail})

    # (a) estimation error ranking FOSMO < SMO < NDO over the whole run.
    claim = "Estimation error ranks FOSMO < SMO < NDO over the whole run (t > 5 s)"
    if None in (f, s, n):
        add("a", claim, "skipped", "needs the fosmo, smo and ndo runs")
    else:
        assert f is not None and s is not None and n is not None
        parts, holds = [], []
        for c in metrics_by_observer[f]["observer_error_rms"]:
            vals = [metrics_by_observer[k]["observer_error_rms"][c]["excluding_jumps"] for k in (f, s, n)]
            vall = [metrics_by_observer[k]["observer_error_rms"][c]["all"] for k in (f, s, n)]
            ok = None not in vals and vals[0] < vals[1] < vals[2]
            ok_all = None not in vall and vall[0] < vall[1] < vall[2]
            holds.append(ok)
            parts.append(
                f"{c}: {' / '.join(fmt(v) for v in vals)} ({'holds' if ok else 'fails'}; "
                f"all samples {' / '.join(fmt(v) for v in vall)}, {'holds' if ok_all else 'fails'})"
            )
        verdict = "reproduced" if all(holds) else "not reproduced" if not any(holds) else "partly reproduced"
        add(
            "a",
            claim,
            verdict,
            "RMS of G − Ĝ, jump seconds excluded, FOSMO / SMO / NDO: " + "; ".join(parts) + ".",
        )

    # (b) position errors differ between the methods (NDO largest, SMO a little above FOSMO).
    claim = f"Position errors differ between the methods after {after_s:g} s (paper: NDO largest)"
    if len(ordered) < 2:
        add("b", claim, "skipped", "needs at least two observer runs")
    else:
        windows = [
            w for w in metrics_by_observer[ordered[0]]["path_error"] if _window_start(w) >= after_s - T_EPS
        ]
        worst = (0.0, "", 0.0)  # spread, entry, relative spread
        differ, order_ok = [], []
        for w in windows:
            for comp in PATH_ERROR_KEYS:
                vals = [
                    metrics_by_observer[k]["path_error"].get(w, {}).get(comp, {}).get("max") for k in ordered
                ]
                if None in vals:
                    continue
                spread, top = max(vals) - min(vals), max(vals)
                rel = spread / top if top > 0 else 0.0
                if spread > worst[0]:
                    worst = (spread, f"max|{comp}| in {w} s", rel)
                if spread > max(agree_abs, agree_rel * top):
                    differ.append(f"max|{comp}| {w} s")
                    order_ok.append(all(a < b for a, b in zip(vals, vals[1:], strict=False)))
        names = " / ".join(o.upper() for o in ordered)
        spread_txt = (
            f"largest spread between {names}: {fmt(worst[0])} m ({100 * worst[2]:.1f} %), at {worst[1]}"
            if worst[1]
            else "no common windows"
        )
        tol_txt = f"agreement = spread ≤ {agree_abs:g} m or ≤ {100 * agree_rel:g} % of the largest"
        if not differ:
            add("b", claim, "not reproduced", f"the maxima agree in every window ({tol_txt}); {spread_txt}.")
        elif all(order_ok):
            add(
                "b",
                claim,
                "reproduced",
                f"they differ in {', '.join(differ)}, ordered {names}; {spread_txt}.",
            )
        else:
            add(
                "b",
                claim,
                "partly reproduced",
                f"they differ in {', '.join(differ)}, but not always in the order {names} "
                f"({tol_txt}); {spread_txt}.",
            )

    # (c) the NDO degrades after the last jump (100 s).
    claim = "The NDO's estimation degrades after 100 s"
    if n is None:
        add("c", claim, "skipped", "needs the ndo run")
    else:
        seg = metrics_by_observer[n]["observer_error_rms_segments"]
        parts, degraded, judged = [], [], 0
        for c, rms in seg.items():
            labels = list(rms)
            if len(labels) < 2:
                continue
            judged += 1
            after, before = rms[labels[-1]], [rms[lab] for lab in labels[:-1]]
            worse = after > max(before)
            degraded.append(worse)
            cmp = "larger than" if worse else "smaller than" if after < min(before) else "between"
            parts.append(
                f"{c}: {labels[-1]} s {fmt(after)}, {cmp} "
                + ", ".join(f"{lab} s {fmt(rms[lab])}" for lab in labels[:-1])
            )
        if judged == 0:
            add("c", claim, "skipped", "the run does not cover a segment before and after the last jump")
        else:
            verdict = (
                "reproduced"
                if all(degraded)
                else "not reproduced"
                if not any(degraded)
                else "partly reproduced"
            )
            add("c", claim, verdict, "NDO RMS of G − Ĝ, jump seconds excluded: " + "; ".join(parts) + ".")

    # (d) all methods bring the vehicle onto the path.
    claim = "All methods bring the vehicle onto the helix"
    if not ordered:
        add("d", claim, "skipped", "no observer runs")
    else:
        parts, ok = [], []
        for k in ordered:
            pe = metrics_by_observer[k]["path_error"]
            if not pe:
                ok.append(False)
                parts.append(f"{k.upper()} no window with data")
                continue
            last = list(pe)[-1]
            worst_m = max(v["max"] for v in pe[last].values())
            ok.append(worst_m < converged_m)
            parts.append(f"{k.upper()} {fmt(worst_m)} m ({last} s)")
        verdict = "reproduced" if all(ok) else "not reproduced" if not any(ok) else "partly reproduced"
        add(
            "d",
            claim,
            verdict,
            f"largest of max|x_e|, max|y_e|, max|z_e| in the last window (threshold {converged_m:g} m): "
            + ", ".join(parts)
            + ".",
        )

    # (e) with the FOSMO the surge reaches its set point fastest.
    claim = "With the FOSMO the surge reaches its set point fastest (2 % band)"
    if f is None or len(ordered) < 2:
        add("e", claim, "skipped", "needs the fosmo run and at least one other")
    else:
        ts = {k: metrics_by_observer[k]["surge_settling_s"] for k in ordered}
        others = [v for k, v in ts.items() if k != f]
        fo = ts[f]
        ok_e = fo is not None and all(v is None or fo < v for v in others)
        add(
            "e",
            claim,
            "reproduced" if ok_e else "not reproduced",
            "settling time: " + ", ".join(f"{k.upper()} {fmt(v)} s" for k, v in ts.items()) + ".",
        )

    # (f) the FOSMO's speed fluctuates least; SMO and NDO oscillate most after the last jump.
    t_last_jump = max(metrics_by_observer[ordered[0]]["run"]["jumps"], default=100.0) if ordered else 100.0
    claim = (
        f"The FOSMO's surge fluctuates least after {after_s:g} s; the SMO's and NDO's speed "
        f"oscillations are strongest after {t_last_jump:g} s"
    )
    if f is None or len(ordered) < 2:
        add("f", claim, "skipped", "needs the fosmo run and at least one other")
    else:
        peak: dict[str, tuple[float, str]] = {}  # observer -> (max |u − u_d|, window of it)
        for k in ordered:
            se = metrics_by_observer[k].get("surge_error", {})
            vals = [(v["max"], w) for w, v in se.items() if _window_start(w) >= after_s - T_EPS]
            if vals:
                peak[k] = max(vals)
        if f not in peak or len(peak) < 2:
            add("f", claim, "skipped", f"no surge-error windows after {after_s:g} s")
        else:
            least = all(peak[f][0] < v[0] for k, v in peak.items() if k != f)
            late = [_window_start(v[1]) >= t_last_jump - T_EPS for k, v in peak.items() if k != f]
            n_ok = int(least) + int(all(late))
            verdict = ("not reproduced", "partly reproduced", "reproduced")[n_ok]
            add(
                "f",
                claim,
                verdict,
                f"largest window max of |u − u_d| after {after_s:g} s: "
                + ", ".join(f"{k.upper()} {fmt(v[0])} m/s (in {v[1]} s)" for k, v in peak.items())
                + f"; FOSMO least: {'yes' if least else 'no'}; the others peak after {t_last_jump:g} s: "
                + ("yes" if all(late) else "no")
                + ".",
            )
    return out


def comparison_markdown(metrics_by_observer: Mapping[str, Metrics]) -> str:
    """Markdown comparison of Case 1 observer runs and the check of the paper's claims.

    Rows are the observers in the order of ``metrics_by_observer`` (e.g. fosmo, smo, ndo). Tables:
    path error y_e and z_e (max / RMS per window, m), estimation error G − Ĝ (RMS with and without
    the jump seconds, max without them, RMS per inter-jump segment; m/s² for u, rad/s² for q, r),
    surge settling time, τ maxima and final α̂, β̂, u. Then "Paper claims" from ``paper_claims``
    (docs/math.md §10, §13.1), each with its verdict computed from the metrics.
    """
    names = list(metrics_by_observer)
    if not names:
        return "# Case 1: observer comparison\n\nNo runs.\n"
    ms = [metrics_by_observer[k] for k in names]
    lines = ["# Case 1: observer comparison (docs/math.md §8, §13.1)", ""]

    windows: list[str] = []
    for m in ms:
        windows += [w for w in m["path_error"] if w not in windows]
    for comp in ("y_e", "z_e"):
        lines += [f"## Path error {comp} (m): max \\|{comp}\\| / RMS per window", ""]
        lines += ["| observer | " + " | ".join(f"{w} s" for w in windows) + " |"]
        lines += ["|---|" + "---|" * len(windows)]
        for k, m in zip(names, ms, strict=True):
            cells = []
            for w in windows:
                st = m["path_error"].get(w, {}).get(comp)
                cells.append("—" if st is None else f"{fmt(st['max'])} / {fmt(st['rms'])}")
            lines.append(f"| {k.upper()} | " + " | ".join(cells) + " |")
        lines.append("")

    chans = list(ms[0]["observer_error_rms"])
    segs: list[str] = []
    for m in ms:
        for c in chans:
            segs += [s for s in m["observer_error_rms_segments"].get(c, {}) if s not in segs]
    cs = " / ".join(chans)
    t0 = ms[0]["run"]["observer_t_start"]
    lines += [
        f"## Estimation error G − Ĝ, channels {cs} (m/s², rad/s², rad/s²), t > {t0:g} s",
        "",
        "Jump seconds: [j, j + 1) s after each disturbance jump "
        f"({', '.join(f'{j:g}' for j in ms[0]['run']['jumps'])} s), where the error equals the jump of G.",
        "",
        "| observer | RMS, jumps excluded | RMS, all samples | max, jumps excluded | "
        + " | ".join(f"RMS {s} s" for s in segs)
        + " |",
        "|---|---|---|---|" + "---|" * len(segs),
    ]
    for k, m in zip(names, ms, strict=True):
        rms, mx, sg = (
            m["observer_error_rms"],
            m["observer_error_max_excluding_jumps"],
            m["observer_error_rms_segments"],
        )
        row = [
            " / ".join(fmt(rms[c]["excluding_jumps"]) for c in chans),
            " / ".join(fmt(rms[c]["all"]) for c in chans),
            " / ".join(fmt(mx[c]) for c in chans),
        ]
        row += [" / ".join(fmt(sg.get(c, {}).get(s)) for c in chans) for s in segs]
        lines.append(f"| {k.upper()} | " + " | ".join(row) + " |")
    lines.append("")

    lines += [
        "## Surge, control effort, final estimates",
        "",
        "| observer | surge settling, 2 % (s) | max \\|τ_X\\| (N) | max \\|τ_M\\| (N·m) "
        "| max \\|τ_N\\| (N·m) | final α̂ (rad) | final β̂ (rad) | final u (m/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, m in zip(names, ms, strict=True):
        tm, fin = m["tau_max"], m["final"]
        lines.append(
            f"| {k.upper()} | {fmt(m['surge_settling_s'])} | {fmt(tm['tau_X'])} | {fmt(tm['tau_M'])} "
            f"| {fmt(tm['tau_N'])} | {fmt(fin['alpha_hat'])} | {fmt(fin['beta_hat'])} | {fmt(fin['u'])} |"
        )
    lines.append("")

    lines += ["## Paper claims (docs/math.md §10, §13.1), checked from the metrics above", ""]
    for c in paper_claims(metrics_by_observer):
        detail = c["detail"][:1].upper() + c["detail"][1:]
        lines.append(f"- **({c['id']}) {c['claim']}** → **{c['verdict']}**. {detail}")
    lines.append("")
    return "\n".join(lines)
