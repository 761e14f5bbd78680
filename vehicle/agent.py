"""One vehicle's whole control step: plant, measured acceleration, guidance, observer, controller.

State in, state out, no transport and no I/O (DESIGN.md §2). The order of operations is
PAPER.md §6.1; time is t_k = k / rate with an integer step rate, so decimal instants such as the
50 s and 100 s disturbance jumps fall exactly on the grid (§12.5).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

from vehicle.control import IsmcGains, IsmcState, ismc, ismc_init
from vehicle.guidance import GuidanceGains, GuidanceOut, ilos
from vehicle.model import Disturbance, State, Vec3, Vec5, VehicleParams, lumped, rk4_step
from vehicle.observers import Observer
from vehicle.paths import Geometry


@dataclass(frozen=True)
class AgentConfig:
    """Everything fixed about one vehicle for a run."""

    rate: int  # control steps per second (1000 for dt = 1 ms)
    vehicle: VehicleParams
    current: Vec3  # v_c in I, m/s
    disturbance: Disturbance
    guidance: GuidanceGains
    ismc: IsmcGains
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


@dataclass(frozen=True, slots=True)
class AgentState:
    k: int  # step index; t = k / rate
    x: State  # plant state (x, y, z, θ, ψ, u, v, w, q, r)
    s: float  # path parameter
    alpha_hat: float  # α̂, rad
    beta_hat: float  # β̂, rad
    obs: Any  # observer state
    ctrl: IsmcState


class StepOut(NamedTuple):
    """What one step computed at t_k (for recording and for the formation layer)."""

    t: float
    geom: Geometry
    guid: GuidanceOut
    u_d: float
    tau: Vec3
    G_meas: Vec5
    G_hat: Vec5


def agent_init(cfg: AgentConfig, x0: State, s0: float = 0.0) -> AgentState:
    """Initial state: estimators at zero, v̂_r(0) = v_r(0) (PAPER.md §11 rows 15–16)."""
    return AgentState(0, x0, s0, 0.0, 0.0, cfg.observer.init(x0[5:10]), ismc_init())


def agent_step(cfg: AgentConfig, st: AgentState, geom: Geometry, u_d: float) -> tuple[AgentState, StepOut]:
    """Advance one vehicle by one control step dt with surge reference ``u_d`` (m/s).

    ``geom`` is the geometry of the vehicle's path at its parameter, ``path.geometry(st.s)``
    (PAPER.md §6.1 step 1; the caller has it already when it needs ρ for the speed law).
    """
    dt = 1.0 / cfg.rate
    t = st.k / cfg.rate
    x = st.x
    p = cfg.vehicle
    guid = ilos(x, geom, st.alpha_hat, st.beta_hat, cfg.current, cfg.guidance)
    G_meas = lumped(x, cfg.disturbance(t), p)
    G_hat = cfg.observer.estimate(st.obs)
    m = p.m
    tau, ctrl, _ = ismc(
        st.ctrl,
        (x[5], x[8], x[9]),
        (u_d, guid.q_d, guid.r_d),
        (G_hat[0], G_hat[3], G_hat[4]),
        (m[0], m[3], m[4]),
        cfg.ismc,
        dt,
        cfg.tau_max,
    )
    x_next = rk4_step(t, x, tau, dt, p, cfg.current, cfg.disturbance, G_meas)
    minv_tau = (tau[0] / m[0], 0.0, 0.0, tau[1] / m[3], tau[2] / m[4])
    obs = cfg.observer.update(st.obs, x[5:10], G_meas, minv_tau, dt)
    nxt = AgentState(
        st.k + 1,
        x_next,
        st.s + dt * guid.s_dot,
        st.alpha_hat + dt * guid.alpha_dot,
        st.beta_hat + dt * guid.beta_dot,
        obs,
        ctrl,
    )
    return nxt, StepOut(t, geom, guid, u_d, tau, G_meas, G_hat)
