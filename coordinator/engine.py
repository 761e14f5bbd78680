"""The in-process engine: vehicles stepped in one process, recorded at a fixed rate.

DESIGN.md §7. A run of one vehicle with one observer returns a ``Trajectory``: a dict of equal-
length float64 arrays named by ``FIELDS``, sampled every ``rate // record_rate`` steps with the
values at t_k (before the step), plus the exact per-step maxima of |τ|.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from coordinator.scenario import Scenario, VehicleSpec
from vehicle.agent import AgentConfig, agent_init, agent_step
from vehicle.model import Disturbance, State
from vehicle.observers import Fosmo, Observer

FIELDS = (
    "t",
    "x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r",
    "s", "xe", "ye", "ze", "xf", "yf", "zf",
    "alpha_hat", "beta_hat", "u_d", "q_d", "r_d",
    "tau_X", "tau_M", "tau_N",
    "G_u", "G_v", "G_w", "G_q", "G_r",
    "Gh_u", "Gh_v", "Gh_w", "Gh_q", "Gh_r",
)  # fmt: skip
TAU_NAMES = ("tau_X", "tau_M", "tau_N")

Trajectory = dict[str, np.ndarray]
Progress = Callable[[float, float], None]  # (simulated seconds done, total)


class SimulationDiverged(RuntimeError):
    """A vehicle's state became NaN or infinite; the message names the vehicle and the time."""


@dataclass(frozen=True)
class RunResult:
    vehicle: str
    observer: str
    traj: Trajectory
    tau_abs_max: dict[str, float]
    wall_s: float


def make_observer(sc: Scenario, name: str) -> Observer:
    """The observer named ``name`` with the scenario's gains (FOSMO horizon = run length + dt)."""
    if name == "fosmo":
        return Fosmo(sc.fosmo, sc.run.dt, sc.run.duration + sc.run.dt)
    if name == "smo":
        return sc.smo
    if name == "ndo":
        return sc.ndo
    raise ValueError(f"unknown observer {name!r}")


def make_agent_config(sc: Scenario, observer: str) -> AgentConfig:
    return AgentConfig(
        rate=sc.run.rate,
        vehicle=sc.vehicle,
        current=sc.current,
        disturbance=Disturbance(sc.disturbance),
        guidance=sc.guidance,
        ismc=sc.ismc,
        observer=make_observer(sc, observer),
    )


def initial_state(v: VehicleSpec) -> State:
    return (*v.initial_pose, *v.initial_velocity)  # type: ignore[return-value]


def run_single(sc: Scenario, observer: str, progress: Progress | None = None, vehicle: int = 0) -> RunResult:
    """Simulate one vehicle of ``sc`` alone on the scenario path with the named observer."""
    spec = sc.vehicles[vehicle]
    cfg = make_agent_config(sc, observer)
    path = sc.path.build()
    st = agent_init(cfg, initial_state(spec))
    steps, every = sc.run.steps, sc.run.rate // sc.run.record_rate
    rows = np.empty((math.ceil(steps / every), len(FIELDS)))
    tmax = [0.0, 0.0, 0.0]
    report_every = sc.run.rate  # once per simulated second
    t0 = time.perf_counter()
    u_d = spec.speed
    for k in range(steps):
        prev = st
        st, out = agent_step(cfg, st, path, u_d)
        tau = out.tau
        for i in range(3):
            a = abs(tau[i])
            if a > tmax[i]:
                tmax[i] = a
        if k % every == 0:
            x = prev.x
            if not all(map(math.isfinite, st.x)):
                raise SimulationDiverged(f"vehicle {spec.name} ({observer}): state not finite at t={out.t:.3f} s: {st.x}")
            g = out.guid
            rows[k // every] = (
                out.t, *x, prev.s, *g.e, *out.geom.p, prev.alpha_hat, prev.beta_hat,
                u_d, g.q_d, g.r_d, *tau, *out.G_meas, *out.G_hat,
            )  # fmt: skip
        if progress is not None and k % report_every == 0:
            progress(k / sc.run.rate, sc.run.duration)
    if progress is not None:
        progress(sc.run.duration, sc.run.duration)
    traj = {name: np.ascontiguousarray(rows[:, i]) for i, name in enumerate(FIELDS)}
    return RunResult(spec.name, observer, traj, dict(zip(TAU_NAMES, tmax, strict=True)), time.perf_counter() - t0)
