"""Tests of the online fractional operators (vehicle/fractional.py) against docs/fractional.md §3–§9.

The recursion is driven from Python by ``fractional_driver`` and compared with the full-memory
schemes of ``fractional_reference``.

Tolerances are about 3× the error measured for the scheme (docs/fractional.md §8), on t ∈ [1, T] with
the §6 metric: pointwise relative error for t², max|error|/max|reference| for the other channels,
absolute error where the reference is identically zero. Measured values are quoted beside each
tolerance (h = 0.01 unless stated).
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest
from fractional_driver import SOEOperator, soe_init, soe_step
from fractional_reference import gl_full_memory, kernel_relative_error, trapezoid_full_memory
from scipy.integrate import quad
from scipy.special import dawsn, fresnel, gammainccinv
from scipy.special import gamma as gamma_fn

from vehicle.fractional import SOEKernel, SOEState, _f0, _f1

SQPI = math.sqrt(math.pi)
H = 0.01  # s, step of the closed-form tests
T_END = 100.0  # s, window [1, T_END]; docs/fractional.md §6 uses 300 s, the maxima sit near t = 1
CHANNELS = ("t^2", "sin", "cos", "exp(-t)", "1")


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def grid(h: float, t_end: float) -> np.ndarray:
    return np.arange(int(round(t_end / h)) + 1) * h


def run_soe(x: np.ndarray, m: float, h: float, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """(D^m x, RL D^(m+1) x) at every sample of x (N, ch), with the functional core."""
    k = SOEKernel.build(m, h, t_end)
    st = soe_init(k, x.shape[1])
    dm = np.empty_like(x)
    dm1 = np.empty_like(x)
    for n in range(x.shape[0]):
        dm[n], dm1[n], st = soe_step(k, st, x[n])
    return dm, dm1


def bdf2_rl_full_memory(x: np.ndarray, nu: float, h: float) -> np.ndarray:
    """docs/fractional.md §4.2 with the full-memory trapezoid: BDF2 of I^ν(x − x_0) + singular term."""
    t = np.arange(x.shape[0]) * h
    j = trapezoid_full_memory(x - x[0], nu, h)
    c = np.zeros_like(j)
    c[1] = (j[1] - j[0]) / h
    c[2:] = (3 * j[2:] - 4 * j[1:-1] + j[:-2]) / (2 * h)
    a = 1.0 - nu
    out = np.full_like(j, np.nan)
    out[1:] = c[1:] + x[0] * (t[1:, None] ** -a) / gamma_fn(1 - a)
    out[0] = np.where(x[0] == 0, 0.0, np.nan)
    return out


def signals(t: np.ndarray) -> np.ndarray:
    return np.stack([t**2, np.sin(t), np.cos(t), np.exp(-t), np.ones_like(t)], axis=1)


def closed_forms(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """I^{1/2}, RL D^{1/2} and Caputo D^{1/2} of ``signals`` (docs/fractional.md §7), t > 0."""
    z = np.sqrt(2 * t / np.pi)
    S, C = fresnel(z)  # scipy returns (S, C) in that order
    r2 = math.sqrt(2.0)
    sing = 1.0 / np.sqrt(np.pi * t)
    integral = np.stack(
        [
            16 / (15 * SQPI) * t**2.5,
            r2 * (np.sin(t) * C - np.cos(t) * S),
            r2 * (np.cos(t) * C + np.sin(t) * S),
            2 / SQPI * dawsn(np.sqrt(t)),
            2 * np.sqrt(t / np.pi),
        ],
        axis=1,
    )
    caputo = np.stack(
        [
            8 / (3 * SQPI) * t**1.5,
            r2 * (np.cos(t) * C + np.sin(t) * S),
            -r2 * (np.sin(t) * C - np.cos(t) * S),
            -2 / SQPI * dawsn(np.sqrt(t)),
            np.zeros_like(t),
        ],
        axis=1,
    )
    x0 = signals(np.zeros(1))[0]
    rl = caputo + x0[None, :] * sing[:, None]
    return integral, rl, caputo


def metric(value: np.ndarray, ref: np.ndarray, relative_cols: tuple[int, ...] = (0,)) -> np.ndarray:
    """docs/fractional.md §6 error per channel: pointwise relative for ``relative_cols``, else
    max|err|/max|ref|, or the absolute error where the reference is identically zero."""
    err = np.abs(value - ref)
    out = np.empty(ref.shape[1])
    for j in range(ref.shape[1]):
        scale = np.abs(ref[:, j]).max()
        if j in relative_cols:
            out[j] = np.max(err[:, j] / np.abs(ref[:, j]))
        elif scale == 0.0:
            out[j] = err[:, j].max()
        else:
            out[j] = err[:, j].max() / scale
    return out


@pytest.fixture(scope="module")
def base_run() -> dict[str, np.ndarray]:
    """One SOE run of the five test signals at h = 0.01 on [0, T_END], and the references."""
    t = grid(H, T_END)
    x = signals(t)
    dm, dm1 = run_soe(x, -0.5, H, T_END)
    with np.errstate(divide="ignore", invalid="ignore"):  # t = 0 row: 1/√(πt) is infinite
        integral, rl, caputo = closed_forms(t)
    return {"t": t, "x": x, "I": dm, "D": dm1, "I_ref": integral, "RL_ref": rl, "C_ref": caputo}


# --------------------------------------------------------------------------------------------
# §3: the SOE kernel
# --------------------------------------------------------------------------------------------


def test_worked_example_parameters() -> None:
    """docs/fractional.md §3.5 worked example: γ = 0.5, ε = 1e-9, δ = 0.001, T = 300.001."""
    k = SOEKernel.build(-0.5, 0.001, 300.001, 1e-9)
    assert k.h_u == pytest.approx(0.43171, abs=5e-6)
    assert k.u_hi == pytest.approx(9.8901, abs=5e-5)
    assert k.u_lo == pytest.approx(-19.5998, abs=5e-5)
    assert k.P == 70 and k.s.shape == k.w.shape == (70,)
    assert k.s[0] == 0.0 and np.all(np.diff(k.s) > 0)
    assert k.s[-1] == pytest.approx(2.1e4, rel=0.03)
    assert k.s[1] == pytest.approx(3.8e-9, rel=0.03)
    assert np.all(k.w > 0) and np.all((k.E > 0) & (k.E <= 1))  # §4.5: unconditionally stable


@pytest.mark.parametrize(
    ("eps", "h_u", "q_inv"), [(1e-6, 0.61863, 13.023), (1e-9, 0.43171, 19.734), (1e-12, 0.33154, 26.501)]
)
def test_step_and_upper_cut(eps: float, h_u: float, q_inv: float) -> None:
    """§3.2 h_u from the Poisson bound and §3.3 Q^{-1}(0.5, ε/3) for the three tabulated ε."""
    k = SOEKernel.build(-0.5, 0.01, 300.0, eps)
    assert k.h_u == pytest.approx(h_u, abs=5e-6)
    assert gammainccinv(0.5, eps / 3) == pytest.approx(q_inv, abs=5e-4)
    assert k.u_hi == pytest.approx(math.log(q_inv / 0.01), abs=1e-4)


P_TABLE = {  # docs/fractional.md §3.5: (δ, T) → P for ε = 1e-6, 1e-9, 1e-12
    (0.01, 300.0): (37, 64, 98),
    (0.01, 3000.0): (41, 70, 105),
    (0.001, 300.0): (41, 70, 105),
    (0.001, 3000.0): (45, 75, 112),
    (1e-4, 300.0): (45, 75, 112),
}


@pytest.mark.parametrize("delta_T", list(P_TABLE))
@pytest.mark.parametrize("i_eps", [0, 1, 2])
def test_P_table_and_kernel_error(delta_T: tuple[float, float], i_eps: int) -> None:
    """§3.5 table of P, and max relative kernel error ≤ ε on a 4000-point geometric grid of [δ, T]
    (measured 5.7e-7, 5.8e-10, 5.5e-13)."""
    eps = (1e-6, 1e-9, 1e-12)[i_eps]
    delta, t_end = delta_T
    k = SOEKernel.build(-0.5, delta, t_end, eps)
    assert P_TABLE[delta_T][i_eps] == k.P
    err = kernel_relative_error(k, np.geomspace(delta, t_end, 4000))
    assert err.max() <= eps
    assert err.max() > eps / 10  # the construction is not wastefully over-resolved


@pytest.mark.parametrize("m", [-0.9, -0.75, -0.25, -0.05])
def test_kernel_error_other_orders(m: float) -> None:
    """The bound holds for any m ∈ (−1, 0), i.e. γ = 1 + m ∈ (0, 1)."""
    k = SOEKernel.build(m, 0.001, 300.0, 1e-9)
    assert kernel_relative_error(k, np.geomspace(0.001, 300.0, 4000)).max() <= 1e-9


def test_kernel_degrades_past_horizon() -> None:
    """§3.6: past T the error grows like (τ/T)^{1+γ} (1e-8 at 10 T, 3e-7 at 100 T)."""
    k = SOEKernel.build(-0.5, 0.001, 300.0, 1e-9)
    e10, e100 = kernel_relative_error(k, np.array([3000.0, 30000.0]))
    assert 1e-9 < e10 < 3e-8
    assert 1e-7 < e100 < 1e-6


def test_rule_consistent_zero_node() -> None:
    """§3.4: the s = 0 weight is the geometric midpoint sum; the 'exact' tail integral
    e^{γ u_lo}/γ instead leaves an error ≈ 2e-6 relative, far above ε."""
    k = SOEKernel.build(-0.5, 0.001, 300.0, 1e-9)
    g = k.gamma
    w0 = k.h_u * math.exp(g * k.u_lo) / (2 * math.sinh(g * k.h_u / 2)) / gamma_fn(g)
    assert k.w[0] == pytest.approx(w0, rel=1e-14)
    w_exact_tail = k.w.copy()
    w_exact_tail[0] = math.exp(g * k.u_lo) / g / gamma_fn(g)
    bad = dataclasses.replace(k, w=w_exact_tail)
    err = kernel_relative_error(bad, np.geomspace(0.001, 300.0, 4000)).max()
    assert 5e-7 < err < 1e-5


def test_f0_f1_series_and_closed_forms() -> None:
    """§4 f0, f1 agree with quadrature across the series thresholds (no cancellation)."""
    y = np.concatenate([[0.0], np.geomspace(1e-9, 50.0, 60), [0.999e-4, 1.001e-4, 0.999e-3, 1.001e-3]])
    f0, f1 = _f0(y), _f1(y)
    for yi, a, b in zip(y, f0, f1, strict=True):
        q0 = quad(lambda p, yi=yi: math.exp(-yi * p), 0, 1, epsabs=0, epsrel=1e-13)[0]
        q1 = quad(lambda p, yi=yi: p * math.exp(-yi * p), 0, 1, epsabs=0, epsrel=1e-13)[0]
        assert a == pytest.approx(q0, rel=1e-12)
        assert b == pytest.approx(q1, rel=1e-12)


# --------------------------------------------------------------------------------------------
# §7–§8: closed forms
# --------------------------------------------------------------------------------------------


def test_integral_closed_forms(base_run: dict[str, np.ndarray]) -> None:
    """I^{1/2} by the SOE product trapezoid: ≤ 1e-4 (measured 3.1e-5 t², 8.2e-6 sin, cos, e^{-t});
    x = 1 exact (≤ 1e-8, measured 8.7e-11)."""
    mask = base_run["t"] >= 1
    e = metric(base_run["I"][mask], base_run["I_ref"][mask])
    assert np.all(e[:4] <= 1e-4), dict(zip(CHANNELS, e, strict=True))
    assert e[4] <= 1e-8


def test_rl_derivative_closed_forms(base_run: dict[str, np.ndarray]) -> None:
    """RL D^{1/2} by BDF2 + singular term: ≤ 2e-4 (measured 1.9e-5 t², 3.0e-5 sin, 2.5e-5 cos,
    7.5e-5 e^{-t}); constant ≤ 1e-7 (measured 3.2e-10)."""
    mask = base_run["t"] >= 1
    e = metric(base_run["D"][mask], base_run["RL_ref"][mask])
    assert np.all(e[:4] <= 2e-4), dict(zip(CHANNELS, e, strict=True))
    assert e[4] <= 1e-7


def test_caputo_closed_forms(base_run: dict[str, np.ndarray]) -> None:
    """Caputo D^{1/2} x = RL D^{1/2}(x − x_0): ≤ 2e-4 (measured 3.1e-5); zero for a constant."""
    t, x = base_run["t"], base_run["x"]
    _, caputo = run_soe(x - x[0], -0.5, H, T_END)
    mask = t >= 1
    e = metric(caputo[mask], base_run["C_ref"][mask])
    assert np.all(e[:4] <= 2e-4), dict(zip(CHANNELS, e, strict=True))
    assert e[4] <= 1e-12


def test_powers_t_and_sqrt_t() -> None:
    """x = t: I^{1/2} exact (trapezoid), RL D^{1/2} = 2√(t/π); x = √t: I^{1/2} = (√π/2) t,
    D^{1/2} = √π/2 (non-smooth at 0, order 1.5). Pointwise relative errors on [1, T]."""
    t = grid(H, T_END)
    x = np.stack([t, np.sqrt(t)], axis=1)
    dm, dm1 = run_soe(x, -0.5, H, T_END)
    mask = t >= 1
    tm = t[mask]
    i_ref = np.stack([4 / (3 * SQPI) * tm**1.5, SQPI / 2 * tm], axis=1)
    d_ref = np.stack([2 * np.sqrt(tm / np.pi), np.full_like(tm, SQPI / 2)], axis=1)
    ei = metric(dm[mask], i_ref, relative_cols=(0, 1))
    ed = metric(dm1[mask], d_ref, relative_cols=(0, 1))
    assert ei[0] <= 1e-8  # exact for x = t (measured 4.2e-11)
    assert ei[1] <= 4e-4  # measured 1.3e-4
    assert ed[0] <= 3e-5  # BDF2 of the exact t^{3/2}/Γ(5/2): not exact, measured 8.4e-6
    assert ed[1] <= 2e-4  # measured 6.6e-5


def test_closed_forms_fine_step() -> None:
    """h = 0.001 on [1, 20]: I ≤ 1e-6 (measured 3.1e-7), RL D ≤ 2e-6 (measured 7.4e-7),
    constants ≤ 1e-8 / 1e-7."""
    h, t_end = 0.001, 20.0
    t = grid(h, t_end)
    dm, dm1 = run_soe(signals(t), -0.5, h, t_end)
    mask = t >= 1
    integral, rl, _ = closed_forms(t[mask])
    ei, ed = metric(dm[mask], integral), metric(dm1[mask], rl)
    assert np.all(ei[:4] <= 1e-6) and ei[4] <= 1e-8, ei
    assert np.all(ed[:4] <= 2e-6) and ed[4] <= 1e-7, ed


# measured max relative errors on [1, 100] for t^k, k = 0, 1, 2, 1/2 (I; RL D):
#   m = −0.25: I 4.5e-11, 1.7e-11, 2.0e-5, 6.1e-5;  D 6.8e-10, 6.3e-6, 7.9e-6, 5.1e-5
#   m = −0.75: I 1.2e-10, 7.3e-11, 4.0e-5, 2.1e-4;  D 5.7e-10, 6.3e-6, 3.3e-5, 4.8e-5
@pytest.mark.parametrize(
    ("m", "tol_i", "tol_d"),
    [
        (-0.25, (1e-8, 1e-8, 6e-5, 2e-4), (1e-8, 2e-5, 3e-5, 2e-4)),
        (-0.75, (1e-8, 1e-8, 1.2e-4, 7e-4), (1e-8, 2e-5, 1e-4, 2e-4)),
    ],
)
def test_general_order_powers(m: float, tol_i: tuple[float, ...], tol_d: tuple[float, ...]) -> None:
    """D^α t^k = Γ(k+1)/Γ(k+1−α) t^{k−α} (§7) for α = m (integral) and α = m + 1 (derivative)."""
    ks = (0.0, 1.0, 2.0, 0.5)
    t = grid(H, T_END)
    dm, dm1 = run_soe(np.stack([t**k for k in ks], axis=1), m, H, T_END)
    mask = t >= 1
    tm = t[mask]
    for alpha, out, tols in ((m, dm, tol_i), (m + 1, dm1, tol_d)):
        ref = np.stack([gamma_fn(k + 1) / gamma_fn(k + 1 - alpha) * tm ** (k - alpha) for k in ks], axis=1)
        e = metric(out[mask], ref, relative_cols=(0, 1, 2, 3))
        assert np.all(e <= np.array(tols)), (alpha, e)


# --------------------------------------------------------------------------------------------
# §4.1: the product trapezoid, and the SOE against the same scheme with the exact kernel
# --------------------------------------------------------------------------------------------


def test_trapezoid_full_memory_exact_for_1_and_t() -> None:
    """The Diethelm–Ford–Freed rule is exact for x = 1 and x = t (rounding only), at any order."""
    t = grid(H, T_END)
    for nu in (0.5, 0.3, 0.8):
        x = np.stack([np.ones_like(t), t], axis=1)
        out = trapezoid_full_memory(x, nu, H)
        ref = np.stack([t**nu / gamma_fn(nu + 1), t ** (nu + 1) / gamma_fn(nu + 2)], axis=1)
        assert out[0, 0] == 0.0 and out[0, 1] == 0.0
        assert np.max(np.abs(out[1:] - ref[1:]) / ref[1:]) <= 1e-12


def test_soe_equals_full_memory_same_scheme(base_run: dict[str, np.ndarray]) -> None:
    """§4.1/§4.2: the online SOE equals the same scheme with the exact kernel to ≤ 1e-8
    (measured ≤ 2.6e-10 for I); the kernel compression adds nothing visible."""
    x = base_run["x"]
    ref_i = trapezoid_full_memory(x, 0.5, H)
    ref_d = bdf2_rl_full_memory(x, 0.5, H)
    ei = np.abs(base_run["I"] - ref_i).max(axis=0) / np.abs(ref_i).max(axis=0)
    ed = np.abs(base_run["D"][1:] - ref_d[1:]).max(axis=0) / np.abs(ref_d[1:]).max(axis=0)
    assert np.all(ei <= 1e-8), ei
    assert np.all(ed <= 1e-8), ed


def test_soe_equals_full_memory_other_order() -> None:
    """Same comparison for m = −0.3 (ν = 0.3, a = 0.7) on a shorter run."""
    t = grid(H, 20.0)
    x = signals(t)
    dm, dm1 = run_soe(x, -0.3, H, 20.0)
    ref_i = trapezoid_full_memory(x, 0.3, H)
    ref_d = bdf2_rl_full_memory(x, 0.3, H)
    assert np.all(np.abs(dm - ref_i).max(axis=0) / np.abs(ref_i).max(axis=0) <= 1e-8)
    assert np.all(np.abs(dm1[1:] - ref_d[1:]).max(axis=0) / np.abs(ref_d[1:]).max(axis=0) <= 1e-8)


# --------------------------------------------------------------------------------------------
# §5: Grünwald–Letnikov cross-check
# --------------------------------------------------------------------------------------------


def test_soe_agrees_with_gl_within_its_first_order_error(base_run: dict[str, np.ndarray]) -> None:
    """SOE and full-memory GL agree to within GL's error: 2e-2 at h = 0.01 (§8; measured 7.1e-3)."""
    mask = base_run["t"] >= 1
    x = base_run["x"]
    for order, soe in ((-0.5, base_run["I"]), (0.5, base_run["D"])):
        gl = gl_full_memory(x, order, H)
        e = np.abs(soe - gl)[mask].max(axis=0) / np.abs(gl[mask]).max(axis=0)
        assert np.all(e <= 2e-2), (order, e)
        assert np.all(e[:4] >= 1e-5)  # GL is first order: the two schemes are visibly different


