"""docs/math.md §7.2: the path estimate ŝ_l, the solution of ds/dt = U_l,d / ρ_0(s) from the last
message (``channel.estimate = "path"``; ``vehicle.formation.parameter_flow``, ``predict``).

Against closed forms: on a circle (ρ constant) it is the frozen-rate extrapolation, to the rounding
of its steps (classic RK4 is exact for a constant rate); on the S-curve over 10 s of age it is the
solution that scipy's DOP853 gives at tight tolerance, within the bound that RK4's fourth order
sets from its error at a coarse step, where the frozen rate is off by a tenth of a unit of s or
more. In the window loop: a message taking effect after 10 s of age, and one held for 10 s (carried
one step of 1 ms at a time), both land on that solution; the sender's own carried prediction is
what its receivers compute; a window boundary is exact with the estimates in the state array;
``channel.estimate = "path"`` selects it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import load
from coordinator.scenario.vehicles import member_configs
from vehicle.agent import AgentConfig
from vehicle.control import IsmcGains
from vehicle.fields import COLUMN as COL
from vehicle.formation import (
    EXTRAPOLATE,
    FLOW_STEP,
    PATH,
    FormationGains,
    PathPlan,
    parameter_flow,
    parameter_step,
    predict,
)
from vehicle.guidance import GuidanceGains
from vehicle.member import LAYOUT, OK, SEND_FIELDS, MemberConfig, frac_init, member_init, run_window
from vehicle.model import Disturbance, DisturbancePhase, VehicleParams
from vehicle.observers import Ndo
from vehicle.paths import Circle, Helix, OffsetPath, SCurve, path_geometry, path_rho
from vehicle.runtime import SampleBuffer
from vehicle.trigger import TriggerGains

RATE, U = 1000, 2.5
SCURVE = SCurve().packed()
EPS = np.finfo(float).eps
X0 = (0.0, 5.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0)


def exact(s_m: float, age: float) -> float:
    """ds/dt = U / ρ_0(s) on the S-curve, s(0) = s_m, at t = age (DOP853, rtol 1e-13)."""
    f = lambda _t, y: [U / SCurve().geometry(float(y[0])).rho]  # noqa: E731
    return float(solve_ivp(f, (0.0, age), [s_m], method="DOP853", rtol=1e-13, atol=1e-13).y[0, -1])


def rk4(s: float, age: float, n: int) -> float:
    for _ in range(n):
        s = parameter_step(SCURVE, s, U, age / n)
    return s


@pytest.mark.parametrize("path", [SCurve(), Helix(), Circle(60.0, (1.0, 2.0, 3.0), 0.5, 0.3),
                                  OffsetPath(SCurve(), (-5.0, 5.0, 1.0))])  # fmt: skip
def test_rho_is_the_geometry_rho_bit_for_bit(path) -> None:
    for s in np.linspace(-40.0, 90.0, 201):
        assert path_rho(path.packed(), float(s)) == path_geometry(path.packed(), float(s)).rho


@pytest.mark.parametrize("age", [0.0, 0.001, 0.1, 3.7, 10.0])
def test_on_a_circle_the_path_estimate_is_the_frozen_rate(age: float) -> None:
    """ρ is constant, so all four RK4 stages are the rate and each step adds h·U/R exactly but for
    rounding: the two differ by at most a few ulp of s per step (n = ⌈age / FLOW_STEP⌉ steps)."""
    circle = Circle(60.0, (0.0, 0.0, 0.0), 2.0, 0.4).packed()
    n = max(1, math.ceil(age / FLOW_STEP))
    for s_m in (0.0, 2.0, 17.3):
        path = predict(PATH, circle, s_m, age, U, math.nan, True)
        frozen = predict(EXTRAPOLATE, circle, s_m, age, U, math.nan, True)
        assert abs(path - frozen) <= 4 * n * EPS * max(1.0, abs(frozen)), (s_m, age)


@pytest.mark.parametrize("s_m", [0.0, 7.0, 15.7, 30.0])
def test_on_the_s_curve_the_path_estimate_is_the_solution_within_rk4_s_bound(s_m: float) -> None:
    """Over 10 s of age. RK4's error at step h is C h⁴ (checked: halving h from 0.5 s divides it by
    about 16), so at FLOW_STEP = 50 ms it is at most the error at 0.25 s times (50 ms / 0.25 s)⁴,
    here at most 2.2e-12, plus the rounding of its 200 steps (a few ulp each) and DOP853's own
    error. The frozen rate U/ρ_0(s_m) is off by 0.05 to 0.8."""
    ref = exact(s_m, 10.0)
    coarse, coarser = rk4(s_m, 10.0, 40) - ref, rk4(s_m, 10.0, 20) - ref
    assert 12.0 < coarser / coarse < 20.0  # fourth order
    got = parameter_flow(SCURVE, s_m, U, 10.0)
    bound = abs(coarse) * (FLOW_STEP / 0.25) ** 4 + 200 * 4 * EPS * abs(ref) + 1e-12
    assert abs(got - ref) <= bound, (got - ref, bound)
    frozen = predict(EXTRAPOLATE, SCURVE, s_m, 10.0, U, math.nan, True)
    assert abs(frozen - ref) > 1e8 * abs(got - ref) and abs(frozen - ref) > 0.04


PERIODIC = TriggerGains()


def member(estimate: str, trigger: TriggerGains = PERIODIC) -> MemberConfig:
    agent = AgentConfig(
        RATE, VehicleParams(), (0.0, 0.0, 0.0), Disturbance([DisturbancePhase(0.0)]), GuidanceGains(),
        IsmcGains(), Ndo(),
    )  # fmt: skip
    return MemberConfig(
        1, agent, PathPlan(SCurve()), ((-5.0, 5.0, 0.0),), U, FormationGains(), 100, estimate, trigger
    )


def window(cfg: MemberConfig, arrivals: list[tuple[int, float, float]], k1: int, z=None, frac=None):
    z = member_init(cfg, X0, 0.0, 0.0) if z is None else z
    frac = frac_init(cfg) if frac is None else frac
    rec, sends = SampleBuffer(k1, 1), np.empty((k1 // 100 + 1, SEND_FIELDS))
    deliveries = np.array(arrivals, dtype=np.float64).reshape(-1, 3)
    opp = np.arange(int(z[LAYOUT["k"]][0]), k1, 100, dtype=np.int64)
    opp = opp[opp % 100 == 0] if len(opp) else opp
    status, k, n = run_window(z, frac, k1, cfg.packed(), deliveries, opp, rec.rows, 0, 1, rec.tmax, sends)
    assert (status, k) == (OK, k1)
    return rec.rows, z, frac


@pytest.mark.slow
def test_the_window_estimate_after_10_s_is_the_solution() -> None:
    """s_m = 7 sent at t = 0: delivered at step 1 and carried 9 999 steps of 1 ms, or delivered at
    10 s and integrated over its age at once. Both are within 1e-10 of the solution (the rounding
    of 10⁴ RK4 steps; the truncation, C·(1 ms)⁴, is far below); the frozen rate is 0.8 off."""
    ref = exact(7.0, 10.0)
    k = 10 * RATE
    carried, _, _ = window(member("path"), [(1, 0.0, 7.0)], k + 1)
    at_once, _, _ = window(member("path"), [(k, 0.0, 7.0)], k + 1)
    frozen, _, _ = window(member("extrapolate"), [(k, 0.0, 7.0)], k + 1)
    for rows in (carried, at_once):
        assert rows[k, COL["t"]] == 10.0 and rows[k, COL["aoi"]] == 10.0
        assert abs(rows[k, COL["s_hat_l"]] - ref) < 1e-10
    assert abs(frozen[k, COL["s_hat_l"]] - ref) > 0.5
    assert abs(carried[k, COL["s_hat_l"]] - at_once[k, COL["s_hat_l"]]) < 1e-10


def test_the_sender_predicts_what_its_receivers_compute() -> None:
    """With a trigger the member carries the path estimate of its own last message; at the end of
    a window it is what a receiver gets by integrating that message over its age."""
    static = TriggerGains("static", c0=1e-4)
    _, z, _ = window(member("path", static), [], 3000)
    own_t, own_s, own_hat = (float(z[LAYOUT[n]][0]) for n in ("own_t", "own_s", "own_hat"))
    assert 0.0 < own_t < 3.0  # it has sent
    receiver = parameter_flow(SCURVE, own_s, U, 3.0 - own_t)
    assert abs(own_hat - receiver) < 1e-12


def test_a_window_boundary_is_exact_with_the_path_estimates() -> None:
    """Windows [0, 1300) and [1300, 3000) give the one window [0, 3000), bit for bit (the carried
    estimates are in the state array that checkpoints save)."""
    cfg = member("path", TriggerGains("static", c0=1e-4))
    arrivals = [(150, 0.1, 0.2), (1250, 1.2, 0.9), (2400, 2.3, 1.7)]
    whole, z_whole, _ = window(cfg, arrivals, 3000)
    _, z, frac = window(cfg, arrivals[:2], 1300)
    rows, z, _ = window(cfg, arrivals[2:], 3000, z, frac)
    assert rows[1300:].tobytes() == whole[1300:].tobytes() and z.tobytes() == z_whole.tobytes()


def test_the_scenario_key_selects_the_path_estimate() -> None:
    sc = load(resolve_scenario_path("case2"), ["channel.estimate='path'"])
    assert [cfg.packed().estimate for cfg in member_configs(sc, "fosmo")] == [PATH] * 3
    with pytest.raises(ValueError, match="estimate must be one of"):
        member("linear")
