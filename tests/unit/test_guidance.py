"""docs/math.md §2.3–§3.4: path-frame error, its exact dynamics, ILOS signs, analytic nav-angle rates."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle.guidance import GuidanceGains, ilos
from vehicle.model import ground_velocity
from vehicle.paths import Helix, SCurve, geometry_from_derivatives

K = GuidanceGains()
KP = K.packed()
STILL = (0.0, 0.0, 0.0)
LEVEL_NORTH = geometry_from_derivatives((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def state(p=(0.0, 0.0, 0.0), theta=0.0, psi=0.0, vel=(2.0, 0.0, 0.0, 0.0, 0.0)):
    return (*p, theta, psi, *vel)


def test_error_is_expressed_in_the_path_frame() -> None:
    out = ilos(state(p=(3.0, 2.0, 1.0)), LEVEL_NORTH, 0.0, 0.0, STILL, KP)
    assert out.e == pytest.approx((3.0, 2.0, 1.0))  # ahead, starboard, below
    heading_east = geometry_from_derivatives((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 0.0))
    out = ilos(state(p=(0.0, 3.0, 0.0)), heading_east, 0.0, 0.0, STILL, KP)
    assert out.e == pytest.approx((3.0, 0.0, 0.0), abs=1e-15)


def test_nav_angles_steer_back_to_the_path() -> None:
    starboard = ilos(state(p=(0.0, 2.0, 0.0)), LEVEL_NORTH, 0.0, 0.0, STILL, KP)
    assert starboard.psi_nav < 0.0  # right of the path: turn to port
    assert starboard.psi_nav == pytest.approx(-math.atan(2.0 / 5.0))
    below = ilos(state(p=(0.0, 0.0, 2.0)), LEVEL_NORTH, 0.0, 0.0, STILL, KP)
    assert below.theta_nav > 0.0  # below the path (z down): nose up
    assert below.theta_nav == pytest.approx(math.atan(2.0 / 5.0))


def test_adaptive_angle_signs_of_eq12() -> None:
    below = ilos(state(p=(0.0, 0.0, 2.0)), LEVEL_NORTH, 0.0, 0.0, STILL, KP)
    assert below.alpha_dot == pytest.approx(-0.09 * 5.0 * 2.0 / math.sqrt(25.0 + 4.0))  # minus: §3.3, §12.4
    starboard = ilos(state(p=(0.0, 2.0, 0.0)), LEVEL_NORTH, 0.0, 0.0, STILL, KP)
    assert starboard.beta_dot == pytest.approx(0.02 * 5.0 * 2.0 / math.sqrt(25.0 + 4.0))
    # the estimates enter the nav angles with the signs of eq. 8
    with_alpha = ilos(state(), LEVEL_NORTH, 0.1, 0.0, STILL, KP)
    with_beta = ilos(state(), LEVEL_NORTH, 0.0, 0.1, STILL, KP)
    assert with_alpha.theta_nav == pytest.approx(-math.atan(0.1))
    assert with_beta.psi_nav == pytest.approx(-math.atan(0.1))


def test_reference_point_speed_and_s_dot() -> None:
    out = ilos(state(p=(1.0, 0.0, 0.0)), LEVEL_NORTH, 0.0, 0.0, STILL, KP)
    assert out.u_f == pytest.approx(2.0 + 5.0 * 1.0)  # t^T ṗ + k1 x_e (eq. 10)
    g = Helix().geometry(2.0)
    out = ilos(state(p=g.p, psi=g.psi, theta=g.theta), g, 0.0, 0.0, STILL, KP)
    assert out.s_dot == pytest.approx(out.u_f / math.sqrt(20.5))  # ṡ = u_f/ρ (§2.5)
    literal = ilos(
        state(p=(1.0, 0.0, 0.0)),
        LEVEL_NORTH,
        0.0,
        0.0,
        (0.3, 0.0, 0.0),
        GuidanceGains(u_f_mode="literal").packed(),
    )
    assert literal.u_f == pytest.approx(2.0 + 5.0)  # U cψ_e cθ_e ignores the current


def _advance(x, s, a, b, out, dt, current):
    """Move position, s, α̂, β̂ along their rates (attitude, velocity held): what e and nav angles see."""
    pd = ground_velocity(x, current)
    x2 = (x[0] + dt * pd[0], x[1] + dt * pd[1], x[2] + dt * pd[2], *x[3:])
    return x2, s + dt * out.s_dot, a + dt * out.alpha_dot, b + dt * out.beta_dot


@pytest.mark.parametrize("path", [Helix(), SCurve()], ids=["helix", "scurve"])
def test_exact_error_dynamics_and_nav_rates_match_finite_differences(path) -> None:
    """ė of §2.4 (exact form) and θ̇_nav, ψ̇_nav of §3.4 against central differences in time."""
    current = (0.2, 0.2, 0.15)
    s0 = 7.0
    g = path.geometry(s0)
    x = (g.p[0] + 1.5, g.p[1] - 2.0, g.p[2] + 0.7, 0.05, g.psi + 0.3, 2.3, 0.1, -0.05, 0.0, 0.0)
    a, b = 0.02, -0.1
    out = ilos(x, g, a, b, current, KP)
    h = 1e-6
    xp, sp, ap, bp = _advance(x, s0, a, b, out, h, current)
    xm, sm, am, bm = _advance(x, s0, a, b, out, -h, current)
    op = ilos(xp, path.geometry(sp), ap, bp, current, KP)
    om = ilos(xm, path.geometry(sm), am, bm, current, KP)
    np.testing.assert_allclose(out.e_dot, (np.subtract(op.e, om.e)) / (2 * h), rtol=1e-5, atol=1e-6)
    # θ_nav, ψ_nav rates hold to first order (α̂̇, β̂̇ vary along the motion only at second order)
    assert (op.theta_nav - om.theta_nav) / (2 * h) == pytest.approx(
        out.q_d + K.k_theta * (x[3] - out.theta_nav), abs=1e-5
    )
    r_from_fd = (op.psi_nav - om.psi_nav) / (2 * h)
    psi_err = math.remainder(x[4] - out.psi_nav, 2 * math.pi)
    assert r_from_fd == pytest.approx(out.r_d / math.cos(x[3]) + K.k_psi * psi_err, abs=1e-5)


def test_rate_laws_give_exponential_angle_errors() -> None:
    """q_d = −k_θ θ̃ + θ̇_nav, r_d = cθ(−k_ψ ψ̃ + ψ̇_nav): on the path with no motion of the nav angles."""
    out = ilos(
        state(theta=0.1, psi=-0.2, vel=(1e-12, 0, 0, 0, 0)),
        LEVEL_NORTH,
        0.0,
        0.0,
        STILL,
        GuidanceGains(k1=1e-9).packed(),
    )
    assert out.q_d == pytest.approx(-12.0 * 0.1, rel=1e-6)
    assert out.r_d == pytest.approx(math.cos(0.1) * 5.0 * 0.2, rel=1e-6)


def test_gains_are_validated() -> None:
    with pytest.raises(ValueError, match="k_alpha"):
        GuidanceGains(k_alpha=-0.09)
    with pytest.raises(ValueError, match="u_f_mode"):
        GuidanceGains(u_f_mode="fast")  # type: ignore[arg-type]
