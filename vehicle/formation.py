"""Leader–follower coordination by path parameters (docs/math.md §2.6, §7, §9).

* The coordination error s̃ = ŝ_l − s_f (eq. 33), with ŝ_l the follower's estimate of the leader's
  parameter as received through its inbox (never the leader's state).
* The follower's desired surge (eq. 34): law (A) paper-literal U_l,d + k_Δ f(s̃/δ_s), or law (B)
  radius-corrected (ρ_f(s_f)/ρ_0(s_f))·(U_l,d + k_Δ f(s̃/δ_s)), with f = tanh or arctan.
* The follower's estimate ŝ_l between messages (§7.2): the last value held, extrapolated at the
  rate of its s, or integrated along the nominal path (ds/dt = U_l,d / ρ_0(s), classic RK4).
* The per-vehicle reference paths η_r,i(s) = p_f(s) + R_SF(s) ι_i with the time switch of path and
  formation vectors: phase 1 on the base path, after ``switch_time`` a circle tangent to it at
  s_mid (the leader's parameter at the switch).

Speeds in m/s, s dimensionless, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from vehicle.compiled import kernel
from vehicle.model import Vec3
from vehicle.paths import (
    Circle,
    Helix,
    OffsetPath,
    Packed,
    SCurve,
    path_geometry,
    path_rho,
    tangent_circle,
    unpack,
    with_offset,
)

Law = Literal["A", "B"]
Shape = Literal["tanh", "arctan"]
PackedFormation = tuple[bool, bool, float, float]  # (law B, arctan, k_Δ, δ_s)

ESTIMATES = ("extrapolate", "hold", "path")
"""The estimates of a neighbour's s between messages (``channel.estimate``), by their code."""
EXTRAPOLATE, HOLD, PATH = range(3)
FLOW_STEP = 0.05
"""s, the longest RK4 step of :func:`parameter_flow` (its error over 10 s of the Case 2 S-curve is
below 3e-12 in s, as small as the rounding of the steps: docs/math.md §7.2)."""


@dataclass(frozen=True, slots=True)
class FormationGains:
    """Coordination parameters (docs/math.md §7.3; defaults §11)."""

    law: Law = "B"  # (B) radius-corrected (default) or (A) paper-literal
    shape: Shape = "tanh"  # saturation of the correction: tanh (eq. 34) or arctan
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

    def packed(self) -> PackedFormation:
        """(law is B, shape is arctan, k_Δ, δ_s) for :func:`follower_speed`."""
        return self.law == "B", self.shape == "arctan", float(self.k_delta), float(self.delta_s)


@kernel
def coordination_error(s_leader_hat: float, s_follower: float) -> float:
    """s̃ = ŝ_l − s_f (eq. 33): positive when the follower is behind its reference."""
    return s_leader_hat - s_follower


@kernel
def follower_speed(s_tilde: float, u_leader: float, rho_f: float, rho_0: float, g: PackedFormation) -> float:
    """Desired surge U_f,d of a follower (eq. 34, laws A and B), m/s; ``g`` packed.

    ``rho_f`` = ‖∂η_r,f/∂s‖ and ``rho_0`` = ‖∂p_f/∂s‖ at the follower's s_f.
    """
    law_b, arctan, k_delta, delta_s = g
    sat = math.atan(s_tilde / delta_s) if arctan else math.tanh(s_tilde / delta_s)
    u = u_leader + k_delta * sat
    return u * (rho_f / rho_0) if law_b else u


@kernel
def parameter_step(path: Packed, s: float, u: float, h: float) -> float:
    """One classic RK4 step of h seconds of ds/dt = u / ρ(s) on ``path`` from s (u in m/s)."""
    k1 = u / path_rho(path, s)
    k2 = u / path_rho(path, s + 0.5 * h * k1)
    k3 = u / path_rho(path, s + 0.5 * h * k2)
    k4 = u / path_rho(path, s + h * k3)
    return s + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@kernel
def parameter_flow(path: Packed, s: float, u: float, age: float) -> float:
    """s after ``age`` seconds of ds/dt = u / ρ(s) on ``path``: RK4 in the fewest equal steps of
    at most :data:`FLOW_STEP` (one step of 0 for age 0)."""
    n = max(1, math.ceil(abs(age) / FLOW_STEP))
    h = age / n
    for _ in range(n):
        s = parameter_step(path, s, u, h)
    return s


@kernel
def predict(
    code: int, nominal: Packed, s_m: float, age: float, u: float, carried: float, fresh: bool
) -> float:
    """The estimate ŝ of a neighbour's s from its message s_m sent ``age`` seconds ago (docs/math.md
    §7.2), for estimate ``code`` (:data:`ESTIMATES`) and the neighbour's nominal speed u (m/s):
    :data:`HOLD` s_m; :data:`EXTRAPOLATE` s_m + (u / ρ_0(s_m)) age; :data:`PATH` the solution of
    ds/dt = u / ρ_0(s) from s_m: :func:`parameter_flow` over the age when the message is ``fresh``,
    else the value ``carried`` from the previous step by one :func:`parameter_step`."""
    if code == HOLD:
        return s_m
    if code == PATH:
        return parameter_flow(nominal, s_m, u, age) if fresh else carried
    return s_m + u / path_geometry(nominal, s_m).rho * age


@dataclass(frozen=True, slots=True)
class PathPlan:
    """A time-switched composition of paths shared by the formation (docs/math.md §9).

    Before ``switch_time`` (inclusive: phase 2 starts at the first step with t > switch_time) the
    nominal path is ``base``; after it, the circle of ``circle_radius`` tangent to ``base`` at
    s_mid. ``switch_time = None`` keeps ``base`` for the whole run.
    """

    base: Helix | SCurve | Circle
    switch_time: float | None = None
    circle_radius: float = 60.0

    def nominal(self, phase: int, s_mid: float) -> Helix | SCurve | Circle:
        if phase == 0:
            return self.base
        circle = unpack(tangent_circle(self.base.packed(), float(s_mid), float(self.circle_radius)))
        assert isinstance(circle, Circle)
        return circle

    def phase_at(self, t: float) -> int:
        return 1 if self.switch_time is not None and t > self.switch_time else 0

    def vehicle_path(self, phase: int, s_mid: float, iota: Vec3) -> Helix | SCurve | Circle | OffsetPath:
        """η_r,i for formation vector ι_i in the given phase (the nominal path itself if ι = 0)."""
        return unpack(with_offset(self.nominal(phase, s_mid).packed(), tuple(map(float, iota))))  # type: ignore[arg-type]
