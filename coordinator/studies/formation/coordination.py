"""Coordination of a formation as it really is: the true coordination error and each follower's error
to its slot (docs/math.md §2.6, §7.2, §9). Pure functions on the trajectories (keys ``t``, ``x``,
``y``, ``z``, ``s``; module ``coordinator.studies.formation.metrics``).

* **True coordination error** e_c = s_l − s_f: the leader's recorded s minus the follower's at the
  same sample, in units of the path parameter (as s̃). The formation vector ι enters the reference
  path η_r,i(s) = p_f(s) + R_SF(s) ι_i, not s (§2.6), so the desired difference is 0 and e_c = 0 at
  perfect coordination; e_c > 0 when the follower is behind. The recorded ``s_tilde`` is the
  follower's *believed* error ŝ_l − s_f (§7.2), which a delayed or lossy channel makes differ.
* **Its length** ρ_0(s_l)·e_c, m: e_c times the path speed ρ_0 = ‖∂p_f/∂s‖ of the leader's nominal
  path at the leader's s (the arc length between s_f and s_l to first order in e_c).
* **Slot error**: the follower's position minus its slot p_l + R_SF(s_l) ι (the leader's position
  plus the formation vector of the sample's phase, in the frame of the leader's nominal path at the
  leader's s), in that frame: **along-track** on the tangent t (positive: the follower is ahead of
  its slot) and **cross-track** on the starboard axis n (positive: to starboard of its slot), m.
  The vertical component is not reported.

The leader's nominal path after the switch is the circle tangent to the base path at s_mid, the
leader's s at the first control step after the switch (§9), taken here from its recorded s by
linear interpolation between the samples around that step (10 ms apart at 100 Hz recording; an
error of the order of s̈·(10 ms)², below 10⁻⁶ of s on Case 2).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields

import numpy as np

from coordinator.studies.formation.geometry import Traj, Vec3, phase_at
from vehicle.formation import PathPlan
from vehicle.paths import frame, path_geometry


def true_coordination_error(s_leader: np.ndarray, s_follower: np.ndarray) -> np.ndarray:
    """e_c = s_l − s_f per sample, path-parameter units (module docstring; desired difference 0)."""
    return np.asarray(s_leader, dtype=float) - np.asarray(s_follower, dtype=float)


@dataclass(frozen=True)
class LeaderFrames:
    """The leader's nominal path at the leader's s, per sample: ``rho`` ρ_0 (N,), m per unit s, and
    ``axes`` (N, 3, 3) whose columns are the tangent t, starboard n and down b of R_SF (§2.2)."""

    rho: np.ndarray
    axes: np.ndarray


def switch_anchor(plan: PathPlan, t: np.ndarray, s_leader: np.ndarray, rate: int) -> float:
    """s_mid: the leader's s at the first control step (``rate`` steps per s) with t > the switch
    time, interpolated linearly in its recorded samples ``t`` (s), ``s_leader``; 0 without a switch."""
    if plan.switch_time is None:
        return 0.0
    t_step = (math.floor(plan.switch_time * rate + 1e-9) + 1) / rate
    return float(np.interp(t_step, t, s_leader))


def leader_frames(plan: PathPlan, t: np.ndarray, s_leader: np.ndarray, s_mid: float) -> LeaderFrames:
    """``LeaderFrames`` of the leader's nominal path (``plan``, phase by sample time t, s; the circle
    anchored at ``s_mid``) at its s ``s_leader``."""
    phase = phase_at(t, plan.switch_time)
    packed = [plan.nominal(p, s_mid).packed() for p in range(2 if phase.any() else 1)]
    n = len(t)
    rho, axes = np.empty(n), np.empty((n, 3, 3))
    for k in range(n):
        g = path_geometry(packed[phase[k]], float(s_leader[k]))
        rho[k] = g.rho
        axes[k] = np.array(frame(g.psi, g.theta)).T
    return LeaderFrames(rho, axes)


def slot_errors(
    p_leader: np.ndarray, p_follower: np.ndarray, iota: np.ndarray, frames: LeaderFrames
) -> tuple[np.ndarray, np.ndarray]:
    """Along-track and cross-track error of the follower to its slot, m (module docstring).

    ``p_leader``, ``p_follower`` (N, 3) positions in NED, m; ``iota`` (N, 3) the formation vector of
    each sample's phase in the path frame, m; ``frames`` the leader's path frames at those samples.
    """
    slot = p_leader + np.einsum("kij,kj->ki", frames.axes, iota)
    d = p_follower - slot
    return np.einsum("ki,ki->k", frames.axes[:, :, 0], d), np.einsum("ki,ki->k", frames.axes[:, :, 1], d)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan


def _max_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else math.nan


@dataclass(frozen=True)
class CoordinationStats:
    """Statistics of the module docstring's errors over a set of samples (NaN if empty): e_c RMS,
    95th percentile of |e_c| and max |e_c| (path-parameter units), RMS and max |.| of ρ_0·e_c (m),
    of the along-track and of the cross-track slot error (m)."""

    true_rms: float
    true_p95: float
    true_max: float
    true_m_rms: float
    true_m_max: float
    along_track_rms: float
    along_track_max: float
    cross_track_rms: float
    cross_track_max: float

    @classmethod
    def of(cls, e: CoordinationSamples) -> CoordinationStats:
        """The statistics of the samples ``e``."""
        abs_c = np.abs(e.true)
        return cls(
            true_rms=_rms(e.true),
            true_p95=float(np.percentile(abs_c, 95)) if abs_c.size else math.nan,
            true_max=_max_abs(e.true),
            true_m_rms=_rms(e.true_m),
            true_m_max=_max_abs(e.true_m),
            along_track_rms=_rms(e.along),
            along_track_max=_max_abs(e.along),
            cross_track_rms=_rms(e.cross),
            cross_track_max=_max_abs(e.cross),
        )

    def as_dict(self) -> dict[str, float]:
        """metrics.json ``coordination.<follower>``: the fields by name."""
        return dict(vars(self))


@dataclass(frozen=True)
class CoordinationSamples:
    """One follower's errors per sample (module docstring): ``true`` e_c (path-parameter units),
    ``true_m`` ρ_0·e_c, ``along`` and ``cross`` the slot errors, m."""

    true: np.ndarray
    true_m: np.ndarray
    along: np.ndarray
    cross: np.ndarray

    @classmethod
    def pooled(cls, parts: Sequence[CoordinationSamples]) -> CoordinationSamples:
        """Every sample of ``parts``, one after the other."""
        return cls(*(np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)))


def coordination_samples(
    trajs: Mapping[str, Traj],
    iotas: Mapping[str, Sequence[Vec3]],
    plan: PathPlan,
    rate: int,
    keep: np.ndarray,
) -> dict[str, CoordinationSamples]:
    """Per follower, ``CoordinationSamples`` at the samples ``keep`` (mask); ``trajs`` leader first,
    sampled at the same times; ``iotas`` per vehicle (ι phase 0, ι phase 1), m; ``rate`` steps per s."""
    names = list(trajs)
    lead = trajs[names[0]]
    t = np.asarray(lead["t"], dtype=float)
    s_l = np.asarray(lead["s"], dtype=float)
    frames = leader_frames(plan, t[keep], s_l[keep], switch_anchor(plan, t, s_l, rate))
    pos = {n: np.stack([np.asarray(trajs[n][k], float)[keep] for k in "xyz"], axis=1) for n in names}
    phase = phase_at(t[keep], plan.switch_time)
    out = {}
    for f in names[1:]:
        e_c = true_coordination_error(s_l[keep], np.asarray(trajs[f]["s"], float)[keep])
        iota = np.array([iotas[f][min(p, len(iotas[f]) - 1)] for p in range(2)], dtype=float)[phase]
        along, cross = slot_errors(pos[names[0]], pos[f], iota, frames)
        out[f] = CoordinationSamples(e_c, frames.rho * e_c, along, cross)
    return out
