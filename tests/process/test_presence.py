"""Presence rests on the run key: a twin liveliness token hides no death (docs/design.md §3, §10;
channel/heartbeat.py; RELIABILITY.md §4).

An intruder that holds the router's credentials but not the run's message key can declare a twin
of any liveliness token, and Zenoh merges the two: when the real process dies, nobody sees its
token go. Every process of a run also watches the sealed heartbeats of the others, which the
intruder can neither forge nor replay. With real processes on localhost Zenoh:

* the coordinator killed (kill -9) on an external router while the intruder holds a twin of
  ``alive/coordinator`` and forges and replays the coordinator's heartbeat: every vehicle and the
  recorder still exit with status 3, on the heartbeat's deadline, and say so in their logs;
* a vehicle stopped (SIGSTOP: its process neither exits nor heartbeats; its token would go
  only when its 10 s lease ran out) while the intruder holds a twin of its token and forges and replays its
  heartbeat: the coordinator declares it lost for its missing heartbeat, within a few deadlines
  and long before the hang timeout, and kills it.

In both, a plain liveliness subscriber shows that the twin hid the death, and the recorder's log
shows that the forged and replayed heartbeats arrived and were refused.
"""

from __future__ import annotations

import json
import os
import queue
import secrets
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import msgpack
import pytest
import zenoh
from polling import running_record, until
from proctree import descendants

from channel import auth, heartbeat, keys
from channel.zconfig import listen_locators, local_config
from coordinator.recording.runlog import read_log

pytestmark = [pytest.mark.zenoh, pytest.mark.slow, pytest.mark.timeout(180)]

ROOT = Path(__file__).resolve().parents[2]
WAIT_S = 60.0  # generous bound for "eventually"
DEADLINE_S = heartbeat.TIMING.deadline
DETECT_S = 4 * DEADLINE_S  # a death is seen within this (measured: one deadline, 1.9–2.0 s) …
EXIT_S = 6 * DEADLINE_S  # … and the processes that saw it have exited (measured: 2.1–4.9 s)

# Runs a command as a child subreaper (prctl PR_SET_CHILD_SUBREAPER = 36), so that the children
# of a killed coordinator become its children: it prints the command's pid, then the exit status
# of every process it reaps, as JSON lines, until none is left.
REAPER = r"""
import ctypes, json, os, subprocess, sys, time
if ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0) != 0:
    sys.exit("prctl(PR_SET_CHILD_SUBREAPER) failed")
with open(sys.argv[1], "wb") as err:
    child = subprocess.Popen(sys.argv[2:], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err)
print(json.dumps({"pid": child.pid}), flush=True)
while True:
    try:
        pid, status = os.wait()
    except ChildProcessError:
        break
    print(json.dumps({"pid": pid, "code": os.waitstatus_to_exitcode(status), "t": time.time()}), flush=True)
"""


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(") ", 1)[-1][0] != "Z"


def _environ(pid: int) -> dict[str, str]:
    raw = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(e.decode(errors="replace").split("=", 1) for e in raw if b"=" in e)


