"""The distributed engine: one OS process per AUV over Zenoh, a recorder, and this coordinator.

docs/design.md §3–§5, docs/zenoh.md §2, §8, §10–§12. The coordinator opens the router (or joins one with
``connect``), starts the recorder and the vehicles with ``subprocess`` (never fork), waits for
their liveliness tokens, drives the lockstep clock, supervises, stops everyone and reads the
trajectories back from the run log. Children's output goes to ``RUN_DIR/logs/<role>.log``.
With ``launch`` (``--launch``) every child's command gets a prefix, e.g. ``ip netns exec
shoal-{name}`` to place it in another network namespace (``options.launch_prefix``, docs/multihost.md).

A lockstep run gives the same trajectories as the in-process engine bit for bit: both run the
same ``VehicleRuntime`` over the same windows, and a vehicle simulates a window only once it holds
every message of the window's frontier.

Security (docs/design.md §10, docs/zenoh.md §13): the embedded router listens on 127.0.0.1 only and admits
only clients with the run's credentials, a random user and password made at launch; every message
carries a keyed MAC under a random per-run key (``channel.auth``). Both reach the children in their
environment (``SHOAL_ZENOH_USER``, ``SHOAL_ZENOH_PASSWORD``, ``SHOAL_RUN_KEY``), never on a command
line. The router's credential file lives in a private temporary directory (0700, file 0600)
only until the router has read it, when its session opens, so not even a kill -9 leaves it
behind. With ``connect`` the external router's credentials come from the coordinator's own
environment, and so does the message key if ``SHOAL_RUN_KEY`` is set (so that vehicles started
by hand on other hosts can share it); otherwise it is made for the run.

Supervision: a vehicle whose process exits, whose liveliness token goes, whose authenticated
heartbeat stops (``channel.heartbeat``: the coordinator publishes its own and watches the
children's), that reports a failure (a non-finite state), or that has not acked a window
``hang_timeout`` s after its grant is lost. ``run.on_vehicle_loss = "continue"`` takes it out of
the barrier and the others go on: its frontier stays at its last ack, so what it published after
that is never decided by any channel layer, and its trajectory ends with the last window it
completed. ``"abort"`` ends the run. Losing the recorder always ends the run, with what it wrote
so far readable.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import zenoh

from channel import auth, heartbeat, keys
from channel.transport import ZenohTransport
from channel.zconfig import LEASE_MS, listen_locators, local_config
from coordinator.engines.clock import Clock, Lockstep, Pacer
from coordinator.engines.lockstep import (
    READY_TIMEOUT_S,
    RECORDER,
    ControlPlane,
    LockstepOutcome,
    Supervision,
)
from coordinator.engines.options import EngineOptions, launch_prefix
from coordinator.engines.results import FormationResult, Progress, RunFailed
from coordinator.engines.session import RunSession
from coordinator.errors import named
from coordinator.recording.live import open_live
from coordinator.recording.resume import Resume, run_identity
from coordinator.recording.run_record import RunRecord, record_path
from coordinator.scenario.spec import Scenario
from coordinator.scenario.vehicles import vehicle_setups
from vehicle.kernels import prepare_kernels
from vehicle.service import EXIT_LOST_COORDINATOR

STOP_TIMEOUT_S = 5.0
__all__ = ["Credentials", "run_distributed"]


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


def _spawn(cmd: list[str], role: str, index: int, name: str, log_dir: Path, env: dict[str, str]) -> Child:
    log_dir.mkdir(parents=True, exist_ok=True)
    log_path = log_dir / f"{name}.log"
    f = log_path.open("ab")
    p = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
    return Child(role, index, name, p, log_path, f)


def _startup_exit(status: int) -> str:
    """Why a child that exits with ``status`` before it is ready stopped, if its status says it
    (a vehicle's and the recorder's status for a lost coordinator are one value), else ''."""
    if status != EXIT_LOST_COORDINATOR:
        return ""
    return (
        f" (it lost the coordinator: its session was dropped, e.g. its {LEASE_MS / 1000:g} s Zenoh lease "
        "ran out while it or the machine stalled, or the coordinator's heartbeat stopped)"
    )


def _tail(path: Path, n: int = 12) -> str:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join("    " + line for line in lines[-n:])


class Processes:
    """The members of a distributed run (``lockstep.Members``): the recorder's and the vehicles'
    OS processes."""

    def __init__(self, children: list[Child], watch: heartbeat.Watch | None = None, run_id: str = "") -> None:
        self.children = children
        self.watch, self.run_id = watch, run_id  # the children's heartbeats, if watched
        self._by_index: dict[int, Child] = {}
        self._indexed = 0  # how many children _by_index has seen

    def _vehicle(self, i: int) -> Child | None:
        if self._indexed != len(self.children):  # children are appended as they start
            self._by_index = {c.index: c for c in self.children if c.role == "auv"}
            self._indexed = len(self.children)
        return self._by_index.get(i)

    def exited(self, i: int) -> int | None:
        c = self._vehicle(i)
        return None if c is None else c.popen.poll()

    def recorder_exited(self) -> int | None:
        c = next((c for c in self.children if c.role == "recorder"), None)
        return None if c is None else c.popen.poll()

    def last_words(self, i: int) -> str:
        c = self._vehicle(i)
        return "" if c is None else _stopped_reason(c)

    def remove(self, i: int) -> None:
        c = self._vehicle(i)
        if c is not None and c.popen.poll() is None:  # lost but there (hung: its lease ran out)
            c.popen.kill()  # out of the run; a stopped or hung process ignores SIGTERM

    def silent(self) -> dict[int, str]:
        """The children whose authenticated heartbeat stopped ``deadline`` s ago or more (by index,
        the recorder as ``RECORDER``), each with why; called on every turn of the lockstep loop's
        wait (``heartbeat.Watch.awake``)."""
        if self.watch is None:
            return {}
        run, why = self.run_id, self.watch.timing.silence()
        who = {keys.heartbeat(run, "recorder"): RECORDER}
        who |= {keys.heartbeat(run, "auv", c.index): c.index for c in self.children if c.role == "auv"}
        now = time.monotonic()
        self.watch.awake(now)  # a stall of this process is not its children's silence
        return {who[k]: why for k in self.watch.silent(now) if k in who}

    def check_started(self) -> None:
        """Raise ``RunFailed`` with the end of its log if a process exited before it was ready."""
        for c in self.children:
            if c.popen.poll() is not None:
                why = _startup_exit(c.popen.returncode)
                raise RunFailed(
                    f"{c.name} exited with status {c.popen.returncode} before it was ready{why}:\n"
                    + _tail(c.log_path)
                )


def run_distributed(
    sc: Scenario,
    observer: str,
    run_dir: Path,
    opts: EngineOptions | None = None,
    log_name: str = "run",
    progress: Progress | None = None,
    resume: Resume | None = None,
) -> FormationResult:
    """Run ``sc`` with one process per vehicle; returns what the recorder logged, read back like
    every engine's run (``coordinator.engines.readback``). ``opts``: router, clock, hang timeout
    and checkpoints (default: the embedded router and the lockstep clock); ``resume``: continue
    that interrupted run."""
    opts = opts or EngineOptions()
    run_id, header = run_identity(sc, observer, "distributed", resume)
    run_dir.mkdir(parents=True, exist_ok=True)
    header_path = run_dir / f"{log_name}.header.json"
    log_path = run_dir / f"{log_name}.mcap"
    run = RunSession(RunRecord(record_path(log_path)), log_path)
    if resume is not None:
        run.note(resumed=header["resumed"])
    children: list[Child] = []
    secret_dir = Path(tempfile.mkdtemp(prefix="shoal-"))  # 0700: the router's credential file
    with run.running():
        try:
            _write_header(header_path, header)
            creds, cfg = _session_config(opts.connect, secret_dir)
            try:
                session = zenoh.open(cfg)
            except zenoh.ZError as exc:
                where = f"the router at {opts.connect}" if opts.connect else "a router on 127.0.0.1"
                raise RunFailed(f"cannot open a Zenoh session with {where}: {exc}") from None
            shutil.rmtree(secret_dir, ignore_errors=True)  # read at open: gone before any child starts
            with session:
                locator = opts.connect or listen_locators(session)[0]
                launch = _Launch(
                    sc, observer, run_id, run_dir, log_path, header_path, locator, creds, opts.quiet, resume,
                    opts.launch,
                )  # fmt: skip
                outcome, rejected = launch.drive(session, run, children, progress, opts)
        finally:
            _stop_children(children)
            shutil.rmtree(secret_dir, ignore_errors=True)
            run.ended["processes"] = [c.describe() for c in children]
    return run.read_back(sc, observer, log_path, outcome, rejected)


def _write_header(path: Path, header: dict[str, Any]) -> None:
    """The run header the recorder stores (``--header``); a write that fails names ``path``."""
    try:
        path.write_text(json.dumps(header, indent=2), encoding="utf-8")
    except OSError as exc:
        raise named(exc, path) from None


def _session_config(connect: str | None, secret_dir: Path) -> tuple[Credentials, zenoh.Config]:
    """The credentials of the run and the coordinator's session: the embedded router, or a client
    of the router at ``connect`` with the credentials (and, if set, the message key) of the
    coordinator's environment."""
    if not connect:
        creds = Credentials.generate()
        return creds, _router_config(creds, secret_dir)
    user = os.environ.get("SHOAL_ZENOH_USER") or None
    try:  # a shared key if one is given, else this run's
        key = auth.key_from_env() if auth.KEY_ENV in os.environ else auth.new_key()
    except ValueError as exc:
        raise RunFailed(str(exc)) from None
    creds = Credentials(user, os.environ.get("SHOAL_ZENOH_PASSWORD"), key)
    return creds, local_config("client", connect=[connect], lease_ms=None, user=user, password=creds.password)


