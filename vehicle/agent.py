"""One vehicle's whole control step: plant, measured acceleration, guidance, observer, controller.

State in, state out, no transport and no I/O (docs/design.md §2). The order of operations
is the one of docs/math.md §6.1; time is t_k = k / rate with an integer step rate, so
decimal instants such as the 50 s and 100 s disturbance jumps fall exactly on the grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

from vehicle.compiled import inlined
from vehicle.control import NO_LIMIT, IsmcState, PackedIsmc, ismc
from vehicle.fractional import PackedKernel
from vehicle.guidance import GuidanceGains, GuidanceOut, PackedGuidance, ilos
from vehicle.model import (
    Disturbance,
    PackedParams,
    Program,
    State,
    Vec3,
    Vec5,
    VehicleParams,
    disturbance_at,
    lumped,
    rk4_step,
)  # fmt: skip
from vehicle.observers import Observer, PackedGains, observer_update
from vehicle.paths import Geometry


class PackedAgent(NamedTuple):
    """What :func:`agent_step` takes: :class:`AgentConfig` as the plain values a kernel reads by name."""

    rate: int  # control steps per second
    vehicle: PackedParams  # VehicleParams.packed
    current: Vec3  # v_c in I, m/s
    disturbance: Program  # Disturbance.program
    guidance: PackedGuidance
    ismc: PackedIsmc
    observer_code: int  # Observer.code
    observer: PackedGains  # Observer.packed
    soe: PackedKernel  # Observer.soe: the SOE coefficients of its fractional memory
    tau_max: Vec3  # actuator limits (N, N·m, N·m); NO_LIMIT for none


StepResult = tuple[State, float, float, float, Vec5, Vec5, Vec5, IsmcState, GuidanceOut, Vec3, Vec5, Vec5]


@dataclass(frozen=True)
class AgentConfig:
    """Everything fixed about one vehicle for a run."""

    rate: int  # control steps per second (1000 for dt = 1 ms)
    vehicle: VehicleParams
    current: Vec3  # v_c in I, m/s
    disturbance: Disturbance
    guidance: GuidanceGains
    ismc: Any  # IsmcGains
    observer: Observer
    tau_max: Vec3 | None = None  # actuator limits (N, N·m, N·m); None = unlimited (the paper)

    def __post_init__(self) -> None:
        if self.rate <= 0:
            raise ValueError(
                f"AgentConfig.rate must be a positive number of steps per second, got {self.rate}"
            )

    @property
    def dt(self) -> float:
        return 1.0 / self.rate

    def packed(self) -> PackedAgent:
        """What :func:`agent_step` takes."""
        (cx, cy, cz), (lx, ly, lz) = self.current, NO_LIMIT if self.tau_max is None else self.tau_max
        current, tau_max = (float(cx), float(cy), float(cz)), (float(lx), float(ly), float(lz))
        return PackedAgent(
            int(self.rate), self.vehicle.packed(), current, self.disturbance.program, self.guidance.packed(),
            self.ismc.packed(), int(self.observer.code), self.observer.packed(), self.observer.soe(), tau_max,
        )  # fmt: skip


@inlined
def agent_step(
    k: int, x: State, s: float, alpha_hat: float, beta_hat: float,
    v_hat: Vec5, G_hat: Vec5, omega_hat: Vec5, frac: Any, ctrl: IsmcState,
    geom: Geometry, u_d: float, tau_d: Vec5, cfg: PackedAgent, scratch: Any,
) -> StepResult:  # fmt: skip
    """Advance one vehicle from step k to k + 1 with surge reference ``u_d`` (m/s).

    ``tau_d`` is the disturbance at t_k (the previous step's value at its end, or
    ``disturbance_at(dist, k / rate)``). The RK4 stages take it at t_k + dt/2 = (2k + 1)/(2 rate)
    and t_k + dt = (k + 1)/rate, instants of the half-step grid, so the value at the end of a
    step is the one at the start of the next: two evaluations per step.

    ``geom`` is the geometry of the vehicle's path at s (docs/math.md §6.1 step 1); the
    observer's fractional memory ``frac`` holds k samples and is advanced in place; ``scratch``
    is the observer's 3 × 5 work array. Returns the
    next (x, s, α̂, β̂, v̂_r, Ĝ, ω̂, controller state), what the step computed at t_k (the
    guidance output, τ and G_meas) and τ_d at t_{k+1}.
    """
    rate, p, dist = cfg.rate, cfg.vehicle, cfg.disturbance
    dt = 1.0 / rate
    m = p[0]
    guid = ilos(x, geom, alpha_hat, beta_hat, cfg.current, cfg.guidance)
    G_meas = lumped(x, tau_d, p)
    tau, ctrl_next, _ = ismc(
        ctrl, (x[5], x[8], x[9]), (u_d, guid.q_d, guid.r_d), (G_hat[0], G_hat[3], G_hat[4]),
        (m[0], m[3], m[4]), cfg.ismc, dt, cfg.tau_max,
    )  # fmt: skip
    d_mid = disturbance_at(dist, (2 * k + 1) / (2 * rate))
    d_end = disturbance_at(dist, (k + 1) / rate)
    x_next = rk4_step(x, tau, dt, p, cfg.current, G_meas, d_mid, d_end)
    minv_tau = (tau[0] / m[0], 0.0, 0.0, tau[1] / m[3], tau[2] / m[4])
    v_r = (x[5], x[6], x[7], x[8], x[9])
    vh, gh, om = observer_update(
        cfg.observer_code, v_hat, G_hat, omega_hat, frac, k, v_r, G_meas, minv_tau, dt, cfg.observer, cfg.soe,
        scratch,
    )  # fmt: skip
    return (
        x_next, s + dt * guid.s_dot, alpha_hat + dt * guid.alpha_dot, beta_hat + dt * guid.beta_dot,
        vh, gh, om, ctrl_next, guid, tau, G_meas, d_end,
    )  # fmt: skip
