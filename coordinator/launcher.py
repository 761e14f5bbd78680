"""The distributed engine: one OS process per AUV over Zenoh, a recorder, and this coordinator.

DESIGN.md §3–§5, ZENOH.md §2, §8, §10–§12. The coordinator opens the router (or joins one with
``connect``), starts the recorder and the vehicles with ``subprocess`` (never fork), waits for
their liveliness tokens, drives the lockstep clock, supervises, stops everyone and reads the
trajectories back from the run log. Children's output goes to ``RUN_DIR/logs/<role>.log``.

A lockstep run gives the same trajectories as the in-process engine bit for bit: both run the
same ``VehicleRuntime`` over the same windows, and a vehicle simulates a window only once it holds
every message of the window's frontier.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import queue
import secrets
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import zenoh

from channel import keys, wire
from channel.zconfig import is_matched, listen_locators, local_config, reliable_publisher
from coordinator.engine import FormationResult, RunResult, events_array, lockstep_windows
from coordinator.scenario import Scenario, to_toml
from vehicle.runtime import FORMATION_FIELDS, STATE_FIELDS, TAU_NAMES

READY_TIMEOUT_S = 60.0
RESEND_AFTER_S = 2.0
STOP_TIMEOUT_S = 5.0
Progress = Callable[[float, float], None]


@dataclass(frozen=True, slots=True)
class EngineOptions:
    """How to run: ``engine`` distributed (default) or inprocess; for distributed runs an external
    router (``connect``), and the clock: ``lockstep`` (deterministic) or ``realtime`` at ``speed``×."""

    engine: str = "distributed"
    connect: str | None = None
    clock: str = "lockstep"
    speed: float = 1.0

    def __post_init__(self) -> None:
        if self.engine not in ("distributed", "inprocess"):
            raise ValueError(f"engine must be 'distributed' or 'inprocess', got {self.engine!r}")
        if self.clock not in ("lockstep", "realtime"):
            raise ValueError(f"clock must be 'lockstep' or 'realtime', got {self.clock!r}")
        if not self.speed > 0:
            raise ValueError(f"speed must be > 0, got {self.speed}")
        if self.engine == "inprocess" and (self.connect or self.clock != "lockstep"):
            raise ValueError("--connect and --clock realtime need the distributed engine")


class RunFailed(RuntimeError):
    """The distributed run could not complete; the message says which process and why."""


@dataclass
class Child:
    role: str  # "recorder" or "auv"
    index: int
    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path
    log_file: IO[bytes]

    def describe(self) -> dict[str, Any]:
        return {"role": self.role, "index": self.index, "name": self.name, "pid": self.popen.pid,
                "returncode": self.popen.returncode, "log": str(self.log_path)}  # fmt: skip


@dataclass
class RunRecord:
    """``RUN_DIR/run.json``: written as soon as the processes are up, and again at the end."""

    path: Path
    data: dict[str, Any] = field(default_factory=dict)

    def write(self) -> None:
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.data, indent=2) + "\n", encoding="utf-8")
        tmp.replace(self.path)


def _spawn(cmd: list[str], role: str, index: int, name: str, log_dir: Path, env: dict[str, str]) -> Child:
    log_dir.mkdir(parents=True, exist_ok=True)
    log_path = log_dir / f"{name}.log"
    f = log_path.open("ab")
    p = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
    return Child(role, index, name, p, log_path, f)


def _tail(path: Path, n: int = 12) -> str:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join("    " + line for line in lines[-n:])


def run_distributed(
    sc: Scenario,
    observer: str,
    run_dir: Path,
    log_name: str = "run",
    progress: Progress | None = None,
    connect: str | None = None,
    clock: str = "lockstep",
    speed: float = 1.0,
) -> FormationResult:
    """Run ``sc`` with one process per vehicle; returns what the recorder logged, like ``run_formation``."""
    if clock not in ("lockstep", "realtime"):
        raise ValueError(f"clock must be 'lockstep' or 'realtime', got {clock!r}")
    if not speed > 0:
        raise ValueError(f"speed must be > 0, got {speed}")
    run_id = secrets.token_hex(6)
    run_dir.mkdir(parents=True, exist_ok=True)
    scenario_path = run_dir / f"{log_name}.scenario.toml"
    scenario_path.write_text(to_toml(sc), encoding="utf-8")
    header_path = run_dir / f"{log_name}.header.json"
    log_path = run_dir / f"{log_name}.mcap"
    header = {
        "run_id": run_id, "scenario_toml": to_toml(sc), "fields": list(FORMATION_FIELDS),
        "state_fields": list(STATE_FIELDS),
        "vehicles": [v.name for v in sc.vehicles], "rate": sc.run.rate, "observer": observer,
        "versions": dict(sc.provenance),
    }  # fmt: skip
    header_path.write_text(json.dumps(header, indent=2), encoding="utf-8")
    record = RunRecord(run_dir / ("run.json" if log_name == "run" else f"{log_name}.run.json"))
    cfg = (
        local_config("client", connect=[connect], lease_ms=None)
        if connect
        else local_config("router", listen=["tcp/127.0.0.1:0"], adminspace=True, lease_ms=None)
    )
    children: list[Child] = []
    t_start = time.time()
    status = "failed"
    try:
        with zenoh.open(cfg) as session:
            locator = connect or listen_locators(session)[0]
            result = _drive(sc, observer, session, locator, run_id, run_dir, scenario_path, header_path,
                            log_path,
                            record, children, progress, clock, speed)  # fmt: skip
            status = "ok"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        _stop_children(children)
        record.data.update(
            {"end": time.time(), "status": status, "processes": [c.describe() for c in children]}
        )
        record.data.setdefault("start", t_start)
        record.write()
    return _read_back(sc, observer, log_path, result)


def _drive(
    sc: Scenario,
    observer: str,
    session: zenoh.Session,
    locator: str,
    run_id: str,
    run_dir: Path,
    scenario_path: Path,
    header_path: Path,
    log_path: Path,
    record: RunRecord,
    children: list[Child],
    progress: Progress | None,
    clock: str,
    speed: float,
) -> dict[str, Any]:
    n = len(sc.vehicles)
    events: queue.SimpleQueue[tuple[str, str, Any]] = queue.SimpleQueue()
    prefix = keys.alive(run_id, "")

    def on_ack(smp: zenoh.Sample) -> None:
        events.put(("ack", "", smp.payload.to_bytes()))

    def on_status(smp: zenoh.Sample) -> None:
        events.put(("status", str(smp.key_expr), smp.payload.to_bytes()))

    def on_alive(smp: zenoh.Sample) -> None:
        events.put(("alive", str(smp.key_expr), smp.kind == zenoh.SampleKind.PUT))

    root = keys.root(run_id)
    subs = [
        session.declare_subscriber(f"{root}/auv/*/ack", on_ack),
        session.declare_subscriber(f"{root}/auv/*/status", on_status),
        session.liveliness().declare_subscriber(f"{prefix}**", on_alive, history=True),
    ]
    clock_pub = reliable_publisher(session, keys.clock(run_id))
    control_pub = reliable_publisher(session, keys.control(run_id))
    token = session.liveliness().declare_token(keys.alive(run_id, "coordinator"))
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    log_dir = run_dir / "logs"
    alive: set[str] = set()
    t_launch = time.perf_counter()
    ok = False
    try:
        children.append(_spawn(
            [sys.executable, "-m", "coordinator.recorder", "--connect", locator, "--run-id", run_id,
             "--out", str(log_path), "--header", str(header_path)],
            "recorder", -1, f"{log_path.stem}-recorder", log_dir, env,
        ))  # fmt: skip
        _await_tokens(events, alive, {keys.alive(run_id, "recorder")}, children)
        for i, v in enumerate(sc.vehicles):
            children.append(_spawn(
                [sys.executable, "-m", "coordinator.cli", "vehicle", "--connect", locator, "--run-id", run_id,
                 "--index", str(i), "--scenario", str(scenario_path), "--observer", observer],
                "auv", i, f"{log_path.stem}-{v.name}", log_dir, env,
            ))  # fmt: skip
        _await_tokens(events, alive, {keys.alive(run_id, "auv", i) for i in range(n)}, children)
        record.data.update({
            "run_id": run_id, "router": locator, "start": time.time(), "clock": clock, "speed": speed,
            "log": str(log_path), "processes": [c.describe() for c in children], "status": "running",
        })  # fmt: skip
        record.write()
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not is_matched(clock_pub):
            if time.monotonic() > deadline:
                raise RunFailed("no vehicle subscribed to the clock")
            time.sleep(0.001)
        t0 = time.perf_counter()
        acks, t_first = _lockstep(sc, events, alive, run_id, clock_pub, children, progress, clock, speed)
        wall = time.perf_counter() - t0
        record.data["startup_to_first_window_s"] = round(t_first - t_launch, 3)
        control_pub.put(wire.encode_runtime(wire.Control("stop", "run complete")))
        ok = True
        _await_exit(children)
        return {"acks": acks, "run_id": run_id, "wall_s": wall, "startup_s": t_first - t_launch}
    finally:
        if not ok:
            control_pub.put(wire.encode_runtime(wire.Control("abort", "coordinator stopping")))
        token.undeclare()
        for sub in subs:
            sub.undeclare()


def _await_tokens(
    events: queue.SimpleQueue[tuple[str, str, Any]], alive: set[str], want: set[str], children: list[Child]
) -> None:
    deadline = time.monotonic() + READY_TIMEOUT_S
    while not want <= alive:
        for c in children:
            if c.popen.poll() is not None:
                raise RunFailed(
                    f"{c.name} exited with status {c.popen.returncode} before it was ready:\n"
                    + _tail(c.log_path)
                )
        if time.monotonic() > deadline:
            raise RunFailed(f"not ready after {READY_TIMEOUT_S:.0f} s: missing {sorted(want - alive)}")
        try:
            kind, key, data = events.get(timeout=0.05)
        except queue.Empty:
            continue
        if kind == "alive":
            (alive.add if data else alive.discard)(key)


def _lockstep(
    sc: Scenario,
    events: queue.SimpleQueue[tuple[str, str, Any]],
    alive: set[str],
    run_id: str,
    clock_pub: zenoh.Publisher,
    children: list[Child],
    progress: Progress | None,
    clock: str,
    speed: float,
) -> tuple[dict[int, wire.Ack], float]:
    """Grant every window and collect its acks; returns the last acks and when window 0 completed."""
    n = len(sc.vehicles)
    names = {keys.alive(run_id, "auv", i): sc.vehicles[i].name for i in range(n)}
    recorder_key = keys.alive(run_id, "recorder")
    frontier = [0] * n
    last: dict[int, wire.Ack] = {}
    t_first = math.nan
    rate = sc.run.rate
    wall0 = time.monotonic()
    next_report = 0
    for w, (k0, k1) in enumerate(lockstep_windows(sc)):
        if clock == "realtime":
            delay = wall0 + k0 / rate / speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)  # pacing to the wall clock is the point of this mode
        grant = wire.encode_runtime(wire.Grant(w, k0, k1, tuple(frontier)))
        clock_pub.put(grant)
        got: dict[int, wire.Ack] = {}
        sent_at = time.monotonic()
        while len(got) < n:
            try:
                kind, key, data = events.get(timeout=0.05)
            except queue.Empty:
                kind = ""
            if kind == "ack":
                a = wire.decode_runtime(data)
                if isinstance(a, wire.Ack) and a.w == w:
                    got[a.src] = a
            elif kind == "status":
                msg = wire.decode_runtime(data)
                why = msg.why if isinstance(msg, wire.Control) else repr(msg)
                raise RunFailed(f"{key.split('/')[-2]} failed at window {w} (t = {k0 / rate:.3f} s): {why}")
            elif kind == "alive":
                (alive.add if data else alive.discard)(key)
                if not data and key in names:
                    raise RunFailed(f"vehicle {names[key]} died at window {w} (t = {k0 / rate:.3f} s)")
                if not data and key == recorder_key:
                    raise RunFailed(f"the recorder died at window {w} (t = {k0 / rate:.3f} s)")
            if time.monotonic() - sent_at > RESEND_AFTER_S:
                clock_pub.put(grant)  # idempotent: vehicles answer a repeated grant with the same ack
                sent_at = time.monotonic()
        for i, a in got.items():
            frontier[i] = a.sent
        last = got
        if w == 0:
            t_first = time.perf_counter()
        if progress is not None and k1 >= next_report:
            progress(k1 / rate, sc.run.duration)
            next_report = k1 + rate
    return last, t_first


def _await_exit(children: list[Child]) -> None:
    deadline = time.monotonic() + STOP_TIMEOUT_S * 2
    for c in children:
        with contextlib.suppress(subprocess.TimeoutExpired):
            c.popen.wait(timeout=max(0.1, deadline - time.monotonic()))


def _stop_children(children: list[Child]) -> None:
    """SIGTERM whoever is still running, SIGKILL after 5 s; reap everyone by PID."""
    for c in children:
        if c.popen.poll() is None:
            c.popen.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_TIMEOUT_S
    for c in children:
        try:
            c.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            c.popen.kill()
            c.popen.wait()
        c.log_file.close()


def _read_back(sc: Scenario, observer: str, log_path: Path, result: dict[str, Any]) -> FormationResult:
    from coordinator.runlog import read_log

    log = read_log(log_path)
    acks: dict[int, wire.Ack] = result["acks"]
    vehicles: dict[str, RunResult] = {}
    problems: list[str] = []
    for i, v in enumerate(sc.vehicles):
        tel = log.telemetry(i)
        traj = {k: tel[k] for k in FORMATION_FIELDS}
        tmax = {name: float(x) for name, x in zip(TAU_NAMES, tel["tau_abs_max"], strict=True)}
        vehicles[v.name] = RunResult(v.name, observer, traj, tmax, result["wall_s"])
        recorded = log.counts.get(keys.path_param(result["run_id"], i), 0)
        if recorded != acks[i].sent:
            problems.append(
                f"vehicle {v.name}: published {acks[i].sent} coordination messages, the log holds {recorded}"
            )
    channel = {
        v.name: {"delivered": acks[i].delivered, "superseded": acks[i].superseded, "invalid": acks[i].invalid}
        for i, v in enumerate(sc.vehicles)
    }
    events = {v.name: events_array(log.events(i)) for i, v in enumerate(sc.vehicles)}
    return FormationResult(observer, vehicles, channel, result["wall_s"], events, tuple(problems))
