"""Kinematic controller: ILOS with adaptive attack and drift angles (docs/math.md §2–§3).

Given the vehicle's pose and velocity and the path geometry at its parameter s, this computes
the path-frame error e (m), the reference-point speed u_f (m/s) and ṡ (1/s), the adaptive-angle
rates α̂̇, β̂̇ (rad/s), and the desired pitch and yaw rates q_d, r_d (rad/s). Pure, compiled; the
estimator states α̂, β̂ and s are integrated by the caller (forward Euler, docs/math.md §6.1 step 7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

from vehicle.compiled import kernel
from vehicle.model import State, Vec3, ground_velocity
from vehicle.paths import Geometry, frame, wrap

PackedGuidance = tuple[float, float, float, float, float, float, float, bool]


@dataclass(frozen=True, slots=True)
class GuidanceGains:
    """ILOS gains (the paper's gain table; the look-ahead distances: docs/math.md §11)."""

    k1: float = 5.0  # 1/s, reference-point speed gain (eq. 10)
    k_theta: float = 12.0  # 1/s, pitch-error gain (eq. 11)
    k_psi: float = 5.0  # 1/s, yaw-error gain (eq. 11)
    k_alpha: float = 0.09  # adaptation gain of α̂ (eq. 12)
    k_beta: float = 0.02  # adaptation gain of β̂ (eq. 12)
    delta_theta: float = 5.0  # m, vertical look-ahead Δ_θ
    delta_psi: float = 5.0  # m, horizontal look-ahead Δ_ψ
    u_f_mode: Literal["ground", "literal"] = "ground"  # t^T ṗ (default) or U cψ_e cθ_e (docs/math.md §3.2)

    def __post_init__(self) -> None:
        for name in ("k1", "k_theta", "k_psi", "k_alpha", "k_beta", "delta_theta", "delta_psi"):
            if not getattr(self, name) > 0:
                raise ValueError(f"GuidanceGains.{name} must be > 0, got {getattr(self, name)}")
        if self.u_f_mode not in ("ground", "literal"):
            raise ValueError(f"GuidanceGains.u_f_mode must be 'ground' or 'literal', got {self.u_f_mode!r}")

    def packed(self) -> PackedGuidance:
        """(k1, k_theta, k_psi, k_alpha, k_beta, delta_theta, delta_psi, literal u_f) for :func:`ilos`."""
        return (
            float(self.k1), float(self.k_theta), float(self.k_psi), float(self.k_alpha),
            float(self.k_beta), float(self.delta_theta), float(self.delta_psi), self.u_f_mode == "literal",
        )  # fmt: skip


class GuidanceOut(NamedTuple):
    e: Vec3  # (x_e, y_e, z_e), m, path frame
    e_dot: Vec3  # ė, m/s (exact form)
    u_f: float  # reference-point speed, m/s (eq. 10)
    s_dot: float  # ṡ = u_f / ρ, 1/s
    theta_nav: float  # rad (eq. 8)
    psi_nav: float  # rad (eq. 8)
    alpha_dot: float  # α̂̇, rad/s (eq. 12)
    beta_dot: float  # β̂̇, rad/s (eq. 12)
    q_d: float  # rad/s (eq. 11)
    r_d: float  # rad/s (eq. 11)


@kernel
def ilos(
    x: State, g: Geometry, alpha_hat: float, beta_hat: float, current: Vec3, k: PackedGuidance
) -> GuidanceOut:
    """One evaluation of the ILOS guidance law (docs/math.md §2.3–§3.4; ``k`` packed)."""
    k1, k_theta, k_psi, k_alpha, k_beta, dth, dps, literal = k
    th, ps = x[3], x[4]
    pdot = ground_velocity(x, current)
    t, n, b = frame(g.psi, g.theta)
    dx, dy, dz = x[0] - g.p[0], x[1] - g.p[1], x[2] - g.p[2]
    xe = t[0] * dx + t[1] * dy + t[2] * dz
    ye = n[0] * dx + n[1] * dy
    ze = b[0] * dx + b[1] * dy + b[2] * dz
    tp = t[0] * pdot[0] + t[1] * pdot[1] + t[2] * pdot[2]
    np_ = n[0] * pdot[0] + n[1] * pdot[1]
    bp = b[0] * pdot[0] + b[1] * pdot[1] + b[2] * pdot[2]

    if not literal:
        u_f = tp + k1 * xe
    else:  # literal eq. 10: U cψ_e cθ_e with α = −atan(w/u), β = atan(v/u)
        u, v, w = x[5], x[6], x[7]
        U = math.sqrt(u * u + v * v + w * w)
        theta_e = th - math.atan2(w, u) - g.theta
        psi_e = math.cos(g.theta) * wrap(ps + math.atan2(v, u) - g.psi)
        u_f = U * math.cos(psi_e) * math.cos(theta_e) + k1 * xe
    s_dot = u_f / g.rho
    psi_f_dot = g.dpsi_ds * s_dot
    theta_f_dot = g.dtheta_ds * s_dot
    s_tf, c_tf = math.sin(g.theta), math.cos(g.theta)
    wz = c_tf * psi_f_dot
    wx = -s_tf * psi_f_dot
    e_dot = (wz * ye - theta_f_dot * ze + tp - u_f, -wz * xe + wx * ze + np_, theta_f_dot * xe - wx * ye + bp)

    gamma_fp = math.atan2(-pdot[2], math.sqrt(pdot[0] * pdot[0] + pdot[1] * pdot[1]))
    c_theta_e = math.cos(gamma_fp - g.theta)
    a = ze / dth - alpha_hat
    bb = ye / dps + beta_hat
    theta_nav = g.theta + math.atan(a)
    psi_nav = g.psi - math.atan(bb)
    alpha_dot = -k_alpha * dth * ze / math.sqrt(dth * dth + (ze - dth * alpha_hat) ** 2)
    beta_dot = k_beta * dps * ye * c_theta_e / math.sqrt(dps * dps + (ye + dps * beta_hat) ** 2)
    theta_nav_dot = theta_f_dot + (e_dot[2] / dth - alpha_dot) / (1.0 + a * a)
    psi_nav_dot = psi_f_dot - (e_dot[1] / dps + beta_dot) / (1.0 + bb * bb)
    q_d = -k_theta * (th - theta_nav) + theta_nav_dot
    r_d = math.cos(th) * (-k_psi * wrap(ps - psi_nav) + psi_nav_dot)
    return GuidanceOut((xe, ye, ze), e_dot, u_f, s_dot, theta_nav, psi_nav, alpha_dot, beta_dot, q_d, r_d)
