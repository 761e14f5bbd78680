"""Reference observers for the tests, written from the equations, not from the code.

Nothing here imports the project's observers or its fractional operators. The reference runs on
recorded inputs: arrays of shape (N, 5) of v_r, G_meas and M⁻¹τ at t_k = k·dt, k = 0..N−1, and
returns Ĝ_k, the estimate the controller used at t_k (before the update of step k).

Fractional operators (RL, lower terminal 0), by full memory with the exact kernel:

* D^m x = I^ν x, ν = −m: the product-trapezoid rule (Diethelm, Ford & Freed 2002): x is replaced
  by its piecewise-linear interpolant and integrated exactly against (t_n − σ)^{ν−1}/Γ(ν). The
  weight of the sample k steps back is the kernel integrated against its hat function:

      I_n = h^ν/Γ(ν+2) [ a_n x_0 + Σ_{k=0}^{n−1} c_k x_{n−k} ],
      c_0 = 1,  c_k = (k+1)^{ν+1} − 2k^{ν+1} + (k−1)^{ν+1},  a_n = (n−1)^{ν+1} − (n−ν−1) n^ν.

  Exact for x = 1 and x = t, second order on smooth x.
* D^{m+1} x = d/dt I^ν x (RL, since m + 1 = 1 − ν): BDF2 of J_n = I_n − x_0 t_n^ν/Γ(ν+1) (= I^ν(x − x_0),
  the rule being exact for constants), (3J_n − 4J_{n−1} + J_{n−2})/(2h), backward Euler at n = 1,
  plus the exact term x_0 t_n^{−(1−ν)}/Γ(ν) of the constant part. Second order.

The FOSMO (He et al. 2025, eqs. 17, 19–21 and the observer model after eq. 16), every estimator
state by forward Euler over [t_k, t_k + dt] with the values at t_k:

    ṽ_k = v_r,k − v̂_k,   ṽ̇_k = G_meas,k − Ĝ_k,   Ω_k = k_s ṽ_k + D^m ṽ_k + ṽ̇_k
    Ĝ_{k+1} = Ĝ_k + dt [ D^{m+1} ṽ_k + k_s ṽ̇_k + ω̂_k sgnΩ_k + μ_1 sig^{e_1}Ω_k + μ_2 sig^{e_2}Ω_k + μ_3 Ω_k ]
    ω̂_{k+1} = ω̂_k + dt λ |Ω_k|,   v̂_{k+1} = v̂_k + dt (Ĝ_k + M⁻¹τ_k)

with v̂_0 = v_r,0, Ĝ_0 = 0, ω̂_0 = 0. ``terms`` multiplies single terms
(0 removes one, −1 flips its sign), so a test can show what a wrong observer would give.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import fftconvolve

# The terms of eqs. 17 and 20–21 a test may remove (factor 0) or flip (factor −1).
TERMS = ("dm", "dm1", "k_s", "omega", "mu1", "mu2", "mu3", "adapt")


@dataclass(frozen=True)
class Gains:
    """The FOSMO gains of the paper's Case 1, with the order m = −0.5 (D^m an integral)."""

    k_s: float = 5.0
    m: float = -0.5
    mu1: float = 1.5
    mu2: float = 1.3
    mu3: float = 0.5
    e1: float = 5.0 / 7.0
    e2: float = 7.0 / 5.0
    lam: float = 5.0


def trapezoid_weights(nu: float, n_max: int) -> tuple[np.ndarray, np.ndarray]:
    """(c_k for k = 0..n_max−1, a_n for n = 0..n_max−1) of the product-trapezoid rule for I^ν."""
    k = np.arange(n_max, dtype=np.float64)
    p = nu + 1.0
    c = (k + 1.0) ** p - 2.0 * k**p + np.abs(k - 1.0) ** p
    c[0] = 1.0
    a = np.zeros(n_max)
    a[1:] = (k[1:] - 1.0) ** p - (k[1:] - nu - 1.0) * k[1:] ** nu
    return c, a


