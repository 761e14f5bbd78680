"""Authenticated presence: every process of a distributed run proves it lives by a sealed heartbeat.

docs/design.md §3, §4, §10. Liveliness tokens (``alive/<role>``) tell quickly who is there and
who went, but they carry no authentication, and Zenoh merges the tokens of two sessions on one
key: a peer holding the router's credentials but not the run key could declare a twin of a
process's token, and that process's death would go unseen. So each process also publishes an
empty message on ``shoal/<run>/heartbeat/<role>`` every ``Timing.period`` seconds, sealed with the
run key (``channel.auth``), and a receiver that has heard one authentic, fresh heartbeat of a
sender and then none for ``Timing.deadline`` seconds takes that sender for dead, whatever the
tokens say. The tokens stay: they are the fast notice and the "ready" signal at start-up; the
heartbeat is the backstop only holders of the key can keep up.

* ``Beat`` publishes from a thread of its own, with a ``Signer`` of its own (a Signer is not
  thread-safe). Its per-key counter is the replay protection: a receiver's ``Verifier`` refuses
  any counter it has seen already, so a recorded heartbeat played again proves nothing.
* ``Watch`` hears heartbeats. It checks each one where it arrives, in the transport's receive
  thread, with a ``Verifier`` of its own under its own lock, and notes the receipt time of the
  authentic ones; the main thread only asks ``silent``. So a flood of forgeries never reaches a
  queue, and a main thread that was busy for a while does not make a live sender look silent.
* A sender's deadline runs from its first authentic heartbeat; before that it is not silent
  (start-up is bounded by the tokens and the ready timeouts of each process).
* A receiver that was itself stalled (stopped, starved of CPU) heard nothing meanwhile, and on
  waking its loop may ask ``silent`` before the heartbeats that queued up are heard. A loop that
  calls ``awake(now)`` on each turn gives every sender a full deadline again after a turn that came
  more than ``Timing.stall`` s after the one before: what it could not watch is not held against
  the sender (a sender really gone is then noticed one deadline later).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from types import TracebackType

from channel import auth
from channel.transport import Declared, Transport

BODY = b""  # a heartbeat says nothing but "still here": the tag and the counter are the message
MAX_BYTES = 16  # a larger payload on a heartbeat key is refused as oversized


@dataclass(frozen=True)
class Timing:
    """How often a process proves it lives (``period``, s) and how long a receiver waits without an
    authentic, fresh heartbeat before it takes the sender for dead (``deadline``, s; wall time)."""

    period: float = 0.25
    deadline: float = 2.0
    stall: float = 1.0  # s between two turns of a receiver's loop that count as its own stall

    def silence(self, who: str = "") -> str:
        """Why a sender counts as dead: ``no authenticated heartbeat [from <who>] for 2 s``."""
        return "no authenticated heartbeat" + (f" from {who}" if who else "") + f" for {self.deadline:g} s"


TIMING = Timing()  # the one setting every process of a run uses


class Beat:
    """Publishes a sealed heartbeat on ``key`` every ``timing.period`` s, from a daemon thread
    started at once, until ``stop`` (call it before the transport closes; idempotent)."""

    def __init__(self, bus: Transport, key: str, run_key: bytes, timing: Timing = TIMING) -> None:
        self._bus, self.key, self._period = bus, key, timing.period
        self._signer = auth.Signer(run_key)  # this thread's own: never the main thread's
        self._stopping = threading.Event()
        self.sent = 0
        self._thread = threading.Thread(target=self._run, name=f"heartbeat {key}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stopping.is_set():
            try:
                self._bus.publish(self.key, BODY, self._signer.seal(self.key, BODY))
            except Exception:
                if self._stopping.is_set():  # the transport closed under a heartbeat still in flight
                    return
                raise  # a real failure: its traceback goes to the process's log
            self.sent += 1
            self._stopping.wait(self._period)

    def stop(self, timeout: float = 1.0) -> None:
        """Stop the thread and wait for it at most ``timeout`` s (a put blocked on a congested link)."""
        self._stopping.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout)

    def alive(self) -> bool:
        return self._thread.is_alive()

    def __enter__(self) -> Beat:
        return self

    def __exit__(
        self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()


class Watch:
    """When each sender on the keys it listens to last proved it lives, and who has been silent
    past the deadline. Thread-safe: the transport's receive threads ``hear``, the main thread asks
    ``silent``."""

    def __init__(self, run_key: bytes, timing: Timing = TIMING) -> None:
        self.timing = timing
        self._verifier = auth.Verifier(run_key)  # the watch's own, used under its lock only
        self._heard: dict[str, float] = {}  # key -> receipt time of its last authentic heartbeat (s)
        self._turn: float | None = None  # the receiver loop's last turn (``awake``), s
        self._lock = threading.Lock()

    def listen(self, bus: Transport, key_expr: str) -> Declared:
        """Hear the heartbeats on ``key_expr`` (one key or a pattern), each stamped on receipt."""

        def on_sample(key: str, payload: bytes, attachment: bytes | None) -> None:
            self.hear(key, payload, attachment, time.monotonic())

        return bus.subscribe(key_expr, on_sample)

    def hear(self, key: str, payload: bytes, attachment: bytes | None, at: float) -> bool:
        """Take in one heartbeat received at ``at`` (s, ``time.monotonic``): True if it was
        authentic and fresh; anything else is counted by reason (``rejected``) and changes nothing."""
        with self._lock:
            try:
                self._verifier.open(key, payload, attachment, MAX_BYTES)
            except auth.Rejected:
                return False
            self._heard[key] = max(at, self._heard.get(key, at))
            return True

    def silent(self, now: float) -> list[str]:
        """The keys heard from at least once whose last authentic heartbeat came more than
        ``timing.deadline`` s before ``now`` (s, ``time.monotonic``)."""
        with self._lock:
            return [k for k, t in self._heard.items() if now - t > self.timing.deadline]

    def awake(self, now: float) -> None:
        """One turn of the receiver's loop at ``now`` (s, ``time.monotonic``): after a gap of more
        than ``timing.stall`` s since the last turn (the receiver stalled), every sender heard so
        far counts as heard at ``now``."""
        with self._lock:
            if self._turn is not None and now - self._turn > self.timing.stall:
                self._heard = {k: max(t, now) for k, t in self._heard.items()}
            self._turn = now

    def heard(self, key: str) -> bool:
        """Whether an authentic heartbeat on ``key`` has come yet."""
        with self._lock:
            return key in self._heard

    def rejected(self) -> dict[str, int]:
        """What failed the check so far, by reason (``channel.auth.REASONS``)."""
        with self._lock:
            return self._verifier.counts()
