"""The observers against references written from their equations (``observer_reference``).

Three kinds of check, none of which calls the project's fractional operator:

* the reference operators against the closed forms of I^{1/2} and D^{1/2} (RL);
* the project's FOSMO, SMO and NDO against the reference observers on the same inputs: a test plant,
  and the signals one observer consumed in a closed-loop run of a shortened Case 1;
* the FOSMO on a plant whose disturbance holds the estimation error G − Ĝ at a constant a: then
  ṽ = a t, D^m ṽ and D^{m+1} ṽ are known in closed form, and so is Ĝ, for any order m.

Each comparison also shows that the tolerance is far below what any single wrong term of eqs. 17,
20 or 21 (removed, or with its sign flipped) would change.
"""

from __future__ import annotations

import math

import numpy as np
import observer_reference as ref
import pytest
from scipy.special import fresnel

from vehicle.observers import Fosmo, FosmoGains, Ndo, Smo

DT = 1e-3
MUTANTS = [(term, f) for term in ref.TERMS for f in (0.0, -1.0)]


def replay(observer, v_r: np.ndarray, G_meas: np.ndarray, minv_tau: np.ndarray) -> np.ndarray:
    """Ĝ_k of a project observer fed the rows of the input arrays, one update per row."""
    st = observer.init(tuple(v_r[0].tolist()))
    out = np.empty_like(v_r)
    for k in range(len(v_r)):
        out[k] = observer.estimate(st)
        st = observer.update(
            st, tuple(v_r[k].tolist()), tuple(G_meas[k].tolist()), tuple(minv_tau[k].tolist()), DT
        )
    return out


def mutant_distance(inputs: tuple[np.ndarray, ...], target: np.ndarray, term: str, f: float) -> float:
    """max |Ĝ_ref − target| when one term of the reference is removed (f = 0) or flipped (f = −1);
    inf if that observer blows up."""
    with np.errstate(all="ignore"):
        d = np.abs(ref.fosmo(*inputs, DT, terms={term: f}) - target).max()
    return float(d) if np.isfinite(d) else math.inf


# --- the reference operators ---------------------------------------------------------------


def test_reference_operators_match_the_closed_forms() -> None:
    """I^{1/2} and RL D^{1/2} of t, t², sin t and 1 at h = 1 ms, t ∈ [1, 5], against their closed
    forms (Oldham & Spanier 1974; for sin t by Fresnel integrals).

    Tolerances are 3–5× the errors measured (in brackets): the product trapezoid is exact for
    x = t and x = 1 and second order otherwise; BDF2 of the exact-for-linear integral is second order.
    """
    n = 5001
    t = np.arange(n) * DT
    x = np.stack([t, t**2, np.sin(t), np.ones(n)], axis=1)
    op = ref.FullMemoryRL(0.5, DT, n, 4)
    got = np.array([np.concatenate(op.step(x[k])) for k in range(n)])
    S, C = fresnel(np.sqrt(2.0 * t / np.pi))  # scipy returns (S, C)
    rt = np.sqrt(np.pi)
    integral = [4 / (3 * rt) * t**1.5, 16 / (15 * rt) * t**2.5,
                math.sqrt(2) * (np.sin(t) * C - np.cos(t) * S), 2 * np.sqrt(t / np.pi)]  # fmt: skip
    with np.errstate(divide="ignore"):
        deriv = [2 * np.sqrt(t / np.pi), 8 / (3 * rt) * t**1.5,
                 math.sqrt(2) * (np.cos(t) * C + np.sin(t) * S), 1 / np.sqrt(np.pi * t)]  # fmt: skip
    late = t >= 1.0
    err = np.abs(got - np.stack(integral + deriv, axis=1))[late].max(axis=0)
    # I: t (3e-14), t² (4.2e-7), sin (1.1e-7), 1 (2e-12); D: t (9.4e-8), t² (2.8e-7), sin (3.1e-7), 1 (5.8e-9)
    tol = [1e-12, 1.5e-6, 4e-7, 1e-10, 3e-7, 1e-6, 1e-6, 3e-8]
    assert np.all(err < tol), err


def test_reference_operators_are_causal_and_start_at_zero() -> None:
    """A history that is zero up to step 100 gives zero output up to step 100 (lower terminal 0)."""
    op = ref.FullMemoryRL(0.5, DT, 300, 1)
    out = [op.step(np.array([0.0 if k < 100 else 1.0])) for k in range(300)]
    assert all(i[0] == 0.0 and d[0] == 0.0 for i, d in out[:100])
    assert out[100][0][0] > 0.0 and out[299][0][0] == pytest.approx(2 * math.sqrt(0.199 / math.pi), rel=2e-3)


