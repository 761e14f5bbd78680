"""Integral sliding-mode dynamic controller with adaptive Φ̂ (docs/math.md §6, eqs. 24–27).

Channels (u, q, r) → (τ_X, τ_M, τ_N) in N, N·m, N·m. For each channel i:

    E = v − v_d,   S = h_1 E + h_2 ∫E,
    τ = M [ −Ĝ + V̇_d − Φ̂ sgn S − (h_2 E + b_1 sig^γ S + b_2 S) / h_1 ],   Φ̂̇ = h_1 k_Φ |S|,

with V̇_d by backward difference (0 at the first step) and ∫E, Φ̂ by forward Euler. Optional
actuator limits clip τ after the law (off by default, as in the paper).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from vehicle.compiled import kernel
from vehicle.model import Vec3, sgn

PackedIsmc = tuple[float, float, float, float, float, float]
NO_LIMIT: Vec3 = (math.inf, math.inf, math.inf)


@dataclass(frozen=True, slots=True)
class IsmcGains:
    """ISMC gains, the same on the u, q, r channels (the paper's gain table)."""

    h1: float = 1.5
    h2: float = 0.5
    b1: float = 0.5
    b2: float = 2.0
    gamma: float = 0.5
    k_phi: float = 0.5

    def __post_init__(self) -> None:
        for n in ("h1", "h2", "b1", "b2", "k_phi"):
            if not getattr(self, n) > 0:
                raise ValueError(f"IsmcGains.{n} must be > 0, got {getattr(self, n)}")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"IsmcGains.gamma must lie in (0, 1), got {self.gamma}")

    def packed(self) -> PackedIsmc:
        """(h1, h2, b1, b2, γ, k_Φ) for :func:`ismc`."""
        return (
            float(self.h1),
            float(self.h2),
            float(self.b1),
            float(self.b2),
            float(self.gamma),
            float(self.k_phi),
        )


class IsmcState(NamedTuple):
    int_e: Vec3  # ∫E dt for (u, q, r): m, rad, rad
    phi_hat: Vec3  # adaptive switching gains Φ̂
    v_d_prev: Vec3  # V_d at the previous step (zeros before the first step)
    started: bool  # whether a previous step exists (V̇_d = 0 at the first step)


def ismc_init() -> IsmcState:
    return IsmcState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False)


@kernel
def _channel(
    e: float, int_e: float, phi: float, G_hat: float, vd_dot: float, mass: float, k: PackedIsmc
) -> tuple[float, float]:
    """(τ, S) of one channel, eq. 27."""
    h1, h2, b1, b2, gam = k[0], k[1], k[2], k[3], k[4]
    s = h1 * e + h2 * int_e
    a = abs(s)
    sg = sgn(s)
    return mass * (-G_hat + vd_dot - phi * sg - (h2 * e + b1 * a**gam * sg + b2 * s) / h1), s


@kernel
def _clip(t: float, limit: float) -> float:
    if t > limit:
        return limit
    if t < -limit:
        return -limit
    return t


@kernel
def ismc(
    st: IsmcState, v: Vec3, v_d: Vec3, G_hat: Vec3, mass: Vec3, k: PackedIsmc, dt: float, tau_max: Vec3
) -> tuple[Vec3, IsmcState, Vec3]:
    """τ_k and the next controller state (docs/math.md §6, eq. 27; ``k`` packed).

    ``v`` = (u, q, r) measured, ``v_d`` = (u_d, q_d, r_d), ``G_hat`` = (Ĝ_u, Ĝ_q, Ĝ_r),
    ``mass`` = (m_1, m_4, m_5), ``tau_max`` the actuator limits (:data:`NO_LIMIT` for none).
    Returns (τ, next state, S) with S the sliding variables.
    """
    h1, k_phi = k[0], k[5]
    prev = st.v_d_prev
    started = st.started
    e0, e1, e2 = v[0] - v_d[0], v[1] - v_d[1], v[2] - v_d[2]
    d0 = (v_d[0] - prev[0]) / dt if started else 0.0
    d1 = (v_d[1] - prev[1]) / dt if started else 0.0
    d2 = (v_d[2] - prev[2]) / dt if started else 0.0
    t0, s0 = _channel(e0, st.int_e[0], st.phi_hat[0], G_hat[0], d0, mass[0], k)
    t1, s1 = _channel(e1, st.int_e[1], st.phi_hat[1], G_hat[1], d1, mass[1], k)
    t2, s2 = _channel(e2, st.int_e[2], st.phi_hat[2], G_hat[2], d2, mass[2], k)
    tau = (_clip(t0, tau_max[0]), _clip(t1, tau_max[1]), _clip(t2, tau_max[2]))
    int_e = (st.int_e[0] + dt * e0, st.int_e[1] + dt * e1, st.int_e[2] + dt * e2)
    ph = st.phi_hat
    c = dt * h1 * k_phi
    phi = (ph[0] + c * abs(s0), ph[1] + c * abs(s1), ph[2] + c * abs(s2))
    return tau, IsmcState(int_e, phi, v_d, True), (s0, s1, s2)
