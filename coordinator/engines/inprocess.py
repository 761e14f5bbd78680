"""The in-process engine: every vehicle and the recorder in one process, on the in-memory bus
(docs/design.md §7).

The vehicles are the ``vehicle.service.VehicleService`` a vehicle process runs, the recorder is
the recorder process's ``Recorder``, and the lockstep loop is ``coordinator.engines.lockstep``:
only the transport differs from the distributed engine. On the in-memory bus a grant is served
by every vehicle before its ``publish`` returns, in vehicle order, which is one of the orders the
distributed engine may see; no message sent inside a window is delivered inside it, so the
order does not matter (docs/design.md §5). The run log goes to ``log_path`` when one is given,
else to a scratch file deleted once read; the result is read back from it like a distributed run's.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path
from typing import IO

import numpy as np

from channel import auth
from channel.transport import MemoryTransport
from coordinator.engines.clock import Lockstep
from coordinator.engines.lockstep import ControlPlane, Supervision
from coordinator.engines.options import CHECKPOINT_EVERY_S
from coordinator.engines.readback import read_back
from coordinator.engines.results import FormationResult, Progress, RunFailed, RunResult
from coordinator.recording.live import open_live
from coordinator.recording.recorder import Recorder
from coordinator.recording.resume import Resume, copy_prefix, run_identity
from coordinator.recording.run_record import RunRecord, completed_status, record_path
from coordinator.recording.runlog import LogWriter, read_log
from coordinator.scenario.spec import Scenario
from coordinator.scenario.vehicles import initial_state, make_agent_config, vehicle_setups
from vehicle import compiled
from vehicle.fields import FIELDS
from vehicle.formation import PathPlan
from vehicle.member import SEND_FIELDS, MemberConfig, frac_init, member_init, run_window
from vehicle.runtime import SampleBuffer, SimulationDiverged, warm_up
from vehicle.service import VehicleService


def prepare_kernels() -> float:
    """Compile the vehicle kernels if this version of them is not in the disk cache yet (saying so
    on stderr, since it takes a while once), else load them; returns the seconds it took."""
    if compiled.JIT and not compiled.cache_is_warm():
        print(f"shoal: compiling the vehicle kernels into {compiled.cache_dir()} (once per version, "
              "about 30 s on two cores)", file=sys.stderr, flush=True)  # fmt: skip
    return warm_up()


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
    """The members of an in-process run: services on the bus, no processes to watch."""

    def __init__(self, services: list[VehicleService]) -> None:
        self.services = services

    def exited(self, i: int) -> int | None:
        return None

    def recorder_exited(self) -> int | None:
        return None

    def last_words(self, i: int) -> str:
        return ""

    def remove(self, i: int) -> None:
        self.services[i].close()

    def silent(self) -> dict[int, str]:
        return {}  # one process: nobody can die alone, so nobody needs to prove it lives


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
    key = auth.new_key()
    run_id, header = run_identity(sc, observer, "inprocess", resume)
    point = None if resume is None else resume.point
    stream: IO[bytes] = open(path, "xb")  # noqa: SIM115 — closed below
    started = {"run_id": run_id, "engine": "inprocess", "start": time.time()}
    if resume is not None:
        started["resumed"] = header["resumed"]
    record = RunRecord(record_path(path), started) if keep else None
    bus = MemoryTransport()
    status = "failed"
    view = None
    try:
        writer = LogWriter(stream, header, json.dumps(header, indent=2).encode(), run_id, durable=keep)
        if resume is not None and point is not None:
            copy_prefix(read_log(resume.source), writer, point)
        recorder = Recorder(writer, run_id, key)
        recorder.listen(bus, recorder.handle)
        view = (
            None
            if live is None
            else open_live(live, run_id, key, [v.name for v in sc.vehicles], sc.run.rate, bus)
        )
        plane = ControlPlane(bus, run_id, key)
        states = None if point is None else point.states
        services = [
            VehicleService.of(s, run_id, bus, key)
            for s in vehicle_setups(sc, observer, checkpoint_every, states)
        ]
        for svc in services:
            svc.open()
        try:
            policy = policy or Supervision(sc.run.on_vehicle_loss)
            outcome = plane.run(sc, Lockstep(), Hosted(services), policy, progress, start=point)
            plane.stop("run complete")
            status = "ok"
        except KeyboardInterrupt:
            status = "interrupted"
            raise
        except RunFailed as exc:
            if record is not None:
                record.data["why"] = str(exc)
            raise
        finally:
            if status != "ok":
                plane.abort("coordinator stopping")
            recorder.finish("stop" if status == "ok" else "abort", recorder.stop[1] if recorder.stop else "")
    finally:
        if view is not None:
            view.close()
        bus.close()
        stream.close()
        if record is not None:
            record.data.update({"end": time.time(), "status": status})
            if status == "ok":
                record.data.update({"lost": [x.as_dict() for x in outcome.lost], "wall_s": outcome.wall_s,
                                    "rejected": plane.verifier.counts()})  # fmt: skip
            record.write()
    result = read_back(sc, observer, read_log(path), outcome, plane.verifier.counts())
    if record is not None:
        record.data.update({"status": completed_status(len(result.lost), len(result.errors)),
                            "errors": list(result.errors)})  # fmt: skip
        record.write()
    return result