@dataclass(frozen=True)
class _Launch:
    """One distributed run's processes: how to start them and drive them."""

    sc: Scenario
    observer: str
    run_id: str
    run_dir: Path
    log_path: Path
    header_path: Path
    locator: str
    creds: Credentials
    quiet: bool = False
    resume: Resume | None = None
    launch: str | None = None  # the --launch prefix of every child (options.launch_prefix)

    def say(self, line: str) -> None:
        if not self.quiet:
            print(line, file=sys.stderr, flush=True)

    def drive(
        self,
        session: zenoh.Session,
        run: RunSession,
        children: list[Child],
        progress: Progress | None,
        opts: EngineOptions,
    ) -> tuple[LockstepOutcome, dict[str, int]]:
        """Start the recorder and the vehicles, run the lockstep loop, stop everyone; returns the
        loop's outcome and what the coordinator refused."""
        bus = ZenohTransport(session)
        names = [v.name for v in self.sc.vehicles]
        view = (
            None
            if opts.live is None
            else open_live(opts.live, self.run_id, self.creds.key, names, self.sc.run.rate, bus)
        )
        plane = ControlPlane(bus, self.run_id, self.creds.key)
        beat = heartbeat.Beat(bus, keys.heartbeat(self.run_id, "coordinator"), self.creds.key)
        members = Processes(children, _watch_children(bus, self.run_id, self.creds.key), self.run_id)
        try:
            with run.lockstep(plane):
                prepare_kernels()  # the vehicles' kernels compiled once, into the disk cache they load
                t_launch = time.perf_counter()
                self._start(plane, children, members, opts.checkpoint_every)
                run.note(
                    run_id=self.run_id, router=self.locator, start=time.time(), clock=opts.clock,
                    speed=opts.speed, log=str(self.log_path), processes=[c.describe() for c in children],
                    status="running",
                )  # fmt: skip
                run.write()
                if not bus.wait_subscribed(keys.clock(self.run_id), READY_TIMEOUT_S):
                    raise RunFailed("no vehicle subscribed to the clock")
                clock: Clock = Pacer(self.sc.run.rate, opts.speed) if opts.clock == "realtime" else Lockstep()
                policy = Supervision(self.sc.run.on_vehicle_loss, opts.hang_timeout)
                point = None if self.resume is None else self.resume.point
                outcome = plane.run(self.sc, clock, members, policy, progress, str(self.log_path), point)
                if (figures := clock.figures()) is not None:
                    run.note(realtime=figures)
                run.note(
                    startup_to_first_window_s=round(outcome.t_first - t_launch, 3), engine="distributed",
                    lost=[x.as_dict() for x in outcome.lost], wall_s=outcome.wall_s,
                    rejected=plane.verifier.counts(),
                )  # fmt: skip
                plane.stop("run complete")
            _await_exit(children)
            return outcome, plane.verifier.counts()
        finally:
            plane.close()
            beat.stop()
            if view is not None:
                view.close()
            bus.close()

    def placed(self, role: str, index: str, name: str) -> list[str]:
        """What goes before a child's command: the ``--launch`` prefix for it, or nothing. The
        child stays a child of this process (supervised by its exit), so the prefix must end by
        running the command in its place and pass the environment on (e.g. ``ip netns exec``)."""
        return [] if self.launch is None else launch_prefix(self.launch, role, index, name)

    def _start(
        self, plane: ControlPlane, children: list[Child], members: Processes, checkpoint_every: float
    ) -> None:
        """The recorder, then (once it is ready) every vehicle with its setup file; returns once
        every one of them has declared its liveliness token."""
        env = {**os.environ, **self.creds.env()}
        env.setdefault("MPLBACKEND", "Agg")
        log_dir, stem, run_id = self.run_dir / "logs", self.log_path.stem, self.run_id
        point = None if self.resume is None else self.resume.point
        prefix = [] if self.resume is None or point is None else [
            "--resume-from", str(self.resume.source), "--resume-window", str(point.window)
        ]  # fmt: skip
        children.append(_spawn(
            self.placed("recorder", "recorder", "recorder") +
            [sys.executable, "-m", "coordinator.recording.recorder", "--connect", self.locator,
             "--run-id", run_id, "--out", str(self.log_path), "--header", str(self.header_path), *prefix],
            "recorder", -1, f"{stem}-recorder", log_dir, env,
        ))  # fmt: skip
        t0 = time.perf_counter()
        self.say(
            f"shoal: starting the recorder and {len(self.sc.vehicles)} vehicle processes on {self.locator}"
        )
        plane.await_presence({keys.alive(run_id, "recorder")}, members.check_started)
        setup_dir = self.run_dir / "vehicles"
        setup_dir.mkdir(mode=0o700, exist_ok=True)
        states = None if point is None else point.states
        setups = vehicle_setups(self.sc, self.observer, checkpoint_every, states)
        for setup, v in zip(setups, self.sc.vehicles, strict=True):
            path = setup_dir / f"{stem}-{v.name}.setup"
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "wb") as f:
                pickle.dump(setup, f, protocol=pickle.HIGHEST_PROTOCOL)
            children.append(_spawn(
                self.placed("auv", str(setup.index), v.name) +
                [sys.executable, "-m", "vehicle", "--connect", self.locator, "--run-id", run_id,
                 "--setup", str(path)],
                "auv", setup.index, f"{stem}-{v.name}", log_dir, env,
            ))  # fmt: skip
        want = {keys.alive(run_id, "auv", i) for i in range(len(self.sc.vehicles))}
        plane.await_presence(want, members.check_started)
        ready = time.perf_counter() - t0
        self.say(f"shoal: every process ready after {ready:.1f} s; the run log is {self.log_path}")


def _watch_children(bus: ZenohTransport, run_id: str, key: bytes) -> heartbeat.Watch:
    """The coordinator's watch over the heartbeats of the recorder and of every vehicle."""
    watch = heartbeat.Watch(key)
    watch.listen(bus, keys.heartbeat(run_id, "recorder"))
    watch.listen(bus, keys.heartbeat(run_id, "auv", "*"))
    return watch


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
