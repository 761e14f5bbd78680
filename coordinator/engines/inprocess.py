"""The in-process engine: every vehicle in one process (docs/design.md §7), and the scenario → vehicle
configuration that every engine shares.

A run returns ``Trajectory`` dicts (``vehicle.runtime.FIELDS``, sampled every
``rate // record_rate`` steps with the values at t_k before the step) plus the exact per-step
maxima of |τ|.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from channel import keys, wire
from channel.emulation import ChannelEvent, Inbox
from channel.transport import MemoryTransport
from coordinator.engines.results import FormationResult, Loss, Progress, RunFailed, RunResult, events_array
from coordinator.scenario.spec import Scenario
from coordinator.scenario.vehicles import (
    initial_state,
    lockstep_windows,
    make_agent_config,
    make_runtime,
    member_configs,
)
from vehicle import compiled
from vehicle.formation import PathPlan
from vehicle.member import SEND_FIELDS, MemberConfig, frac_init, member_init, run_window
from vehicle.runtime import FIELDS, SampleBuffer, Sender, SimulationDiverged, warm_up


def prepare_kernels() -> float:
    """Compile the vehicle kernels if this version of them is not in the disk cache yet (saying so
    on stderr, since it takes a while once), else load them; returns the seconds it took."""
    if compiled.JIT and not compiled.cache_is_warm():
        print(f"shoal: compiling the vehicle kernels into {compiled.cache_dir()} (once per version, "
              "about 30 s on two cores)", file=sys.stderr, flush=True)  # fmt: skip
    return warm_up()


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
    rec = SampleBuffer(sc.run.steps, sc.run.rate // sc.run.record_rate)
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


def _receiver(inbox: Inbox) -> Callable[[str, bytes, bytes | None], None]:
    return lambda _key, payload, attachment: inbox.on_payload(payload, attachment)


def _sender(bus: MemoryTransport, key: str) -> Sender:
    return lambda m, pos: bus.publish(key, wire.encode(m), wire.encode_position(pos))


def run_formation(
    sc: Scenario, observer: str = "fosmo", progress: Progress | None = None, run_id: str = "inprocess"
) -> FormationResult:
    """All vehicles of ``sc`` in one process, exchanging s through the channel layer.

    Window by window (``coordinator.engines.clock``): every vehicle simulates the window, publishing its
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
