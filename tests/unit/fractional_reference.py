"""Full-memory references for the online fractional operators of ``vehicle.fractional``.

O(N²) schemes that ``test_fractional.py`` compares the SOE recursion with (docs/fractional.md §4.1,
§5, §8): the relative error of the SOE kernel itself (:func:`kernel_relative_error`), the
Grünwald–Letnikov operator (:func:`gl_full_memory`) and the product trapezoid with the exact kernel
(:func:`trapezoid_full_memory`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.special

from vehicle.fractional import FloatArray, SOEKernel

__all__ = ["gl_full_memory", "kernel_relative_error", "trapezoid_full_memory"]


def kernel_relative_error(kernel: SOEKernel, tau: npt.ArrayLike) -> FloatArray:
    """Relative error |Σ_j w_j e^{−s_j τ}·τ^γ − 1| of the SOE at lags τ (docs/fractional.md §3, §8).

    Parameters
    ----------
    kernel : SOEKernel
    tau : array_like
        Lags τ > 0 (s). The bound ``kernel.eps`` holds on [kernel.dt, kernel.horizon].

    Returns
    -------
    ndarray
        Relative error at each τ (same shape as ``tau``).
    """
    t = np.asarray(tau, dtype=np.float64)
    flat = t.reshape(-1)
    approx = np.exp(-np.multiply.outer(flat, kernel.s)) @ kernel.w
    err = np.abs(approx * flat**kernel.gamma - 1.0)
    return err.reshape(t.shape)


def _as_2d(x: npt.ArrayLike) -> tuple[FloatArray, bool]:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        return a[:, None], True
    if a.ndim != 2:
        raise ValueError(f"x must have shape (N,) or (N, channels), got {a.shape}")
    return a, False


def _causal_convolve(c: FloatArray, x: FloatArray) -> FloatArray:
    """y_n = Σ_{k=0}^{n} c_k x_{n−k} per column of x (N, ch), exact direct sums (np.convolve)."""
    n = x.shape[0]
    return np.stack([np.convolve(c, x[:, j])[:n] for j in range(x.shape[1])], axis=1)


def gl_full_memory(x: npt.ArrayLike, order: float, dt: float) -> FloatArray:
    """Full-memory Grünwald–Letnikov D^order x at every sample (docs/fractional.md §5; Podlubny 1999).

    D^α x(t_n) ≈ h^{−α} Σ_{j=0}^{n} g_j x_{n−j}, g_0 = 1, g_j = g_{j−1}(1 − (α+1)/j). First order;
    RL sense. A negative ``order`` gives the integral of order −order. O(N²): a test reference only.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, channels)
        Samples at t_n = n·dt, n = 0..N−1.
    order : float
        α, of either sign (α = −0.5: I^{0.5}; α = 0.5: RL D^{0.5}).
    dt : float
        Step h > 0 (s).

    Returns
    -------
    ndarray, same shape as ``x``
    """
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got dt={dt!r}")
    xs, flat = _as_2d(x)
    n = xs.shape[0]
    g = np.ones(n)
    if n > 1:
        j = np.arange(1, n, dtype=np.float64)
        g[1:] = np.cumprod(1.0 - (order + 1.0) / j)
    y = dt ** (-order) * _causal_convolve(g, xs)
    return y[:, 0] if flat else y


def _binom_tail(p: float, u: FloatArray, start: int, step: int, terms: int) -> FloatArray:
    """Σ_{k} |C(p, k)| u^k for k = start, start+step, …, `terms` terms (all terms positive here)."""
    out = np.zeros_like(u)
    coef = 1.0
    for k in range(1, start + step * (terms - 1) + 1):
        coef *= (p - k + 1) / k  # C(p, k)
        if k >= start and (k - start) % step == 0:
            out += abs(coef) * u**k
    return out


def trapezoid_full_memory(x: npt.ArrayLike, nu: float, dt: float) -> FloatArray:
    """Full-memory product-trapezoid I^ν x (Diethelm, Ford & Freed 2002; docs/fractional.md §4.1).

    I_n = h^ν/Γ(ν+2)·[a_{0,n} x_0 + Σ_{k=0}^{n−1} c_k x_{n−k}], c_0 = 1,
    c_k = (k+1)^{ν+1} − 2k^{ν+1} + (k−1)^{ν+1}, a_{0,n} = (n−1)^{ν+1} − (n−ν−1) n^ν, I_0 = 0.
    This is the scheme of ``soe_advance`` with the exact kernel. c_k and a_{0,n} are evaluated
    by their positive binomial series for k ≥ 8 (the closed forms lose ~k² ulp to cancellation).
    O(N²); a test reference only.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, channels)
        Samples at t_n = n·dt.
    nu : float
        Integral order ν ∈ (0, 1) (= −m).
    dt : float
        Step h > 0 (s).

    Returns
    -------
    ndarray, same shape as ``x``
        I^ν x at t_n (unit of x times s^ν).
    """
    if not 0.0 < nu < 1.0:
        raise ValueError(f"nu must satisfy 0 < nu < 1, got nu={nu!r}")
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got dt={dt!r}")
    xs, flat = _as_2d(x)
    n = xs.shape[0]
    p = nu + 1.0
    k = np.arange(n, dtype=np.float64)
    c = np.ones(n)
    a0 = np.zeros(n)
    kmin = 8
    small = (k >= 1) & (k < kmin)
    ks = k[small]
    c[small] = (ks + 1) ** p - 2 * ks**p + (ks - 1) ** p
    a0[small] = (ks - 1) ** p - (ks - nu - 1) * ks**nu
    big = k >= kmin
    if np.any(big):
        kb = k[big]
        u = 1.0 / kb
        # (1+u)^p + (1−u)^p − 2 = 2 Σ_{j≥1} C(p, 2j) u^{2j};  (1−u)^p − 1 + p u = Σ_{j≥2} |C(p, j)| u^j
        c[big] = kb**p * 2.0 * _binom_tail(p, u, start=2, step=2, terms=14)
        a0[big] = kb**p * _binom_tail(p, u, start=2, step=1, terms=24)
    conv = _causal_convolve(c, xs)
    y = np.zeros_like(xs)
    if n > 1:
        y[1:] = a0[1:, None] * xs[0] + conv[1:] - c[1:, None] * xs[0]
    y *= dt**nu / float(scipy.special.gamma(nu + 2.0))
    return y[:, 0] if flat else y