def test_gl_reference_closed_forms(base_run: dict[str, np.ndarray]) -> None:
    """GL against the closed forms: ≤ 2e-2 (measured 6.3e-3 for I, 7.2e-3 for RL); 1-D input."""
    mask = base_run["t"] >= 1
    x = base_run["x"]
    assert np.all(metric(gl_full_memory(x, -0.5, H)[mask], base_run["I_ref"][mask]) <= 2e-2)
    assert np.all(metric(gl_full_memory(x, 0.5, H)[mask], base_run["RL_ref"][mask]) <= 2e-2)
    one_d = gl_full_memory(x[:, 1], 0.5, H)
    assert one_d.shape == (x.shape[0],)
    np.testing.assert_array_equal(one_d, gl_full_memory(x[:, 1:2], 0.5, H)[:, 0])


# --------------------------------------------------------------------------------------------
# §9: convergence orders
# --------------------------------------------------------------------------------------------

CONV_STEPS = [0.04 / 2**i for i in range(6)]  # 0.04 … 0.00125
CONV_T = 20.0


@pytest.fixture(scope="module")
def convergence() -> dict[str, dict[float, np.ndarray]]:
    """Errors (max over the common grid of h = 0.04, per channel) for x = t², sin, cos, e^{−t}, √t
    at six steps; keyed by scheme, then by the window start."""
    out: dict[str, dict[float, list[np.ndarray]]] = {
        s: {1.0: [], 0.1: []} for s in ("trap", "bdf2", "gl_int", "gl_der")
    }
    for h in CONV_STEPS:
        t = grid(h, CONV_T)
        x = np.stack([t**2, np.sin(t), np.cos(t), np.exp(-t), np.sqrt(t)], axis=1)
        dm, dm1 = run_soe(x, -0.5, h, CONV_T)
        stride = int(round(CONV_STEPS[0] / h))
        tc = t[::stride]
        z = np.sqrt(2 * tc / np.pi)
        S, C = fresnel(z)
        r2 = math.sqrt(2.0)
        with np.errstate(divide="ignore"):
            sing = 1 / np.sqrt(np.pi * tc)
            i_ref = np.stack(
                [
                    16 / (15 * SQPI) * tc**2.5,
                    r2 * (np.sin(tc) * C - np.cos(tc) * S),
                    r2 * (np.cos(tc) * C + np.sin(tc) * S),
                    2 / SQPI * dawsn(np.sqrt(tc)),
                    SQPI / 2 * tc,
                ],
                axis=1,
            )
            d_ref = np.stack(
                [
                    8 / (3 * SQPI) * tc**1.5,
                    r2 * (np.cos(tc) * C + np.sin(tc) * S),
                    -r2 * (np.sin(tc) * C - np.cos(tc) * S) + sing,
                    -2 / SQPI * dawsn(np.sqrt(tc)) + sing,
                    np.full_like(tc, SQPI / 2),
                ],
                axis=1,
            )
        values = {
            "trap": (dm[::stride], i_ref),
            "bdf2": (dm1[::stride], d_ref),
            "gl_int": (gl_full_memory(x, -0.5, h)[::stride], i_ref),
            "gl_der": (gl_full_memory(x, 0.5, h)[::stride], d_ref),
        }
        for scheme, (val, ref) in values.items():
            for t0 in (1.0, 0.1):
                w = tc >= t0 - 1e-12
                out[scheme][t0].append(np.abs(val[w] - ref[w]).max(axis=0))
    return {s: {t0: np.array(v) for t0, v in d.items()} for s, d in out.items()}