class Run:
    """``shoal run case2 …`` under the reaper, and what it wrote."""

    def __init__(self, tmp: Path, args: list[str], env: dict[str, str]) -> None:
        self.out = tmp / "run"
        self.err = tmp / "shoal.err"
        cmd = [sys.executable, "-c", REAPER, str(self.err), sys.executable, "-m", "coordinator.cli"]
        cmd += ["run", "case2", "--no-figures", "-o", str(self.out), *args]  # checked: the processes
        self.reaper = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE)
        self._lines: queue.SimpleQueue[dict[str, Any]] = queue.SimpleQueue()
        assert self.reaper.stdout is not None
        threading.Thread(target=self._read, args=(self.reaper.stdout,), daemon=True).start()
        self.coordinator = int(self._lines.get(timeout=WAIT_S)["pid"])
        self.exits: dict[int, tuple[int, float]] = {}  # pid -> (exit status, wall time of the exit)
        self.children: dict[str, int] = {}  # name -> pid, from run.json

    def _read(self, stream: IO[bytes]) -> None:
        for line in stream:
            self._lines.put(json.loads(line))

    def stderr(self) -> str:
        return self.err.read_text(errors="replace") if self.err.is_file() else ""

    def running(self) -> dict[str, Any]:
        """run.json once every process is up (it is written then, before the first window)."""
        run = until(
            lambda: running_record(self.out / "run.json"),
            WAIT_S,
            lambda: f"the run did not start (run.json never said running):\n{self.stderr()}",
            check=self._check_alive,
        )
        self.children = {p["name"].removeprefix("run-"): int(p["pid"]) for p in run["processes"]}
        return run

    def _check_alive(self) -> None:
        assert _alive(self.coordinator), f"the coordinator exited before the run started:\n{self.stderr()}"

    def await_exits(self, pids: set[int], timeout: float) -> dict[int, tuple[int, float]]:
        """(exit status, wall time) of each of ``pids`` once all have exited."""
        deadline = time.monotonic() + timeout
        while not pids <= self.exits.keys():
            try:
                e = self._lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                left = sorted(pids - self.exits.keys())
                raise TimeoutError(f"still running {timeout:g} s on: {left}") from None
            self.exits[int(e["pid"])] = (int(e["code"]), float(e["t"]))
        return {p: self.exits[p] for p in pids}

    def log(self, name: str) -> str:
        return (self.out / "logs" / f"run-{name}.log").read_text(errors="replace")

    def kill(self) -> None:
        """SIGKILL every process below the reaper (whether or not run.json named it), then reap."""
        for pid in [self.coordinator, *self.children.values(), *descendants(self.reaper.pid)]:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        try:
            self.reaper.wait(timeout=10.0)  # it ends once every process below it has
        except subprocess.TimeoutExpired:
            self.reaper.kill()
            self.reaper.wait()

    def final(self, name: str) -> int | None:
        """The exit status of child ``name`` as the coordinator recorded it in run.json."""
        run = json.loads((self.out / "run.json").read_text())
        return next(p["returncode"] for p in run["processes"] if p["name"] == f"run-{name}")


