"""The in-process engine: every vehicle in one process (docs/design.md §7), and the scenario → vehicle
configuration that every engine shares.

A run returns ``Trajectory`` dicts (``vehicle.runtime.FIELDS``, sampled every
``rate // record_rate`` steps with the values at t_k before the step) plus the exact per-step
maxima of |τ|.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from channel import keys, wire
from channel.emulation import ChannelEvent, Inbox
from channel.transport import MemoryTransport
from coordinator.clock import windows
from coordinator.scenario import Scenario, VehicleSpec
from vehicle import compiled
from vehicle.agent import AgentConfig
from vehicle.formation import PathPlan
from vehicle.member import SEND_FIELDS, MemberConfig, frac_init, member_init, run_window
from vehicle.model import Disturbance, State
from vehicle.observers import Fosmo, Observer
from vehicle.runtime import FIELDS, Recorder, Sender, SimulationDiverged, Trajectory, VehicleRuntime, warm_up

Progress = Callable[[float, float], None]  # (simulated seconds done, total)


class RunFailed(RuntimeError):
    """The run could not complete; the message says which process or vehicle and why."""


@dataclass(frozen=True)
class Loss:
    """A vehicle that stopped before the end of a run (``run.on_vehicle_loss = "continue"``).

    Its trajectory ends at ``t_s``: the start of the window ``window`` it did not complete.
    """

    vehicle: str
    index: int
    window: int
    t_s: float  # s, simulated
    reason: str
    detected_at: float | None = None  # Unix time (s) the coordinator noticed (distributed engine)

    def as_dict(self) -> dict[str, object]:
        return {"vehicle": self.vehicle, "index": self.index, "window": self.window, "t_s": self.t_s,
                "reason": self.reason, "detected_at": self.detected_at}  # fmt: skip


@dataclass(frozen=True)
class RunResult:
    vehicle: str
    observer: str
    traj: Trajectory
    tau_abs_max: dict[str, float]
    wall_s: float


def prepare_kernels() -> float:
    """Compile the vehicle kernels if this version of them is not in the disk cache yet (saying so
    on stderr, since it takes a while once), else load them; returns the seconds it took."""
    if compiled.JIT and not compiled.cache_is_warm():
        print(f"shoal: compiling the vehicle kernels into {compiled.cache_dir()} (once per version, "
              "about 30 s on two cores)", file=sys.stderr, flush=True)  # fmt: skip
    return warm_up()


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
        tau_max=sc.actuators.tau_max,
    )


def initial_state(v: VehicleSpec) -> State:
    return (*v.initial_pose, *v.initial_velocity)


def run_single(sc: Scenario, observer: str, progress: Progress | None = None, vehicle: int = 0) -> RunResult:
    """Simulate one vehicle of ``sc`` alone on the scenario path with the named observer.

    The vehicle alone, in one-second pieces of the compiled window loop, without a channel: the
    reference the formation engine must reproduce for N = 1.
    """
    spec = sc.vehicles[vehicle]
    cfg = MemberConfig(
        0, make_agent_config(sc, observer), PathPlan(sc.path.build()), ((0.0, 0.0, 0.0),), spec.speed,
        sc.formation, sc.run.steps + 1,
    )  # fmt: skip
    z = member_init(cfg, initial_state(spec), spec.initial_s, spec.initial_s)
    frac = frac_init(cfg)
    rec = Recorder(sc.run.steps, sc.run.rate // sc.run.record_rate)
    packed, none, sends = cfg.packed(), np.zeros((0, 3)), np.empty((1, SEND_FIELDS))
    who = f"vehicle {spec.name} ({observer})"
    rate, steps = sc.run.rate, sc.run.steps
    t0 = time.perf_counter()
    for k0 in range(0, steps, rate):
        status, k, _ = run_window(
            z, frac, min(k0 + rate, steps), packed, none, rec.rows, 0, rec.every, rec.tmax, sends
        )
        if status != 0:
            raise SimulationDiverged(f"{who}: diverged at t = {k / rate:.3f} s")
        if progress is not None:
            progress(min(k0 + rate, steps) / rate, sc.run.duration)
    traj = rec.trajectory(FIELDS)
    return RunResult(spec.name, observer, traj, rec.tau_abs_max(), time.perf_counter() - t0)


@dataclass(frozen=True)
class FormationResult:
    observer: str
    vehicles: dict[str, RunResult]
    channel: dict[str, dict[str, int]]  # per receiver: delivered, superseded, invalid counts
    wall_s: float
    events: dict[str, np.ndarray]  # per receiver: rows (src, seq, t_sent, step, outcome), channel decisions
    errors: tuple[str, ...] = ()  # problems found after the run (e.g. messages missing from the log)
    lost: tuple[Loss, ...] = ()  # vehicles that stopped early, in the order they stopped
    rejected: dict[str, dict[str, int]] = field(default_factory=dict)  # per process: dropped, by reason


def member_configs(sc: Scenario, observer: str) -> list[MemberConfig]:
    plan = PathPlan(
        sc.path.build(),
        None if sc.switch is None else sc.switch.time,
        60.0 if sc.switch is None else sc.switch.circle_radius,
    )
    return [
        MemberConfig(
            i,
            make_agent_config(sc, observer),
            plan,
            v.iota,
            sc.vehicles[0].speed,
            sc.formation,
            sc.send_every(i),
            sc.channel.estimate == "hold",
        )
        for i, v in enumerate(sc.vehicles)
    ]


def make_runtime(sc: Scenario, cfg: MemberConfig, observer: str, keep: str = "all") -> VehicleRuntime:
    """Vehicle ``cfg.index`` of ``sc`` with its inbox; every vehicle knows the others' s(0) (§11 row 16).
    ``keep``: the recorder's rows, ``"all"`` or only the current ``"window"`` (``Recorder``)."""
    prior = {i: v.initial_s for i, v in enumerate(sc.vehicles)}
    v = sc.vehicles[cfg.index]
    inbox = Inbox(cfg.index, sc.run.rate, sc.channel, prior, seed=sc.run.seed)
    every = sc.run.rate // sc.run.record_rate
    return VehicleRuntime(
        cfg, initial_state(v), v.initial_s, inbox, sc.run.steps, every, f"vehicle {v.name} ({observer})", keep
    )


