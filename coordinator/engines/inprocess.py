"""The in-process engine: every vehicle and the recorder in one process, on the in-memory bus
(docs/design.md §7).

The vehicles are the ``vehicle.service.VehicleService`` a vehicle process runs, the recorder is
the recorder process's ``Recorder``, and the lockstep loop is ``coordinator.engines.lockstep``:
only the transport differs from the distributed engine. The in-memory bus queues what is
published and delivers it, first in first out, when the loop drains it; a grant is delivered to
the vehicles in vehicle order, each simulating its window in turn, and what a window publishes
is delivered after every grant before it, never inside another vehicle's window. That is one of
the orders the distributed engine may see, and a vehicle simulates a window only once it holds
every message of the window's frontier, which were all delivered before the grant (they precede
the acks of the window before), so the order does not matter (docs/design.md §5). Nothing on the
bus is sealed or verified (``channel.auth.UNSEALED``): nothing outside this process can publish
there. The run log goes
to ``log_path`` when one is given, else to a scratch file deleted once read; the result is read
back from it like a distributed run's.
"""

from __future__ import annotations

import contextlib
import json
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from channel import auth
from channel.transport import MemoryTransport
from coordinator.engines.clock import Lockstep
from coordinator.engines.lockstep import ControlPlane, Supervision
from coordinator.engines.options import CHECKPOINT_EVERY_S
from coordinator.engines.results import FormationResult, Progress, RunResult
from coordinator.engines.session import RunSession
from coordinator.recording.live import open_live
from coordinator.recording.recorder import Recorder
from coordinator.recording.resume import Resume, copy_prefix, run_identity
from coordinator.recording.run_record import RunRecord, record_path
from coordinator.recording.runlog import LogWriter, closing_log, read_log
from coordinator.scenario.spec import Scenario
from coordinator.scenario.vehicles import initial_state, make_agent_config, vehicle_setups
from vehicle.fields import FIELDS
from vehicle.formation import PathPlan
from vehicle.member import SEND_FIELDS, MemberConfig, frac_init, member_init, run_window
from vehicle.runtime import SampleBuffer, SimulationDiverged
from vehicle.service import EXIT_FAILED, VehicleService


