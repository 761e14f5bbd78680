"""The true coordination error, the slot errors and the channel traffic of a formation in closed form
(coordinator.studies.formation.coordination, coordinator.studies.formation.links): synthetic
trajectories on a straight line and on a circle, and a known link's frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from channel.emulation import MIN_PAYLOAD_BYTES
from channel.links import LinkModel
from coordinator.studies.formation.coordination import (
    CoordinationStats,
    coordination_samples,
    switch_anchor,
    true_coordination_error,
)
from coordinator.studies.formation.links import message_airtimes_s, traffic
from vehicle.formation import PathPlan
from vehicle.paths import Circle, SCurve

T = np.arange(0.0, 20.0, 0.01)
LINE = PathPlan(SCurve(along=3.0, amplitude=0.0, climb=0.0))  # x = 3 s: ρ_0 = 3, tangent +x, starboard +y
IOTAS = {"leader": ((0.0, 0.0, 0.0),), "f1": ((0.0, -5.0, 0.0),)}


def _traj(pos: np.ndarray, s: np.ndarray) -> dict[str, np.ndarray]:
    return {"t": T, "x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2], "s": s}


def _line_run(slip: float, shift: tuple[float, float, float]) -> CoordinationStats:
    """Leader exactly on the line at s = 0.5 t; f1 with s_f = s_l − slip, at its slot + ``shift`` (m)."""
    s_l = 0.5 * T
    lead = np.stack([3.0 * s_l, np.zeros_like(T), np.zeros_like(T)], axis=1)
    slot = lead + np.array([0.0, -5.0, 0.0])
    trajs = {"leader": _traj(lead, s_l), "f1": _traj(slot + np.array(shift), s_l - slip)}
    e = coordination_samples(trajs, IOTAS, LINE, 1000, np.ones(T.size, bool))["f1"]
    return CoordinationStats.of(e)


def test_the_true_error_is_zero_when_the_follower_has_the_leaders_s() -> None:
    st = _line_run(0.0, (0.0, 0.0, 0.0))
    assert st.true_rms == st.true_p95 == st.true_max == st.true_m_max == 0.0
    assert st.along_track_max == pytest.approx(0.0, abs=1e-12)
    assert st.cross_track_max == pytest.approx(0.0, abs=1e-12)


def test_a_constant_slip_is_a_constant_error_and_its_length_is_rho_times_it() -> None:
    st = _line_run(0.2, (0.0, 0.0, 0.0))  # the offset ι enters the path, not s: desired difference 0
    assert st.true_rms == pytest.approx(0.2) and st.true_p95 == pytest.approx(0.2)
    assert st.true_max == pytest.approx(0.2)
    assert st.true_m_rms == pytest.approx(0.6) and st.true_m_max == pytest.approx(0.6)  # ρ_0 = 3
    assert true_coordination_error(np.array([1.0]), np.array([1.25]))[0] == -0.25  # ahead: e_c < 0


def test_the_slot_error_is_split_along_and_across_the_leaders_tangent() -> None:
    ahead = _line_run(0.0, (2.0, 0.0, 0.0))  # 2 m ahead of the slot (+x, the direction of travel)
    assert ahead.along_track_rms == pytest.approx(2.0) and ahead.cross_track_max == pytest.approx(0.0)
    starboard = _line_run(0.0, (0.0, 1.5, 0.7))  # 1.5 m to starboard, 0.7 m deeper (not reported)
    assert starboard.cross_track_rms == pytest.approx(1.5) and starboard.along_track_max == pytest.approx(0.0)
    s_l = 0.5 * T
    lead = np.stack([3.0 * s_l, np.zeros_like(T), np.zeros_like(T)], axis=1)
    trajs = {"leader": _traj(lead, s_l), "f1": _traj(lead + np.array([-1.0, -5.0 + 0.5, 0.0]), s_l)}
    e = coordination_samples(trajs, IOTAS, LINE, 1000, np.ones(T.size, bool))["f1"]
    assert np.allclose(e.along, -1.0) and np.allclose(e.cross, 0.5)  # behind: negative; starboard: positive


def test_on_a_circle_the_frame_turns_with_the_leaders_s() -> None:
    plan = PathPlan(Circle(radius=60.0, anchor=(0.0, 0.0, 0.0)))  # ψ_f = s, ρ = 60
    s_l = 0.04 * T
    tang = np.stack([np.cos(s_l), np.sin(s_l), np.zeros_like(T)], axis=1)
    star = np.stack([-np.sin(s_l), np.cos(s_l), np.zeros_like(T)], axis=1)
    lead = np.stack([60 * np.sin(s_l), 60 - 60 * np.cos(s_l), np.zeros_like(T)], axis=1)
    iotas = {"leader": ((0.0, 0.0, 0.0),), "f1": ((-5.0, 5.0, 0.0),)}
    f1 = lead - 5.0 * tang + 5.0 * star + 0.3 * tang - 0.4 * star
    trajs = {"leader": _traj(lead, s_l), "f1": _traj(f1, s_l - 0.01)}
    e = coordination_samples(trajs, iotas, plan, 1000, np.ones(T.size, bool))["f1"]
    assert np.allclose(e.along, 0.3) and np.allclose(e.cross, -0.4)
    assert np.allclose(e.true, 0.01) and np.allclose(e.true_m, 0.6)


def test_the_circle_is_anchored_at_the_leaders_s_at_the_first_step_after_the_switch() -> None:
    plan = PathPlan(SCurve(), switch_time=150.0)
    t = np.array([149.99, 150.0, 150.01])
    assert switch_anchor(plan, t, np.array([1.0, 2.0, 3.0]), 1000) == pytest.approx(2.1)  # s at 150.001 s
    assert switch_anchor(PathPlan(SCurve()), t, t, 1000) == 0.0


def test_airtime_per_second_is_the_messages_times_their_airtime() -> None:
    link = LinkModel(preamble_s=0.005, header_bytes=8, bitrate_bps=4800.0)
    air = 0.005 + 8 * (8 + MIN_PAYLOAD_BYTES) / 4800.0  # src 0, seq < 128: the smallest message
    assert message_airtimes_s(link, 0, 10) == pytest.approx(np.full(10, air))
    x = traffic({"leader": np.arange(10), "f1": np.arange(0)}, link, 20.0)
    assert x["leader"].msgs_per_s == 0.5 and x["leader"].airtime_per_s == pytest.approx(10 * air / 20.0)
    assert x["f1"].airtime_per_s == 0.0
    assert message_airtimes_s(LinkModel(bitrate_bps=math.inf), 1, 200).sum() == 0.0  # ideal: no airtime
    fixed = LinkModel(header_bytes=8, bitrate_bps=80.0, payload_bytes=16)  # packed payload: 24 B on air
    assert message_airtimes_s(fixed, 2, 300) == pytest.approx(np.full(300, 8 * 24 / 80.0))
