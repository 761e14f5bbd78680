"""docs/math.md §1: kinematics, dynamics signs (against Kirchhoff's equations), lumped term, RK4."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vehicle.model import (
    Disturbance,
    DisturbancePhase,
    VehicleParams,
    ground_velocity,
    lumped,
    rhs,
    rk4_step,
)

P = VehicleParams()
PP = P.packed()
NO_DIST = Disturbance([DisturbancePhase(0.0)])


def kirchhoff_accel(x: np.ndarray, tau_d: np.ndarray, p: VehicleParams) -> np.ndarray:
    """Independent formulation: Kirchhoff's equations for a diagonal-mass body, φ = p = 0.

    F = −ω × (M_lin v), M = −v × (M_lin v) − ω × (M_ang ω) − g, then v̇ = (F, M) / m_i.
    """
    th, u, v, w, q, r = x[3], x[5], x[6], x[7], x[8], x[9]
    m = np.array(p.m)
    lin = np.array([u, v, w])
    om = np.array([0.0, q, r])
    mlin = m[:3] * lin
    mang = np.array([1.0, m[3], m[4]]) * om
    force = -np.cross(om, mlin) - np.array(p.d[:3]) * lin
    moment = -np.cross(lin, mlin) - np.cross(om, mang) - np.array([0.0, p.d[3] * q, p.d[4] * r])
    moment[1] -= p.w_bg * math.sin(th)
    acc = np.array([force[0], force[1], force[2], moment[1], moment[2]]) + tau_d
    return acc / m


def test_lumped_matches_kirchhoff_on_random_states() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        x = rng.normal(size=10)
        x[3] = rng.uniform(-1.0, 1.0)
        tau_d = rng.normal(scale=10.0, size=5)
        got = np.array(lumped(tuple(map(float, x)), tuple(map(float, tau_d)), PP))
        np.testing.assert_allclose(got, kirchhoff_accel(x, tau_d, P), rtol=1e-12, atol=1e-12)


def test_restoring_moment_opposes_pitch() -> None:
    x = (0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert lumped(x, (0.0,) * 5, PP)[3] == pytest.approx(-36.26 * math.sin(0.2) / 80.0)


@pytest.mark.parametrize(
    ("theta", "psi", "vel", "expected"),
    [
        (0.0, 0.0, (1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),  # surge north
        (0.0, math.pi / 2, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),  # heading east
        (0.0, 0.0, (0.0, 1.0, 0.0), (0.0, 1.0, 0.0)),  # sway to starboard = east
        (0.3, 0.0, (1.0, 0.0, 0.0), (math.cos(0.3), 0.0, -math.sin(0.3))),  # nose up climbs (z down)
        (0.0, 0.0, (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),  # heave down
    ],
)
def test_ground_velocity_signs(theta: float, psi: float, vel: tuple, expected: tuple) -> None:
    x = (0.0, 0.0, 0.0, theta, psi, *vel, 0.0, 0.0)
    np.testing.assert_allclose(ground_velocity(x, (0.0, 0.0, 0.0)), expected, atol=1e-15)
    np.testing.assert_allclose(
        ground_velocity(x, (0.2, -0.1, 0.15)), np.add(expected, (0.2, -0.1, 0.15)), atol=1e-15
    )


def test_yaw_kinematics_divides_by_cos_theta() -> None:
    x = (0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.1, 0.2)
    d = rhs(0.0, x, (0.0, 0.0, 0.0), PP, (0.0, 0.0, 0.0), NO_DIST.program)
    assert d[3] == 0.1
    assert d[4] == pytest.approx(0.2 / math.cos(0.5))


def test_tau_enters_only_u_q_r() -> None:
    x = (0.0,) * 5 + (1.0, 0.1, 0.1, 0.05, 0.05)
    base = rhs(0.0, x, (0.0, 0.0, 0.0), PP, (0.0, 0.0, 0.0), NO_DIST.program)
    pushed = rhs(0.0, x, (215.0, 80.0, 160.0), PP, (0.0, 0.0, 0.0), NO_DIST.program)
    np.testing.assert_allclose(np.subtract(pushed, base), [0, 0, 0, 0, 0, 1.0, 0, 0, 1.0, 2.0], atol=1e-12)


def _reference_solution(x0: tuple, tau: tuple, dist: Disturbance, t_end: float) -> np.ndarray:
    sol = solve_ivp(
        lambda t, y: rhs(t, tuple(map(float, y)), tau, PP, (0.2, 0.2, 0.15), dist.program),
        (0.0, t_end),
        x0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    )
    return sol.y[:, -1]


def test_rk4_is_fourth_order() -> None:
    dist = Disturbance([DisturbancePhase(0.0, tau_u="15*sin(1.5*t)", tau_q="10*cos(1.2*t)", tau_r="3")])
    x0 = (1.0, 2.0, 0.0, 0.1, 0.3, 1.5, 0.1, -0.1, 0.05, 0.1)
    tau = (150.0, 5.0, -3.0)
    t_end = 2.0
    ref = _reference_solution(x0, tau, dist, t_end)
    errs = []
    for n in (20, 40, 80):
        x, dt = x0, t_end / n
        for k in range(n):
            g0 = lumped(x, dist(k * dt), PP)
            x = rk4_step(x, tau, dt, PP, (0.2, 0.2, 0.15), g0, dist((k + 0.5) * dt), dist((k + 1) * dt))
        errs.append(np.max(np.abs(np.array(x) - ref)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.3), (errs, orders)


def test_rk4_first_stage_is_the_given_lumped_term() -> None:
    """k1 comes from g0 = G(x, t) as given (the observer's G_meas): a different g0 moves the step."""
    dist = Disturbance([DisturbancePhase(0.0, tau_u="15*sin(0.5*t)")])
    x = (0.0, 0.0, 0.0, 0.1, 0.2, 2.0, 0.1, 0.0, 0.01, 0.02)
    g0, d_mid, d_end = lumped(x, dist(0.3), PP), dist(0.3005), dist(0.301)
    a = rk4_step(x, (10.0, 1.0, 1.0), 0.001, PP, (0.2, 0.2, 0.15), g0, d_mid, d_end)
    shifted = (g0[0] + 1.0, *g0[1:])
    b = rk4_step(x, (10.0, 1.0, 1.0), 0.001, PP, (0.2, 0.2, 0.15), shifted, d_mid, d_end)
    assert b[5] - a[5] == pytest.approx(0.001 / 6.0, rel=1e-3)  # k1 enters u with weight dt/6 (+ O(dt²))


def test_disturbance_phases_switch_at_start_times() -> None:
    d = Disturbance(
        [
            DisturbancePhase(0.0, tau_u="1"),
            DisturbancePhase(50.0, tau_u="2"),
            DisturbancePhase(100.0, tau_q="t"),
        ]
    )
    assert d(49.999)[0] == 1.0
    assert d(50.0)[0] == 2.0  # "t < 50" belongs to phase 1, t = 50 to phase 2 (docs/math.md §12.5)
    assert d(100.0) == (0.0, 0.0, 0.0, 100.0, 0.0)


def test_disturbance_expression_is_evaluated_like_python() -> None:
    d = Disturbance([DisturbancePhase(0.0, tau_u="15*sin(1.5*t)*cos(1.3*t)", tau_r="-3*cos(0.5*t) + pi")])
    t = 7.3
    assert d(t)[0] == 15 * math.sin(1.5 * t) * math.cos(1.3 * t)
    assert d(t)[4] == -3 * math.cos(0.5 * t) + math.pi


@pytest.mark.parametrize(
    "expr",
    ["__import__('os')", "t.real", "open", "[1, 2]", "sin(t, 2)", "x*2", "lambda: 1", "'a'", "1 if t else 2"],
)
def test_disturbance_rejects_anything_but_arithmetic(expr: str) -> None:
    with pytest.raises(ValueError, match="tau_u"):
        DisturbancePhase(0.0, tau_u=expr)


def test_disturbance_phases_must_increase_from_zero() -> None:
    with pytest.raises(ValueError, match="start at 0"):
        Disturbance([DisturbancePhase(1.0)])
    with pytest.raises(ValueError, match="increase"):
        Disturbance([DisturbancePhase(0.0), DisturbancePhase(5.0), DisturbancePhase(5.0)])


def test_vehicle_params_refuse_nonpositive_mass() -> None:
    with pytest.raises(ValueError, match="m_i > 0"):
        VehicleParams(m=(215.0, 0.0, 265.0, 80.0, 80.0))