def observed_orders(errors: np.ndarray) -> np.ndarray:
    """log2(e(h)/e(h/2)) for consecutive levels: shape (levels − 1, channels)."""
    return np.log2(errors[:-1] / errors[1:])


# expected orders per channel (t², sin, cos, e^{−t}, √t), docs/fractional.md §9
EXPECTED = {
    "trap": (2.0, 2.0, 2.0, 2.0, 1.5),
    "bdf2": (2.0, 2.0, 2.0, 2.0, 1.5),
    "gl_int": (1.0, 1.0, 1.0, 1.0, 1.0),  # √t: 0.95–0.99 (measured 0.990–0.997)
    "gl_der": (1.0, 1.0, 1.0, 1.0, 1.5),
}


@pytest.mark.parametrize("scheme", list(EXPECTED))
def test_convergence_order(convergence: dict[str, dict[float, np.ndarray]], scheme: str) -> None:
    """Window [1, 20], h = 0.04 → 0.00125: every observed order within ±0.1 of the expected one
    (measured: trapezoid 1.98–2.00, √t 1.50; BDF2 2.00–2.05, √t 1.50; GL 0.99–1.00, √t D 1.50)."""
    orders = observed_orders(convergence[scheme][1.0])
    assert np.all(np.abs(orders - np.array(EXPECTED[scheme])) <= 0.1), orders


