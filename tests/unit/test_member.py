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
from vehicle.fields import COLUMN as COL
from vehicle.fields import TAU_NAMES
from vehicle.formation import FormationGains, PathPlan
from vehicle.guidance import GuidanceGains
from vehicle.member import (
    LAYOUT,
    OK,
    SEND_FIELDS,
    SEND_POSITION,
    SEND_S,
    SEND_SEQ,
    SEND_T,
    SEND_WAITED,
    MemberConfig,
    frac_init,
    member_init,
    run_window,
)  # fmt: skip
from vehicle.model import Disturbance, DisturbancePhase, VehicleParams
from vehicle.observers import Ndo
from vehicle.paths import SCurve, path_geometry
from vehicle.runtime import SampleBuffer

RATE, U_LEAD = 1000, 2.5
PATH = SCurve()
X0 = (0.0, 5.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0)


def member(estimate: str, send_every: int = 7) -> MemberConfig:
    agent = AgentConfig(
        RATE, VehicleParams(), (0.0, 0.0, 0.0), Disturbance([DisturbancePhase(0.0)]), GuidanceGains(),
        IsmcGains(), Ndo(),
    )  # fmt: skip
    return MemberConfig(
        1, agent, PathPlan(PATH), ((-5.0, 5.0, 0.0),), U_LEAD, FormationGains(), send_every, estimate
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
    rows, _, _ = run(member("hold" if hold else "extrapolate"), [(10, 0.004, 5.0), (20, 0.015, 7.0)])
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
    rows, sends, _ = run(member("extrapolate", send_every=7), [])
    assert sends[:, SEND_SEQ].tolist() == [0, 1, 2, 3, 4]  # seq at k = 0, 7, 14, 21, 28
    for m in sends:
        k = round(m[SEND_T] * RATE)
        assert k % 7 == 0
        position = tuple(m[SEND_POSITION : SEND_POSITION + 3])
        assert m[SEND_S] == rows[k, COL["s"]] and position == tuple(rows[k, [COL["x"], COL["y"], COL["z"]]])
        assert m[SEND_WAITED] == 0.0  # periodic: never waits


def test_each_column_holds_the_field_the_table_names_it() -> None:
    """Step by step, a recorded row against the state before the step (``vehicle.fields``): t = k/rate,
    the plant state, s, the estimates α̂, β̂, Ĝ, the point of the vehicle's path at s, and |τ|
    against the window's maxima of |τ| over that one step."""
    cfg = member("extrapolate")
    z, frac, rec = member_init(cfg, X0, 0.0, 0.0), frac_init(cfg), SampleBuffer(20, 1)
    sends, none, opp = np.empty((1, SEND_FIELDS)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    names = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
    for k in range(20):
        before = z.copy()
        rec.tmax[:] = 0.0
        run_window(z, frac, k + 1, cfg.packed(), none, opp, rec.rows, 0, 1, rec.tmax, sends)
        row = {name: rec.rows[k, j] for name, j in COL.items()}
        assert row["t"] == k / RATE
        assert [row[n] for n in names] == before[LAYOUT["x"]].tolist()
        assert row["s"] == before[LAYOUT["s"]][0]
        assert (row["alpha_hat"], row["beta_hat"]) == (
            before[LAYOUT["alpha_hat"]][0],
            before[LAYOUT["beta_hat"]][0],
        )
        assert [row[f"Gh_{c}"] for c in "uvwqr"] == before[LAYOUT["G_hat"]].tolist()
        path = tuple(before[LAYOUT["path"]].tolist())
        assert (row["xf"], row["yf"], row["zf"]) == path_geometry(path, row["s"]).p
        assert [abs(row[n]) for n in TAU_NAMES] == rec.tmax.tolist()


def test_a_window_boundary_is_exact() -> None:
    """Two windows [0, 13) and [13, 30) give what one window [0, 30) gives, bit for bit."""
    cfg = member("extrapolate")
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
