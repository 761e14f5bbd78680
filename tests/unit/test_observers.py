"""PAPER.md §4, §5: each observer converges to a known constant and a known sinusoidal G.

Test plant on all five channels: v̇ = G(t) + M⁻¹τ with τ = −M·k v (keeps v bounded); the plant is
integrated exactly enough by Euler at dt = 1 ms, and the observer gets G_meas = G(t) (§4.1).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle.observers import Fosmo, FosmoGains, Ndo, Smo

DT = 1e-3


def simulate(observer, G, t_end: float):
    v = np.zeros(5)
    st = observer.init(tuple(v.tolist()))
    ts, err = [], []
    for k in range(int(round(t_end / DT))):
        t = k * DT
        g = G(t)
        minv_tau = -2.0 * v  # M⁻¹τ
        gh = np.array(observer.estimate(st))
        ts.append(t)
        err.append(g - gh)
        st = observer.update(st, tuple(v.tolist()), tuple(g.tolist()), tuple(minv_tau.tolist()), DT)
        v = v + DT * (g + minv_tau)
    return np.array(ts), np.array(err)


CONST = np.array([0.3, -0.2, 0.1, 0.25, -0.15])


def const(t: float) -> np.ndarray:
    return CONST


def sinus(t: float) -> np.ndarray:
    return CONST * math.sin(0.5 * t) + 0.05 * math.cos(1.3 * t)


def make(name: str):
    return {"fosmo": Fosmo(FosmoGains(), DT, 31.0), "smo": Smo(), "ndo": Ndo()}[name]


@pytest.mark.parametrize("name", ["fosmo", "smo", "ndo"])
def test_converges_to_a_constant(name: str) -> None:
    t, e = simulate(make(name), const, 10.0)
    assert np.abs(e[0]).max() == pytest.approx(np.abs(CONST).max())  # starts at Ĝ = 0
    late = np.abs(e[t >= 5.0]).max()
    assert late < 2e-3, late


@pytest.mark.parametrize(("name", "tol"), [("fosmo", 0.01), ("smo", 0.01)])
def test_sliding_mode_observers_track_a_sinusoid(name: str, tol: float) -> None:
    t, e = simulate(make(name), sinus, 30.0)
    late = np.abs(e[t >= 5.0]).max()
    assert late < tol, late


def test_ndo_is_a_first_order_lag_with_the_closed_form_amplitude() -> None:
    """Ĝ̇ = L(G − Ĝ): for G = A sin ωt the error amplitude is A ω / sqrt(L² + ω²) (§5.2)."""
    L, w = 5.0, 0.5
    t, e = simulate(Ndo(gain=L), lambda t: CONST * math.sin(w * t), 30.0)
    amp = np.abs(e[t >= 15.0]).max(axis=0)
    np.testing.assert_allclose(amp, np.abs(CONST) * w / math.hypot(L, w), rtol=2e-3)


def test_fosmo_step_is_eq17_and_eq20_term_by_term() -> None:
    """One update from a state with fractional history, against eqs. 17, 20, 21 written out."""
    from vehicle.fractional import soe_step

    obs = Fosmo(FosmoGains(), DT, 2.0)
    rng = np.random.default_rng(3)
    v0 = (1.0, 0.2, -0.1, 0.05, 0.02)
    st = obs.init(v0)
    st = obs.update(st, v0, (0.3,) * 5, (0.1,) * 5, DT)  # ṽ(0) = 0: RL = Caputo, no singular term (§4)
    for _ in range(20):  # build some history
        st = obs.update(
            st,
            tuple((rng.normal(size=5) * 0.01 + 1.0).tolist()),
            tuple(rng.normal(size=5).tolist()),
            (0.1,) * 5,
            DT,
        )
    v_r, G_meas, minv_tau = rng.normal(size=5), rng.normal(size=5), rng.normal(size=5)
    nxt = obs.update(st, tuple(v_r.tolist()), tuple(G_meas.tolist()), tuple(minv_tau.tolist()), DT)
    k = obs.gains
    vt = v_r - np.array(st.v_hat)
    vtd = G_meas - np.array(st.G_hat)
    dm, dm1, _ = soe_step(obs.kernel, st.frac, vt)
    omega = k.k_s * vt + dm + vtd  # eq. 17
    sig = lambda x, p: np.abs(x) ** p * np.sign(x)  # noqa: E731
    G_dot = (
        dm1
        + k.k_s * vtd
        + np.array(st.omega_hat) * np.sign(omega)
        + k.mu1 * sig(omega, k.e1)
        + k.mu2 * sig(omega, k.e2)
        + k.mu3 * omega
    )
    np.testing.assert_allclose(nxt.G_hat, np.array(st.G_hat) + DT * G_dot, rtol=1e-13, atol=1e-15)  # eq. 20
    np.testing.assert_allclose(
        nxt.omega_hat, np.array(st.omega_hat) + DT * k.lam * np.abs(omega), rtol=1e-13
    )  # eq. 21
    np.testing.assert_allclose(
        nxt.v_hat, np.array(st.v_hat) + DT * (np.array(st.G_hat) + minv_tau), rtol=1e-13
    )


def test_update_does_not_modify_its_input_state() -> None:
    obs = Fosmo(FosmoGains(), DT, 2.0)
    st = obs.init((1.0, 0.0, 0.0, 0.0, 0.0))
    snap = (st.v_hat, st.G_hat, st.omega_hat, st.frac.Z.copy())
    for _ in range(3):
        nxt = obs.update(st, (1.1, 0.0, 0.0, 0.0, 0.0), (0.5,) * 5, (0.0,) * 5, DT)
    assert (st.v_hat, st.G_hat, st.omega_hat) == snap[:3]
    np.testing.assert_array_equal(st.frac.Z, snap[3])
    assert nxt.frac is not st.frac and nxt.G_hat != st.G_hat


def test_adaptive_gain_grows_with_the_sliding_variable() -> None:
    obs = Smo()
    st = obs.init((0.0,) * 5)
    st = obs.update(st, (0.0,) * 5, (1.0, -1.0, 0.0, 0.0, 0.0), (0.0,) * 5, DT)
    # Ω = k_s·0 + (G − Ĝ) = G; ω̂̇ = λ|Ω|
    np.testing.assert_allclose(st.omega_hat, DT * 5.0 * np.array([1.0, 1.0, 0.0, 0.0, 0.0]))
    # Ĝ̇ = k_s ṽ̇ + ω̂ sgnΩ + μ3 Ω with ω̂(0) = 0
    np.testing.assert_allclose(st.G_hat, DT * (5.0 + 0.5) * np.array([1.0, -1.0, 0.0, 0.0, 0.0]))


def test_gains_are_validated() -> None:
    with pytest.raises(ValueError, match="m must lie"):
        FosmoGains(m=0.5)  # the paper's printed "m = 0.5" is m = −0.5 (PAPER.md §4)
    with pytest.raises(ValueError, match="e1"):
        FosmoGains(e1=1.2)
    with pytest.raises(ValueError, match="gain"):
        Ndo(gain=0.0)
