"""Online Riemann–Liouville fractional operators for the FOSMO (docs/fractional.md §3–§4, docs/math.md §4.2).

For an order m ∈ (−1, 0) the observer needs, at every control step t_n = n·dt (s), two operators
of a signal x (any unit, one value per channel):

* ``D^m x`` with m < 0: the RL fractional **integral** of order ν = −m > 0, written I^ν x
  (unit of x times s^ν);
* ``D^(m+1) x`` = D^a x with a = m + 1 ∈ (0, 1): the RL fractional **derivative** of order a
  (unit of x times s^−a).

Both share the kernel τ^{ν−1} = τ^{−a}. It is approximated by a sum of exponentials (SOE) to a
uniform relative error ε on [dt, horizon] (docs/fractional.md §3; Jiang, Zhang, Zhang & Zhang 2017,
Commun. Comput. Phys. 21:650–678; McLean 2018). I^ν is the product-trapezoid rule of Diethelm,
Ford & Freed (2002, Nonlinear Dyn. 29:3–22) with the history carried by P first-order recursions
(§4.1); D^a is BDF2 of J = I^ν(x − x_0) plus the exact singular term x_0 t^{−a}/Γ(1−a) (§4.2).
Both are second order on smooth signals; cost and memory per step do not depend on the run length.

Names keep the sign of the order explicit (docs/fractional.md §10 pitfall 10): ``m`` is the paper's
negative order, ``integral_order`` = ν = −m > 0 and ``derivative_order`` = a = m + 1 > 0.

Public API
----------
* :class:`SOEKernel` (``SOEKernel.build``): the SOE of the kernel and the per-step coefficients.
* :class:`SOEState`: the memory after n samples, one float64 array.
* :func:`soe_advance`: the compiled step that the FOSMO runs (``vehicle/observers.py``), in place.

The tests drive the recursion step by step from Python (``tests/unit/fractional_driver.py``) and
compare it with full-memory references (``tests/unit/fractional_reference.py``).

This module imports only numpy and scipy (no zenoh, no msgpack: docs/design.md §2), and scipy only
when a kernel is built (``_special``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from vehicle import compiled

__all__ = ["PackedKernel", "SOEKernel", "SOEState", "soe_advance"]

FloatArray = npt.NDArray[np.float64]

# Layout of the state array Z, shape (channels, P + 6): columns 0..P-1 are the history modes
# H_j, then the columns below, counted from the end.
_XA = -6  # x_{n-2}: the sample before the last one
_XB = -5  # x_{n-1}: the last sample
_IA = -4  # I_{n-2}
_IB = -3  # I_{n-1}
_D = -2  # BDF2 of I at the last step (an output; not read by the next step)
_X0 = -1  # x_0, the first sample

# Bracket for the quadrature step h_u in u = ln s (docs/fractional.md §3.2).
_HU_MIN = 0.05
_HU_MAX = 5.0


# --------------------------------------------------------------------------------------------
# Argument checks
# --------------------------------------------------------------------------------------------


def _special() -> Any:
    """``scipy.special``, imported only when a kernel is built: its import (0.2 s, numpy.f2py
    included, through scipy's array-API layer) is spared every vehicle process, whose observer
    arrives built in its setup."""
    import scipy.special

    return scipy.special


def _check_args(m: float, dt: float, horizon: float, eps: float) -> None:
    """Raise ValueError naming the first bad argument of :meth:`SOEKernel.build`."""
    if not (math.isfinite(m) and -1.0 < m < 0.0):
        raise ValueError(f"m must satisfy -1 < m < 0 (D^m is an integral of order -m), got m={m!r}")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite step > 0 s, got dt={dt!r}")
    if not (math.isfinite(horizon) and horizon >= dt):
        raise ValueError(f"horizon must be finite and >= dt={dt!r} s, got horizon={horizon!r}")
    if not (math.isfinite(eps) and 0.0 < eps < 1.0):
        raise ValueError(f"eps must satisfy 0 < eps < 1 (relative kernel error), got eps={eps!r}")


# --------------------------------------------------------------------------------------------
# Local integrals f0, f1 (docs/fractional.md §4)
# --------------------------------------------------------------------------------------------


def _f0(y: FloatArray) -> FloatArray:
    """f0(y) = (1 − e^{−y})/y = ∫_0^1 e^{−yφ} dφ, with its series for y < 1e-4 (docs/fractional.md §4).

    Parameters
    ----------
    y : ndarray
        s_j·dt ≥ 0 (dimensionless).
    """
    out = np.empty_like(y)
    small = y < 1e-4
    ys = y[small]
    out[small] = 1.0 - ys / 2.0 + ys**2 / 6.0 - ys**3 / 24.0
    yl = y[~small]
    out[~small] = -np.expm1(-yl) / yl
    return out


def _f1(y: FloatArray) -> FloatArray:
    """f1(y) = (1 − e^{−y}(1 + y))/y² = ∫_0^1 φ e^{−yφ} dφ, series for y < 1e-3 (docs/fractional.md §4).

    Parameters
    ----------
    y : ndarray
        s_j·dt ≥ 0 (dimensionless).
    """
    out = np.empty_like(y)
    small = y < 1e-3
    ys = y[small]
    out[small] = 0.5 - ys / 3.0 + ys**2 / 8.0 - ys**3 / 30.0 + ys**4 / 144.0
    yl = y[~small]
    out[~small] = (-np.expm1(-yl) - yl * np.exp(-yl)) / yl**2
    return out


def _readonly(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


# --------------------------------------------------------------------------------------------
# The kernel: SOE nodes and weights plus the folded per-step coefficients
# --------------------------------------------------------------------------------------------


def _solve_h_u(gamma: float, eps: float) -> float:
    """Quadrature step h_u in u from the Poisson bound (docs/fractional.md §3.2).

    Solves 2|Γ(γ + 2πi/h_u)|/Γ(γ) = ε/3 for h_u on [0.05, 5] on the logarithm
    (``scipy.special.loggamma`` of the complex argument), by bisection to the last bit: the left
    side grows monotonically with h_u (|Γ(γ + iy)| falls with |y|), so 64 halvings pin the root
    at no cost, and every vehicle process is spared importing ``scipy.optimize`` for Brent's
    method (0.2 s). If even h_u = 5 already meets the bound (only for ε close to 1 or γ close to
    0), h_u = 5 is returned.

    Parameters
    ----------
    gamma : float
        Exponent γ ∈ (0, 1) of the kernel τ^{−γ}.
    eps : float
        Target relative error ε of the whole SOE; a third of it is given to the discretisation.

    Returns
    -------
    float
        h_u (dimensionless step in u = ln s).
    """
    sp = _special()
    target = math.log(eps / 3.0)
    lg0 = float(sp.gammaln(gamma))

    def g(h: float) -> float:
        lg = float(np.real(sp.loggamma(complex(gamma, 2.0 * math.pi / h))))
        return math.log(2.0) + lg - lg0 - target

    g_lo, g_hi = g(_HU_MIN), g(_HU_MAX)
    if g_hi <= 0.0:
        return _HU_MAX
    if g_lo > 0.0:
        raise ValueError(f"eps={eps!r} is too small: h_u would fall below {_HU_MIN}")
    lo, hi = _HU_MIN, _HU_MAX  # g(lo) <= 0 < g(hi)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if g(mid) > 0.0:
            hi = mid
        else:
            lo = mid
    return hi


@dataclass(frozen=True, slots=True, eq=False)
class SOEKernel:
    """SOE approximation of the kernel of D^m, m ∈ (−1, 0), and the per-step coefficients.

    Build it with :meth:`SOEKernel.build`; the arrays are read-only. Implements docs/fractional.md §3
    (SOE, Jiang et al. 2017; McLean 2018) and the coefficients of §4–§4.5.

    With γ = a = m + 1 = 1 − ν:

        τ^{−γ} ≈ Σ_j w_j e^{−s_j τ},   max over τ ∈ [dt, horizon] of |approx·τ^γ − 1| ≤ eps,

    and the integral kernel is τ^{ν−1}/Γ(ν) ≈ Σ_j (w_j/Γ(ν)) e^{−s_j τ}.

    Attributes
    ----------
    m : float
        The paper's order, −1 < m < 0 (D^m is the integral of order −m).
    dt : float
        Time step h (s); also the lower end δ of the SOE validity interval.
    horizon : float
        Upper end T (s) of the validity interval; the error bound holds for t_n ≤ horizon, so it
        must be at least the run length (§3.6: past it the error grows like (t/T)^{1+γ}).
    eps : float
        Uniform relative error bound of the SOE on [dt, horizon].
    h_u, u_lo, u_hi : float
        Quadrature step and truncation points in u = ln s (§3.2, §3.3).
    s : ndarray, shape (P,)
        Exponents s_j (1/s), ascending; s[0] = 0 is the lumped lower tail (§3.4).
    w : ndarray, shape (P,)
        Weights w̃_j (unit s^{−γ}) of the SOE of τ^{−γ} (not divided by Γ(ν)).
    E, A0, A1 : ndarray, shape (P,)
        e^{−s_j h}, h·f0(s_j h) and h·f1(s_j h) (s) of §4.
    c1, c2, wf : ndarray, shape (P,)
        The per-step coefficients of the recursion (§4.1, §4.5): H_j(n) = E_j H_j(n−1) +
        c2_j x_{n−2} + c1_j x_{n−1} with c2 = E·A1 and c1 = E·(A0 − A1) (s), and the weights
        wf = w/Γ(ν) of the kernel τ^{ν−1}/Γ(ν), so that I_n = Σ_j wf_j H_j(n) + local_prev x_{n−1}
        + local_new x_n.
    """

    m: float
    dt: float
    horizon: float
    eps: float
    h_u: float
    u_lo: float
    u_hi: float
    s: FloatArray
    w: FloatArray
    E: FloatArray
    A0: FloatArray
    A1: FloatArray
    c1: FloatArray
    c2: FloatArray
    wf: FloatArray
    local_prev: float  # ν h^ν/Γ(ν+2), weight of x_{n−1} in the last-interval term (s^ν)
    local_new: float  # h^ν/Γ(ν+2), weight of x_n (s^ν)
    tau_coef: float  # h^ν/Γ(ν+1): I^ν 1 at t_n is tau_coef·n^ν (s^ν)
    sigma_coef: float  # h^{−a}/Γ(1−a): RL D^a 1 at t_n is sigma_coef·n^{−a} (s^−a)

    def __post_init__(self) -> None:
        _check_args(self.m, self.dt, self.horizon, self.eps)

    # -- derived orders (explicit signs, docs/fractional.md §10 pitfall 10) --------------------------------

    @property
    def P(self) -> int:
        """Number of SOE terms, including the s = 0 node (docs/fractional.md §3.4–§3.5)."""
        return int(self.s.shape[0])

    @property
    def integral_order(self) -> float:
        """ν = −m > 0: D^m is the RL integral I^ν."""
        return -self.m

    @property
    def derivative_order(self) -> float:
        """a = m + 1 ∈ (0, 1): D^(m+1) is the RL derivative of order a."""
        return 1.0 + self.m

    @property
    def gamma(self) -> float:
        """Exponent γ = 1 − ν = a of the approximated kernel τ^{−γ} (docs/fractional.md §3)."""
        return 1.0 + self.m

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def build(cls, m: float, dt: float, horizon: float, eps: float = 1e-9) -> SOEKernel:
        """Build the SOE of τ^{m} on [dt, horizon] and the step coefficients (docs/fractional.md §3–§4).

        Parameters
        ----------
        m : float
            Order of D^m, −1 < m < 0 (e.g. −0.5: integral of order 0.5, derivative of order 0.5).
        dt : float
            Time step h > 0 (s). The SOE holds from δ = dt.
        horizon : float
            T ≥ dt (s): the largest time at which the error bound is guaranteed (≥ run length).
        eps : float, optional
            Relative error bound of the kernel approximation, 0 < eps < 1 (default 1e-9).

        Returns
        -------
        SOEKernel

        Raises
        ------
        ValueError
            If an argument is out of range; the message names it.

        Notes
        -----
        §3.2: h_u from 2|Γ(γ + 2πi/h_u)|/Γ(γ) = ε/3. §3.3: u_hi = ln(Q^{−1}(γ, ε/3)/δ),
        u_lo = [ln((ε/3)Γ(γ)(1+γ)) − (1+γ) ln T]/(1+γ), N = ⌈(u_hi − u_lo)/h_u⌉ midpoints.
        §3.4: an s = 0 node with the rule-consistent weight h_u e^{γ u_lo}/(2 sinh(γ h_u/2))/Γ(γ).
        P = N + 1 (e.g. 70 for m = −0.5, eps = 1e-9, dt = 1 ms, horizon = 300 s).
        """
        m, dt, horizon, eps = float(m), float(dt), float(horizon), float(eps)
        _check_args(m, dt, horizon, eps)
        nu = -m
        gam = 1.0 + m  # γ = 1 − ν
        h = dt
        h_u = _solve_h_u(gam, eps)
        sp = _special()
        u_hi = math.log(float(sp.gammainccinv(gam, eps / 3.0)) / dt)
        lg = float(sp.gammaln(gam))
        u_lo = (math.log(eps / 3.0) + lg + math.log1p(gam) - (1.0 + gam) * math.log(horizon)) / (1.0 + gam)
        n_nodes = max(1, math.ceil((u_hi - u_lo) / h_u))
        u = u_lo + h_u * (np.arange(n_nodes, dtype=np.float64) + 0.5)
        g_gam = math.exp(lg)
        w0 = h_u * math.exp(gam * u_lo) / (2.0 * math.sinh(gam * h_u / 2.0)) / g_gam
        s = np.concatenate(([0.0], np.exp(u)))
        w = np.concatenate(([w0], h_u * np.exp(gam * u) / g_gam))

        # Per-step coefficients (§4, §4.5).
        y = s * h
        E = np.exp(-y)
        A0 = h * _f0(y)
        A1 = h * _f1(y)
        c2 = E * A1  # weight of x_{n-2} in the history update
        c1 = E * (A0 - A1)  # weight of x_{n-1}
        wf = w / float(sp.gamma(nu))  # weights of the kernel τ^{ν−1}/Γ(ν)
        local_new = h**nu / float(sp.gamma(nu + 2.0))
        local_prev = nu * local_new

        return cls(
            m=m,
            dt=dt,
            horizon=horizon,
            eps=eps,
            h_u=h_u,
            u_lo=u_lo,
            u_hi=u_hi,
            s=_readonly(s),
            w=_readonly(w),
            E=_readonly(E),
            A0=_readonly(A0),
            A1=_readonly(A1),
            c1=_readonly(c1),
            c2=_readonly(c2),
            wf=_readonly(wf),
            local_prev=local_prev,
            local_new=local_new,
            tau_coef=h**nu / float(sp.gamma(nu + 1.0)),
            sigma_coef=h ** (-(1.0 - nu)) / float(sp.gamma(nu)),
        )

    # -- scalar start-value corrections (docs/fractional.md §4.2) ----------------------------------

    def singular_coef(self, n: int) -> float:
        """Coefficient κ_n with RL_n = BDF2(I)_n + κ_n x_0, for n ≥ 2 (docs/fractional.md §4.2).

        BDF2 is linear, so BDF2 of J = I − x_0 τ plus the singular term x_0 σ_n equals BDF2(I)
        plus κ_n x_0 with κ_n = σ_n − BDF2(τ)_n, τ_k = t_k^ν/Γ(ν+1), σ_k = t_k^{−a}/Γ(1−a).
        The differences k^ν − (k−1)^ν are formed with expm1/log1p (no cancellation).

        Parameters
        ----------
        n : int
            Step index, n ≥ 2.

        Returns
        -------
        float
            κ_n (s^−a).
        """
        return _singular_coef(n, -self.m, self.tau_coef, self.sigma_coef, self.dt)

    @property
    def packed(self) -> PackedKernel:
        """What :func:`soe_advance` takes: (E, c1, c2, wf, local_prev, local_new, dt, ν, τ-, σ-coef)."""
        return (
            self.E, self.c1, self.c2, self.wf, self.local_prev, self.local_new, self.dt,
            -self.m, self.tau_coef, self.sigma_coef,
        )  # fmt: skip


PackedKernel = tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, float, float, float, float, float]


@compiled.kernel
def _singular_coef(n: int, nu: float, tau_coef: float, sigma_coef: float, dt: float) -> float:
    """κ_n of :meth:`SOEKernel.singular_coef` (k^ν − (k−1)^ν by expm1/log1p, no cancellation)."""
    d_n = 1.0 if n == 1 else -(n**nu) * math.expm1(nu * math.log1p(-1.0 / n))
    m = n - 1
    d_m = 1.0 if m == 1 else -(m**nu) * math.expm1(nu * math.log1p(-1.0 / m))
    bdf2_tau = tau_coef * (3.0 * d_n - d_m) / (2.0 * dt)
    return sigma_coef * n ** (nu - 1.0) - bdf2_tau


@compiled.kernel
def soe_advance(
    Z: FloatArray, n: int, x: FloatArray, k: PackedKernel, dm: FloatArray, dm1: FloatArray
) -> None:
    """Consume the samples x_n (one per channel) into the memory ``Z`` **in place** (docs/fractional.md §4).

    ``Z`` (channels × P + 6) holds the memory after n samples; afterwards it holds the memory
    after n + 1. ``dm`` and ``dm1`` receive D^m x(t_n) = I^ν x(t_n), ν = −m (0 at n = 0), and
    RL D^(m+1) x(t_n), backward Euler at n = 1; at n = 0 it is 0 where x_0 = 0 and NaN where
    x_0 ≠ 0 (the RL derivative is infinite there; never feed it to an observer).
    For n ≥ 2, per channel (§4.1, §4.2, §4.5):

        H_j ← E_j H_j + c2_j x_{n−2} + c1_j x_{n−1},
        I_n = Σ_j wf_j H_j + local_prev x_{n−1} + local_new x_n,
        D^(m+1) x(t_n) = (3 I_n − 4 I_{n−1} + I_{n−2}) / (2h) + κ_n x_0.
    """
    E, c1, c2, wf, local_prev, local_new, dt, nu, tau_coef, sigma_coef = k
    P = E.shape[0]
    xa_, xb_, ia_, ib_, d_, x0_ = P, P + 1, P + 2, P + 3, P + 4, P + 5
    kappa = 0.0
    for i in range(Z.shape[0]):
        xn = x[i]
        if n == 0:  # §4.4: store x_0; I_0 = 0; RL_0 = 0 if x_0 = 0, else undefined (nan)
            Z[i, x0_] = xn
            Z[i, xb_] = xn
            dm[i] = 0.0
            dm1[i] = 0.0 if xn == 0.0 else math.nan
            continue
        x0 = Z[i, x0_]
        if n == 1:  # empty history: the last interval only; backward Euler on J = I − x_0 τ
            i1 = local_prev * x0 + local_new * xn
            d = (i1 - tau_coef * x0) / dt + sigma_coef * x0
            Z[i, xa_] = x0
            Z[i, xb_] = xn
            Z[i, ib_] = i1
            Z[i, d_] = d
            dm[i] = i1
            dm1[i] = d
            continue
        xa, xb, ia, ib = Z[i, xa_], Z[i, xb_], Z[i, ia_], Z[i, ib_]
        acc = 0.0
        for j in range(P):
            h = E[j] * Z[i, j] + c2[j] * xa + c1[j] * xb
            Z[i, j] = h
            acc += wf[j] * h
        i_n = acc + local_prev * xb + local_new * xn
        d = (1.5 * i_n - 2.0 * ib + 0.5 * ia) / dt
        Z[i, xa_] = xb
        Z[i, xb_] = xn
        Z[i, ia_] = ib
        Z[i, ib_] = i_n
        Z[i, d_] = d
        dm[i] = i_n
        if x0 != 0.0:  # the observer's x_0 is 0 (RL = Caputo): no scalar work
            if kappa == 0.0:
                kappa = _singular_coef(n, nu, tau_coef, sigma_coef, dt)
            d += kappa * x0
        dm1[i] = d


# --------------------------------------------------------------------------------------------
# State
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class SOEState:
    """Memory of the online operators after n samples (docs/fractional.md §4.5). Read-only array.

    Attributes
    ----------
    n : int
        Number of samples consumed; the next call of :func:`soe_advance` is at t_n = n·dt.
    Z : ndarray, shape (channels, P + 6)
        Packed memory: the history modes H_j (columns 0..P−1, unit of x times s) followed by
        x_{n−2}, x_{n−1}, I_{n−2}, I_{n−1}, the last BDF2 value and x_0. Use the properties below
        rather than the column layout.

    Notes
    -----
    docs/fractional.md §4.5 lists J_{n−1}, J_{n−2} with J = I^ν(x − x_0). The state holds I_{n−1},
    I_{n−2} instead, an equivalent parametrisation: J_k = I_k − x_0 t_k^ν/Γ(ν+1), and BDF2 is
    linear, so the x_0 part enters the derivative as one scalar (:meth:`SOEKernel.singular_coef`).
    """

    n: int
    Z: FloatArray

    @property
    def x0(self) -> FloatArray:
        """The first sample x_0 (zeros before the first step)."""
        return self.Z[:, _X0]

    @property
    def x0_nonzero(self) -> bool:
        """Whether any channel of x_0 is non-zero (only then the singular RL term is added)."""
        return bool(np.any(self.Z[:, _X0] != 0.0))

    @property
    def channels(self) -> int:
        """Number of channels."""
        return int(self.Z.shape[0])

    @property
    def H(self) -> FloatArray:
        """History modes H_j, shape (channels, P) (docs/fractional.md §4.1), for the next step."""
        return self.Z[:, :_XA]

    @property
    def x_prev1(self) -> FloatArray:
        """x_{n−1}, the last sample consumed (zeros if n = 0)."""
        return self.Z[:, _XB]

    @property
    def x_prev2(self) -> FloatArray:
        """x_{n−2} (zeros if n < 2)."""
        return self.Z[:, _XA]

    @property
    def I_prev1(self) -> FloatArray:
        """I_{n−1} = D^m x at the last step."""
        return self.Z[:, _IB]

    @property
    def I_prev2(self) -> FloatArray:
        """I_{n−2}."""
        return self.Z[:, _IA]
