"""Integral sliding-mode dynamic controller with adaptive Φ̂ (PAPER.md §6, eqs. 24–27).

Channels (u, q, r) → (τ_X, τ_M, τ_N) in N, N·m, N·m. For each channel i:

    E = v − v_d,   S = h_1 E + h_2 ∫E,
    τ = M [ −Ĝ + V̇_d − Φ̂ sgn S − (h_2 E + b_1 sig^γ S + b_2 S) / h_1 ],   Φ̂̇ = h_1 k_Φ |S|,

with V̇_d by backward difference (0 at the first step, §6 and §11 row 17) and ∫E, Φ̂ by forward
Euler (§6.1 step 7). Optional actuator limits clip τ after the law (off by default, §11 row 33).
"""

from __future__ import annotations

from dataclasses import dataclass

from vehicle.model import Vec3


@dataclass(frozen=True, slots=True)
class IsmcGains:
    """ISMC gains, the same on the u, q, r channels (PAPER.md §8 table)."""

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


@dataclass(frozen=True, slots=True)
class IsmcState:
    int_e: Vec3  # ∫E dt for (u, q, r): m, rad, rad
    phi_hat: Vec3  # adaptive switching gains Φ̂
    v_d_prev: Vec3 | None  # V_d at the previous step (None before the first step)


def ismc_init() -> IsmcState:
    return IsmcState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None)


def ismc(
    st: IsmcState,
    v: Vec3,
    v_d: Vec3,
    G_hat: Vec3,
    mass: Vec3,
    k: IsmcGains,
    dt: float,
    tau_max: Vec3 | None = None,
) -> tuple[Vec3, IsmcState, Vec3]:
    """τ_k and the next controller state (PAPER.md eq. 27, §6.1 step 5).

    ``v`` = (u, q, r) measured, ``v_d`` = (u_d, q_d, r_d), ``G_hat`` = (Ĝ_u, Ĝ_q, Ĝ_r),
    ``mass`` = (m_1, m_4, m_5). Returns (τ, next state, S) with S the sliding variables.
    """
    prev = st.v_d_prev
    h1, h2, b1, b2, gam, kp = k.h1, k.h2, k.b1, k.b2, k.gamma, k.k_phi
    tau: list[float] = []
    s_out: list[float] = []
    int_e: list[float] = []
    phi: list[float] = []
    for i in range(3):
        e = v[i] - v_d[i]
        s = h1 * e + h2 * st.int_e[i]
        a = abs(s)
        sg = (s > 0.0) - (s < 0.0)
        vd_dot = 0.0 if prev is None else (v_d[i] - prev[i]) / dt
        t = mass[i] * (-G_hat[i] + vd_dot - st.phi_hat[i] * sg - (h2 * e + b1 * a**gam * sg + b2 * s) / h1)
        if tau_max is not None:
            t = min(max(t, -tau_max[i]), tau_max[i])
        tau.append(t)
        s_out.append(s)
        int_e.append(st.int_e[i] + dt * e)
        phi.append(st.phi_hat[i] + dt * h1 * kp * a)
    return (
        (tau[0], tau[1], tau[2]),
        IsmcState((int_e[0], int_e[1], int_e[2]), (phi[0], phi[1], phi[2]), v_d),
        (s_out[0], s_out[1], s_out[2]),
    )
