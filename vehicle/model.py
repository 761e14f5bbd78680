"""The 5-DOF underactuated AUV of PAPER.md §1, its disturbances and its RK4 step.

State ``x = (x, y, z, theta, psi, u, v, w, q, r)``: position in the NED inertial frame I (m),
pitch and yaw (rad, pitch nose-up positive, roll ≡ 0), and the velocity relative to the water in
the body frame B (m/s for u, v, w; rad/s for q, r). Control ``tau = (tau_X, tau_M, tau_N)`` in
N, N·m, N·m (the sway and heave forces are zero: the vehicle is underactuated). The disturbance
``tau_d = (tau_du, tau_dv, tau_dw, tau_dq, tau_dr)`` has the same units per channel.

Every function here is pure and works on tuples of Python floats: one vehicle step is a few
hundred scalar operations, for which numpy's per-call overhead would dominate.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

State = tuple[float, float, float, float, float, float, float, float, float, float]
Vec3 = tuple[float, float, float]
Vec5 = tuple[float, float, float, float, float]

STATE_NAMES = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
CHANNELS = ("u", "v", "w", "q", "r")


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Rigid-body + added-mass inertia and linear damping (PAPER.md §1.2, values §11 rows 2–4).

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

    @property
    def m_inv(self) -> Vec5:
        """M⁻¹ diagonal (1/kg, 1/(kg·m²))."""
        m = self.m
        return (1.0 / m[0], 1.0 / m[1], 1.0 / m[2], 1.0 / m[3], 1.0 / m[4])


# --- disturbance expressions ---------------------------------------------------------------

_FUNCS: dict[str, Callable[[float], float]] = {
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "exp": math.exp,
    "sqrt": math.sqrt,
    "tanh": math.tanh,
    "abs": abs,
}
_CONSTS = {"pi": math.pi}
_ALLOWED_NODES = (
    ast.Expression,
    ast.BinOp,
    ast.UnaryOp,
    ast.Add,
    ast.Sub,
    ast.Mult,
    ast.Div,
    ast.Pow,
    ast.USub,
    ast.UAdd,
    ast.Constant,
    ast.Name,
    ast.Load,
    ast.Call,
)


def check_expression(text: str, where: str) -> ast.Expression:
    """Parse a disturbance expression of time ``t`` (s) and refuse anything but arithmetic.

    Allowed: numbers, ``t``, ``pi``, ``+ - * / **``, and the functions sin, cos, tan, exp,
    sqrt, tanh, abs. Raises ``ValueError`` naming ``where`` and the offending part.
    """
    try:
        tree = ast.parse(text.strip() or "0", mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"{where}: not an expression of t: {text!r} ({exc.msg})") from None
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED_NODES):
            raise ValueError(f"{where}: {type(node).__name__} not allowed in {text!r}")
        if isinstance(node, ast.Constant) and (
            isinstance(node.value, bool) or not isinstance(node.value, int | float)
        ):
            raise ValueError(f"{where}: only numbers allowed, got {node.value!r} in {text!r}")
        if isinstance(node, ast.Name) and node.id != "t" and node.id not in _FUNCS and node.id not in _CONSTS:
            allowed = ", ".join(["t", *_CONSTS, *_FUNCS])
            raise ValueError(f"{where}: unknown name {node.id!r} in {text!r} (allowed: {allowed})")
        if isinstance(node, ast.Call) and (
            not isinstance(node.func, ast.Name)
            or node.func.id not in _FUNCS
            or len(node.args) != 1
            or node.keywords
        ):
            raise ValueError(f"{where}: only one-argument calls of {sorted(_FUNCS)} allowed in {text!r}")
    return tree


@dataclass(frozen=True, slots=True)
class DisturbancePhase:
    """Disturbance expressions (of t in s) valid from ``start`` (s) until the next phase starts.

    Units N for tau_u, tau_v, tau_w and N·m for tau_q, tau_r (PAPER.md §8, §9).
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
    """A piecewise disturbance schedule, compiled once to Python functions of t.

    Phase k applies for ``start_k <= t < start_{k+1}`` (PAPER.md §12.5: the Case 1 jumps at
    50 s and 100 s are evaluated with "t < 50", "t < 100" as written).
    """

    __slots__ = ("_funcs", "_starts", "phases")

    def __init__(self, phases: Sequence[DisturbancePhase]) -> None:
        if not phases:
            phases = (DisturbancePhase(start=0.0),)
        starts = [p.start for p in phases]
        if starts[0] != 0.0 or any(b <= a for a, b in zip(starts, starts[1:], strict=False)):
            raise ValueError(f"disturbance phases must start at 0 and increase strictly, got {starts}")
        self.phases = tuple(phases)
        self._starts = tuple(starts)
        self._funcs = tuple(self._compile(p) for p in phases)

    @staticmethod
    def _compile(p: DisturbancePhase) -> Callable[[float], Vec5]:
        body = ", ".join(f"({getattr(p, 'tau_' + ch).strip() or '0'})" for ch in CHANNELS)
        code = compile(f"lambda t: ({body})", "<disturbance>", "eval")
        fn: Callable[[float], Vec5] = eval(code, {"__builtins__": {}, **_FUNCS, **_CONSTS})  # noqa: S307 (AST-checked above)
        return fn

    def __call__(self, t: float) -> Vec5:
        """tau_d(t) = (tau_du, tau_dv, tau_dw, tau_dq, tau_dr)."""
        starts = self._starts
        k = len(starts) - 1
        while t < starts[k]:
            k -= 1
        v = self._funcs[k](t)
        return (float(v[0]), float(v[1]), float(v[2]), float(v[3]), float(v[4]))


