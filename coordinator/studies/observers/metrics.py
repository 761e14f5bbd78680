"""Metrics of a single-vehicle observer run as typed records (docs/math.md §8 scenario, §13.1).

``observer_metrics`` computes an ``ObserverMetrics`` from a trajectory (keys and units in
``coordinator.studies.observers.report``); ``ObserverMetrics.as_dict`` gives the JSON of metrics.json and
``ObserverMetrics.from_dict`` reads it back. Error units: m/s² for the u channel, rad/s² for q and r.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from coordinator.studies.statistics import (
    OBSERVER_CHANNELS,
    PATH_ERROR_KEYS,
    T_EPS,
    MaxRms,
    Window,
    check_traj,
    in_window,
    median_spacing,
    window_label,
    window_max_rms,
)

#: Path-error windows of the helix run, s (docs/math.md §13.1).
OBSERVER_WINDOWS: tuple[Window, ...] = (
    (0.0, 20.0),
    (20.0, 50.0),
    (50.0, 100.0),
    (100.0, 150.0),
    (150.0, 200.0),
)
#: Times of the disturbance jumps of the helix run, s (docs/math.md §8).
DISTURBANCE_JUMPS: tuple[float, ...] = (50.0, 100.0)
#: Length, s, of the interval [j, j + JUMP_EXCL_S) excluded after each disturbance jump j.
JUMP_EXCL_S = 1.0
#: The estimation-error statistics use t > OBSERVER_T_START_S, s (the start-up transient is
#: excluded, docs/math.md §13.1).
OBSERVER_T_START_S = 5.0
#: Relative surge band of the settling time: |u − u_d| ≤ SURGE_BAND·|u_d| (0.02 = 2 %). metrics.json
#: does not record it; the claims and comparison.md quote this value.
SURGE_BAND = 0.02
#: Control effort keys, in the order of metrics.json: τ_X in N, τ_M and τ_N in N·m.
TAU_KEYS: tuple[str, ...] = ("tau_X", "tau_M", "tau_N")


@dataclass(frozen=True)
class ChannelError:
    """Estimation error G − Ĝ of one observer channel after the start-up transient (t > t_obs_start).

    ``None`` where no sample is left. ``rms_segments`` is the RMS between the disturbance jumps,
    jump seconds excluded, keyed by segment label (``"5-50"``, ``"51-100"``, ...; segments with data).
    """

    rms_all: float | None
    rms_excluding_jumps: float | None
    max_excluding_jumps: float | None
    rms_segments: Mapping[str, float]


@dataclass(frozen=True)
class FinalState:
    """Last sample of the run: time t (s), α̂ and β̂ (rad), surge u (m/s)."""

    t: float
    alpha_hat: float
    beta_hat: float
    u: float

    def as_dict(self) -> dict[str, float]:
        """``{"t", "alpha_hat", "beta_hat", "u"}``."""
        return {"t": self.t, "alpha_hat": self.alpha_hat, "beta_hat": self.beta_hat, "u": self.u}


@dataclass(frozen=True)
class ObserverRunInfo:
    """Sampling of the run and the settings of the error statistics, s (``n_samples`` a count)."""

    t_first: float
    t_last: float
    n_samples: int
    dt: float
    jumps: tuple[float, ...]
    jump_excl_s: float
    observer_t_start: float

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ObserverRunInfo:
        """Inverse of ``as_dict``."""
        return cls(
            t_first=d["t_first"],
            t_last=d["t_last"],
            n_samples=d["n_samples"],
            dt=d["dt"],
            jumps=tuple(d["jumps"]),
            jump_excl_s=d["jump_excl_s"],
            observer_t_start=d["observer_t_start"],
        )

    def as_dict(self) -> dict[str, Any]:
        """The ``run`` entry of metrics.json."""
        return {
            "t_first": self.t_first,
            "t_last": self.t_last,
            "n_samples": self.n_samples,
            "dt": self.dt,
            "jumps": list(self.jumps),
            "jump_excl_s": self.jump_excl_s,
            "observer_t_start": self.observer_t_start,
        }


@dataclass(frozen=True)
class ObserverMetrics:
    """Metrics of one observer run.

    ``path_error``: {window: {"x_e"|"y_e"|"z_e": MaxRms}}, m; ``surge_error``: {window: MaxRms} of
    u − u_d, m/s; ``channel_error``: {channel: ChannelError}; ``tau_max``: {"tau_X": N, "tau_M": N·m,
    "tau_N": N·m}, max |τ| over the run; ``surge_settling_s``: s, or None if the surge has not
    settled. Windows and segments without samples are absent.
    """

    path_error: Mapping[str, Mapping[str, MaxRms]]
    surge_error: Mapping[str, MaxRms]
    channel_error: Mapping[str, ChannelError]
    final: FinalState
    tau_max: Mapping[str, float]
    surge_settling_s: float | None
    run: ObserverRunInfo

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ObserverMetrics:
        """Inverse of ``as_dict`` (a metrics dict without ``surge_error`` reads as one without windows)."""
        rms, seg = d["observer_error_rms"], d["observer_error_rms_segments"]
        mx = d["observer_error_max_excluding_jumps"]
        return cls(
            path_error={
                w: {c: MaxRms.from_dict(st) for c, st in comps.items()}
                for w, comps in d["path_error"].items()
            },
            surge_error={w: MaxRms.from_dict(st) for w, st in d.get("surge_error", {}).items()},
            channel_error={
                c: ChannelError(r["all"], r["excluding_jumps"], mx.get(c), dict(seg.get(c, {})))
                for c, r in rms.items()
            },
            final=FinalState(**d["final"]),
            tau_max=dict(d["tau_max"]),
            surge_settling_s=d["surge_settling_s"],
            run=ObserverRunInfo.from_dict(d["run"]),
        )

    def as_dict(self) -> dict[str, Any]:
        """The JSON of metrics.json (plain floats and None), as ``observer_metrics`` documents."""
        ce = self.channel_error
        return {
            "path_error": {
                w: {c: st.as_dict() for c, st in comps.items()} for w, comps in self.path_error.items()
            },
            "surge_error": {w: st.as_dict() for w, st in self.surge_error.items()},
            "observer_error_rms": {
                c: {"all": e.rms_all, "excluding_jumps": e.rms_excluding_jumps} for c, e in ce.items()
            },
            "observer_error_max_excluding_jumps": {c: e.max_excluding_jumps for c, e in ce.items()},
            "observer_error_rms_segments": {c: dict(e.rms_segments) for c, e in ce.items()},
            "final": self.final.as_dict(),
            "tau_max": dict(self.tau_max),
            "surge_settling_s": self.surge_settling_s,
            "run": self.run.as_dict(),
        }


def surge_settling_time(
    t: np.ndarray, u: np.ndarray, u_d: np.ndarray, tol: float = SURGE_BAND
) -> float | None:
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


def _channel_error(
    t: np.ndarray, e: np.ndarray, obs: np.ndarray, keep: np.ndarray, segs: Sequence[tuple[str, float, float]]
) -> ChannelError:
    """Statistics of the estimation error e over the samples ``obs`` (t > t_obs_start) and ``keep``
    (the same without the jump seconds), and per segment of ``segs``."""
    kept = MaxRms.of(e[keep]) if keep.any() else None
    rms_segments = {}
    for label, a, b in segs:
        m = keep & in_window(t, a, b)
        if m.any():
            rms_segments[label] = MaxRms.of(e[m]).rms
    return ChannelError(
        rms_all=MaxRms.of(e[obs]).rms if obs.any() else None,
        rms_excluding_jumps=None if kept is None else kept.rms,
        max_excluding_jumps=None if kept is None else kept.max,
        rms_segments=rms_segments,
    )


def _channel_errors(
    t: np.ndarray,
    traj: Mapping[str, np.ndarray],
    channels: Sequence[str],
    jumps: Sequence[float],
    jump_excl: float,
    t_obs_start: float,
    last_window_end: float,
) -> dict[str, ChannelError]:
    """``ChannelError`` of every channel: G_c − Gh_c for t > t_obs_start, s, jump seconds
    [j, j + jump_excl) excluded where the key says so.

    The last inter-jump segment is labelled with the nominal run end ``last_window_end`` if the
    data end within it (200 s for the helix run), else with the time just after the last sample.
    """
    t_end_label = last_window_end if t[-1] < last_window_end else round(float(t[-1]) + median_spacing(t), 6)
    obs = t > t_obs_start + T_EPS
    in_jump = np.zeros(t.shape, dtype=bool)
    for j in jumps:
        in_jump |= in_window(t, j, j + jump_excl)
    keep = obs & ~in_jump
    segs = _segments(t_obs_start, jumps, jump_excl, t_end_label)
    return {
        c: _channel_error(
            t, np.asarray(traj[f"G_{c}"], float) - np.asarray(traj[f"Gh_{c}"], float), obs, keep, segs
        )
        for c in channels
    }


def _path_errors(
    t: np.ndarray, traj: Mapping[str, np.ndarray], windows: Sequence[Window]
) -> dict[str, dict[str, MaxRms]]:
    """{window: {"x_e"|"y_e"|"z_e": MaxRms}} of the path-frame position error, m."""
    out: dict[str, dict[str, MaxRms]] = {}
    for name, key in PATH_ERROR_KEYS.items():
        for w, st in window_max_rms(t, np.asarray(traj[key], float), windows).items():
            out.setdefault(w, {})[name] = st
    return out


def _checked_time(
    traj: Mapping[str, np.ndarray],
    tau_abs_max: Mapping[str, float],
    channels: Sequence[str],
    jump_excl: float,
) -> np.ndarray:
    """The sample times t, s, of a trajectory that has every key ``observer_metrics`` reads, with
    ``tau_abs_max`` complete and ``jump_excl`` > 0 s."""
    keys = ["t", *PATH_ERROR_KEYS.values(), "u", "u_d", "alpha_hat", "beta_hat"]
    keys += [f"G_{c}" for c in channels] + [f"Gh_{c}" for c in channels]
    t = check_traj(traj, keys, "observer_metrics")
    if not jump_excl > 0:
        raise ValueError(f"observer_metrics: jump_excl must be > 0 s, got {jump_excl}")
    missing_tau = set(TAU_KEYS) - set(tau_abs_max)
    if missing_tau:
        raise KeyError(f"observer_metrics: tau_abs_max lacks {sorted(missing_tau)}")
    return t


def _final_state(t: np.ndarray, traj: Mapping[str, np.ndarray]) -> FinalState:
    """The last sample of the run."""
    return FinalState(
        t=float(t[-1]),
        alpha_hat=float(traj["alpha_hat"][-1]),
        beta_hat=float(traj["beta_hat"][-1]),
        u=float(traj["u"][-1]),
    )


def observer_metrics(
    traj: Mapping[str, np.ndarray],
    tau_abs_max: Mapping[str, float],
    jumps: Sequence[float] = DISTURBANCE_JUMPS,
    jump_excl: float = JUMP_EXCL_S,
    *,
    windows: Sequence[Window] = OBSERVER_WINDOWS,
    t_obs_start: float = OBSERVER_T_START_S,
    settle_tol: float = SURGE_BAND,
    channels: Sequence[str] = OBSERVER_CHANNELS,
) -> ObserverMetrics:
    """Metrics of one helix observer run (docs/math.md §8 scenario, §13.1 magnitudes).

    ``traj``: the trajectory sampled at t_k (keys and units in ``coordinator.studies.observers.report``);
    ``tau_abs_max``: ``{"tau_X": N, "tau_M": N·m, "tau_N": N·m}``, max |τ| over every step of the
    run; ``jumps``: the disturbance jump times, s; ``jump_excl``: length, s, of the interval
    [j, j + jump_excl) excluded after each jump; ``windows``: path-error windows [a, b), s;
    ``t_obs_start``: the estimation-error statistics use t > t_obs_start, s; ``settle_tol``: relative
    surge band of ``surge_settling_s``; ``channels``: observer channels (G_c / Gh_c keys).

    ``as_dict()`` of the result is JSON (plain floats, ``None``)::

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
    t = _checked_time(traj, tau_abs_max, channels, jump_excl)
    u, u_d = np.asarray(traj["u"], float), np.asarray(traj["u_d"], float)
    last_window_end = float(windows[-1][1]) if windows else math.inf
    return ObserverMetrics(
        path_error=_path_errors(t, traj, windows),
        surge_error=window_max_rms(t, u - u_d, windows),
        channel_error=_channel_errors(t, traj, channels, jumps, jump_excl, t_obs_start, last_window_end),
        final=_final_state(t, traj),
        tau_max={k: float(tau_abs_max[k]) for k in TAU_KEYS},
        surge_settling_s=surge_settling_time(t, traj["u"], traj["u_d"], settle_tol),
        run=ObserverRunInfo(
            t_first=float(t[0]),
            t_last=float(t[-1]),
            n_samples=int(t.size),
            dt=median_spacing(t),
            jumps=tuple(float(j) for j in jumps),
            jump_excl_s=float(jump_excl),
            observer_t_start=float(t_obs_start),
        ),
    )
