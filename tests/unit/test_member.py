"""docs/math.md §7, §9: a formation member's window (``vehicle.member.run_window``).

The follower's estimate of the leader's parameter from the last message held (s_m, t_m):
extrapolated, ŝ_l = s_m + (U_l,d / ρ_0(s_m))·(t − t_m), or held, ŝ_l = s_m; the message takes
effect at the step it arrives; the age of information is t − t_m; a message goes out every send
period with the s and the position before the step; the state array carries a window boundary
exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle.agent import AgentConfig
from vehicle.control import IsmcGains
from vehicle.formation import FormationGains, PathPlan
from vehicle.guidance import GuidanceGains
from vehicle.member import LAYOUT, OK, SEND_FIELDS, MemberConfig, frac_init, member_init, run_window
from vehicle.model import Disturbance, DisturbancePhase, VehicleParams
from vehicle.observers import Ndo
from vehicle.paths import SCurve
from vehicle.runtime import FORMATION_FIELDS, SampleBuffer

RATE, U_LEAD = 1000, 2.5
PATH = SCurve()
X0 = (0.0, 5.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0)
COL = {name: i for i, name in enumerate(FORMATION_FIELDS)}


def member(hold: bool, send_every: int = 7) -> MemberConfig:
    agent = AgentConfig(
        RATE, VehicleParams(), (0.0, 0.0, 0.0), Disturbance([DisturbancePhase(0.0)]), GuidanceGains(),
        IsmcGains(), Ndo(),
    )  # fmt: skip
    return MemberConfig(
        1, agent, PathPlan(PATH), ((-5.0, 5.0, 0.0),), U_LEAD, FormationGains(), send_every, hold
    )


def run(cfg: MemberConfig, arrivals: list[tuple[int, float, float]], k1: int = 30):
    z, frac, rec = member_init(cfg, X0, 0.0, 0.0), frac_init(cfg), SampleBuffer(k1, 1)
    sends = np.empty((k1 // cfg.send_every + 1, SEND_FIELDS))
    deliveries = np.array(arrivals, dtype=np.float64).reshape(-1, 3)
    opp = np.arange(0, k1, cfg.send_every, dtype=np.int64)
    status, k, n = run_window(z, frac, k1, cfg.packed(), deliveries, opp, rec.rows, 0, 1, rec.tmax, sends)
    assert (status, k) == (OK, k1)
    return rec.rows, sends[:n], z


@pytest.mark.parametrize("hold", [False, True])
def test_the_leader_estimate_takes_each_message_at_its_arrival_step(hold: bool) -> None:
    rows, _, _ = run(member(hold), [(10, 0.004, 5.0), (20, 0.015, 7.0)])
    t, s_hat, aoi = rows[:, COL["t"]], rows[:, COL["s_hat_l"]], rows[:, COL["aoi"]]
    rate = lambda s: U_LEAD / PATH.geometry(s).rho  # noqa: E731  ṡ_l,nom along the nominal path
    for k in range(30):
        s_m, t_m = (0.0, 0.0) if k < 10 else (5.0, 0.004) if k < 20 else (7.0, 0.015)
        want = s_m if hold else s_m + rate(s_m) * (t[k] - t_m)
        assert s_hat[k] == pytest.approx(want, rel=1e-15, abs=1e-15), k
        assert aoi[k] == pytest.approx(t[k] - t_m, abs=1e-15), k
    s_tilde = rows[:, COL["s_tilde"]]
    np.testing.assert_array_equal(s_tilde, s_hat - rows[:, COL["s"]])  # s̃ = ŝ_l − s_f (eq. 33)


def test_messages_every_send_period_carry_s_and_position_before_the_step() -> None:
    rows, sends, _ = run(member(False, send_every=7), [])
    assert sends[:, 0].tolist() == [0, 1, 2, 3, 4]  # seq at k = 0, 7, 14, 21, 28
    for m in sends:
        k = round(m[1] * RATE)
        assert k % 7 == 0
        assert m[2] == rows[k, COL["s"]] and tuple(m[3:6]) == tuple(rows[k, COL["x"] : COL["x"] + 3])
        assert m[6] == 0.0  # periodic: never waits


def test_a_window_boundary_is_exact() -> None:
    """Two windows [0, 13) and [13, 30) give what one window [0, 30) gives, bit for bit."""
    cfg = member(False)
    whole, _, z_whole = run(cfg, [(10, 0.004, 5.0), (20, 0.015, 7.0)])
    z, frac, rec = member_init(cfg, X0, 0.0, 0.0), frac_init(cfg), SampleBuffer(30, 1)
    sends = np.empty((10, SEND_FIELDS))
    first = np.array([[10.0, 0.004, 5.0]])
    opp = np.arange(0, 30, cfg.send_every, dtype=np.int64)
    run_window(z, frac, 13, cfg.packed(), first, opp[opp < 13], rec.rows, 0, 1, rec.tmax, sends)
    assert z[LAYOUT["k"]][0] == 13 and z[LAYOUT["lead_s"]][0] == 5.0
    second = np.array([[20.0, 0.015, 7.0]])
    run_window(z, frac, 30, cfg.packed(), second, opp[opp >= 13], rec.rows, 0, 1, rec.tmax, sends)
    assert rec.rows.tobytes() == whole.tobytes() and z.tobytes() == z_whole.tobytes()
    assert math.isfinite(float(z[LAYOUT["s"]][0]))
