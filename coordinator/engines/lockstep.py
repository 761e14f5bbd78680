"""The lockstep loop that drives every engine: grants, frontier, acks, supervision, progress.

docs/design.md §5. The coordinator grants window w = [k0, k1) with the frontier: how many
coordination messages each vehicle had published when it acked the window before. A vehicle
simulates the window once it holds them all, publishes what it produced and acks with its new
count. The next window is granted once every vehicle still in the run has acked.

The loop speaks only to a ``channel.transport.Transport``: the in-process engine gives it the
in-memory bus, which delivers only when drained, and the loop drains it where it waits (after a
grant, for each event, after stop or abort: ``Transport.drain``, which Zenoh, delivering on its own
threads, does not need); the distributed engine gives it Zenoh. Everything else an engine knows of
its vehicles (their processes) comes through ``Members``. So both engines run this one loop and its
policies, and produce the same result by construction.

Supervision (``Supervision``): a vehicle that reports a failure on ``status``, whose liveliness
token goes, whose process exits, whose authenticated heartbeat stops (``Members.silent``), or that
has not acked a window ``hang_timeout`` s after its grant is lost. ``on_vehicle_loss =
"continue"`` takes it out of the barrier and the others go on: its frontier stays at its last ack,
so what it published after that is never decided by any channel layer, and its trajectory ends
with the last window it completed. ``"abort"`` ends the run. The recorder's token going, its
process exiting or its heartbeat stopping always ends the run, in the recorder's own words if it
reported why it stops (on ``recorder/status``, just before it exits: ``WriteFailed`` when it cannot
write the run log). A grant not answered within
``resend_after`` s is published again; vehicles answer a repeated grant with the same ack.
"""

from __future__ import annotations

import math
import queue
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from channel import auth, keys, wire
from channel.transport import Declared, Sealed, Transport
from coordinator.engines.clock import Clock, lockstep_windows
from coordinator.engines.options import HANG_TIMEOUT_S
from coordinator.engines.results import Loss, Progress, RunFailed, WriteFailed
from coordinator.errors import CANNOT_WRITE
from coordinator.recording.resume import ResumePoint
from coordinator.scenario.spec import Scenario

READY_TIMEOUT_S = 60.0
RESEND_AFTER_S = 2.0

POLL_S = 0.05  # how often (s) the loop looks at the processes and heartbeats while it waits
RECORDER = -1  # the recorder where ``Members.silent`` names a member
LAST_WORDS_S = 0.5  # a recorder gone: how long its report of why may follow its token, exit or silence


class Members(Protocol):
    """What an engine knows of a run's vehicles and recorder besides the bus."""

    def exited(self, i: int) -> int | None:
        """Vehicle i's exit status once its process has ended, else None."""
        ...

    def recorder_exited(self) -> int | None: ...

    def last_words(self, i: int) -> str:
        """Why vehicle i stopped, in its own words if it left any (else "")."""
        ...

    def remove(self, i: int) -> None:
        """Take lost vehicle i out of the run for good (a hung process is killed)."""
        ...

    def silent(self) -> dict[int, str]:
        """The members that have stopped proving they live (``channel.heartbeat``), each with why:
        vehicles by index, the recorder as ``RECORDER``."""
        ...


@dataclass(frozen=True)
class Supervision:
    """What the loop does about a vehicle that stops answering (module docstring)."""

    on_vehicle_loss: str = "continue"  # or "abort"
    hang_timeout: float = HANG_TIMEOUT_S  # s of wall time
    resend_after: float = RESEND_AFTER_S  # s of wall time


@dataclass(frozen=True)
class LockstepOutcome:
    """What the loop saw: every vehicle's last ack, the vehicles lost in the order they were lost,
    when its first window completed (``time.perf_counter``) and the wall time of the windows (s)."""

    acks: dict[int, wire.Ack]
    lost: tuple[Loss, ...]
    t_first: float
    wall_s: float


Event = tuple[str, str, Any]  # ("msg", key, authentic payload) or ("alive", key, appeared?)


