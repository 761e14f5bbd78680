"""docs/math.md §6: ISMC signs (eq. 27), V̇_d by backward difference, adaptive Φ̂, closed loop."""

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


def test_closed_loop_surge_with_unknown_constant_disturbance() -> None:
    """u̇ = G + τ/m with G = −0.4 unknown to the controller (Ĝ = 0): the robust term and Φ̂ absorb it."""
    dt, m, G = 0.001, 215.0, -0.4
    u, st = 0.5, ismc_init()
    for _ in range(int(20.0 / dt)):
        tau, st, S = ismc(
            st, (u, 0.0, 0.0), (2.5, 0.0, 0.0), (0.0, 0.0, 0.0), (m, 80.0, 80.0), KP, dt, NO_LIMIT
        )
        u += dt * (G + tau[0] / m)
    assert abs(u - 2.5) < 2e-3
    assert st.phi_hat[0] > 0.0


def test_sliding_variable_obeys_the_reaching_law_through_the_plant() -> None:
    """On the plant v̇ = G + τ/M with an estimate off by d = G − Ĝ, eqs. 24–27 make the sliding variable
    follow Ṡ = h_1 d − h_1 Φ̂ sgnS − b_1 sig^γ S − b_2 S (the derivative of the Lyapunov function of
    eq. 29), with Φ̂_{k+1} = Φ̂_k + dt h_1 k_Φ |S_k|. By forward Euler this holds step by step to
    rounding; a reference ramp (q channel) is cancelled by the feed-forward V̇_d from the second step
    on (at the first, V̇_d = 0 and the ramp b adds −h_1 b). A sign error in any term of eq. 27 breaks it.
    """
    dt = 0.001
    G, d = (-0.4, 0.3, 0.1), (0.05, -0.02, 0.0)  # the true G and the estimate's error
    G_hat = tuple(g - e for g, e in zip(G, d, strict=True))
    ramp = (0.0, 0.2, 0.0)  # rad/s² on q_d
    v, st = [2.0, 0.1, -0.2], ismc_init()
    S_prev, phi = None, [0.0, 0.0, 0.0]
    for k in range(3000):
        v_d = (2.5, 0.05 + ramp[1] * k * dt, 0.0)
        tau, st, S = ismc(st, tuple(v), v_d, G_hat, M, KP, dt, NO_LIMIT)
        if S_prev is not None:
            for i in range(3):
                s = S_prev[i]
                sgn = (s > 0) - (s < 0)
                law = K.h1 * d[i] - K.h1 * phi[i] * sgn - K.b1 * abs(s) ** K.gamma * sgn - K.b2 * s
                if k == 1:
                    law -= K.h1 * ramp[i]
                assert (S[i] - s) / dt == pytest.approx(law, abs=1e-8), (k, i)
                phi[i] += dt * K.h1 * K.k_phi * abs(s)
        S_prev = S
        v = [v[i] + dt * (G[i] + tau[i] / M[i]) for i in range(3)]
    assert max(abs(x) for x in S_prev) < 0.01  # and it reaches the surface


def test_gains_are_validated() -> None:
    with pytest.raises(ValueError, match="gamma"):
        IsmcGains(gamma=1.5)
    with pytest.raises(ValueError, match="h1"):
        IsmcGains(h1=0.0)
