"""The 5-DOF underactuated AUV (docs/math.md §1), its disturbances and its RK4 step.

State ``x = (x, y, z, theta, psi, u, v, w, q, r)``: position in the NED inertial frame I (m),
pitch and yaw (rad, pitch nose-up positive, roll ≡ 0), and the velocity relative to the water in
the body frame B (m/s for u, v, w; rad/s for q, r). Control ``tau = (tau_X, tau_M, tau_N)`` in
N, N·m, N·m (the sway and heave forces are zero: the vehicle is underactuated). The disturbance
``tau_d = (tau_du, tau_dv, tau_dw, tau_dq, tau_dr)`` has the same units per channel.

The functions marked ``@kernel`` are pure and compiled (``vehicle.compiled``); they take the
parameters as the plain tuples of :meth:`VehicleParams.packed` and the disturbance as the program
of :attr:`Disturbance.program`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vehicle.compiled import inlined, kernel
from vehicle.expressions import check_expression, compile_expression, evaluate

State = tuple[float, float, float, float, float, float, float, float, float, float]
Vec3 = tuple[float, float, float]
Vec5 = tuple[float, float, float, float, float]
PackedParams = tuple[Vec5, Vec5, float]  # (m, d, w_bg) of VehicleParams
Program = tuple[Any, Any, Any, Any, Any]  # (starts, spans, code, consts, stack) of Disturbance

STATE_NAMES = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
CHANNELS = ("u", "v", "w", "q", "r")


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Rigid-body + added-mass inertia and linear damping (docs/math.md §1.2, values §11).

    ``m`` = (m_1..m_5) in kg, kg, kg, kg·m², kg·m²; ``d`` = (d_1..d_5) in kg/s, kg/s, kg/s,
    kg·m²/s, kg·m²/s; ``w_bg`` = W·BG in N·m, the restoring moment being M_g = w_bg·sin θ.
    """

    m: Vec5 = (215.0, 265.0, 265.0, 80.0, 80.0)
    d: Vec5 = (70.0, 100.0, 100.0, 50.0, 50.0)
    w_bg: float = 36.26

    def __post_init__(self) -> None:
        if len(self.m) != 5 or len(self.d) != 5:
            raise ValueError(f"VehicleParams: m and d need 5 entries each, got {self.m}, {self.d}")
        if min(self.m) <= 0 or min(self.d) < 0 or self.w_bg < 0:
            raise ValueError(f"VehicleParams: need m_i > 0, d_i >= 0, w_bg >= 0: {self}")

    def packed(self) -> PackedParams:
        """(m, d, w_bg) as floats, the form the kernels take."""
        return tuple(map(float, self.m)), tuple(map(float, self.d)), float(self.w_bg)  # type: ignore[return-value]


# --- disturbance expressions ---------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class DisturbancePhase:
    """Disturbance expressions (of t in s) valid from ``start`` (s) until the next phase starts.

    Units N for tau_u, tau_v, tau_w and N·m for tau_q, tau_r (docs/math.md §8, §9).
    """

    start: float
    tau_u: str = "0"
    tau_v: str = "0"
    tau_w: str = "0"
    tau_q: str = "0"
    tau_r: str = "0"

    def __post_init__(self) -> None:
        for ch in CHANNELS:
            check_expression(getattr(self, f"tau_{ch}"), f"tau_{ch}")


class Disturbance:
    """A piecewise disturbance schedule, translated once into postfix programs (``vehicle.expressions``).

    Phase k applies for ``start_k <= t < start_{k+1}`` (the Case 1 jumps at 50 s and 100 s are
    evaluated with "t < 50", "t < 100" as written). :attr:`program` is what the kernels take.
    """

    __slots__ = ("phases", "program")

    def __init__(self, phases: Sequence[DisturbancePhase]) -> None:
        if not phases:
            phases = (DisturbancePhase(start=0.0),)
        starts = [p.start for p in phases]
        if starts[0] != 0.0 or any(b <= a for a, b in zip(starts, starts[1:], strict=False)):
            raise ValueError(f"disturbance phases must start at 0 and increase strictly, got {starts}")
        self.phases = tuple(phases)
        code: list[tuple[int, int]] = []
        consts: list[float] = []
        spans: list[tuple[int, int]] = []
        depth = 1
        for p in phases:
            for ch in CHANNELS:
                c, k, d = compile_expression(getattr(p, f"tau_{ch}"), f"tau_{ch}")
                spans.append((len(code), len(code) + len(c)))
                code += [(op, arg + len(consts) if op == 0 else arg) for op, arg in c]
                consts += k
                depth = max(depth, d)
        self.program: Program = (
            np.array(starts, dtype=np.float64),
            np.array(spans, dtype=np.int64).reshape(-1, 2),
            np.array(code, dtype=np.int64).reshape(-1, 2),
            np.array(consts or [0.0], dtype=np.float64),
            np.zeros(depth, dtype=np.float64),
        )

    def __call__(self, t: float) -> Vec5:
        """tau_d(t) = (tau_du, tau_dv, tau_dw, tau_dq, tau_dr)."""
        return disturbance_at(self.program, float(t))


