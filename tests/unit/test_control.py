"""PAPER.md §6: ISMC signs (eq. 27), V̇_d by backward difference, adaptive Φ̂, closed loop."""

from __future__ import annotations

import math

import pytest

from vehicle.control import NO_LIMIT, IsmcGains, ismc, ismc_init

K = IsmcGains()
KP = K.packed()
M = (215.0, 80.0, 80.0)


def test_first_step_law_matches_eq27_with_zero_vd_dot() -> None:
    st = ismc_init()
    v, vd, gh = (2.0, 0.1, -0.2), (2.5, 0.0, 0.0), (0.3, -0.1, 0.05)
    tau, nxt, S = ismc(st, v, vd, gh, M, KP, 0.001, NO_LIMIT)
    for i in range(3):
        e = v[i] - vd[i]
        s = K.h1 * e  # ∫E(0) = 0
        assert S[i] == pytest.approx(s)
        sig = math.copysign(abs(s) ** K.gamma, s)
        expected = M[i] * (-gh[i] + 0.0 - 0.0 - (K.h2 * e + K.b1 * sig + K.b2 * s) / K.h1)
        assert tau[i] == pytest.approx(expected)
        assert nxt.int_e[i] == pytest.approx(0.001 * e)
        assert nxt.phi_hat[i] == pytest.approx(0.001 * K.h1 * K.k_phi * abs(s))


def test_below_reference_pushes_forward_above_pulls_back() -> None:
    slow, _, _ = ismc(ismc_init(), (2.0, 0.0, 0.0), (2.5, 0.0, 0.0), (0.0, 0.0, 0.0), M, KP, 0.001, NO_LIMIT)
    fast, _, _ = ismc(ismc_init(), (3.0, 0.0, 0.0), (2.5, 0.0, 0.0), (0.0, 0.0, 0.0), M, KP, 0.001, NO_LIMIT)
    assert slow[0] > 0 > fast[0]


def test_vd_dot_is_a_backward_difference() -> None:
    _, st, _ = ismc(ismc_init(), (2.5, 0.0, 0.0), (2.5, 0.0, 0.0), (0.0,) * 3, M, KP, 0.001, NO_LIMIT)
    tau, _, _ = ismc(st, (2.5, 0.0, 0.0), (2.501, 0.0, 0.0), (0.0,) * 3, M, KP, 0.001, NO_LIMIT)
    # E = −0.001: feedback terms are tiny; the feed-forward M·V̇_d = 215 · (0.001/0.001) dominates
    e = -0.001
    s = K.h1 * e
    fb = (K.h2 * e + K.b1 * math.copysign(abs(s) ** 0.5, s) + K.b2 * s) / K.h1
    phi = st.phi_hat[0]
    assert tau[0] == pytest.approx(215.0 * (1.0 - phi * -1.0 - fb))


def test_actuator_limits_clip() -> None:
    tau, _, _ = ismc(
        ismc_init(), (0.0, 0.0, 0.0), (2.5, 1.0, -1.0), (0.0,) * 3, M, KP, 0.001, (100.0, 10.0, 10.0)
    )
    assert tau == (100.0, 10.0, -10.0)


@pytest.mark.parametrize("flip", [False, True])
def test_closed_loop_surge_with_unknown_constant_disturbance(flip: bool) -> None:
    """u̇ = G + τ/m with G = −0.4 unknown to the controller (Ĝ = 0): the robust term and Φ̂ absorb it.

    With the sign of the feedback flipped (a sign error in eq. 27) the loop diverges.
    """
    dt, m, G = 0.001, 215.0, -0.4
    u, st = 0.5, ismc_init()
    for _ in range(int(20.0 / dt)):
        tau, st, S = ismc(
            st, (u, 0.0, 0.0), (2.5, 0.0, 0.0), (0.0, 0.0, 0.0), (m, 80.0, 80.0), KP, dt, NO_LIMIT
        )
        if flip:
            tau = (2 * m * (-0.0) - tau[0], tau[1], tau[2])
        u += dt * (G + tau[0] / m)
        if abs(u) > 1e3:
            break
    if flip:
        assert abs(u - 2.5) > 10.0
    else:
        assert abs(u - 2.5) < 2e-3
        assert st.phi_hat[0] > 0.0


def test_gains_are_validated() -> None:
    with pytest.raises(ValueError, match="gamma"):
        IsmcGains(gamma=1.5)
    with pytest.raises(ValueError, match="h1"):
        IsmcGains(h1=0.0)
