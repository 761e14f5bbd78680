"""Metrics of Case 2 formation runs and the check of the paper's claims (docs/math.md §7, §9, §10, §13.2).

Pure functions on numpy arrays: no files, no clock, no plotting.

Input is one *trajectory* per vehicle, as produced by ``coordinator.engines.inprocess.run_formation``:
``{vehicle name: traj}`` ordered leader first, then the followers. Each ``traj`` is a
``dict[str, np.ndarray]`` of 1-D float arrays of one length N, sampled every 10 ms at the step
times t_k (values before the step), with the Case 1 keys (``coordinator.reports.observers``) plus:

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

Conventions (as ``coordinator.reports.observers``)
-----------------------------------------
* Every window is half-open, [a, b) in s, edges snapped by ``T_EPS``. A window that holds no sample
  is **omitted**; a window the run covers only partly is kept under its nominal label.
* The path error of a vehicle is max(|x_e|, |y_e|, |z_e|) per sample, m (docs/math.md §13.2).
* The switch applies from the first step with t > switch_time (docs/math.md §9), so a sample at
  exactly the switch time still has the phase-0 targets.
* All returned numbers are plain Python floats, so the metrics dict can be written with
  ``json.dumps``. A diverged run gives NaN/inf values, which are reported, not hidden.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from coordinator.reports.observers import OBSERVER_CHANNELS, PATH_ERROR_KEYS, T_EPS, check_traj, window_label
from coordinator.reports.observers import fmt as case1_fmt

#: Windows of the s̃ statistics, s (docs/math.md §13.2).
S_TILDE_WINDOWS: tuple[tuple[float, float], ...] = ((20.0, 75.0), (75.0, 150.0), (230.0, 300.0))
#: Path-error windows, s: the initial transient and the settled circle (docs/math.md §13.2). The
#: switch window [switch, switch + SWITCH_WINDOW_S) and the one before it are added by
#: ``formation_metrics``.
PATH_ERROR_WINDOWS: tuple[tuple[float, float], ...] = ((0.0, 20.0), (230.0, 300.0))
#: Length, s, of the path-error window starting at the switch (150-170 s in docs/math.md §13.2).
SWITCH_WINDOW_S = 20.0
#: Length, s, of the window after the switch in which the observer-error peak is taken.
SWITCH_OBSERVER_S = 1.0
#: Windows of the inter-vehicle distances: one per formation phase, s (docs/math.md §13.2).
DISTANCE_WINDOWS: tuple[tuple[float, float], ...] = ((100.0, 150.0), (230.0, 300.0))
#: Windows of the mean surge speed, s (docs/math.md §13.2).
SURGE_WINDOWS: tuple[tuple[float, float], ...] = ((20.0, 75.0), (75.0, 150.0), (230.0, 300.0))
#: Window of the followers' surge range on the S-bends, s.
SURGE_RANGE_WINDOW: tuple[float, float] = (75.0, 150.0)
#: Window of the settled-circle statistics (observer RMS, circle radius), s.
CIRCLE_WINDOW: tuple[float, float] = (230.0, 300.0)

Vec3 = Sequence[float]
Traj = Mapping[str, np.ndarray]
Metrics = dict[str, Any]


# ----------------------------------------------------------------------------------------------
# Helpers


def _in_window(t: np.ndarray, a: float, b: float) -> np.ndarray:
    """Boolean mask of the samples t (s) in [a, b), with edges snapped by ``T_EPS``."""
    return (t >= a - T_EPS) & (t < b - T_EPS)


def _max_rms(x: np.ndarray) -> dict[str, float]:
    """max |x| and RMS sqrt(mean(x²)) of a non-empty array, in the units of x."""
    return {"max": float(np.max(np.abs(x))), "rms": float(np.sqrt(np.mean(np.square(x))))}


def pair_label(a: str, b: str) -> str:
    """Label of the vehicle pair (a, b), e.g. ``"leader-f1"``."""
    return f"{a}-{b}"


def path_error(traj: Traj) -> np.ndarray:
    """Path error max(|x_e|, |y_e|, |z_e|) per sample, m (docs/math.md §13.2)."""
    e = np.abs(np.stack([np.asarray(traj[k], float) for k in ("xe", "ye", "ze")]))
    return np.asarray(np.max(e, axis=0))


def phase_at(t: np.ndarray | float, switch_time: float | None) -> np.ndarray:
    """Formation phase (0 or 1) at time(s) t, s: 1 for t > switch_time (docs/math.md §9)."""
    tt = np.asarray(t, dtype=float)
    if switch_time is None:
        return np.zeros(tt.shape, dtype=int)
    return (tt > switch_time + T_EPS).astype(int)


def target_distances(
    iotas: Mapping[str, Sequence[Vec3]] | Sequence[Sequence[Vec3]],
    phase: int,
    names: Sequence[str] | None = None,
) -> dict[str, float]:
    """Target distance of every vehicle pair in one formation phase, m (docs/math.md §2.6, §9).

    The reference point of vehicle i is p_f(s) + R_2 ι_i with one rotation R_2 (the leader's path
    frame) for all vehicles, so at equal s the distance between i and j is |R_2 (ι_i − ι_j)| =
    |ι_i − ι_j|, independent of the path direction.

    Parameters
    ----------
    iotas : dict or sequence
        ``{name: (ι phase 0, ι phase 1, ...)}``, or a sequence of such per-vehicle tuples in
        vehicle order (leader first); each ι is a 3-vector in the path frame, m.
    phase : int
        Path phase (0: S-curve, 1: circle).
    names : sequence of str, optional
        Vehicle names for a sequence ``iotas``; default ``leader, f1, f2, ...``. Ignored for a dict.

    Returns
    -------
    dict
        ``{"a-b": |ι_a − ι_b|}`` in m, for every pair a before b in vehicle order.
    """
    if isinstance(iotas, Mapping):
        items = [(str(k), v) for k, v in iotas.items()]
    else:
        seq = list(iotas)
        nm = list(names) if names is not None else ["leader"] + [f"f{i}" for i in range(1, len(seq))]
        if len(nm) != len(seq):
            raise ValueError(f"target_distances: {len(seq)} vehicles but {len(nm)} names")
        items = list(zip(nm, seq, strict=True))
    out: dict[str, float] = {}
    for (na, ia), (nb, ib) in itertools.combinations(items, 2):
        if not 0 <= phase < min(len(ia), len(ib)):
            raise ValueError(f"target_distances: no formation vector for phase {phase} of {na} or {nb}")
        d = np.asarray(ia[phase], float) - np.asarray(ib[phase], float)
        out[pair_label(na, nb)] = float(np.linalg.norm(d))
    return out


def fit_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares circle through the points (x, y), m: centre (x_c, y_c) and radius.

    Algebraic (Kåsa) fit of x² + y² + D x + E y + F = 0. Collinear points give a huge radius.
    """
    a = np.column_stack([x, y, np.ones_like(x)])
    b = -(np.square(x) + np.square(y))
    (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    xc, yc = -d / 2.0, -e / 2.0
    r2 = xc * xc + yc * yc - f
    return float(xc), float(yc), float(math.sqrt(r2)) if r2 > 0 else math.inf


def _check(trajs: Mapping[str, Traj], keys: Sequence[str]) -> np.ndarray:
    """Validate the trajectories (keys, shapes, one common increasing t); return t."""
    if len(trajs) < 1:
        raise ValueError("formation_metrics: no trajectories")
    t0: np.ndarray | None = None
    for name, tr in trajs.items():
        t = check_traj(tr, keys, f"formation_metrics: {name}")
        if t0 is None:
            t0 = t
        elif t.shape != t0.shape or not np.allclose(t, t0, rtol=0.0, atol=T_EPS):
            raise ValueError(f"formation_metrics: {name} is not sampled at the leader's times")
    assert t0 is not None
    return t0


# ----------------------------------------------------------------------------------------------
# Metrics


def formation_metrics(
    trajs: Mapping[str, Traj],
    iotas: Mapping[str, Sequence[Vec3]],
    switch_time: float | None = 150.0,
    *,
    channels: Sequence[str] = OBSERVER_CHANNELS,
    sample_period: float | None = None,
) -> Metrics:
    """Metrics of one Case 2 formation run (docs/math.md §9 scenario, §13.2 magnitudes).

    Parameters
    ----------
    trajs : dict of trajectories
        ``{vehicle name: traj}``, leader first (see the module docstring for keys and units). All
        vehicles must be sampled at the same times.
    iotas : dict
        ``{vehicle name: (ι phase 0, ι phase 1, ...)}``, m (path frame). Only phase 0 is needed
        if ``switch_time`` is None.
    switch_time : float or None
        Time of the path and formation switch, s (150 in Case 2); None for a run without switch
        (the switch windows are then omitted and every target is that of phase 0).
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
        JSON-serialisable (plain floats). Windows the run does not cover are omitted; every entry
        keyed by a follower is absent for the leader. With L the leader, F the followers, V every
        vehicle, P every pair ``"a-b"``::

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
    names = list(trajs)
    leader, followers = names[0], names[1:]
    keys = ["t", "x", "y", "z", "xe", "ye", "ze", "u", "xf", "yf", "s_tilde", "aoi"]
    keys += [f"G_{c}" for c in channels] + [f"Gh_{c}" for c in channels]
    t_all = _check(trajs, keys)
    missing = [n for n in names if n not in iotas]
    if missing:
        raise KeyError(f"formation_metrics: no formation vectors for {missing}")
    if sample_period is None:
        keep = np.ones(t_all.shape, dtype=bool)
    else:
        if not sample_period > 0:
            raise ValueError(f"formation_metrics: sample_period must be > 0 s, got {sample_period}")
        ph = t_all / sample_period
        keep = np.abs(ph - np.round(ph)) * sample_period <= 1e-6
        if not keep.any():
            raise ValueError(f"formation_metrics: no sample at a multiple of {sample_period} s")
    t = t_all[keep]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    sw = switch_time

    def covered(a: float, b: float) -> np.ndarray | None:
        m = _in_window(t, a, b)
        return m if m.any() else None

    def arr(name: str, key: str) -> np.ndarray:
        return np.asarray(trajs[name][key], dtype=float)[keep]

    # s̃ per follower
    s_tilde: dict[str, dict[str, dict[str, float]]] = {}
    for f in followers:
        st = arr(f, "s_tilde")
        s_tilde[f] = {}
        for a, b in S_TILDE_WINDOWS:
            m = covered(a, b)
            if m is not None:
                s_tilde[f][window_label(a, b)] = _max_rms(st[m])

    # Path error per vehicle, and the peak after the switch per follower
    pe_windows = list(PATH_ERROR_WINDOWS)
    if sw is not None:
        pe_windows[1:1] = [(sw - SWITCH_WINDOW_S, sw), (sw, sw + SWITCH_WINDOW_S)]
    pe_all = {n: path_error(trajs[n])[keep] for n in names}
    path_err: dict[str, dict[str, dict[str, float]]] = {}
    path_comp: dict[str, dict[str, dict[str, float]]] = {}
    for n in names:
        path_err[n], path_comp[n] = {}, {}
        comps = {name: arr(n, key) for name, key in PATH_ERROR_KEYS.items()}
        for a, b in pe_windows:
            m = covered(a, b)
            if m is not None:
                path_err[n][window_label(a, b)] = _max_rms(pe_all[n][m])
                path_comp[n][window_label(a, b)] = {c: float(np.max(np.abs(x[m]))) for c, x in comps.items()}
    switch_peak: dict[str, float] = {}
    if sw is not None:
        m = covered(sw, sw + SWITCH_WINDOW_S)
        if m is not None:
            switch_peak = {f: float(np.max(pe_all[f][m])) for f in followers}

    # Inter-vehicle distances against the per-sample target
    n_phases = 1 if sw is None else 2
    targets = {str(p): target_distances({n: iotas[n] for n in names}, p) for p in range(n_phases)}
    phase = phase_at(t, sw)
    pos = {n: np.stack([arr(n, "x"), arr(n, "y"), arr(n, "z")]) for n in names}
    distances: dict[str, dict[str, dict[str, float]]] = {}
    for a_name, b_name in itertools.combinations(names, 2):
        p = pair_label(a_name, b_name)
        d = np.linalg.norm(pos[a_name] - pos[b_name], axis=0)
        tgt = np.array([targets[str(k)][p] for k in range(n_phases)])[phase]
        distances[p] = {}
        for a, b in DISTANCE_WINDOWS:
            m = covered(a, b)
            if m is not None:
                distances[p][window_label(a, b)] = {
                    "min": float(np.min(d[m])),
                    "max": float(np.max(d[m])),
                    "target": float(tgt[m][-1]),
                }
        distances[p]["at_end"] = {
            "t": float(t[-1]),
            "value": float(d[-1]),
            "target": float(tgt[-1]),
            "error": float(d[-1] - tgt[-1]),
        }

    # Surge
    mean_surge: dict[str, dict[str, float]] = {}
    for n in names:
        u = arr(n, "u")
        mean_surge[n] = {}
        for a, b in SURGE_WINDOWS:
            m = covered(a, b)
            if m is not None:
                mean_surge[n][window_label(a, b)] = float(np.mean(u[m]))
    surge_range: dict[str, dict[str, dict[str, float]]] = {}
    m_sr = covered(*SURGE_RANGE_WINDOW)
    for f in followers:
        surge_range[f] = {}
        if m_sr is not None:
            u = arr(f, "u")[m_sr]
            surge_range[f][window_label(*SURGE_RANGE_WINDOW)] = {
                "min": float(np.min(u)),
                "max": float(np.max(u)),
            }

    # Radius of each vehicle's track about the leader's circle (settled phase 1 only)
    circle_radius: dict[str, dict[str, float]] = {n: {} for n in names}
    m_c = covered(*CIRCLE_WINDOW) if sw is not None and CIRCLE_WINDOW[0] >= sw else None
    if m_c is not None and int(m_c.sum()) >= 3:
        xc, yc, _ = fit_circle(arr(leader, "xf")[m_c], arr(leader, "yf")[m_c])
        for n in names:
            r = np.hypot(arr(n, "x")[m_c] - xc, arr(n, "y")[m_c] - yc)
            circle_radius[n][window_label(*CIRCLE_WINDOW)] = float(np.mean(r))

    # Observer errors
    obs_rms: dict[str, dict[str, dict[str, float]]] = {}
    obs_switch: dict[str, dict[str, float]] = {}
    m_o = covered(*CIRCLE_WINDOW)
    m_s = covered(sw, sw + SWITCH_OBSERVER_S) if sw is not None else None
    for n in names:
        err = {c: arr(n, f"G_{c}") - arr(n, f"Gh_{c}") for c in channels}
        obs_rms[n] = {}
        if m_o is not None:
            obs_rms[n][window_label(*CIRCLE_WINDOW)] = {c: _max_rms(e[m_o])["rms"] for c, e in err.items()}
        if m_s is not None:
            obs_switch[n] = {c: _max_rms(e[m_s])["max"] for c, e in err.items()}

    aoi = {f: {"mean": float(np.mean(arr(f, "aoi"))), "max": float(np.max(arr(f, "aoi")))} for f in followers}

    return {
        "s_tilde": s_tilde,
        "path_error": path_err,
        "path_error_components": path_comp,
        "switch_peak": switch_peak,
        "distances": distances,
        "targets": targets,
        "mean_surge": mean_surge,
        "surge_range": surge_range,
        "circle_radius": circle_radius,
        "observer_error_rms": obs_rms,
        "max_observer_error_after_switch": obs_switch,
        "aoi": aoi,
        "run": {
            "t_first": float(t[0]),
            "t_last": float(t[-1]),
            "n_samples": int(t.size),
            "dt": dt,
            "switch_time": None if sw is None else float(sw),
            "vehicles": names,
            "sample_period": None if sample_period is None else float(sample_period),
        },
    }


# ----------------------------------------------------------------------------------------------
# The paper's claims (docs/math.md §10 Case 2, §13.2), checked from the metrics


def _fmt(x: float | None) -> str:
    """Number for a Markdown cell: as in Case 1, but speeds and distances in [1, 10) keep a digit more."""
    if x is not None and math.isfinite(x) and 1 <= abs(x) < 10:
        return f"{x:.3f}" if abs(x) < 3 else f"{x:.2f}"
    return case1_fmt(x)


def _short(name: str) -> str:
    """Display name of a vehicle: ``L`` for the leader, else the name in capitals."""
    return "L" if name.lower() == "leader" else name.upper()


def _vehicles(m: Metrics) -> tuple[str, list[str]]:
    names = list(m["run"]["vehicles"])
    return names[0], names[1:]


def _max_rel_dev(win: Mapping[str, float]) -> float:
    """Largest |distance − target| / target over a distance window, from its min and max."""
    tgt = win["target"]
    dev = max(abs(win["min"] - tgt), abs(win["max"] - tgt))
    return dev / tgt if tgt > 0 else math.inf


def _sw_labels(m: Metrics) -> tuple[str | None, str | None]:
    """Labels of the windows before and after the switch, or None if there is no switch."""
    sw = m["run"]["switch_time"]
    if sw is None:
        return None, None
    return window_label(sw - SWITCH_WINDOW_S, sw), window_label(sw, sw + SWITCH_WINDOW_S)


def _pair_variants(names: Sequence[str]) -> tuple[str, str] | None:
    """(law-B variant, law-A variant) to compare, same shape preferred; None if either is absent.

    Variants are recognised by their name: ``"B-tanh"``, ``"A-arctan"``, ``"B"``, ... (the law
    letter first, case-insensitive).
    """

    def law_shape(k: str) -> tuple[str, str]:
        head, _, tail = k.partition("-")
        return head.strip().upper(), tail.strip().lower()

    bs = [k for k in names if law_shape(k)[0] == "B"]
    as_ = [k for k in names if law_shape(k)[0] == "A"]
    if not bs or not as_:
        return None
    for a in as_:
        for b in bs:
            if law_shape(a)[1] == law_shape(b)[1]:
                return b, a
    return bs[0], as_[0]


def formation_claims(
    metrics_by_variant: Mapping[str, Metrics],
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
    """Check the paper's qualitative Case 2 claims (docs/math.md §10, §13.2) against the metrics.

    Every verdict is computed from the numbers; nothing is hard-coded. Claims (a)-(f) are judged
    per variant; claim (g) compares a law-B with a law-A variant. A claim whose windows the run
    does not cover, or whose variants are absent, is ``"skipped"``.

    Parameters
    ----------
    metrics_by_variant : dict
        ``{variant name: formation_metrics(...)}``, e.g. ``"B-tanh"``, ``"A-tanh"``, ``"B-arctan"``.
    distance_tol : float
        (a), (g): the formation is held in a window if every distance stays within this fraction
        of its target (0.25 = 25 %; a 7.07 m side may then vary by ±1.8 m, about the arc that an
        s̃ of 0.03 rad gives on the 60 m circle, docs/math.md §13.2).
    initial_ratio : float
        (b): a follower's initial path error is "clearly larger" if it exceeds the leader's by
        this factor (0-20 s maxima).
    rise_ratio : float
        (c): "rise at the switch" = for every vehicle, the maximum of some component |x_e|, |y_e|
        or |z_e| in the 20 s after the switch exceeds its maximum in the 20 s before by this
        factor; "short" = every settled path-error maximum (230-300 s) is below the vehicle's
        switch-window maximum divided by this factor.
    common_abs, common_rel : float
        (c): the settled maxima (230-300 s) form a common level if their spread is ≤
        max(common_abs m, common_rel · largest); they must also be below ``settled_m`` m.
    settled_m : float
        (c): largest settled path error, m.
    observer_good : float
        (f): estimates are "good overall" if every RMS of G − Ĝ in 230-300 s is below this.
    observer_loss_ratio : float
        (f): accuracy is "lost briefly at the switch" if some channel's error maximum in the 1 s
        after the switch exceeds this many times the largest settled RMS, on every vehicle.
    steady_ratio : float
        (g): law A "leaves a steady s̃" if its max |s̃| in 230-300 s exceeds law B's by this factor
        for every follower, with RMS/max ≥ 0.5 (a bias, not an oscillation).

    Returns
    -------
    list of dict
        ``{"id", "claim", "variant", "verdict", "detail"}``, verdict one of ``"reproduced"``,
        ``"not reproduced"``, ``"skipped"``; ``variant`` is ``""`` for claim (g) if skipped.
    """
    out: list[dict[str, str]] = []

    def add(cid: str, claim: str, variant: str, ok: bool | None, detail: str) -> None:
        verdict = "skipped" if ok is None else "reproduced" if ok else "not reproduced"
        out.append({"id": cid, "claim": claim, "variant": variant, "verdict": verdict, "detail": detail})

    win_d = [window_label(a, b) for a, b in DISTANCE_WINDOWS]
    w_circ = window_label(*CIRCLE_WINDOW)
    w_init = window_label(*PATH_ERROR_WINDOWS[0])
    w_s1, w_s2 = (window_label(*w) for w in SURGE_WINDOWS[:2])

    # (a) formation held in both phases
    claim = f"The formation is held in both phases (distances within {100 * distance_tol:g} % of the targets)"
    for v, m in metrics_by_variant.items():
        parts, ok_all, judged = [], True, 0
        for w in win_d:
            devs = {p: _max_rel_dev(d[w]) for p, d in m["distances"].items() if w in d}
            if not devs:
                continue
            judged += 1
            worst = max(devs, key=lambda p: devs[p])
            ok = devs[worst] <= distance_tol
            ok_all &= ok
            ranges = ", ".join(
                f"{p} {_fmt(m['distances'][p][w]['min'])}–{_fmt(m['distances'][p][w]['max'])} "
                f"(target {_fmt(m['distances'][p][w]['target'])})"
                for p in devs
            )
            parts.append(f"{w} s: {ranges} m; worst {worst} {100 * devs[worst]:.1f} %")
        if judged < len(win_d):
            add("a", claim, v, None, f"the run covers {judged} of the windows {', '.join(win_d)} s")
        else:
            add("a", claim, v, ok_all, "; ".join(parts) + ".")

    # (b) followers' initial path errors clearly larger than the leader's
    claim = (
        "The followers' initial path errors are clearly larger than the leader's "
        f"(×{initial_ratio:g}, 0-20 s)"
    )
    for v, m in metrics_by_variant.items():
        lead, fols = _vehicles(m)
        pe = m["path_error"]
        if not fols or w_init not in pe.get(lead, {}) or any(w_init not in pe.get(f, {}) for f in fols):
            add("b", claim, v, None, f"needs followers and the {w_init} s window")
            continue
        le = pe[lead][w_init]["max"]
        ok = all(pe[f][w_init]["max"] > initial_ratio * le for f in fols)
        txt = " / ".join(_fmt(pe[n][w_init]["max"]) for n in [lead, *fols])
        lab = " / ".join(_short(n) for n in [lead, *fols])
        add("b", claim, v, ok, f"max path error {w_init} s {lab}: {txt} m.")

    # (c) short rise at the switch, then a common level
    claim = "The switch causes a short rise of the path errors, then all vehicles settle to one level"
    for v, m in metrics_by_variant.items():
        lead, fols = _vehicles(m)
        names = [lead, *fols]
        w_pre, w_sw = _sw_labels(m)
        pe, pc = m["path_error"], m["path_error_components"]
        if w_sw is None or any(w not in pe[n] for n in names for w in (w_pre, w_sw, w_circ)):
            add("c", claim, v, None, f"needs a switch and the windows before, after it and {w_circ} s")
            continue
        assert w_pre is not None
        # Rise: the component that grows most across the switch, per vehicle (Fig. 10 plots
        # x_e, y_e, z_e separately: the leader's rise is in z_e, the followers' in x_e).
        growth: dict[str, str] = {}
        for n in names:
            gain = {c: pc[n][w_sw][c] / max(pc[n][w_pre][c], 1e-12) for c in pc[n][w_sw]}
            growth[n] = max(gain, key=gain.__getitem__)
        ratio = {n: pc[n][w_sw][growth[n]] / max(pc[n][w_pre][growth[n]], 1e-12) for n in names}
        rise = all(r > rise_ratio for r in ratio.values())
        at = [pe[n][w_sw]["max"] for n in names]
        late = [pe[n][w_circ]["max"] for n in names]
        short = all(lt * rise_ratio < a for lt, a in zip(late, at, strict=True))
        spread = max(late) - min(late)
        common = spread <= max(common_abs, common_rel * max(late)) and max(late) < settled_m
        lab = " / ".join(_short(n) for n in names)
        rises = ", ".join(
            f"{_short(n)} {growth[n]} {_fmt(pc[n][w_pre][growth[n]])} → {_fmt(pc[n][w_sw][growth[n]])} m"
            for n in names
        )
        add(
            "c",
            claim,
            v,
            rise and short and common,
            f"largest rise of a component, {w_pre} s → {w_sw} s: {rises} "
            f"(each ×{rise_ratio:g} or more: {'yes' if rise else 'no'}); max path error {lab} {w_sw} s "
            f"{' / '.join(_fmt(x) for x in at)} m, {w_circ} s {' / '.join(_fmt(x) for x in late)} m "
            f"(back below 1/{rise_ratio:g} of the switch peak: {'yes' if short else 'no'}); settled spread "
            f"{_fmt(spread)} m (one level if ≤ max({common_abs:g} m, {100 * common_rel:g} % of the largest) "
            f"and all below {settled_m:g} m: {'yes' if common else 'no'}).",
        )

    # (d) phase 1: followers' speeds swing symmetrically about the leader's on the bends
    claim = (
        "Phase 1: the followers' speeds vary symmetrically about the leader's on the bends "
        "(one above, one below; sides swap on the next bend)"
    )
    for v, m in metrics_by_variant.items():
        lead, fols = _vehicles(m)
        ms = m["mean_surge"]
        w_r = window_label(*SURGE_RANGE_WINDOW)
        if len(fols) != 2 or any(w not in ms[n] for n in [lead, *fols] for w in (w_s1, w_s2)):
            add("d", claim, v, None, f"needs two followers and the windows {w_s1}, {w_s2} s")
            continue
        f1, f2 = fols
        offs = {w: [ms[f][w] - ms[lead][w] for f in fols] for w in (w_s1, w_s2)}
        opposite = all(o[0] * o[1] < 0 for o in offs.values())
        swap = offs[w_s1][0] * offs[w_s2][0] < 0
        sr = m["surge_range"]
        straddle = all(w_r in sr[f] and sr[f][w_r]["min"] < ms[lead][w_s2] < sr[f][w_r]["max"] for f in fols)
        rng = "; ".join(
            f"{_short(f)} {_fmt(sr[f][w_r]['min'])}–{_fmt(sr[f][w_r]['max'])}" for f in fols if w_r in sr[f]
        )
        add(
            "d",
            claim,
            v,
            opposite and swap and straddle,
            "mean surge minus the leader's, "
            + "; ".join(
                f"{w} s: {_short(f1)} {offs[w][0]:+.3f}, {_short(f2)} {offs[w][1]:+.3f} m/s"
                for w in (w_s1, w_s2)
            )
            + f" (opposite signs: {'yes' if opposite else 'no'}; sides swap: {'yes' if swap else 'no'}); "
            f"surge range {w_r} s {rng} m/s about the leader's {_fmt(ms[lead][w_s2])} m/s "
            f"(straddles: {'yes' if straddle else 'no'}).",
        )

    # (e) phase 2: speeds ordered by radius
    claim = f"Phase 2: speeds are ordered by the radius of each vehicle's circle ({w_circ} s)"
    for v, m in metrics_by_variant.items():
        lead, fols = _vehicles(m)
        names = [lead, *fols]
        cr, ms = m["circle_radius"], m["mean_surge"]
        if any(w_circ not in cr.get(n, {}) or w_circ not in ms.get(n, {}) for n in names) or not fols:
            add("e", claim, v, None, f"needs a switch and the {w_circ} s window")
            continue
        by_r = sorted(names, key=lambda n: -cr[n][w_circ])
        by_u = sorted(names, key=lambda n: -ms[n][w_circ])
        add(
            "e",
            claim,
            v,
            by_r == by_u,
            "radius "
            + ", ".join(f"{_short(n)} {cr[n][w_circ]:.1f} m" for n in by_r)
            + "; mean surge "
            + ", ".join(f"{_short(n)} {ms[n][w_circ]:.3f} m/s" for n in by_u)
            + f"; order by radius {' > '.join(_short(n) for n in by_r)}, by speed "
            + " > ".join(_short(n) for n in by_u)
            + ".",
        )

    # (f) disturbance estimates good overall, brief loss at the switch
    claim = "The disturbance estimates are good overall and lose accuracy briefly at the switch"
    for v, m in metrics_by_variant.items():
        lead, fols = _vehicles(m)
        names = [lead, *fols]
        rms, sw_err = m["observer_error_rms"], m["max_observer_error_after_switch"]
        if any(w_circ not in rms.get(n, {}) or n not in sw_err for n in names):
            add("f", claim, v, None, f"needs a switch and the {w_circ} s window")
            continue
        worst_rms = {n: max(rms[n][w_circ].values()) for n in names}
        worst_sw = {n: max(sw_err[n].values()) for n in names}
        good = all(x < observer_good for x in worst_rms.values())
        loss = all(worst_sw[n] > observer_loss_ratio * worst_rms[n] for n in names)
        add(
            "f",
            claim,
            v,
            good and loss,
            f"largest RMS of G − Ĝ over the channels, {w_circ} s: "
            + ", ".join(f"{_short(n)} {_fmt(worst_rms[n])}" for n in names)
            + f" (good if < {observer_good:g}: {'yes' if good else 'no'}); largest error in the 1 s after "
            "the switch: "
            + ", ".join(f"{_short(n)} {_fmt(worst_sw[n])}" for n in names)
            + f" (> ×{observer_loss_ratio:g} the RMS: {'yes' if loss else 'no'}).",
        )

    # (g) law B keeps the triangle, law A leaves a steady s̃
    claim = "Law (B) keeps the triangle where law (A) leaves a steady s̃ (docs/math.md §7.3, §13.2)"
    pair = _pair_variants(list(metrics_by_variant))
    if pair is None:
        add("g", claim, "", None, "needs a law-B and a law-A variant")
    else:
        vb, va = pair
        mb, ma = metrics_by_variant[vb], metrics_by_variant[va]
        _, fols = _vehicles(mb)
        have = (
            fols
            and all(w_circ in mb["s_tilde"].get(f, {}) and w_circ in ma["s_tilde"].get(f, {}) for f in fols)
            and all(w_circ in d for d in mb["distances"].values())
            and all(w_circ in d for d in ma["distances"].values())
        )
        if not have:
            add("g", claim, f"{vb} vs {va}", None, f"needs the {w_circ} s window in both runs")
        else:
            dev_b = max(_max_rel_dev(d[w_circ]) for d in mb["distances"].values())
            dev_a = max(_max_rel_dev(d[w_circ]) for d in ma["distances"].values())
            sb = {f: mb["s_tilde"][f][w_circ] for f in fols}
            sa = {f: ma["s_tilde"][f][w_circ] for f in fols}
            steady = all(
                sa[f]["max"] > steady_ratio * sb[f]["max"] and sa[f]["rms"] >= 0.5 * sa[f]["max"]
                for f in fols
            )
            keeps = dev_b <= distance_tol < dev_a
            add(
                "g",
                claim,
                f"{vb} vs {va}",
                keeps and steady,
                f"{w_circ} s: worst distance deviation {vb} {100 * dev_b:.1f} %, {va} {100 * dev_a:.1f} % "
                f"(tolerance {100 * distance_tol:g} %); max|s̃| (RMS) "
                + "; ".join(
                    f"{_short(f)} {vb} {_fmt(sb[f]['max'])} ({_fmt(sb[f]['rms'])}), "
                    f"{va} {_fmt(sa[f]['max'])} ({_fmt(sa[f]['rms'])})"
                    for f in fols
                )
                + f"; A's s̃ steady and ×{steady_ratio:g} B's: {'yes' if steady else 'no'}.",
            )
    return out


# ----------------------------------------------------------------------------------------------
# Markdown


def _slash(m: Metrics, getter: Any, names: Sequence[str]) -> str:
    """``a / b / c`` of getter(m, name) over names; missing values as —."""
    vals = []
    for n in names:
        try:
            vals.append(_fmt(getter(m, n)))
        except (KeyError, TypeError):
            vals.append("—")
    return " / ".join(vals)


def formation_comparison_markdown(metrics_by_variant: Mapping[str, Metrics], **claim_options: Any) -> str:
    """Markdown comparison of Case 2 variants and the check of the paper's claims.

    One column per variant (in the order of ``metrics_by_variant``, e.g. ``B-tanh``, ``A-tanh``,
    ``B-arctan``), rows as docs/math.md §13.2: max |s̃| per window (rad), path error at the start, at
    the switch and on the settled circle (m), inter-vehicle distances against their targets (m),
    mean surge per window and the followers' surge range (m/s), track radius on the circle (m),
    observer errors (m/s², rad/s²) and the age of information (s). Then "Paper claims" from
    ``formation_claims`` (docs/math.md §10, §13.2), each with its verdict computed from the metrics;
    ``claim_options`` are passed on to it.
    """
    variants = list(metrics_by_variant)
    if not variants:
        return "# Case 2: formation comparison\n\nNo runs.\n"
    ms = [metrics_by_variant[k] for k in variants]
    lead, fols = _vehicles(ms[0])
    names = [lead, *fols]
    lab_all = " / ".join(_short(n) for n in names)
    lab_f = " / ".join(_short(n) for n in fols)
    rows: list[tuple[str, list[str]]] = []

    def row(label: str, fn: Any) -> None:
        cells = [fn(m) for m in ms]
        if any(c.replace("—", "").replace("/", "").strip() for c in cells):
            rows.append((label, cells))

    for a, b in S_TILDE_WINDOWS:
        w = window_label(a, b)
        row(
            f"max \\|s̃\\| {lab_f}, {w} s (rad)",
            lambda m, w=w: _slash(m, lambda mm, n: mm["s_tilde"][n][w]["max"], fols),
        )
    w_pre, w_sw = _sw_labels(ms[0])
    pe_w = [window_label(*PATH_ERROR_WINDOWS[0])]
    pe_w += [w for w in (w_pre, w_sw) if w is not None]
    pe_w += [window_label(*PATH_ERROR_WINDOWS[1])]
    for w in pe_w:
        note = " (switch)" if w == w_sw else " (before the switch)" if w == w_pre else ""
        row(
            f"max path error {lab_all}, {w} s{note} (m)",
            lambda m, w=w: _slash(m, lambda mm, n: mm["path_error"][n][w]["max"], names),
        )
    row(
        f"RMS path error {lab_all}, {window_label(*PATH_ERROR_WINDOWS[1])} s (m)",
        lambda m: _slash(
            m, lambda mm, n: mm["path_error"][n][window_label(*PATH_ERROR_WINDOWS[1])]["rms"], names
        ),
    )
    pairs = list(ms[0]["distances"])
    lab_p = " / ".join("–".join(_short(x) for x in p.split("-", 1)) for p in pairs)

    def drange(m: Metrics, w: str) -> str:
        cells = []
        for p in pairs:
            d = m["distances"].get(p, {}).get(w)
            cells.append("—" if d is None else f"{_fmt(d['min'])}–{_fmt(d['max'])}")
        return " / ".join(cells)

    for a, b in DISTANCE_WINDOWS:
        w = window_label(a, b)
        tg = next((m["distances"][p][w]["target"] for m in ms for p in pairs if w in m["distances"][p]), None)
        if tg is None:
            continue
        tgt = " / ".join(
            _fmt(ms[0]["distances"][p][w]["target"]) if w in ms[0]["distances"][p] else "—" for p in pairs
        )
        row(f"distances {lab_p}, {w} s (target {tgt}) (m)", lambda m, w=w: drange(m, w))
    t_end = ms[0]["run"]["t_last"]
    tgt_end = " / ".join(_fmt(ms[0]["distances"][p]["at_end"]["target"]) for p in pairs)
    row(
        f"distances {lab_p} at the end, t = {t_end:.2f} s (target {tgt_end}) (m)",
        lambda m: _slash(m, lambda mm, p: mm["distances"][p]["at_end"]["value"], pairs),
    )
    for a, b in SURGE_WINDOWS:
        w = window_label(a, b)
        row(
            f"mean surge {lab_all}, {w} s (m/s)",
            lambda m, w=w: _slash(m, lambda mm, n: mm["mean_surge"][n][w], names),
        )
    w_r = window_label(*SURGE_RANGE_WINDOW)

    def srange(m: Metrics) -> str:
        cells = []
        for f in fols:
            r = m["surge_range"].get(f, {}).get(w_r)
            cells.append("—" if r is None else f"{_fmt(r['min'])}–{_fmt(r['max'])}")
        return " / ".join(cells)

    row(f"surge range {lab_f}, {w_r} s (m/s)", srange)
    w_c = window_label(*CIRCLE_WINDOW)
    row(
        f"track radius on the circle {lab_all}, {w_c} s (m)",
        lambda m: _slash(m, lambda mm, n: mm["circle_radius"][n][w_c], names),
    )
    for n in names:
        row(
            f"RMS of G − Ĝ (u / q / r) {_short(n)}, {w_c} s",
            lambda m, n=n: _slash(m, lambda mm, c: mm["observer_error_rms"][n][w_c][c], OBSERVER_CHANNELS),
        )
    for n in names:
        row(
            f"max \\|G − Ĝ\\| (u / q / r) {_short(n)}, 1 s after the switch",
            lambda m, n=n: _slash(
                m, lambda mm, c: mm["max_observer_error_after_switch"][n][c], OBSERVER_CHANNELS
            ),
        )
    row(
        f"age of information {lab_f}: mean / max (s)",
        lambda m: " ; ".join(
            f"{_fmt(m['aoi'][f]['mean'])} / {_fmt(m['aoi'][f]['max'])}" if f in m["aoi"] else "—"
            for f in fols
        ),
    )

    lines = ["# Case 2: formation comparison (docs/math.md §9, §13.2)", ""]
    lines += [
        "Path error = max(\\|x_e\\|, \\|y_e\\|, \\|z_e\\|) per sample; windows [a, b) in s; observer "
        "errors in m/s² (u) and rad/s² (q, r). Windows the runs do not cover are left out.",
        "",
    ]
    lines += ["| metric | " + " | ".join(variants) + " |", "|---|" + "---|" * len(variants)]
    lines += [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows]
    lines.append("")

    lines += ["## Paper claims (docs/math.md §10 Case 2, §13.2), checked from the metrics above", ""]
    claims = formation_claims(metrics_by_variant, **claim_options)
    seen: list[str] = []
    for c in claims:
        if c["id"] not in seen:
            seen.append(c["id"])
    for cid in seen:
        group = [c for c in claims if c["id"] == cid]
        lines.append(f"- **({cid}) {group[0]['claim']}**")
        for c in group:
            who = f"{c['variant']}: " if c["variant"] else ""
            lines.append(f"  - {who}**{c['verdict']}**. {c['detail']}")
    lines.append("")
    return "\n".join(lines)