@inlined
def disturbance_at(prog: Program, t: float) -> Vec5:
    """τ_d(t) of the phase that holds at t (N, N·m)."""
    starts, spans, code, consts, stack = prog
    k = starts.shape[0] - 1
    while t < starts[k]:
        k -= 1
    i = 5 * k
    return (
        evaluate(code, consts, spans[i, 0], spans[i, 1], t, stack),
        evaluate(code, consts, spans[i + 1, 0], spans[i + 1, 1], t, stack),
        evaluate(code, consts, spans[i + 2, 0], spans[i + 2, 1], t, stack),
        evaluate(code, consts, spans[i + 3, 0], spans[i + 3, 1], t, stack),
        evaluate(code, consts, spans[i + 4, 0], spans[i + 4, 1], t, stack),
    )


@kernel
def sgn(x: float) -> float:
    """sgn(x): 1, −1 or 0."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


# --- kinematics and dynamics ---------------------------------------------------------------


@kernel
def ground_velocity(x: State, current: Vec3) -> Vec3:
    """ṗ = R_z(ψ) R_y(θ) [u, v, w]^T + v_c (docs/math.md §1.1), m/s in I."""
    th, ps, u, v, w = x[3], x[4], x[5], x[6], x[7]
    ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    a = u * ct + w * st
    return (a * cp - v * sp + current[0], a * sp + v * cp + current[1], -u * st + w * ct + current[2])


@kernel
def lumped(x: State, tau_d: Vec5, p: PackedParams) -> Vec5:
    """G(v_r, η, t) = v̇_r − M⁻¹τ (docs/math.md §1.3): the dynamics without τ.

    This is also the acceleration "measurement" G_meas the observers take (m/s², rad/s²).
    """
    th, u, v, w, q, r = x[3], x[5], x[6], x[7], x[8], x[9]
    (m1, m2, m3, m4, m5), (d1, d2, d3, d4, d5), w_bg = p
    return (
        (m2 * v * r - m3 * w * q - d1 * u + tau_d[0]) / m1,
        (-m1 * u * r - d2 * v + tau_d[1]) / m2,
        (m1 * u * q - d3 * w + tau_d[2]) / m3,
        ((m3 - m1) * u * w - d4 * q - w_bg * math.sin(th) + tau_d[3]) / m4,
        ((m1 - m2) * u * v - d5 * r + tau_d[4]) / m5,
    )


@kernel
def deriv(x: State, g: Vec5, tau: Vec3, p: PackedParams, current: Vec3) -> State:
    """ẋ from x and G(x, t) (the lumped term already includes τ_d(t))."""
    th, ps, u, v, w = x[3], x[4], x[5], x[6], x[7]
    ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    a = u * ct + w * st
    m = p[0]
    return (
        a * cp - v * sp + current[0],
        a * sp + v * cp + current[1],
        -u * st + w * ct + current[2],
        x[8],
        x[9] / ct,
        g[0] + tau[0] / m[0],
        g[1],
        g[2],
        g[3] + tau[1] / m[3],
        g[4] + tau[2] / m[4],
    )


@kernel
def rhs(t: float, x: State, tau: Vec3, p: PackedParams, current: Vec3, dist: Program) -> State:
    """ẋ = f(t, x, τ) for the full 10-state model (docs/math.md §1.1–§1.2)."""
    return deriv(x, lumped(x, disturbance_at(dist, t), p), tau, p, current)


@kernel
def _axpy(x: State, h: float, k: State) -> State:
    return (
        x[0] + h * k[0],
        x[1] + h * k[1],
        x[2] + h * k[2],
        x[3] + h * k[3],
        x[4] + h * k[4],
        x[5] + h * k[5],
        x[6] + h * k[6],
        x[7] + h * k[7],
        x[8] + h * k[8],
        x[9] + h * k[9],
    )


@kernel
def rk4_step(
    x: State, tau: Vec3, dt: float, p: PackedParams, current: Vec3, g0: Vec5, d_mid: Vec5, d_end: Vec5
) -> State:
    """One classical RK4 step over [t, t + dt] with τ held (zero-order hold, docs/math.md §6.1 step 6).

    ``g0`` = G(x, t), which the caller has already (it is the observer's G_meas); ``d_mid`` and
    ``d_end`` are τ_d at the stage times t + dt/2 and t + dt.
    """
    h2 = 0.5 * dt
    k1 = deriv(x, g0, tau, p, current)
    x2 = _axpy(x, h2, k1)
    k2 = deriv(x2, lumped(x2, d_mid, p), tau, p, current)
    x3 = _axpy(x, h2, k2)
    k3 = deriv(x3, lumped(x3, d_mid, p), tau, p, current)
    x4 = _axpy(x, dt, k3)
    k4 = deriv(x4, lumped(x4, d_end, p), tau, p, current)
    h6 = dt / 6.0
    return (
        x[0] + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        x[1] + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        x[2] + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
        x[3] + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
        x[4] + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
        x[5] + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
        x[6] + h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]),
        x[7] + h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
        x[8] + h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8]),
        x[9] + h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9]),
    )