def lockstep_windows(sc: Scenario) -> list[tuple[int, int]]:
    rate = sc.run.rate
    periods = [sc.send_every(i) for i in range(len(sc.vehicles))]
    return list(windows(sc.run.steps, periods, sc.channel.min_delay_steps(rate)))


def _receiver(inbox: Inbox) -> Callable[[str, bytes, bytes | None], None]:
    return lambda _key, payload, attachment: inbox.on_payload(payload, attachment)


def _sender(bus: MemoryTransport, key: str) -> Sender:
    return lambda m, pos: bus.publish(key, wire.encode(m), wire.encode_position(pos))


def run_formation(
    sc: Scenario, observer: str = "fosmo", progress: Progress | None = None, run_id: str = "inprocess"
) -> FormationResult:
    """All vehicles of ``sc`` in one process, exchanging s through the channel layer.

    Window by window (``coordinator.clock``): every vehicle simulates the window, publishing its
    messages on the in-memory transport as it goes. No message sent inside a window is delivered
    inside it, so the order in which the vehicles run a window does not matter, and the result is
    the one every engine that respects the windows produces (the distributed one included).
    """
    cfgs = member_configs(sc, observer)
    rts = [make_runtime(sc, c, observer) for c in cfgs]
    bus = MemoryTransport()
    for rt in rts:
        bus.subscribe(keys.all_path_params(run_id), _receiver(rt.inbox))
    senders = [_sender(bus, keys.path_param(run_id, i)) for i in range(len(rts))]
    events: list[list[ChannelEvent]] = [[] for _ in rts]
    rate = sc.run.rate
    lost: dict[int, Loss] = {}
    t0 = time.perf_counter()
    next_report = 0
    frontier = [0] * len(rts)  # messages of each sender that the channel may decide (Inbox.decide)
    for w, (k0, k1) in enumerate(lockstep_windows(sc)):
        front = tuple(frontier)
        for i, (rt, send, ev) in enumerate(zip(rts, senders, events, strict=True)):
            if i in lost:
                continue
            tmax, counts = rt.rec.tmax.copy(), replace(rt.inbox.stats)
            counts.received_from = dict(counts.received_from)
            try:
                ev += rt.run(k0, k1, send, front)
            except SimulationDiverged as exc:  # the vehicle stops, as its process would (vehicle.process)
                if sc.run.on_vehicle_loss == "abort":
                    raise RunFailed(f"{exc}; run.on_vehicle_loss = 'abort' stops the run") from None
                lost[i] = Loss(sc.vehicles[i].name, i, w, k0 / rate, str(exc))
                rt.rec.tmax, rt.inbox.stats = tmax, counts  # as its process last reported: windows completed
                if len(lost) == len(rts):
                    why = f"every vehicle was lost, the last at t = {k0 / rate:.3f} s: {exc}"
                    raise RunFailed(why) from None
                continue
            frontier[i] = rt.sent
        if progress is not None and (k1 >= next_report or k1 == sc.run.steps):
            progress(k1 / rate, sc.run.duration)
            next_report = k1 + rate
    wall = time.perf_counter() - t0
    vehicles = {}
    for i, (v, rt) in enumerate(zip(sc.vehicles, rts, strict=True)):
        traj = rt.rec.trajectory()
        if i in lost:  # what its process would have published: the windows it completed
            end = rt.rec.row_range(round(lost[i].t_s * rate), round(lost[i].t_s * rate))[0]
            traj = {name: col[:end].copy() for name, col in traj.items()}
        vehicles[v.name] = RunResult(v.name, observer, traj, rt.rec.tau_abs_max(), wall)
    stats = {
        v.name: {"delivered": rt.inbox.stats.delivered, "superseded": rt.inbox.stats.superseded,
                 "invalid": rt.inbox.stats.invalid}
        for v, rt in zip(sc.vehicles, rts, strict=True)
    }  # fmt: skip
    evs = {v.name: events_array(ev) for v, ev in zip(sc.vehicles, events, strict=True)}
    return FormationResult(observer, vehicles, stats, wall, evs, lost=tuple(lost.values()))


def events_array(rows: Sequence[Sequence[float]]) -> np.ndarray:
    """Channel events as an (n, 6) float64 array: src, seq, t_sent (s), step, outcome, delay (s)."""
    return np.array(rows, dtype=np.float64).reshape(-1, 6)
