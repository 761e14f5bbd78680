"""Metrics of a formation run as typed records (docs/math.md §9 scenario, §13.2 magnitudes).

``formation_record`` computes a ``FormationMetrics`` from the trajectories; ``FormationMetrics.as_dict``
gives the JSON of metrics.json and ``FormationMetrics.from_dict`` reads it back (ignoring the keys
the runs add, such as ``tau_max``). Windows the run does not cover are absent from every mapping.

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
---------------------------------------------------------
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
from dataclasses import dataclass
from typing import Any

import numpy as np

from coordinator.studies.formation.geometry import (
    Traj,
    Vec3,
    analysis_pairs,
    fit_circle,
    pair_label,
    path_error,
    phase_at,
    target_distances,
)
from coordinator.studies.statistics import (
    OBSERVER_CHANNELS,
    PATH_ERROR_KEYS,
    T_EPS,
    MaxRms,
    Span,
    Window,
    check_traj,
    covered_windows,
    in_window,
    median_spacing,
    window_label,
)

#: A metrics dict as written to metrics.json (``FormationMetrics.as_dict`` and the runs' own keys).
Metrics = dict[str, Any]

#: Windows of the s̃ statistics, s (docs/math.md §13.2).
S_TILDE_WINDOWS: tuple[Window, ...] = ((20.0, 75.0), (75.0, 150.0), (230.0, 300.0))
#: Path-error windows, s: the initial transient and the settled circle (docs/math.md §13.2). The
#: switch window [switch, switch + SWITCH_WINDOW_S) and the one before it are added by
#: ``formation_record``.
PATH_ERROR_WINDOWS: tuple[Window, ...] = ((0.0, 20.0), (230.0, 300.0))
#: Length, s, of the path-error window starting at the switch (150-170 s in docs/math.md §13.2).
SWITCH_WINDOW_S = 20.0
#: Length, s, of the window after the switch in which the observer-error peak is taken.
SWITCH_OBSERVER_S = 1.0
#: Windows of the inter-vehicle distances: one per formation phase, s (docs/math.md §13.2).
DISTANCE_WINDOWS: tuple[Window, ...] = ((100.0, 150.0), (230.0, 300.0))
#: Windows of the mean surge speed, s (docs/math.md §13.2).
SURGE_WINDOWS: tuple[Window, ...] = ((20.0, 75.0), (75.0, 150.0), (230.0, 300.0))
#: Window of the followers' surge range on the S-bends, s.
SURGE_RANGE_WINDOW: Window = (75.0, 150.0)
#: Window of the settled-circle statistics (observer RMS, circle radius), s.
CIRCLE_WINDOW: Window = (230.0, 300.0)


@dataclass(frozen=True)
class DistanceWindow:
    """Smallest and largest distance of a pair over a window and the target at its last sample, m."""

    min: float
    max: float
    target: float

    @property
    def rel_deviation(self) -> float:
        """Largest |distance − target| / target over the window (inf for a target ≤ 0)."""
        dev = max(abs(self.min - self.target), abs(self.max - self.target))
        return dev / self.target if self.target > 0 else float("inf")

    def as_dict(self) -> dict[str, float]:
        """``{"min", "max", "target"}``."""
        return {"min": self.min, "max": self.max, "target": self.target}


@dataclass(frozen=True)
class DistanceAtEnd:
    """Distance of a pair at the last sample (time t, s) against its target, m."""

    t: float
    value: float
    target: float
    error: float

    def as_dict(self) -> dict[str, float]:
        """``{"t", "value", "target", "error"}``."""
        return {"t": self.t, "value": self.value, "target": self.target, "error": self.error}


@dataclass(frozen=True)
class PairDistances:
    """Distance of one vehicle pair: per window of ``DISTANCE_WINDOWS`` and at the end of the run."""

    windows: Mapping[str, DistanceWindow]
    at_end: DistanceAtEnd

    @classmethod
    def from_dict(cls, d: Mapping[str, Mapping[str, float]]) -> PairDistances:
        """Inverse of ``as_dict``."""
        return cls(
            windows={w: DistanceWindow(**v) for w, v in d.items() if w != "at_end"},
            at_end=DistanceAtEnd(**d["at_end"]),
        )

    def as_dict(self) -> dict[str, dict[str, float]]:
        """``{window: {"min", "max", "target"}, ..., "at_end": {...}}``."""
        return {**{w: v.as_dict() for w, v in self.windows.items()}, "at_end": self.at_end.as_dict()}


@dataclass(frozen=True)
class AoiStats:
    """A follower's age of information on the leader's s over the run: mean, max, median and 95th
    percentile, s."""

    mean: float
    max: float
    median: float
    p95: float

    @classmethod
    def of(cls, aoi: np.ndarray) -> AoiStats:
        """The statistics of the non-empty samples ``aoi``, s."""
        return cls(
            float(np.mean(aoi)), float(np.max(aoi)), float(np.median(aoi)), float(np.percentile(aoi, 95))
        )

    def as_dict(self) -> dict[str, float]:
        """``{"mean", "max", "median", "p95"}``."""
        return {"mean": self.mean, "max": self.max, "median": self.median, "p95": self.p95}


@dataclass(frozen=True)
class FormationRunInfo:
    """Sampling of the analysed samples (s; ``dt`` their period), switch time (s or None), vehicle
    names (leader first) and the ``sample_period`` asked for (s or None)."""

    t_first: float
    t_last: float
    n_samples: int
    dt: float
    switch_time: float | None
    vehicles: tuple[str, ...]
    sample_period: float | None

    @property
    def leader(self) -> str:
        """Name of the leader."""
        return self.vehicles[0]

    @property
    def followers(self) -> list[str]:
        """Names of the followers, in vehicle order."""
        return list(self.vehicles[1:])

    @property
    def switch_windows(self) -> tuple[str | None, str | None]:
        """Labels of the path-error windows before and after the switch, or None without a switch."""
        sw = self.switch_time
        if sw is None:
            return None, None
        return window_label(sw - SWITCH_WINDOW_S, sw), window_label(sw, sw + SWITCH_WINDOW_S)

    def as_dict(self) -> dict[str, Any]:
        """The ``run`` entry of metrics.json."""
        return {
            "t_first": self.t_first,
            "t_last": self.t_last,
            "n_samples": self.n_samples,
            "dt": self.dt,
            "switch_time": self.switch_time,
            "vehicles": list(self.vehicles),
            "sample_period": self.sample_period,
        }


def _nested(d: Mapping[str, Mapping[str, Any]], leaf: Any) -> dict[str, dict[str, Any]]:
    """{a: {b: leaf(value)}} of a two-level mapping."""
    return {a: {b: leaf(v) for b, v in inner.items()} for a, inner in d.items()}


@dataclass(frozen=True)
class FormationMetrics:
    """Metrics of one formation run. F: followers, V: every vehicle, P: pair labels ``"a-b"``.

    ``s_tilde`` {F: {window: MaxRms}} rad; ``path_error`` {V: {window: MaxRms}} m of
    max(|x_e|, |y_e|, |z_e|); ``path_error_components`` {V: {window: {"x_e"|"y_e"|"z_e": max}}} m;
    ``switch_peak`` {F: max path error after the switch} m; ``distances`` {P: PairDistances};
    ``targets`` {"0"|"1": {P: m}}; ``mean_surge`` {V: {window: m/s}}; ``surge_range``
    {F: {window: Span}} m/s; ``circle_radius`` {V: {window: m}}; ``observer_error_rms``
    {V: {window: {channel: RMS}}} and ``max_observer_error_after_switch`` {V: {channel: max}} in
    m/s² (u) and rad/s² (q, r); ``aoi`` {F: AoiStats} s.
    """

    s_tilde: Mapping[str, Mapping[str, MaxRms]]
    path_error: Mapping[str, Mapping[str, MaxRms]]
    path_error_components: Mapping[str, Mapping[str, Mapping[str, float]]]
    switch_peak: Mapping[str, float]
    distances: Mapping[str, PairDistances]
    targets: Mapping[str, Mapping[str, float]]
    mean_surge: Mapping[str, Mapping[str, float]]
    surge_range: Mapping[str, Mapping[str, Span]]
    circle_radius: Mapping[str, Mapping[str, float]]
    observer_error_rms: Mapping[str, Mapping[str, Mapping[str, float]]]
    max_observer_error_after_switch: Mapping[str, Mapping[str, float]]
    aoi: Mapping[str, AoiStats]
    run: FormationRunInfo

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FormationMetrics:
        """Inverse of ``as_dict``; other keys of ``d`` are ignored."""
        run: dict[str, Any] = {**d["run"], "vehicles": tuple(d["run"]["vehicles"])}
        return cls(
            s_tilde=_nested(d["s_tilde"], MaxRms.from_dict),
            path_error=_nested(d["path_error"], MaxRms.from_dict),
            path_error_components=_nested(d["path_error_components"], dict),
            switch_peak=dict(d["switch_peak"]),
            distances={p: PairDistances.from_dict(v) for p, v in d["distances"].items()},
            targets=_nested(d["targets"], float),
            mean_surge=_nested(d["mean_surge"], float),
            surge_range=_nested(d["surge_range"], Span.from_dict),
            circle_radius=_nested(d["circle_radius"], float),
            observer_error_rms=_nested(d["observer_error_rms"], dict),
            max_observer_error_after_switch=_nested(d["max_observer_error_after_switch"], float),
            aoi={f: AoiStats(**v) for f, v in d["aoi"].items()},
            run=FormationRunInfo(**run),
        )

    def as_dict(self) -> dict[str, Any]:
        """The JSON of metrics.json (plain floats), as ``formation_record`` documents."""
        return {
            "s_tilde": _nested(self.s_tilde, MaxRms.as_dict),
            "path_error": _nested(self.path_error, MaxRms.as_dict),
            "path_error_components": _nested(self.path_error_components, dict),
            "switch_peak": dict(self.switch_peak),
            "distances": {p: v.as_dict() for p, v in self.distances.items()},
            "targets": _nested(self.targets, float),
            "mean_surge": _nested(self.mean_surge, float),
            "surge_range": _nested(self.surge_range, Span.as_dict),
            "circle_radius": _nested(self.circle_radius, float),
            "observer_error_rms": _nested(self.observer_error_rms, dict),
            "max_observer_error_after_switch": _nested(self.max_observer_error_after_switch, float),
            "aoi": {f: v.as_dict() for f, v in self.aoi.items()},
            "run": self.run.as_dict(),
        }


@dataclass(frozen=True)
class _Samples:
    """The analysed samples of every vehicle: times t, s, and the mask ``keep`` of the samples used."""

    trajs: Mapping[str, Traj]
    keep: np.ndarray
    t: np.ndarray

    def arr(self, name: str, key: str) -> np.ndarray:
        """Signal ``key`` of vehicle ``name`` at the analysed samples."""
        return np.asarray(self.trajs[name][key], dtype=float)[self.keep]

    def covered(self, a: float, b: float) -> np.ndarray | None:
        """Mask of the analysed samples in [a, b), s, or None if it holds none."""
        m = in_window(self.t, a, b)
        return m if m.any() else None


def _check(trajs: Mapping[str, Traj], keys: Sequence[str]) -> np.ndarray:
    """Validate the trajectories (keys, shapes, one common increasing t); return t, s."""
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


def _sampling(t_all: np.ndarray, period: float | None) -> np.ndarray:
    """Mask of the samples at multiples of ``period``, s (every sample for None)."""
    if period is None:
        return np.ones(t_all.shape, dtype=bool)
    if not period > 0:
        raise ValueError(f"formation_metrics: sample_period must be > 0 s, got {period}")
    ph = t_all / period
    keep = np.abs(ph - np.round(ph)) * period <= 1e-6
    if not keep.any():
        raise ValueError(f"formation_metrics: no sample at a multiple of {period} s")
    return np.asarray(keep)


def _path_errors(
    s: _Samples, names: Sequence[str], sw: float | None
) -> tuple[dict[str, dict[str, MaxRms]], dict[str, dict[str, dict[str, float]]], dict[str, float]]:
    """Path error per vehicle and window (m), its components' maxima, and the followers' peak in the
    window after the switch (the window before the switch shows the rise)."""
    pe_windows = list(PATH_ERROR_WINDOWS)
    if sw is not None:
        pe_windows[1:1] = [(sw - SWITCH_WINDOW_S, sw), (sw, sw + SWITCH_WINDOW_S)]
    pe_all = {n: path_error(s.trajs[n])[s.keep] for n in names}
    path_err: dict[str, dict[str, MaxRms]] = {}
    path_comp: dict[str, dict[str, dict[str, float]]] = {}
    covered = covered_windows(s.t, pe_windows)
    for n in names:
        comps = {name: s.arr(n, key) for name, key in PATH_ERROR_KEYS.items()}
        path_err[n] = {w: MaxRms.of(pe_all[n][m]) for w, m in covered}
        path_comp[n] = {w: {c: float(np.max(np.abs(x[m]))) for c, x in comps.items()} for w, m in covered}
    m_sw = s.covered(sw, sw + SWITCH_WINDOW_S) if sw is not None else None
    switch_peak = {} if m_sw is None else {f: float(np.max(pe_all[f][m_sw])) for f in names[1:]}
    return path_err, path_comp, switch_peak


def _distances(
    s: _Samples, iotas: Mapping[str, Sequence[Vec3]], pairs: Sequence[tuple[str, str]], sw: float | None
) -> tuple[dict[str, PairDistances], dict[str, dict[str, float]]]:
    """Distance of every pair of ``pairs`` against its per-sample target (the phase's |ι_a − ι_b|),
    m, and the targets per phase."""
    n_phases = 1 if sw is None else 2
    targets = {str(p): target_distances(iotas, p, pairs=pairs) for p in range(n_phases)}
    phase = phase_at(s.t, sw)
    names = dict.fromkeys(n for ab in pairs for n in ab)
    pos = {n: np.stack([s.arr(n, "x"), s.arr(n, "y"), s.arr(n, "z")]) for n in names}
    distances: dict[str, PairDistances] = {}
    for a_name, b_name in pairs:
        p = pair_label(a_name, b_name)
        d = np.linalg.norm(pos[a_name] - pos[b_name], axis=0)
        tgt = np.array([targets[str(k)][p] for k in range(n_phases)])[phase]
        distances[p] = PairDistances(
            windows={
                w: DistanceWindow(float(np.min(d[m])), float(np.max(d[m])), float(tgt[m][-1]))
                for w, m in covered_windows(s.t, DISTANCE_WINDOWS)
            },
            at_end=DistanceAtEnd(float(s.t[-1]), float(d[-1]), float(tgt[-1]), float(d[-1] - tgt[-1])),
        )
    return distances, targets


def _circle_radius(s: _Samples, names: Sequence[str], sw: float | None) -> dict[str, dict[str, float]]:
    """Mean radius of each vehicle's (x, y) track about the circle fitted to the leader's reference
    path in ``CIRCLE_WINDOW`` (settled phase 1 only), m."""
    out: dict[str, dict[str, float]] = {n: {} for n in names}
    m_c = s.covered(*CIRCLE_WINDOW) if sw is not None and CIRCLE_WINDOW[0] >= sw else None
    if m_c is not None and int(m_c.sum()) >= 3:
        xc, yc, _ = fit_circle(s.arr(names[0], "xf")[m_c], s.arr(names[0], "yf")[m_c])
        for n in names:
            r = np.hypot(s.arr(n, "x")[m_c] - xc, s.arr(n, "y")[m_c] - yc)
            out[n][window_label(*CIRCLE_WINDOW)] = float(np.mean(r))
    return out


def _observer_errors(
    s: _Samples, names: Sequence[str], channels: Sequence[str], sw: float | None
) -> tuple[dict[str, dict[str, dict[str, float]]], dict[str, dict[str, float]]]:
    """RMS of G_c − Ĝ_c on the settled circle and its max in the ``SWITCH_OBSERVER_S`` after the
    switch, per vehicle and channel (m/s² for u, rad/s² for q and r)."""
    obs_rms: dict[str, dict[str, dict[str, float]]] = {}
    obs_switch: dict[str, dict[str, float]] = {}
    m_o = s.covered(*CIRCLE_WINDOW)
    m_s = s.covered(sw, sw + SWITCH_OBSERVER_S) if sw is not None else None
    for n in names:
        err = {c: s.arr(n, f"G_{c}") - s.arr(n, f"Gh_{c}") for c in channels}
        obs_rms[n] = {}
        if m_o is not None:
            obs_rms[n][window_label(*CIRCLE_WINDOW)] = {c: MaxRms.of(e[m_o]).rms for c, e in err.items()}
        if m_s is not None:
            obs_switch[n] = {c: MaxRms.of(e[m_s]).max for c, e in err.items()}
    return obs_rms, obs_switch


# long: its docstring documents every key of the record (about 60 lines)
def formation_record(
    trajs: Mapping[str, Traj],
    iotas: Mapping[str, Sequence[Vec3]],
    switch_time: float | None = 150.0,
    *,
    channels: Sequence[str] = OBSERVER_CHANNELS,
    sample_period: float | None = None,
    pairs: Sequence[tuple[str, str]] | None = None,
) -> FormationMetrics:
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
    pairs : sequence of (name, name), optional
        The vehicle pairs whose distances are analysed (``geometry.analysis_pairs``); default the
        leader–follower and formation-neighbour pairs of ``iotas``.
    sample_period : float or None
        If given, s: use only the samples at multiples of this period (0.1 reproduces the
        sampling of docs/math.md §13). The default uses every sample. The peaks right after the
        switch depend on it: x_e of a follower steps by about 5 m when its formation vector changes
        and decays by a third within 0.1 s, and the q-channel observer error peaks in the first
        10 ms.

    Returns
    -------
    FormationMetrics
        Its ``as_dict()`` is JSON-serialisable (plain floats). Windows the run does not
        cover are omitted; every entry keyed by a follower is absent for the leader. With L the
        leader, F the followers, V every vehicle, P every analysed pair ``"a-b"``::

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
            aoi:         {F: {"mean", "max", "median", "p95"}}                        s, all samples
                  (with ``sample_period`` equal to the exchange period the samples all fall at
                  the same phase of the sawtooth, so mean = max)
            run:         {"t_first", "t_last", "n_samples", "dt", "switch_time", "vehicles",
                          "sample_period"}   (dt is the period of the samples used)

        Observer-error units: m/s² for u, rad/s² for q and r.
    """
    names = list(trajs)
    followers = names[1:]
    keys = ["t", "x", "y", "z", "xe", "ye", "ze", "u", "xf", "yf", "s_tilde", "aoi"]
    keys += [f"G_{c}" for c in channels] + [f"Gh_{c}" for c in channels]
    t_all = _check(trajs, keys)
    missing = [n for n in names if n not in iotas]
    if missing:
        raise KeyError(f"formation_metrics: no formation vectors for {missing}")
    keep = _sampling(t_all, sample_period)
    s = _Samples(trajs, keep, t_all[keep])
    sw = switch_time
    path_err, path_comp, switch_peak = _path_errors(s, names, sw)
    chosen = analysis_pairs({n: iotas[n] for n in names}) if pairs is None else pairs
    distances, targets = _distances(s, iotas, chosen, sw)
    obs_rms, obs_switch = _observer_errors(s, names, channels, sw)
    m_sr = s.covered(*SURGE_RANGE_WINDOW)
    return FormationMetrics(
        s_tilde={
            f: {w: MaxRms.of(s.arr(f, "s_tilde")[m]) for w, m in covered_windows(s.t, S_TILDE_WINDOWS)}
            for f in followers
        },
        path_error=path_err,
        path_error_components=path_comp,
        switch_peak=switch_peak,
        distances=distances,
        targets=targets,
        mean_surge={
            n: {w: float(np.mean(s.arr(n, "u")[m])) for w, m in covered_windows(s.t, SURGE_WINDOWS)}
            for n in names
        },
        surge_range={
            f: {} if m_sr is None else {window_label(*SURGE_RANGE_WINDOW): Span.of(s.arr(f, "u")[m_sr])}
            for f in followers
        },
        circle_radius=_circle_radius(s, names, sw),
        observer_error_rms=obs_rms,
        max_observer_error_after_switch=obs_switch,
        aoi={f: AoiStats.of(s.arr(f, "aoi")) for f in followers},
        run=FormationRunInfo(
            t_first=float(s.t[0]),
            t_last=float(s.t[-1]),
            n_samples=int(s.t.size),
            dt=median_spacing(s.t),
            switch_time=None if sw is None else float(sw),
            vehicles=tuple(names),
            sample_period=None if sample_period is None else float(sample_period),
        ),
    )
