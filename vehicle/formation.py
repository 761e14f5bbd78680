"""Leader–follower coordination by path parameters (PAPER.md §2.6, §7, §9).

* The coordination error s̃ = ŝ_l − s_f (eq. 33), with ŝ_l the follower's estimate of the leader's
  parameter as received through its inbox (never the leader's state).
* The follower's desired surge (eq. 34): law (A) paper-literal U_l,d + k_Δ f(s̃/δ_s), or law (B)
  radius-corrected (ρ_f(s_f)/ρ_0(s_f))·(U_l,d + k_Δ f(s̃/δ_s)), with f = tanh or arctan (§7.3).
* The per-vehicle reference paths η_r,i(s) = p_f(s) + R_SF(s) ι_i with the time switch of path and
  formation vectors (§9): phase 1 on the base path, after ``switch_time`` a circle tangent to it at
  s_mid (the leader's parameter at the switch).

Speeds in m/s, s dimensionless, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from vehicle.model import Vec3
from vehicle.paths import OffsetPath, Path, tangent_circle

Law = Literal["A", "B"]
Shape = Literal["tanh", "arctan"]


@dataclass(frozen=True, slots=True)
class FormationGains:
    """Coordination parameters (PAPER.md §7.3, §11 rows 7–10)."""

    law: Law = "B"  # (B) radius-corrected (default) or (A) paper-literal
    shape: Shape = "tanh"  # saturation of the correction: tanh (eq. 34) or arctan (Note 3)
    k_delta: float = 1.0  # m/s, k_Δ
    delta_s: float = 1.0  # scale δ_s of s̃ inside the saturation

    def __post_init__(self) -> None:
        if self.law not in ("A", "B"):
            raise ValueError(f"FormationGains.law must be 'A' or 'B', got {self.law!r}")
        if self.shape not in ("tanh", "arctan"):
            raise ValueError(f"FormationGains.shape must be 'tanh' or 'arctan', got {self.shape!r}")
        if not self.k_delta > 0 or not self.delta_s > 0:
            raise ValueError(
                f"FormationGains.k_delta and delta_s must be > 0, got {self.k_delta}, {self.delta_s}"
            )


def coordination_error(s_leader_hat: float, s_follower: float) -> float:
    """s̃ = ŝ_l − s_f (eq. 33): positive when the follower is behind its reference."""
    return s_leader_hat - s_follower


def follower_speed(s_tilde: float, u_leader: float, rho_f: float, rho_0: float, g: FormationGains) -> float:
    """Desired surge U_f,d of a follower (eq. 34, laws A and B of §7.3), m/s.

    ``rho_f`` = ‖∂η_r,f/∂s‖ and ``rho_0`` = ‖∂p_f/∂s‖ at the follower's s_f (§11 row 10).
    """
    sat = math.tanh(s_tilde / g.delta_s) if g.shape == "tanh" else math.atan(s_tilde / g.delta_s)
    u = u_leader + g.k_delta * sat
    return u * (rho_f / rho_0) if g.law == "B" else u


@dataclass(frozen=True, slots=True)
class PathPlan:
    """A time-switched composition of paths shared by the formation (PAPER.md §9).

    Before ``switch_time`` (inclusive: phase 2 starts at the first step with t > switch_time) the
    nominal path is ``base``; after it, the circle of ``circle_radius`` tangent to ``base`` at
    s_mid. ``switch_time = None`` keeps ``base`` for the whole run.
    """

    base: Path
    switch_time: float | None = None
    circle_radius: float = 60.0

    def nominal(self, phase: int, s_mid: float) -> Path:
        return self.base if phase == 0 else tangent_circle(self.base, s_mid, self.circle_radius)

    def phase_at(self, t: float) -> int:
        return 1 if self.switch_time is not None and t > self.switch_time else 0

    def vehicle_path(self, phase: int, s_mid: float, iota: Vec3) -> Path:
        """η_r,i for formation vector ι_i in the given phase (the nominal path itself if ι = 0)."""
        nominal = self.nominal(phase, s_mid)
        return nominal if iota == (0.0, 0.0, 0.0) else OffsetPath(nominal, iota)