class ControlPlane:
    """The coordinator's end of a run on ``bus``: it declares the coordinator's liveliness token,
    listens to acks, status reports and liveliness, and seals what it publishes."""

    def __init__(self, bus: Transport, run_id: str, key: bytes | None) -> None:
        self.bus, self.run_id = bus, run_id
        self.verifier = auth.Verifier(key)
        self._out = Sealed(bus, auth.Signer(key))
        self.events: queue.SimpleQueue[Event] = queue.SimpleQueue()
        self.alive: set[str] = set()
        self.reached: float | None = None  # simulated s: the start of the window granted last
        root = keys.root(run_id)
        put = self.events.put
        self._declared: list[Declared] = [
            bus.subscribe(f"{root}/auv/*/ack", self._door),
            bus.subscribe(f"{root}/auv/*/status", self._door),
            bus.subscribe(keys.recorder_status(run_id), self._door),
            bus.subscribe_presence(keys.alive(run_id, "**"), lambda k, up: put(("alive", k, up))),
        ]
        self._declared.append(bus.declare_token(keys.alive(run_id, "coordinator")))

    def _door(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        """Queue an ack or status report for the loop if it is authentic (checked where it arrives,
        in the transport's receive thread: a flood never reaches the loop, ``channel.flood``)."""
        try:
            self.verifier.open(key, payload, attachment, wire.MAX_COMMAND_BYTES)
        except auth.Rejected:
            return
        self.events.put(("msg", key, payload))

    def close(self) -> None:
        for d in reversed(self._declared):
            d.undeclare()
        self._declared.clear()

    def publish(self, key: str, msg: wire.RuntimeMessage) -> None:
        self._out.put(key, wire.encode_runtime(msg))

    def stop(self, why: str) -> None:
        """Tell everyone to stop, delivered before this returns on the in-memory bus."""
        self.publish(keys.control(self.run_id), wire.Control("stop", why))
        self.bus.drain()

    def abort(self, why: str) -> None:
        """Tell everyone to abort, delivered before this returns on the in-memory bus."""
        self.publish(keys.control(self.run_id), wire.Control("abort", why))
        self.bus.drain()

    def next_event(self, timeout: float) -> Event | None:
        """The next event, liveliness already applied to ``alive``; None after ``timeout`` s. The
        bus is drained first: on the in-memory bus, what is delivered then is what there is."""
        self.bus.drain()
        try:
            ev = self.events.get(timeout=timeout) if timeout > 0 else self.events.get_nowait()
        except queue.Empty:
            return None
        if ev[0] == "alive":
            (self.alive.add if ev[2] else self.alive.discard)(ev[1])
        return ev

    def await_presence(
        self, want: set[str], check: Callable[[], None], timeout: float = READY_TIMEOUT_S
    ) -> None:
        """Wait until every token of ``want`` is present; ``check()`` raises if a member failed."""
        deadline = time.monotonic() + timeout
        while not want <= self.alive:
            check()
            if time.monotonic() > deadline:
                raise RunFailed(f"not ready after {timeout:.0f} s: missing {sorted(want - self.alive)}")
            self.next_event(POLL_S)

    def read(self, payload: bytes) -> wire.RuntimeMessage | None:
        """The authentic message ``payload`` decoded, else None (counted as malformed)."""
        try:
            return wire.decode_runtime(payload)
        except wire.WireError:
            self.verifier.count(auth.MALFORMED)
            return None

    def run(
        self,
        sc: Scenario,
        clock: Clock,
        members: Members,
        policy: Supervision,
        progress: Progress | None = None,
        log: str = "",
        start: ResumePoint | None = None,
    ) -> LockstepOutcome:
        """Grant every window of ``sc`` and collect its acks (module docstring); ``log`` names the
        run log in the error that ends a run whose recorder was lost. ``start``: resume there (its
        window, frontier and the acks before it) instead of at window 0."""
        loop = _Windows(self, sc, members, policy, log)
        first = 0
        if start is not None:
            first, loop.frontier, loop.last = start.window, list(start.frontier), dict(start.acks)
        t0 = time.perf_counter()
        t_first = math.nan
        windows = lockstep_windows(sc)
        next_report = windows[first][0] if first < len(windows) else 0
        clock.start(next_report)
        for w, (k0, k1) in enumerate(windows[first:], start=first):
            clock.wait(k0)
            loop.window(w, k0, k1)
            if w == first:
                t_first = time.perf_counter()
            if progress is not None and (k1 >= next_report or k1 == sc.run.steps):
                progress(k1 / sc.run.rate, sc.run.duration)
                next_report = k1 + sc.run.rate
        clock.finish(sc.run.steps)
        return LockstepOutcome(loop.last, tuple(loop.lost.values()), t_first, time.perf_counter() - t0)


class _Windows:
    """The state of the loop across windows: frontier, last acks and losses."""

    def __init__(
        self, plane: ControlPlane, sc: Scenario, members: Members, policy: Supervision, log: str
    ) -> None:
        self.plane, self.sc, self.members, self.policy = plane, sc, members, policy
        self.stopped = "the vehicles were stopped" + (f", and the run log up to then is {log}" if log else "")
        run_id, n = plane.run_id, len(sc.vehicles)
        self.n = n
        self.index_of = {keys.alive(run_id, "auv", i): i for i in range(n)}
        self.index_of.update({keys.ack(run_id, i): i for i in range(n)})
        self.status_keys = {keys.status(run_id, i): i for i in range(n)}
        self.index_of.update(self.status_keys)
        self.recorder_key = keys.alive(run_id, "recorder")
        self.recorder_status = keys.recorder_status(run_id)
        self.frontier = [0] * n
        self.last: dict[int, wire.Ack] = {}
        self.lost: dict[int, Loss] = {}

    def window(self, w: int, k0: int, k1: int) -> None:
        """Grant window w = [k0, k1) and wait until every vehicle still in the run has acked it."""
        plane, policy, rate = self.plane, self.policy, self.sc.run.rate
        grant = wire.Grant(w, k0, k1, tuple(self.frontier))
        got: dict[int, wire.Ack] = {}
        plane.reached = k0 / rate
        plane.publish(keys.clock(plane.run_id), grant)
        plane.bus.drain()  # the in-memory bus: every vehicle serves the grant here, one after another
        sent_at = granted_at = time.monotonic()  # so the hang timeout counts from the grant's delivery
        checked_at = -math.inf  # the processes: once a window, then every POLL_S (not per ack: O(N²))
        while any(i not in got and i not in self.lost for i in range(self.n)):
            ev = plane.next_event(POLL_S)
            now = time.monotonic()
            late = now - granted_at > policy.hang_timeout
            if ev is not None and ev[0] == "msg":
                self._message(ev[1], ev[2], w, k0, k1, got, late)
            elif ev is not None and not ev[2]:  # a liveliness token went
                if ev[1] in self.index_of:
                    self._lose(self.index_of[ev[1]], "its liveliness token went", w, k0, k1, got)
                elif ev[1] == self.recorder_key:
                    raise self._recorder_lost(f"the recorder died at t = {k0 / rate:.3f} s; {self.stopped}")
            if ev is None or now - checked_at >= POLL_S:
                self._check_processes(w, k0, k1, got)
                checked_at = now
            if late:  # alive, but its main loop answers no more
                for i in [i for i in range(self.n) if i not in got and i not in self.lost]:
                    self._lose(i, f"no ack {policy.hang_timeout:g} s after its grant: hung", w, k0, k1, got)
            if time.monotonic() - sent_at > policy.resend_after:
                plane.publish(keys.clock(plane.run_id), grant)  # idempotent: answered with the same ack
                sent_at = time.monotonic()
        for i, a in got.items():
            self.frontier[i] = a.sent
            self.last[i] = a

    def _message(
        self, key: str, data: Any, w: int, k0: int, k1: int, got: dict[int, wire.Ack], late: bool
    ) -> None:
        if key == self.recorder_status:
            raise self._reported(data) or RunFailed(f"the recorder stopped; {self.stopped}")
        i = self.index_of.get(key)
        msg = self.plane.read(data)
        if i is None or msg is None:
            return
        if isinstance(msg, wire.Ack) and msg.src == i and key not in self.status_keys:
            if msg.w == w and i not in self.lost:  # a lost vehicle's late ack moves nothing
                if late:  # it had not acked in time
                    self._lose(
                        i, f"no ack {self.policy.hang_timeout:g} s after its grant: hung", w, k0, k1, got
                    )
                else:
                    got[i] = msg
        elif isinstance(msg, wire.Control) and key in self.status_keys:
            self._lose(i, msg.why, w, k0, k1, got)
        else:
            self.plane.verifier.count(auth.WRONG_SENDER)

    def _check_processes(self, w: int, k0: int, k1: int, got: dict[int, wire.Ack]) -> None:
        for i in range(self.n):
            status = None if i in self.lost else self.members.exited(i)
            if status is not None:
                self._lose(i, f"its process exited with status {status}", w, k0, k1, got)
        status = self.members.recorder_exited()
        if status is not None:
            t = k0 / self.sc.run.rate
            raise self._recorder_lost(
                f"the recorder exited with status {status} at t = {t:.3f} s; {self.stopped}"
            )
        for i, why in self.members.silent().items():
            if i == RECORDER:
                t = k0 / self.sc.run.rate
                raise self._recorder_lost(f"the recorder died at t = {t:.3f} s ({why}); {self.stopped}")
            self._lose(i, why, w, k0, k1, got)

    def _reported(self, data: bytes) -> RunFailed | None:
        """The recorder's report of why it stops (``recorder/status``) as the error that ends the
        run: ``WriteFailed`` naming the file it cannot write, else ``RunFailed``; None if it is no
        report."""
        msg = self.plane.read(data)
        if not isinstance(msg, wire.Control):
            return None
        if msg.why.startswith(CANNOT_WRITE):
            return WriteFailed(f"the recorder {msg.why}")
        t = self.plane.reached or 0.0
        return RunFailed(f"the recorder failed at t = {t:.3f} s ({msg.why}); {self.stopped}")

    def _recorder_lost(self, lost: str) -> RunFailed:
        """The error that ends a run whose recorder is gone: its own report if that arrives within
        ``LAST_WORDS_S`` (its token, its exit and its report may be seen in any order), else ``lost``."""
        deadline = time.monotonic() + LAST_WORDS_S
        while (left := deadline - time.monotonic()) > 0:
            ev = self.plane.next_event(min(left, POLL_S))
            if ev is not None and ev[0] == "msg" and ev[1] == self.recorder_status:
                return self._reported(ev[2]) or RunFailed(lost)
        return RunFailed(lost)

    def _lose(self, i: int, why: str, w: int, k0: int, k1: int, got: dict[int, wire.Ack]) -> None:
        if i in self.lost:
            return
        why = self.members.last_words(i) or why
        name = self.sc.vehicles[i].name
        done = i in got  # it acked this window: it is lost from the next one
        t = (k1 if done else k0) / self.sc.run.rate
        if self.policy.on_vehicle_loss == "abort":
            raise RunFailed(f"vehicle {name} lost at t = {t:.3f} s ({why}); "
                            "run.on_vehicle_loss = 'abort' stops the run")  # fmt: skip
        self.lost[i] = Loss(name, i, w + done, t, why, time.time())
        self.members.remove(i)
        print(f"shoal: vehicle {name} lost at t = {t:.3f} s ({why}); the others go on "
              "(run.on_vehicle_loss = 'continue')", file=sys.stderr, flush=True)  # fmt: skip
        if len(self.lost) == self.n:
            raise RunFailed(f"every vehicle was lost, the last one at t = {t:.3f} s ({why})")