# --- kinematics and dynamics ---------------------------------------------------------------


def ground_velocity(x: State, current: Vec3) -> Vec3:
    """ṗ = R_z(ψ) R_y(θ) [u, v, w]^T + v_c (PAPER.md eq. 2, §1.1), m/s in I."""
    th, ps, u, v, w = x[3], x[4], x[5], x[6], x[7]
    ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    a = u * ct + w * st
    return (a * cp - v * sp + current[0], a * sp + v * cp + current[1], -u * st + w * ct + current[2])


def lumped(x: State, tau_d: Vec5, p: VehicleParams) -> Vec5:
    """G(v_r, η, t) = v̇_r − M⁻¹τ (PAPER.md §1.3): the right-hand side of §1.2 without τ.

    This is also the acceleration "measurement" G_meas of PAPER.md §4.1 (units m/s², rad/s²).
    """
    th, u, v, w, q, r = x[3], x[5], x[6], x[7], x[8], x[9]
    m1, m2, m3, m4, m5 = p.m
    d1, d2, d3, d4, d5 = p.d
    return (
        (m2 * v * r - m3 * w * q - d1 * u + tau_d[0]) / m1,
        (-m1 * u * r - d2 * v + tau_d[1]) / m2,
        (m1 * u * q - d3 * w + tau_d[2]) / m3,
        ((m3 - m1) * u * w - d4 * q - p.w_bg * math.sin(th) + tau_d[3]) / m4,
        ((m1 - m2) * u * v - d5 * r + tau_d[4]) / m5,
    )


def rhs(t: float, x: State, tau: Vec3, p: VehicleParams, current: Vec3, dist: Disturbance) -> State:
    """ẋ = f(t, x, τ) for the full 10-state model (PAPER.md eqs. 2 and 3)."""
    return _deriv(x, lumped(x, dist(t), p), tau, p, current)


def _deriv(x: State, g: Vec5, tau: Vec3, p: VehicleParams, current: Vec3) -> State:
    """ẋ from x and G(x, t) (the lumped term already includes τ_d(t))."""
    th, ps, u, v, w = x[3], x[4], x[5], x[6], x[7]
    ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    a = u * ct + w * st
    m = p.m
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


def rk4_step(
    t: float,
    x: State,
    tau: Vec3,
    dt: float,
    p: VehicleParams,
    current: Vec3,
    dist: Disturbance,
    g0: Vec5 | None = None,
) -> State:
    """One classical RK4 step over [t, t + dt] with τ held (zero-order hold, PAPER.md §6.1 step 6).

    The disturbance is evaluated at the stage times t, t + dt/2, t + dt. ``g0`` = G(x, t) if
    already known (it is the observer's G_meas; saves one evaluation).
    """
    h2 = 0.5 * dt
    d_mid = dist(t + h2)
    k1 = _deriv(x, lumped(x, dist(t), p) if g0 is None else g0, tau, p, current)
    x2 = _axpy(x, h2, k1)
    k2 = _deriv(x2, lumped(x2, d_mid, p), tau, p, current)
    x3 = _axpy(x, h2, k2)
    k3 = _deriv(x3, lumped(x3, d_mid, p), tau, p, current)
    x4 = _axpy(x, dt, k3)
    k4 = _deriv(x4, lumped(x4, dist(t + dt), p), tau, p, current)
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
