"""The distributed engine: one OS process per AUV over Zenoh, a recorder, and this coordinator.

docs/design.md §3–§5, docs/zenoh.md §2, §8, §10–§12. The coordinator opens the router (or joins one with
``connect``), starts the recorder and the vehicles with ``subprocess`` (never fork), waits for
their liveliness tokens, drives the lockstep clock, supervises, stops everyone and reads the
trajectories back from the run log. Children's output goes to ``RUN_DIR/logs/<role>.log``.

A lockstep run gives the same trajectories as the in-process engine bit for bit: both run the
same ``VehicleRuntime`` over the same windows, and a vehicle simulates a window only once it holds
every message of the window's frontier.

Security (docs/design.md §10, docs/zenoh.md §13): the embedded router listens on 127.0.0.1 only and admits
only clients with the run's credentials, a random user and password made at launch; every message
carries an HMAC under a random per-run key (``channel.auth``). Both reach the children in their
environment (``SHOAL_ZENOH_USER``, ``SHOAL_ZENOH_PASSWORD``, ``SHOAL_RUN_KEY``), never on a command
line. The router's credential file lives in a private temporary directory (0700, file 0600)
only until the router has read it, when its session opens, so not even a kill -9 leaves it
behind. With ``connect`` the external router's credentials come from the coordinator's own
environment, and so does the message key if ``SHOAL_RUN_KEY`` is set (so that vehicles started
by hand on other hosts can share it); otherwise it is made for the run.

Supervision: a vehicle whose process exits, whose liveliness token goes, that reports a failure
(a non-finite state), or that has not acked a window ``hang_timeout`` s after its grant is
lost. ``run.on_vehicle_loss = "continue"`` takes it out of the barrier and the others go on:
its frontier stays at its last ack, so what it published after that is never decided by any
channel layer, and its trajectory ends with the last window it completed. ``"abort"`` ends the
run. Losing the recorder always ends the run, with what it wrote so far readable.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import queue
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import zenoh

from channel import auth, keys, wire
from channel.zconfig import SealedPublisher, is_matched, listen_locators, local_config
from coordinator.engines.clock import Pacer
from coordinator.engines.inprocess import prepare_kernels
from coordinator.engines.results import FormationResult, Loss, RunFailed, RunResult, events_array
from coordinator.scenario.spec import Scenario, to_toml
from coordinator.scenario.vehicles import lockstep_windows
from vehicle.runtime import FORMATION_FIELDS, STATE_FIELDS, TAU_NAMES

READY_TIMEOUT_S = 60.0
RESEND_AFTER_S = 2.0
STOP_TIMEOUT_S = 5.0
HANG_TIMEOUT_S = 60.0  # no ack this long after a grant: the vehicle is hung (a window takes ~0.01–1 s)
Progress = Callable[[float, float], None]


@dataclass(frozen=True, slots=True)
class EngineOptions:
    """How to run: ``engine`` distributed (default) or inprocess; for distributed runs an external
    router (``connect``), the clock: ``lockstep`` (deterministic) or ``realtime`` at ``speed``×,
    and how long a vehicle may take to ack a window before it counts as hung (``hang_timeout`` s)."""

    engine: str = "distributed"
    connect: str | None = None
    clock: str = "lockstep"
    speed: float = 1.0
    hang_timeout: float = HANG_TIMEOUT_S

    def __post_init__(self) -> None:
        if self.engine not in ("distributed", "inprocess"):
            raise ValueError(f"engine must be 'distributed' or 'inprocess', got {self.engine!r}")
        if self.clock not in ("lockstep", "realtime"):
            raise ValueError(f"clock must be 'lockstep' or 'realtime', got {self.clock!r}")
        if not self.speed > 0:
            raise ValueError(f"speed must be > 0, got {self.speed}")
        if not (self.hang_timeout > 0 and math.isfinite(self.hang_timeout)):
            raise ValueError(
                f"--hang-timeout must be a finite number of seconds > 0, got {self.hang_timeout}"
            )
        if self.engine == "inprocess" and (self.connect or self.clock != "lockstep"):
            raise ValueError("--connect and --clock realtime need the distributed engine")


__all__ = ["Credentials", "EngineOptions", "RunFailed", "run_distributed"]


@dataclass(frozen=True, repr=False)
class Credentials:
    """What a process needs to join a run: the Zenoh user and password, and the message key."""

    user: str | None
    password: str | None
    key: bytes

    @classmethod
    def generate(cls) -> Credentials:
        return cls("shoal-" + secrets.token_hex(4), secrets.token_urlsafe(24), auth.new_key())

    def env(self) -> dict[str, str]:
        out = {auth.KEY_ENV: self.key.hex()}
        if self.user is not None:
            out.update({"SHOAL_ZENOH_USER": self.user, "SHOAL_ZENOH_PASSWORD": self.password or ""})
        return out


def _router_config(creds: Credentials, secret_dir: Path) -> zenoh.Config:
    """The embedded router: loopback, and only ``creds.user`` may connect (usrpwd, docs/zenoh.md §13)."""
    dictionary = secret_dir / "credentials"
    fd = os.open(dictionary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(f"{creds.user}:{creds.password}\n")
    return local_config(
        "router", listen=["tcp/127.0.0.1:0"], adminspace=True, lease_ms=None,
        user="router", password=secrets.token_urlsafe(24), dictionary_file=str(dictionary),
    )  # fmt: skip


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
    hang_timeout: float = HANG_TIMEOUT_S,
) -> FormationResult:
    """Run ``sc`` with one process per vehicle; returns what the recorder logged, like ``run_formation``.
    A vehicle that has not acked a window ``hang_timeout`` s after its grant is lost as hung."""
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
    children: list[Child] = []
    t_start = time.time()
    status = "failed"
    secret_dir = Path(tempfile.mkdtemp(prefix="shoal-"))  # 0700: the router's credential file
    try:
        if connect:
            user = os.environ.get("SHOAL_ZENOH_USER") or None
            try:  # a shared key if one is given, else this run's
                key = auth.key_from_env() if auth.KEY_ENV in os.environ else auth.new_key()
            except ValueError as exc:
                raise RunFailed(str(exc)) from None
            creds = Credentials(user, os.environ.get("SHOAL_ZENOH_PASSWORD"), key)
            cfg = local_config("client", connect=[connect], lease_ms=None, user=user, password=creds.password)
        else:
            creds = Credentials.generate()
            cfg = _router_config(creds, secret_dir)
        try:
            session = zenoh.open(cfg)
        except zenoh.ZError as exc:
            where = f"the router at {connect}" if connect else "a router on 127.0.0.1"
            raise RunFailed(f"cannot open a Zenoh session with {where}: {exc}") from None
        shutil.rmtree(secret_dir, ignore_errors=True)  # read at open: gone before any child starts
        with session:
            locator = connect or listen_locators(session)[0]
            result = _drive(sc, observer, session, locator, run_id, run_dir, scenario_path, header_path,
                            log_path, record, children, progress, clock, speed, creds,
                            hang_timeout)  # fmt: skip
            status = "ok"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        _stop_children(children)
        shutil.rmtree(secret_dir, ignore_errors=True)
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
    creds: Credentials,
    hang_timeout: float,
) -> dict[str, Any]:
    n = len(sc.vehicles)
    events: queue.SimpleQueue[tuple[str, str, Any]] = queue.SimpleQueue()
    prefix = keys.alive(run_id, "")

    def on_message(smp: zenoh.Sample) -> None:
        att = smp.attachment
        events.put(
            ("msg", str(smp.key_expr), (smp.payload.to_bytes(), None if att is None else att.to_bytes()))
        )

    def on_alive(smp: zenoh.Sample) -> None:
        events.put(("alive", str(smp.key_expr), smp.kind == zenoh.SampleKind.PUT))

    root = keys.root(run_id)
    subs = [
        session.declare_subscriber(f"{root}/auv/*/ack", on_message),
        session.declare_subscriber(f"{root}/auv/*/status", on_message),
        session.liveliness().declare_subscriber(f"{prefix}**", on_alive, history=True),
    ]
    signer = auth.Signer(creds.key)
    bus = _Bus(auth.Verifier(creds.key), SealedPublisher(session, keys.clock(run_id), signer))
    control_pub = SealedPublisher(session, keys.control(run_id), signer)
    token = session.liveliness().declare_token(keys.alive(run_id, "coordinator"))
    env = {**os.environ, **creds.env()}
    env.setdefault("MPLBACKEND", "Agg")
    log_dir = run_dir / "logs"
    alive: set[str] = set()
    prepare_kernels()  # compile the vehicles' kernels once, into the disk cache they load them from
    t_launch = time.perf_counter()
    ok = False
    try:
        children.append(_spawn(
            [sys.executable, "-m", "coordinator.recording.recorder", "--connect", locator, "--run-id", run_id,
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
        while not is_matched(bus.clock.pub):
            if time.monotonic() > deadline:
                raise RunFailed("no vehicle subscribed to the clock")
            time.sleep(0.001)
        t0 = time.perf_counter()
        pacer = Pacer(sc.run.rate, speed) if clock == "realtime" else None
        acks, lost, t_first = _lockstep(sc, events, alive, run_id, bus, children, progress, pacer,
                                        log_path, hang_timeout)  # fmt: skip
        wall = time.perf_counter() - t0
        if pacer is not None:
            record.data["realtime"] = pacer.figures()
        record.data["startup_to_first_window_s"] = round(t_first - t_launch, 3)
        record.data["lost"] = [x.as_dict() for x in lost]
        control_pub.put(wire.encode_runtime(wire.Control("stop", "run complete")))
        ok = True
        _await_exit(children)
        return {"acks": acks, "lost": lost, "run_id": run_id, "wall_s": wall, "startup_s": t_first - t_launch,
                "rejected": bus.verifier.counts()}  # fmt: skip
    finally:
        if not ok:
            control_pub.put(wire.encode_runtime(wire.Control("abort", "coordinator stopping")))
        token.undeclare()
        for sub in subs:
            sub.undeclare()


@dataclass
class _Bus:
    """The coordinator's end of the run's messages: it checks what it reads and seals the clock."""

    verifier: auth.Verifier
    clock: SealedPublisher

    def read(self, key: str, data: tuple[bytes, bytes | None]) -> wire.RuntimeMessage | None:
        """The message on ``key`` if it is authentic and decodes, else None (counted by reason)."""
        try:
            self.verifier.open(key, data[0], data[1], wire.MAX_COMMAND_BYTES)
            return wire.decode_runtime(data[0])
        except auth.Rejected:
            return None
        except wire.WireError:
            self.verifier.count(auth.MALFORMED)
            return None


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
    bus: _Bus,
    children: list[Child],
    progress: Progress | None,
    pacer: Pacer | None,
    log_path: Path,
    hang_timeout: float = HANG_TIMEOUT_S,
) -> tuple[dict[int, wire.Ack], list[Loss], float]:
    """Grant every window and collect its acks; returns every vehicle's last ack, the vehicles
    lost on the way, and when window 0 completed. With a ``pacer`` (the real-time clock) each
    grant waits until its window is due, and the pacer measures how far behind the run falls."""
    n = len(sc.vehicles)
    index_of = {keys.alive(run_id, "auv", i): i for i in range(n)}
    index_of.update({keys.ack(run_id, i): i for i in range(n)})
    index_of.update({keys.status(run_id, i): i for i in range(n)})
    recorder_key = keys.alive(run_id, "recorder")
    procs = {c.index: c for c in children if c.role == "auv"}
    recorder = next(c for c in children if c.role == "recorder")
    frontier = [0] * n
    last: dict[int, wire.Ack] = {}
    lost: dict[int, Loss] = {}
    t_first = math.nan
    rate = sc.run.rate
    if pacer is not None:
        pacer.start()
    next_report = 0
    for w, (k0, k1) in enumerate(lockstep_windows(sc)):
        if pacer is not None:
            pacer.wait(k0)
        grant = wire.encode_runtime(wire.Grant(w, k0, k1, tuple(frontier)))
        bus.clock.put(grant)
        got: dict[int, wire.Ack] = {}

        def lose(
            i: int, why: str, w: int = w, k0: int = k0, k1: int = k1, got: dict[int, wire.Ack] = got
        ) -> None:
            if i in lost:
                return
            if i in procs:
                why = _stopped_reason(procs[i]) or why  # its own words, if it left any
            name = sc.vehicles[i].name
            done = i in got  # it acked this window: it is lost from the next one
            t = (k1 if done else k0) / rate
            if sc.run.on_vehicle_loss == "abort":
                raise RunFailed(f"vehicle {name} lost at t = {t:.3f} s ({why}); "
                                "run.on_vehicle_loss = 'abort' stops the run")  # fmt: skip
            lost[i] = Loss(name, i, w + done, t, why, time.time())
            if i in procs and procs[i].popen.poll() is None:  # lost but there (hung: its lease ran out)
                procs[i].popen.kill()  # out of the run; a stopped or hung process ignores SIGTERM
            print(f"shoal: vehicle {name} lost at t = {t:.3f} s ({why}); the others go on "
                  "(run.on_vehicle_loss = 'continue')", file=sys.stderr, flush=True)  # fmt: skip
            if len(lost) == n:
                raise RunFailed(f"every vehicle was lost, the last one at t = {t:.3f} s ({why})")

        sent_at = granted_at = time.monotonic()
        while any(i not in got for i in range(n) if i not in lost):
            try:
                kind, key, data = events.get(timeout=0.05)
            except queue.Empty:
                kind = ""
            if kind == "msg":
                i = index_of.get(key)
                msg = bus.read(key, data)
                if i is None or msg is None:
                    pass
                elif isinstance(msg, wire.Ack) and msg.src == i:
                    if msg.w == w and i not in lost:  # a lost vehicle's late ack moves nothing
                        if time.monotonic() - granted_at > hang_timeout:  # it had not acked in time
                            lose(i, f"no ack {hang_timeout:g} s after its grant: hung")
                        else:
                            got[i] = msg
                elif isinstance(msg, wire.Control) and key == keys.status(run_id, i):
                    lose(i, msg.why)
                else:
                    bus.verifier.count(auth.WRONG_SENDER)
            elif kind == "alive":
                (alive.add if data else alive.discard)(key)
                if not data and key in index_of:
                    lose(index_of[key], "its liveliness token went")
                elif not data and key == recorder_key:
                    raise RunFailed(f"the recorder died at t = {k0 / rate:.3f} s; the vehicles were stopped, "
                                    f"and the run log up to then is {log_path}")  # fmt: skip
            for i, c in procs.items():
                if i not in lost and c.popen.poll() is not None:
                    lose(i, f"its process exited with status {c.popen.returncode}")
            if recorder.popen.poll() is not None:
                raise RunFailed(f"the recorder exited with status {recorder.popen.returncode} at t = "
                                f"{k0 / rate:.3f} s; the vehicles were stopped, and the run log up to then "
                                f"is {log_path}")  # fmt: skip
            if time.monotonic() - granted_at > hang_timeout:  # alive, but its main loop answers no more
                for i in [i for i in range(n) if i not in got and i not in lost]:
                    lose(i, f"no ack {hang_timeout:g} s after its grant: hung")
            if time.monotonic() - sent_at > RESEND_AFTER_S:
                bus.clock.put(grant)  # idempotent: vehicles answer a repeated grant with the same ack
                sent_at = time.monotonic()
        for i, a in got.items():
            frontier[i] = a.sent
            last[i] = a
        if w == 0:
            t_first = time.perf_counter()
        if progress is not None and (k1 >= next_report or k1 == sc.run.steps):
            progress(k1 / rate, sc.run.duration)
            next_report = k1 + rate
    if pacer is not None:
        pacer.finish(sc.run.steps)
    return last, list(lost.values()), t_first


def _stopped_reason(c: Child) -> str:
    """Why a vehicle stopped itself, from the last line of its log (``vehicle.process`` prints it
    before it reports on ``status`` and exits: the status message may arrive after its token goes)."""
    mark = f"shoal vehicle {c.index}: stopped: "
    for line in reversed(_tail(c.log_path, 5).splitlines()):
        if mark in line:
            return line.split(mark, 1)[1].strip()
    return ""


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
    from coordinator.recording.runlog import read_log

    log = read_log(log_path)
    acks: dict[int, wire.Ack] = result["acks"]
    lost: dict[int, Loss] = {x.index: x for x in result["lost"]}
    vehicles: dict[str, RunResult] = {}
    problems: list[str] = []
    rate, every = sc.run.rate, sc.run.rate // sc.run.record_rate
    n_windows = len(lockstep_windows(sc))
    for i, v in enumerate(sc.vehicles):
        until = lost[i].window if i in lost else n_windows  # a lost vehicle: the windows it completed
        have = log.windows(i).tolist()
        whole = next((w for w, got in enumerate(have) if w != got), len(have))  # up to the first gap
        if whole < until:
            problems.append(f"vehicle {v.name}: the log lacks its telemetry from window {whole} on, "
                            f"which it acked; its trajectory ends there")  # fmt: skip
            until = whole
        tel = log.telemetry(i, until)
        traj = {k: tel[k] for k in FORMATION_FIELDS}
        if i in lost:
            rows = -(-round(lost[i].t_s * rate) // every)
            traj = {k: col[:rows] for k, col in traj.items()}
        tmax = {name: float(x) for name, x in zip(TAU_NAMES, tel["tau_abs_max"], strict=True)}
        vehicles[v.name] = RunResult(v.name, observer, traj, tmax, result["wall_s"])
        recorded = log.counts.get(keys.path_param(result["run_id"], i), 0)
        sent = acks[i].sent if i in acks else 0
        if recorded != sent and not (i in lost and recorded > sent):  # a lost one may have sent more
            problems.append(
                f"vehicle {v.name}: published {sent} coordination messages, the log holds {recorded}"
            )
    none = wire.Ack(0, 0, 0)
    channel = {
        v.name: {"delivered": a.delivered, "superseded": a.superseded, "invalid": a.invalid}
        for i, v in enumerate(sc.vehicles)
        for a in [acks.get(i, none)]
    }
    events = {
        v.name: events_array(log.events(i, lost[i].window if i in lost else None))
        for i, v in enumerate(sc.vehicles)
    }
    rejected = {"coordinator": result["rejected"], "recorder": log.rejected_counts()}
    rejected.update({v.name: log.rejections(i) for i, v in enumerate(sc.vehicles)})
    return FormationResult(observer, vehicles, channel, result["wall_s"], events, tuple(problems),
                           tuple(result["lost"]), rejected)  # fmt: skip