# --- the test plant ------------------------------------------------------------------------


def test_plant(t_end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """v̇ = G(t) + M⁻¹τ with M⁻¹τ = −2 v (by Euler at DT) and G a sum of sinusoids: the observer's
    inputs (v_r, G_meas = G, M⁻¹τ) at every step. The plant does not depend on the estimate."""
    n = int(round(t_end / DT))
    t = np.arange(n) * DT
    amp = np.array([0.3, -0.2, 0.1, 0.25, -0.15])
    G = amp * np.sin(0.5 * t)[:, None] + 0.05 * np.cos(1.3 * t)[:, None] + 0.1 * amp
    v = np.zeros((n, 5))
    for k in range(n - 1):
        v[k + 1] = v[k] + DT * (G[k] - 2.0 * v[k])
    return v, G, -2.0 * v


test_plant.__test__ = False  # type: ignore[attr-defined]  # a helper, not a test

# On both input sets below the project's FOSMO and the reference differ by at most 1.5e-11 (measured;
# 1.8e-13 on the test plant), while the smallest change a single wrong term makes is 1.3e-3 (test
# plant, D^{m+1} removed) and 4.4e-2 (Case 1, D^m removed).
# TOL: the SOE kernel (ε = 1e-9 relative error of the kernel on [dt, horizon]) moves D^m ṽ by at most
# ε·max|ṽ|·T^ν/Γ(1+ν) ≈ 2e-9 (max|ṽ| = 0.65 in Case 1, T = 10 s), D^{m+1} by its BDF2 difference,
# and eq. 20 passes these to Ĝ with a gain of a few: 1e-8. The reference uses the same second-order
# rules as the project with the exact kernel, so no step-size error enters. (A first-order
# reference, e.g. Grünwald–Letnikov, would differ by O(dt) ≈ 1e-3 relative in D^m, more than the
# smallest |Ω_k| of a run, 2e-7 in Case 1, so its switching decisions sgn Ω would differ.)
TOL = 1e-8


def test_fosmo_matches_the_reference_on_the_test_plant() -> None:
    """The project's FOSMO reproduces eqs. 17, 19–21 on the test plant for 5 s; every single-term
    change of the reference moves its estimate over the first 2 s more than 1e5·TOL away."""
    inputs = test_plant(5.0)
    got = replay(Fosmo(FosmoGains(), DT, 5.0 + DT), *inputs)
    assert np.abs(ref.fosmo(*inputs, DT) - got).max() < TOL
    head = tuple(x[:2000] for x in inputs)
    for term, f in MUTANTS:  # smallest measured: 1.3e-3 (D^{m+1} removed), 1.6e-3 (D^m removed)
        assert mutant_distance(head, got[:2000], term, f) > 1e5 * TOL, (term, f)


def test_smo_matches_the_reference_on_the_test_plant() -> None:
    """Method 1 (the SMO) on the test plant for 5 s (measured difference 0: same arithmetic)."""
    inputs = test_plant(5.0)
    assert np.abs(ref.smo(*inputs, DT) - replay(Smo(), *inputs)).max() < TOL


def test_ndo_matches_its_closed_form_on_the_test_plant() -> None:
    """Method 2 (the NDO), Ĝ_k = Σ_{j<k} c(1 − c)^{k−1−j} G_j with c = L dt (measured 2e-16)."""
    v, G, u = test_plant(5.0)
    for gain in (5.0, 2.0):
        assert np.abs(ref.ndo(G, DT, gain) - replay(Ndo(gain=gain), v, G, u)).max() < TOL


def test_smo_takes_its_first_two_steps_by_eqs_of_method_1() -> None:
    """From Ĝ = 0, ω̂ = 0, ṽ = 0 with G = g: Ĝ_1 = dt (k_s + μ_3) g; at the second step ṽ = dt g and
    Ω = k_s dt g + g − Ĝ_1, so Ĝ_2 = Ĝ_1 + dt (k_s (g − Ĝ_1) + ω̂_1 sgnΩ + μ_3 Ω) with ω̂_1 = dt λ |g|."""
    obs, g = Smo(), np.array([1.0, -1.0, 0.0, 0.5, -2.0])
    zero = (0.0,) * 5
    st = obs.init(zero)
    st = obs.update(st, zero, tuple(g.tolist()), zero, DT)
    g1 = DT * (5.0 + 0.5) * g
    np.testing.assert_allclose(obs.estimate(st), g1, rtol=1e-14)
    st = obs.update(st, tuple((DT * g).tolist()), tuple(g.tolist()), zero, DT)  # v = dt·g, v̂ = 0
    omega = 5.0 * DT * g + g - g1
    g2 = g1 + DT * (5.0 * (g - g1) + DT * 5.0 * np.abs(g) * np.sign(omega) + 0.5 * omega)
    np.testing.assert_allclose(obs.estimate(st), g2, rtol=1e-14)


# --- a plant on which D^m and D^{m+1} contribute known amounts -----------------------------

A = np.array([0.1, -0.05, 0.2, -0.15, 0.08])  # G − Ĝ held on the five channels


def held_error_run(m: float, t_end: float) -> np.ndarray:
    """The FOSMO of order m on the plant v̇ = G + M⁻¹τ with M⁻¹τ = 0 and a disturbance that stays
    A above the estimate (G_k = Ĝ_k + A). Then ṽ̇ = A and ṽ(0) = 0, so ṽ = A t exactly (forward Euler).
    Returns Ĝ_k for k = 0..n."""
    obs = Fosmo(FosmoGains(m=m), DT, t_end + DT)
    n = int(round(t_end / DT))
    v = np.zeros(5)
    st = obs.init(tuple(v.tolist()))
    out = np.empty((n + 1, 5))
    for k in range(n):
        out[k] = obs.estimate(st)
        G = out[k] + A
        st = obs.update(st, tuple(v.tolist()), tuple(G.tolist()), (0.0,) * 5, DT)
        v = v + DT * G
    out[n] = obs.estimate(st)
    return out


def held_error_prediction(m: float, n: int, terms: dict[str, float] | None = None) -> np.ndarray:
    """Ĝ_k, k = 0..n, from the closed forms for ṽ = A t (D^α t = t^{1−α}/Γ(2−α) for either sign of α):

        D^m ṽ = A t^{1+ν}/Γ(2+ν),  D^{m+1} ṽ = A t^ν/Γ(1+ν)  (ν = −m),  ṽ̇ = A,
        Ω = k_s A t + D^m ṽ + A  (eq. 17; never 0 for t ≥ 0, so sgnΩ = sgn A),

    and eqs. 20–21 summed by forward Euler, as the observer integrates them."""
    f = dict.fromkeys(ref.TERMS, 1.0) | (terms or {})
    g, nu = ref.Gains(), -m
    t = np.arange(n)[:, None] * DT
    k_s = f["k_s"] * g.k_s
    omega = k_s * A * t + f["dm"] * A * t ** (1 + nu) / math.gamma(2 + nu) + A
    sg = np.sign(omega)
    om_hat = np.vstack([np.zeros(5), np.cumsum(DT * f["adapt"] * g.lam * np.abs(omega), axis=0)[:-1]])
    G_dot = (
        f["dm1"] * A * t**nu / math.gamma(1 + nu)
        + k_s * A
        + f["omega"] * om_hat * sg
        + f["mu1"] * g.mu1 * np.abs(omega) ** g.e1 * sg
        + f["mu2"] * g.mu2 * np.abs(omega) ** g.e2 * sg
        + f["mu3"] * g.mu3 * omega
    )
    return np.vstack([np.zeros(5), np.cumsum(DT * G_dot, axis=0)])


def held_error_tolerance(m: float) -> np.ndarray:
    """The fractional rules' error in Ĝ on this plant, per channel.

    The product trapezoid is exact for ṽ = A t, so D^m and Ω are exact (to the SOE's ε = 1e-9). The
    BDF2 derivative of the exact J = A t^{1+ν}/Γ(2+ν) starts with one backward-Euler step, off by
    ν A h^ν/Γ(2+ν); in Ĝ that is ν A h^{1+ν}/Γ(2+ν) (measured exactly this: 1.19e-5·|A| at m = −0.5,
    3.2e-5·|A| at −0.3, 3.6e-6·|A| at −0.7), and the later BDF2 steps add O(h^{1+ν}) more. Tolerance:
    3 h^{1+ν}/Γ(2+ν)·|A|, 4.3× the measured error at m = −0.7, 6× at −0.5, 10× at −0.3. A first-order
    rule would be off by O(h).
    """
    nu = -m
    return 3.0 * DT ** (1 + nu) / math.gamma(2 + nu) * np.abs(A)


@pytest.mark.parametrize("m", [-0.5, -0.3, -0.7])
def test_fosmo_estimate_is_the_closed_form_when_the_error_is_held(m: float) -> None:
    """Ĝ(t) for ṽ = A t over 1 s against its closed-form prediction, for three orders m; every
    single-term change of the prediction moves it by more than 1000× the tolerance (measured: 2600×
    at least, for m = −0.3)."""
    n = 1000
    got, want = held_error_run(m, n * DT), held_error_prediction(m, n)
    tol = held_error_tolerance(m)
    assert np.all(np.abs(got - want).max(axis=0) < tol), np.abs(got - want).max(axis=0) / tol
    for term, f in MUTANTS:
        moved = np.abs(held_error_prediction(m, n, {term: f}) - want).max(axis=0)
        assert np.all(moved > 1000 * tol), (term, f, moved / tol)


def test_the_fractional_order_changes_the_estimate_by_the_predicted_amount() -> None:
    """m = −0.3 against m = −0.5 on the held-error plant: Ĝ(1 s) differs by the closed-form amount
    (0.047, −0.023, 0.096, −0.071, 0.037 on u, v, w, q, r), which is over 1000× the tolerance."""
    n = 1000
    got = held_error_run(-0.3, n * DT)[-1] - held_error_run(-0.5, n * DT)[-1]
    want = held_error_prediction(-0.3, n)[-1] - held_error_prediction(-0.5, n)[-1]
    tol = held_error_tolerance(-0.3) + held_error_tolerance(-0.5)
    assert np.all(np.abs(got - want) < tol), (got, want)
    assert np.all(np.abs(want) > 1000 * tol)


# --- a closed-loop segment of Case 1 -------------------------------------------------------

CASE1_SEGMENT = [
    "run.duration=10",
    "run.record_rate=1000",  # every step: the inputs of every observer update
    "disturbance.1.start=6.0",  # a disturbance jump inside the segment (G_q jumps by −0.24)
]


@pytest.fixture(scope="module")
def case1_inputs(scenarios_dir):
    """Per observer: what it consumed in a closed-loop run of Case 1 (v_r = u..r, G_meas = G_u..G_r,
    M⁻¹τ from τ and the vehicle's masses) and the estimates Ĝ_k it gave (Gh_u..Gh_r)."""
    from coordinator.engines.inprocess import run_single
    from coordinator.scenario.spec import load

    sc = load(scenarios_dir / "case1.toml", CASE1_SEGMENT)
    assert sc.run.record_rate == sc.run.rate and sc.run.dt == DT
    m = sc.vehicle.m
    out = {}
    for name in ("fosmo", "smo", "ndo"):
        tr = run_single(sc, name).traj
        assert len(tr["t"]) == sc.run.steps
        v_r = np.stack([tr[c] for c in "uvwqr"], axis=1)
        G = np.stack([tr[f"G_{c}"] for c in "uvwqr"], axis=1)
        zero = np.zeros_like(tr["t"])
        u = np.stack([tr["tau_X"] / m[0], zero, zero, tr["tau_M"] / m[3], tr["tau_N"] / m[4]], axis=1)
        G_hat = np.stack([tr[f"Gh_{c}"] for c in "uvwqr"], axis=1)
        out[name] = ((v_r, G, u), G_hat)
    return out


@pytest.mark.slow
def test_fosmo_in_closed_loop_case1_matches_the_reference(case1_inputs) -> None:
    """Ĝ of the FOSMO over 10 s of Case 1 (start-up transient with |Ĝ| up to 9.4, and a disturbance
    jump) equals the reference's on the same inputs to TOL (measured 1.5e-11); every single-term
    change of the reference, over the first 3 s, moves it by more than 1e5·TOL."""
    inputs, got = case1_inputs["fosmo"]
    assert np.abs(ref.fosmo(*inputs, DT) - got).max() < TOL
    head = tuple(x[:3000] for x in inputs)
    for term, f in MUTANTS:  # smallest measured: 4.4e-2 (D^m removed, q channel), 0.11 (D^{m+1} removed)
        assert mutant_distance(head, got[:3000], term, f) > 1e5 * TOL, (term, f)


@pytest.mark.slow
def test_smo_and_ndo_in_closed_loop_case1_match_their_references(case1_inputs) -> None:
    """The same for Method 1 and Method 2 (measured differences 0 and 3e-16)."""
    inputs, got = case1_inputs["smo"]
    assert np.abs(ref.smo(*inputs, DT) - got).max() < TOL
    inputs, got = case1_inputs["ndo"]
    assert np.abs(ref.ndo(inputs[1], DT) - got).max() < TOL
    # the two are not interchangeable: the SMO's inputs through the NDO give another estimate
    assert np.abs(ref.ndo(case1_inputs["smo"][0][1], DT) - case1_inputs["smo"][1]).max() > 1e5 * TOL