class FullMemoryRL:
    """I^ν x and RL D^{1−ν} x of a stream of samples (vectors over channels), full memory.

    ``step(x_n) -> (I_n, D_n)``. The history is kept newest first, so each step is one dot product
    of the weights with a contiguous slice: O(n) per step, O(N²) for a run of N steps.
    """

    def __init__(self, nu: float, h: float, n_max: int, channels: int) -> None:
        self.nu, self.h = nu, h
        self.c, self.a = trapezoid_weights(nu, n_max)
        self.scale = h**nu / math.gamma(nu + 2.0)
        self.rev = np.zeros((n_max, channels))  # rev[n_max − 1 − k] = x_k
        self.n = 0
        self.J: list[np.ndarray] = []

    def step(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, h, nu = self.n, self.h, self.nu
        top = self.rev.shape[0] - 1
        self.rev[top - n] = x
        x0 = self.rev[top]
        if n == 0:
            integral = np.zeros_like(x0)
        else:  # Σ_{k=0}^{n−1} c_k x_{n−k}: rows top−n .. top−1 hold x_n .. x_1
            integral = self.scale * (self.a[n] * x0 + self.c[:n] @ self.rev[top - n : top])
        t = n * h
        J = integral - x0 * t**nu / math.gamma(nu + 1.0)
        self.J.append(J)
        if n == 0:
            d = np.zeros_like(x0) if not np.any(x0) else np.full_like(x0, np.nan)
        else:
            Jd = (J - self.J[-2]) / h if n == 1 else (3.0 * J - 4.0 * self.J[-2] + self.J[-3]) / (2.0 * h)
            d = Jd + x0 * t ** (nu - 1.0) / math.gamma(nu)
        if len(self.J) > 3:
            self.J.pop(0)
        self.n += 1
        return integral, d


def _sig(x: np.ndarray, p: float) -> np.ndarray:
    return np.abs(x) ** p * np.sign(x)


def fosmo(
    v_r: np.ndarray,
    G_meas: np.ndarray,
    minv_tau: np.ndarray,
    dt: float,
    gains: Gains = Gains(),  # noqa: B008  # frozen
    terms: dict[str, float] | None = None,
) -> np.ndarray:
    """Ĝ_k (N, 5) of the FOSMO (eqs. 17, 19–21) on the recorded inputs; ``terms``: see the module."""
    f = dict.fromkeys(TERMS, 1.0) | (terms or {})
    g = gains
    n_steps, ch = v_r.shape
    frac = FullMemoryRL(-g.m, dt, n_steps, ch)
    v_hat = v_r[0].astype(np.float64).copy()
    G_hat = np.zeros(ch)
    om_hat = np.zeros(ch)
    out = np.empty((n_steps, ch))
    k_s = f["k_s"] * g.k_s
    for k in range(n_steps):
        out[k] = G_hat
        vt = v_r[k] - v_hat
        dm, dm1 = frac.step(vt)
        vtd = G_meas[k] - G_hat
        omega = k_s * vt + f["dm"] * dm + vtd  # eq. 17
        reach = (
            f["omega"] * om_hat * np.sign(omega)
            + f["mu1"] * g.mu1 * _sig(omega, g.e1)
            + f["mu2"] * g.mu2 * _sig(omega, g.e2)
            + f["mu3"] * g.mu3 * omega
        )
        v_hat = v_hat + dt * (G_hat + minv_tau[k])
        G_hat = G_hat + dt * (f["dm1"] * dm1 + k_s * vtd + reach)  # eq. 20
        om_hat = om_hat + dt * f["adapt"] * g.lam * np.abs(omega)  # eq. 21
    return out


def smo(
    v_r: np.ndarray,
    G_meas: np.ndarray,
    minv_tau: np.ndarray,
    dt: float,
    k_s: float = 5.0,
    mu3: float = 0.5,
    lam: float = 5.0,
) -> np.ndarray:
    """Ĝ_k of Method 1, the linear-reaching-law SMO: Ω = k_s ṽ + ṽ̇, Ĝ̇ = k_s ṽ̇ + ω̂ sgnΩ + μ_3 Ω, ω̂̇ = λ|Ω|."""
    n_steps, ch = v_r.shape
    v_hat = v_r[0].astype(np.float64).copy()
    G_hat = np.zeros(ch)
    om_hat = np.zeros(ch)
    out = np.empty((n_steps, ch))
    for k in range(n_steps):
        out[k] = G_hat
        vtd = G_meas[k] - G_hat
        omega = k_s * (v_r[k] - v_hat) + vtd
        v_hat = v_hat + dt * (G_hat + minv_tau[k])
        G_hat = G_hat + dt * (k_s * vtd + om_hat * np.sign(omega) + mu3 * omega)
        om_hat = om_hat + dt * lam * np.abs(omega)
    return out


def ndo(G_meas: np.ndarray, dt: float, gain: float = 5.0) -> np.ndarray:
    """Ĝ_k of Method 2, the NDO of Chen et al. (2000) in direct form Ĝ̇ = L(G_meas − Ĝ), Ĝ_0 = 0, by
    forward Euler, in closed form: Ĝ_k = Σ_{j<k} c (1 − c)^{k−1−j} G_j with c = L dt (a discrete
    convolution, no loop)."""
    c = gain * dt
    n = G_meas.shape[0]
    w = c * (1.0 - c) ** np.arange(n - 1)
    out = np.zeros_like(G_meas, dtype=np.float64)
    for i in range(G_meas.shape[1]):
        out[1:, i] = fftconvolve(G_meas[:-1, i], w)[: n - 1]
    return out