class Peer:
    """A session with the run's router credentials and without its message key."""

    def __init__(self, locator: str, user: str, password: str) -> None:
        self.session = zenoh.open(local_config("client", connect=[locator], user=user, password=password))
        self._declared: list[Any] = []
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.changes: queue.SimpleQueue[tuple[float, str, bool]] = queue.SimpleQueue()
        self.forged = 0

    def close(self) -> None:
        """Stop forging, undeclare everything, close the session (idempotent)."""
        self._stop.set()
        for t in self._threads:
            t.join(timeout=5)
        for d in reversed(self._declared):
            d.undeclare()
        self._declared.clear()
        if not self.session.is_closed():
            self.session.close()

    def watch_tokens(self, key: str) -> None:
        """Note every appearance and disappearance of token ``key`` (wall time, key, appeared?)."""
        put = zenoh.SampleKind.PUT
        self._declared.append(self.session.liveliness().declare_subscriber(
            key, lambda s: self.changes.put((time.time(), str(s.key_expr), s.kind == put)), history=True
        ))  # fmt: skip

    def gone(self, key: str) -> list[float]:
        """When token ``key`` was seen to disappear, among the changes noted so far."""
        out = []
        while True:
            try:
                t, k, up = self.changes.get_nowait()
            except queue.Empty:
                return out
            if k == key and not up:
                out.append(t)

    def twin(self, key: str, witness: Peer) -> None:
        """Declare a twin of token ``key``; returns once the router holds it (a probe token
        declared after it on the same link has reached ``witness``)."""
        self._declared.append(self.session.liveliness().declare_token(key))
        probe = f"shoal-test-probe/{secrets.token_hex(6)}"
        seen: queue.SimpleQueue[bool] = queue.SimpleQueue()
        sub = witness.session.liveliness().declare_subscriber(probe, lambda s: seen.put(True), history=True)
        self._declared.append(self.session.liveliness().declare_token(probe))
        try:
            seen.get(timeout=WAIT_S)
        finally:
            sub.undeclare()

    def capture(self, key: str, n: int) -> list[tuple[bytes, bytes | None]]:
        """The next ``n`` messages on ``key``, as received (to replay them)."""
        q: queue.SimpleQueue[tuple[bytes, bytes | None]] = queue.SimpleQueue()

        def put(s: zenoh.Sample) -> None:
            q.put((s.payload.to_bytes(), None if s.attachment is None else s.attachment.to_bytes()))

        sub = self.session.declare_subscriber(key, put)
        try:
            return [q.get(timeout=WAIT_S) for _ in range(n)]
        finally:
            sub.undeclare()

    def forge(self, key: str, replays: list[tuple[bytes, bytes | None]]) -> None:
        """From now until ``close``, every 20 ms: a heartbeat without a tag, one with a random tag,
        or one of ``replays`` again, on ``key``."""
        pub = self.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        self._declared.append(pub)

        def run() -> None:
            i = 0
            while not self._stop.wait(0.02):
                if i % 3 == 0:
                    pub.put(heartbeat.BODY)
                elif i % 3 == 1:
                    pub.put(heartbeat.BODY, attachment=secrets.token_bytes(auth.HEAD_BYTES))
                else:
                    payload, att = replays[(i // 3) % len(replays)]
                    pub.put(payload, attachment=att)
                i += 1
                self.forged += 1

        t = threading.Thread(target=run, name=f"forge {key}", daemon=True)
        self._threads.append(t)
        t.start()


@pytest.fixture
def peers() -> Iterator[list[Peer]]:
    opened: list[Peer] = []
    yield opened
    for p in reversed(opened):
        p.close()


def _await_window(session: zenoh.Session, run_id: str, vehicle: int, w: int) -> None:
    """Block until vehicle ``vehicle`` acks window ``w`` (acks are readable without the key)."""
    q: queue.SimpleQueue[int] = queue.SimpleQueue()
    sub = session.declare_subscriber(
        keys.ack(run_id, vehicle), lambda s: q.put(msgpack.unpackb(s.payload.to_bytes())["w"])
    )
    try:
        deadline = time.monotonic() + WAIT_S
        while q.get(timeout=max(0.0, deadline - time.monotonic())) < w:
            pass
    finally:
        sub.undeclare()


def _refused(run_dir: Path, key: str) -> dict[str, int]:
    """What the recorder refused on ``key``, by reason, from the run log."""
    out: dict[str, int] = {}
    for k, reason, *_ in read_log(run_dir / "run.mcap").rejected():
        if k == key:
            out[reason] = out.get(reason, 0) + 1
    return out


def test_a_twin_token_does_not_hide_the_coordinators_death(tmp_path: Path, peers: list[Peer]) -> None:
    user, password = "shoal-test", secrets.token_urlsafe(18)
    creds = tmp_path / "credentials"
    creds.write_text(f"{user}:{password}\n", encoding="utf-8")
    cfg = local_config(
        "router", listen=["tcp/127.0.0.1:0"], adminspace=True, lease_ms=None,
        user="router", password=secrets.token_urlsafe(18), dictionary_file=str(creds),
    )  # fmt: skip
    with zenoh.open(cfg) as router:
        locator = listen_locators(router)[0]
        env = {k: v for k, v in os.environ.items() if k != auth.KEY_ENV}  # the run makes its own key
        env.update({"SHOAL_ZENOH_USER": user, "SHOAL_ZENOH_PASSWORD": password})
        run = Run(tmp_path, ["--set", "run.duration=300", "--clock", "realtime", "--connect", locator], env)
        try:
            run_id = run.running()["run_id"]
            intruder, witness = Peer(locator, user, password), Peer(locator, user, password)
            peers += [intruder, witness]
            assert auth.KEY_ENV not in env and auth.KEY_ENV in _environ(run.children["f1"])
            _await_window(intruder.session, run_id, 0, 5)  # under way: every heartbeat heard
            token, beat = keys.alive(run_id, "coordinator"), keys.heartbeat(run_id, "coordinator")
            replays = intruder.capture(beat, 4)
            witness.watch_tokens(token)
            intruder.twin(token, witness)
            intruder.forge(beat, replays)
            t_kill = time.time()
            os.kill(run.coordinator, signal.SIGKILL)
            exits = run.await_exits(set(run.children.values()), WAIT_S)
            assert witness.gone(token) == []  # the twin hid the coordinator's death from its token
            forged = intruder.forged
        finally:
            run.kill()
            for p in reversed(peers):  # before their router goes
                p.close()
    took = {name: exits[pid][1] - t_kill for name, pid in run.children.items()}
    print("coordinator killed behind a twin token → exit 3 after " + ", ".join(
        f"{name} {dt:.2f} s" for name, dt in sorted(took.items())
    ) + f"; {forged} forged heartbeats meanwhile")  # fmt: skip
    assert {name: exits[pid][0] for name, pid in run.children.items()} == dict.fromkeys(run.children, 3)
    assert all(DEADLINE_S / 2 < dt < EXIT_S for dt in took.values()), took
    why = heartbeat.TIMING.silence("the coordinator")
    for name in ("leader", "f1", "f2"):
        assert f"stopped: {why}" in run.log(name), name
    assert f"recorder: coordinator-lost ({why})" in run.log("recorder")
    refused = _refused(run.out, beat)  # the forgeries reached the recorder, which refused every one
    assert refused.get(auth.UNAUTHENTICATED, 0) > 0 and refused.get(auth.REPLAYED, 0) > 0, refused


def test_a_twin_token_does_not_hide_a_stopped_vehicle(tmp_path: Path, peers: list[Peer]) -> None:
    run = Run(tmp_path, ["--set", "run.duration=24", "--clock", "realtime", "--speed", "4"], dict(os.environ))
    try:
        info = run.running()
        run_id, locator, f1 = info["run_id"], info["router"], run.children["f1"]
        env = _environ(f1)  # the credentials, as an attacker on the same account could read them
        intruder = Peer(locator, env["SHOAL_ZENOH_USER"], env["SHOAL_ZENOH_PASSWORD"])
        witness = Peer(locator, env["SHOAL_ZENOH_USER"], env["SHOAL_ZENOH_PASSWORD"])
        peers += [intruder, witness]
        _await_window(intruder.session, run_id, 0, 10)
        token, beat = keys.alive(run_id, "auv", 1), keys.heartbeat(run_id, "auv", 1)
        replays = intruder.capture(beat, 4)
        witness.watch_tokens(token)
        intruder.twin(token, witness)
        intruder.forge(beat, replays)
        t_stop = time.time()
        os.kill(f1, signal.SIGSTOP)
        (code, _) = run.await_exits({run.coordinator}, WAIT_S * 2)[run.coordinator]
        gone = witness.gone(token)  # once the run is over, its router (in the coordinator) is gone too
        forged = intruder.forged
    finally:
        run.kill()
    assert code == 1, run.stderr()  # the run completes; the loss is an error of the run
    metrics = json.loads((run.out / "metrics.json").read_text())["variants"]["B-tanh"]
    (loss,) = metrics["vehicle_loss"]["lost"]
    took = loss["detected_at"] - t_stop
    print(f"f1 stopped behind a twin token → lost after {took:.2f} s ({loss['reason']}); "
          f"{forged} forged heartbeats meanwhile")  # fmt: skip
    assert loss["vehicle"] == "f1" and loss["reason"] == heartbeat.TIMING.silence(), loss
    assert not [t for t in gone if t < loss["detected_at"]], gone  # the heartbeat told, not a token
    assert DEADLINE_S / 2 < took < DETECT_S, loss  # the hang timeout is 60 s
    assert run.final("f1") == -signal.SIGKILL  # the coordinator killed it: out of the run for good
    refused = _refused(run.out, beat)
    assert refused.get(auth.UNAUTHENTICATED, 0) > 0 and refused.get(auth.REPLAYED, 0) > 0, refused
