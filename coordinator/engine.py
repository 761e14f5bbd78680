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

from channel import keys, wire
from channel.emulation import Inbox
from channel.transport import MemoryTransport
from coordinator.scenario import Scenario, VehicleSpec
from vehicle.agent import AgentConfig, AgentState, StepOut, agent_init, agent_step
from vehicle.formation import PathPlan
from vehicle.member import MemberConfig, member_init, member_step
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


class _Recorder:
    """Preallocated rows of ``fields``, one every ``every`` steps, plus exact per-step maxima of |τ|."""

    def __init__(self, steps: int, every: int, fields: tuple[str, ...]) -> None:
        self.every = every
        self.fields = fields
        self.rows = np.empty((math.ceil(steps / every), len(fields)))
        self.tmax = [0.0, 0.0, 0.0]

    def add(self, k: int, prev: AgentState, nxt: AgentState, out: StepOut, extra: tuple[float, ...], who: str) -> None:
        tau, tmax = out.tau, self.tmax
        for i in range(3):
            a = abs(tau[i])
            if a > tmax[i]:
                tmax[i] = a
        if k % self.every:
            return
        if not all(map(math.isfinite, nxt.x)):
            raise SimulationDiverged(f"{who}: state not finite after t={out.t:.3f} s: {nxt.x}")
        g = out.guid
        self.rows[k // self.every] = (
            out.t, *prev.x, prev.s, *g.e, *out.geom.p, prev.alpha_hat, prev.beta_hat,
            out.u_d, g.q_d, g.r_d, *tau, *out.G_meas, *out.G_hat, *extra,
        )  # fmt: skip

    def trajectory(self) -> Trajectory:
        return {name: np.ascontiguousarray(self.rows[:, i]) for i, name in enumerate(self.fields)}

    def tau_abs_max(self) -> dict[str, float]:
        return dict(zip(TAU_NAMES, self.tmax, strict=True))


def run_single(sc: Scenario, observer: str, progress: Progress | None = None, vehicle: int = 0) -> RunResult:
    """Simulate one vehicle of ``sc`` alone on the scenario path with the named observer.

    The plain loop over ``agent_step``: the reference the formation engine must reproduce for N = 1.
    """
    spec = sc.vehicles[vehicle]
    cfg = make_agent_config(sc, observer)
    path = sc.path.build()
    st = agent_init(cfg, initial_state(spec), spec.initial_s)
    rec = _Recorder(sc.run.steps, sc.run.rate // sc.run.record_rate, FIELDS)
    t0 = time.perf_counter()
    u_d = spec.speed
    who = f"vehicle {spec.name} ({observer})"
    for k in range(sc.run.steps):
        prev = st
        st, out = agent_step(cfg, st, path.geometry(st.s), u_d)
        rec.add(k, prev, st, out, (), who)
        if progress is not None and k % sc.run.rate == 0:
            progress(k / sc.run.rate, sc.run.duration)
    if progress is not None:
        progress(sc.run.duration, sc.run.duration)
    return RunResult(spec.name, observer, rec.trajectory(), rec.tau_abs_max(), time.perf_counter() - t0)


FORMATION_FIELDS = (*FIELDS, "s_hat_l", "s_tilde", "aoi")


@dataclass(frozen=True)
class FormationResult:
    observer: str
    vehicles: dict[str, RunResult]
    channel: dict[str, dict[str, int]]  # per receiver: delivered, superseded, invalid counts
    wall_s: float


def member_configs(sc: Scenario, observer: str) -> list[MemberConfig]:
    plan = PathPlan(
        sc.path.build(),
        None if sc.switch is None else sc.switch.time,
        60.0 if sc.switch is None else sc.switch.circle_radius,
    )
    send_every = sc.channel.period_steps(sc.run.rate)
    return [
        MemberConfig(i, make_agent_config(sc, observer), plan, v.iota, sc.vehicles[0].speed, sc.formation, send_every)
        for i, v in enumerate(sc.vehicles)
    ]


def run_formation(sc: Scenario, observer: str = "fosmo", progress: Progress | None = None, run_id: str = "inprocess") -> FormationResult:
    """All vehicles of ``sc`` in one process, in lockstep, exchanging s through the channel layer.

    Each step: every inbox delivers what has arrived by t_k, then every vehicle steps (in index
    order) and publishes its message on the in-memory transport. A message sent at t_k is
    delivered at step k + 1 at the earliest, so the order of the vehicles within a step does not
    matter, and the result is the same as in any engine that respects the delivery steps.
    """
    cfgs = member_configs(sc, observer)
    states = [member_init(c, initial_state(v), v.initial_s) for c, v in zip(cfgs, sc.vehicles, strict=True)]
    bus = MemoryTransport()
    prior = {i: st.agent.s for i, st in enumerate(states)}
    inboxes = [Inbox(i, sc.run.rate, sc.channel, prior) for i in range(len(cfgs))]
    for box in inboxes:
        bus.subscribe(keys.all_path_params(run_id), lambda _key, payload, box=box: box.on_payload(payload))
    every = sc.run.rate // sc.run.record_rate
    recs = [_Recorder(sc.run.steps, every, FORMATION_FIELDS) for _ in cfgs]
    whos = [f"vehicle {v.name} ({observer})" for v in sc.vehicles]
    u_lead, rate = sc.vehicles[0].speed, sc.run.rate
    t0 = time.perf_counter()
    for k in range(sc.run.steps):
        t = k / rate
        for box in inboxes:
            box.advance(k)
        for i, cfg in enumerate(cfgs):
            box = inboxes[i]

            def leader_estimate(nominal, box=box, t=t):  # type: ignore[no-untyped-def]
                return box.estimate(0, t, lambda s: u_lead / nominal.geometry(s).rho)

            prev = states[i]
            st, out, msg = member_step(cfg, prev, leader_estimate)
            states[i] = st
            recs[i].add(k, prev.agent, st.agent, out.step, (out.s_leader_hat, out.s_tilde, out.aoi), whos[i])
            if msg is not None:
                bus.publish(keys.path_param(run_id, i), wire.encode(msg))
        if progress is not None and k % rate == 0:
            progress(t, sc.run.duration)
    if progress is not None:
        progress(sc.run.duration, sc.run.duration)
    wall = time.perf_counter() - t0
    vehicles = {
        v.name: RunResult(v.name, observer, r.trajectory(), r.tau_abs_max(), wall)
        for v, r in zip(sc.vehicles, recs, strict=True)
    }
    stats = {
        v.name: {"delivered": b.stats.delivered, "superseded": b.stats.superseded, "invalid": b.stats.invalid}
        for v, b in zip(sc.vehicles, inboxes, strict=True)
    }
    return FormationResult(observer, vehicles, stats, wall)