@pytest.mark.parametrize("scheme", list(EXPECTED))
def test_convergence_order_from_start_up(
    convergence: dict[str, dict[float, np.ndarray]], scheme: str
) -> None:
    """Window [0.1, 20]: the start-up lowers the order at coarse h (BDF2 on √t: 0.64 between
    0.04 and 0.02), and the asymptotic order is reached at the three finest levels."""
    orders = observed_orders(convergence[scheme][0.1])
    assert np.all(np.abs(orders[-3:] - np.array(EXPECTED[scheme])) <= 0.1), orders
    if scheme == "bdf2":
        assert orders[0, 4] < 1.0  # the coarse-level start-up defect is real and detected


# --------------------------------------------------------------------------------------------
# §7 property tests
# --------------------------------------------------------------------------------------------


def test_linearity(base_run: dict[str, np.ndarray]) -> None:
    """D^m and D^(m+1) are linear in x (including the x_0 singular term)."""
    x = base_run["x"][:3000]
    y = np.roll(x, 1, axis=1) + 0.3
    i_x, d_x = base_run["I"][:3000], base_run["D"][:3000]
    i_y, d_y = run_soe(y, -0.5, H, T_END)
    i_c, d_c = run_soe(2.0 * x - 3.0 * y, -0.5, H, T_END)
    np.testing.assert_allclose(i_c, 2.0 * i_x - 3.0 * i_y, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(d_c[1:], 2.0 * d_x[1:] - 3.0 * d_y[1:], rtol=1e-10, atol=1e-10)


def test_semigroup_and_inverse(base_run: dict[str, np.ndarray]) -> None:
    """I^{1/2} I^{1/2} x = ∫_0^t x and D^{1/2} I^{1/2} x = x on [1, T]. The second pass sees the
    non-smooth input I^{1/2} x ~ √t near 0: semigroup ≤ 5e-4 (measured 1.5e-4),
    inverse ≤ 5e-4 (measured 1.6e-4)."""
    t, x = base_run["t"], base_run["x"]
    i2, d2 = run_soe(base_run["I"], -0.5, H, T_END)
    integral = np.stack([t**3 / 3, 1 - np.cos(t), np.sin(t), 1 - np.exp(-t), t], axis=1)
    mask = t >= 1
    e_semi = metric(i2[mask], integral[mask], relative_cols=())
    e_inv = metric(d2[mask], x[mask], relative_cols=())
    assert np.all(e_semi <= 5e-4), e_semi
    assert np.all(e_inv <= 5e-4), e_inv


def test_rl_minus_caputo_is_singular_term(base_run: dict[str, np.ndarray]) -> None:
    """RL D^{1/2} x − Caputo D^{1/2} x = x_0 t^{−1/2}/√π (§2), to ≤ 1e-7 relative (constants of §8)."""
    t, x = base_run["t"], base_run["x"]
    _, caputo = run_soe(x - x[0], -0.5, H, T_END)
    diff = base_run["D"][1:] - caputo[1:]
    expected = x[0][None, :] / np.sqrt(np.pi * t[1:, None])
    scale = np.abs(expected).max(axis=0)
    err = np.abs(diff - expected).max(axis=0)
    assert np.all(err <= 1e-7 * np.maximum(scale, 1.0)), err
    assert np.all(expected[:, 0] == 0.0) and np.all(diff[:, 0] == 0.0)  # x_0 = 0: RL = Caputo


# --------------------------------------------------------------------------------------------
# §4.4 start-up, purity, object API
# --------------------------------------------------------------------------------------------


def test_first_steps() -> None:
    """n = 0: (0, 0) where x_0 = 0 and (0, NaN) where x_0 ≠ 0; n = 1: local terms only."""
    k = SOEKernel.build(-0.5, 0.01, 10.0)
    st = soe_init(k, 2)
    dm, dm1, st = soe_step(k, st, np.array([0.0, 2.0]))
    np.testing.assert_array_equal(dm, [0.0, 0.0])
    assert dm1[0] == 0.0 and np.isnan(dm1[1])
    dm, dm1, st = soe_step(k, st, np.array([1.0, 2.0]))
    h, nu = 0.01, 0.5
    b = h**nu / gamma_fn(nu + 2)
    np.testing.assert_allclose(dm, [b * 1.0, b * (nu * 2.0 + 2.0)], rtol=1e-15)
    # x = 2 constant: backward Euler of J = 0 is 0, RL = 2 h^{-1/2}/Γ(1/2) exactly
    assert dm1[1] == pytest.approx(2.0 / math.sqrt(math.pi * h), rel=1e-13)
    assert dm1[0] == pytest.approx(b / h, rel=1e-14)  # backward Euler of J_1 = b·x_1


def test_zero_start_gives_zero_outputs() -> None:
    """x ≡ 0 gives exactly zero outputs at every step (no spurious start-up term)."""
    op = SOEOperator(-0.5, 0.01, 10.0)
    for _ in range(5):
        dm, dm1 = op.step(np.zeros(5))
        np.testing.assert_array_equal(dm, 0.0)
        np.testing.assert_array_equal(dm1, 0.0)


def test_step_does_not_mutate_state() -> None:
    """The functional core is pure: input state unchanged, replay gives identical results."""
    k = SOEKernel.build(-0.5, 0.01, 10.0)
    st = soe_init(k, 3)
    rng = np.random.default_rng(7)
    for n in range(6):  # covers the n = 0, n = 1 and general branches
        x = rng.normal(size=3)
        z_before, x0_before, n_before = st.Z.copy(), st.x0.copy(), st.n
        a1, b1, st1 = soe_step(k, st, x)
        a2, b2, st2 = soe_step(k, st, x)
        assert st.n == n_before == n and st1.n == n + 1
        np.testing.assert_array_equal(st.Z, z_before)
        np.testing.assert_array_equal(st.x0, x0_before)
        np.testing.assert_array_equal(a1, a2)
        np.testing.assert_array_equal(b1, b2)
        np.testing.assert_array_equal(st1.Z, st2.Z)
        assert st1 is not st and st1.Z is not st.Z
        a1 += 1.0  # outputs are fresh arrays: changing them leaves the new state alone
        np.testing.assert_array_equal(st1.Z, st2.Z)
        st = st1
    with pytest.raises(ValueError):
        st.Z[0, 0] = 1.0  # read-only memory
    with pytest.raises(dataclasses.FrozenInstanceError):
        st.n = 0  # type: ignore[misc]


def test_state_views_and_constant_size() -> None:
    """State accessors of §4.5 and a memory size independent of the run length."""
    k = SOEKernel.build(-0.5, 0.01, 100.0)
    st = soe_init(k, 5)
    xs = signals(grid(0.01, 20.0))
    sizes = set()
    dm = np.zeros(5)
    for n, x in enumerate(xs):
        dm, _, st = soe_step(k, st, x)
        if n in (10, 2000):
            sizes.add(st.Z.nbytes)
    assert sizes == {5 * (k.P + 6) * 8}
    assert isinstance(st, SOEState) and st.channels == 5 and st.H.shape == (5, k.P)
    np.testing.assert_array_equal(st.x_prev1, xs[-1])
    np.testing.assert_array_equal(st.x_prev2, xs[-2])
    np.testing.assert_array_equal(st.I_prev1, dm)
    np.testing.assert_array_equal(st.x0, xs[0])


def test_operator_matches_functional_core(base_run: dict[str, np.ndarray]) -> None:
    """SOEOperator wraps soe_step bit for bit; the first call is t = 0."""
    op = SOEOperator(m=-0.5, dt=H, horizon=T_END)
    assert op.integral_order == 0.5 and op.derivative_order == 0.5 and op.t == 0.0
    for n in range(200):
        dm, dm1 = op.step(base_run["x"][n])
        np.testing.assert_array_equal(dm, base_run["I"][n])
        np.testing.assert_array_equal(dm1, base_run["D"][n])
    assert op.n == 200 and op.t == pytest.approx(2.0)
    op.reset()
    assert op.n == 0
    dm, dm1 = op.step([1.0, 2.0])  # channel count taken from the first sample after a reset
    assert dm.shape == (2,) and np.all(np.isnan(dm1))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"m": 0.5}, "m"),
        ({"m": 0.0}, "m"),
        ({"m": -1.0}, "m"),
        ({"m": -1.5}, "m"),
        ({"m": float("nan")}, "m"),
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.01}, "dt"),
        ({"dt": float("inf")}, "dt"),
        ({"horizon": 0.005}, "horizon"),
        ({"horizon": float("inf")}, "horizon"),
        ({"eps": 0.0}, "eps"),
        ({"eps": 1.0}, "eps"),
        ({"eps": -1e-9}, "eps"),
    ],
)
def test_bad_arguments(kwargs: dict[str, float], name: str) -> None:
    """A bad argument raises ValueError naming it, from the kernel builder and the operator."""
    args: dict[str, float] = {"m": -0.5, "dt": 0.01, "horizon": 10.0, "eps": 1e-9} | kwargs
    with pytest.raises(ValueError, match=rf"^{name} must"):
        SOEKernel.build(**args)
    with pytest.raises(ValueError, match=rf"^{name} must"):
        SOEOperator(args["m"], args["dt"], args["horizon"], args["eps"])


def test_bad_shapes() -> None:
    """Channel count is checked in soe_init and soe_step."""
    k = SOEKernel.build(-0.5, 0.01, 10.0)
    with pytest.raises(ValueError, match="channels"):
        soe_init(k, 0)
    st = soe_init(k, 3)
    with pytest.raises(ValueError, match="shape"):
        soe_step(k, st, np.zeros(4))
    with pytest.raises(ValueError, match="1-D"):
        SOEOperator(-0.5, 0.01, 10.0).step(np.zeros((2, 2)))


def test_no_transport_imports() -> None:
    """The numerics import neither zenoh nor msgpack (docs/design.md §2); fresh interpreter."""
    code = "import sys, vehicle.fractional; print(sorted({'zenoh', 'msgpack'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