def run_single(sc: Scenario, observer: str, progress: Progress | None = None, vehicle: int = 0) -> RunResult:
    """Simulate one vehicle of ``sc`` alone on the scenario path with the named observer.

    The vehicle alone, in one-second pieces of the compiled window loop, with no bus, recorder or
    channel: the reference that every engine must reproduce for N = 1, and the bare step that the
    step benchmarks time.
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
    silent = np.zeros(0, dtype=np.int64)  # alone: nothing to send
    who = f"vehicle {spec.name} ({observer})"
    rate, steps = sc.run.rate, sc.run.steps
    t0 = time.perf_counter()
    for k0 in range(0, steps, rate):
        status, k, _ = run_window(
            z, frac, min(k0 + rate, steps), packed, none, silent, rec.rows, 0, rec.every, rec.tmax, sends
        )
        if status != 0:
            raise SimulationDiverged(f"{who}: diverged at t = {k / rate:.3f} s")
        if progress is not None:
            progress(min(k0 + rate, steps) / rate, sc.run.duration)
    traj = rec.trajectory(FIELDS)
    return RunResult(spec.name, observer, traj, rec.tau_abs_max(), time.perf_counter() - t0)


class Hosted:
    """The members of an in-process run (``lockstep.Members``): services on the bus, each vehicle's
    service standing for its process.

    A service that stops itself (a non-finite state, or an exception in its handling of a message:
    ``VehicleService.fail``) has ended as a vehicle process would have exited, with its exit status
    and its last words; the loop loses it by ``run.on_vehicle_loss`` as it loses a process that
    dies. A window that never acks is lost after the hang timeout; one that never returns cannot be
    (it holds the only thread). Nothing can fall silent alone in one process, so nobody proves it
    lives by heartbeat, and there is no recorder process to exit.
    """

    def __init__(self, services: list[VehicleService]) -> None:
        self.services = services

    def exited(self, i: int) -> int | None:
        return self.services[i].exit

    def recorder_exited(self) -> int | None:
        return None

    def last_words(self, i: int) -> str:
        """Why vehicle i stopped itself (it reports that on ``status`` too)."""
        svc = self.services[i]
        return svc.why if svc.exit == EXIT_FAILED else ""

    def remove(self, i: int) -> None:
        self.services[i].close()

    def silent(self) -> dict[int, str]:
        return {}


def run_formation(
    sc: Scenario,
    observer: str = "fosmo",
    progress: Progress | None = None,
    log_path: Path | None = None,
    policy: Supervision | None = None,
    live: int | None = None,
    checkpoint_every: float = CHECKPOINT_EVERY_S,
    resume: Resume | None = None,
) -> FormationResult:
    """Run every vehicle of ``sc`` in this process; the run log goes to ``log_path`` (which must not
    exist; ``run.json`` beside it, ``coordinator.recording.run_record``) or, without one, to a
    scratch file deleted once it is read back: the read-back reads a log on demand and maps the
    trajectories, so memory does not grow with the run's length either way.
    ``policy``: supervision (default: the scenario's loss policy); ``live``: serve the run to Foxglove
    on this port of 127.0.0.1 (``coordinator.recording.live``); ``checkpoint_every``: simulated s
    between the vehicles' checkpoints; ``resume``: continue that interrupted run."""
    if log_path is not None:
        return _run_logged(sc, observer, progress, log_path, True, policy, live, checkpoint_every, resume)
    with tempfile.TemporaryDirectory(prefix="shoal-run-") as scratch:
        path = Path(scratch) / "run.mcap"
        return _run_logged(sc, observer, progress, path, False, policy, live, checkpoint_every, resume)


def _run_logged(
    sc: Scenario,
    observer: str,
    progress: Progress | None,
    path: Path,
    keep: bool,
    policy: Supervision | None,
    live: int | None,
    checkpoint_every: float,
    resume: Resume | None,
) -> FormationResult:
    """``run_formation`` with its log at ``path``; ``keep``: a run's own log (with ``run.json``, and
    fsynced), not a scratch one."""
    key = auth.UNSEALED  # the in-memory bus: only this process publishes there (channel.auth)
    run_id, header = run_identity(sc, observer, "inprocess", resume)
    point = None if resume is None else resume.point
    started = {"run_id": run_id, "engine": "inprocess", "start": time.time(), "status": "running"}
    if resume is not None:
        started["resumed"] = header["resumed"]
    run = RunSession(RunRecord(record_path(path), started) if keep else None, path)
    stream = open(path, "xb")  # noqa: SIM115 — before the record: an existing log is refused, not run
    bus = MemoryTransport()
    with run.running(), closing_log(stream), contextlib.closing(bus):
        run.write()  # running, until it ends: a record (and its room on disk) from the start
        writer = LogWriter(stream, header, json.dumps(header, indent=2).encode(), run_id, durable=keep)
        if resume is not None and point is not None:
            copy_prefix(read_log(resume.source), writer, point)
        recorder = Recorder(writer, run_id, key)
        recorder.listen(bus, recorder.handle)
        with _live_view(live, run_id, key, sc, bus):
            plane = ControlPlane(bus, run_id, key)
            states = None if point is None else point.states
            services = [
                VehicleService.of(s, run_id, bus, key)
                for s in vehicle_setups(sc, observer, checkpoint_every, states)
            ]
            for svc in services:
                svc.open()
            try:
                with run.lockstep(plane):
                    policy = policy or Supervision(sc.run.on_vehicle_loss)
                    outcome = plane.run(sc, Lockstep(), Hosted(services), policy, progress, start=point)
                    plane.stop("run complete")
            finally:
                ok = run.status == "ok"
                recorder.finish("stop" if ok else "abort", recorder.stop[1] if recorder.stop else "")
            run.ended.update({"lost": [x.as_dict() for x in outcome.lost], "wall_s": outcome.wall_s,
                              "rejected": plane.verifier.counts()})  # fmt: skip
    return run.read_back(sc, observer, path, outcome, plane.verifier.counts())


@contextlib.contextmanager
def _live_view(
    live: int | None, run_id: str, key: bytes | None, sc: Scenario, bus: MemoryTransport
) -> Iterator[None]:
    """The run served to Foxglove on port ``live`` of 127.0.0.1 meanwhile (None: not served)."""
    view = (
        None
        if live is None
        else open_live(live, run_id, key, [v.name for v in sc.vehicles], sc.run.rate, bus)
    )
    try:
        yield
    finally:
        if view is not None:
            view.close()
