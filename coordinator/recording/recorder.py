"""The recorder: one OS process per run that writes everything said on ``shoal/<run>/**`` to the run log.

    python -m coordinator.recording.recorder --connect LOCATOR --run-id RUN_ID --out LOG.mcap --header H.json
        [--resume-from OLD.mcap --resume-window W]

``--header`` names the JSON file the coordinator wrote before it started the recorder. It must
hold a JSON object, at least run_id, scenario_toml, fields, vehicles, rate and versions. The
recorder stores it and checks only that its run_id matches. Credentials come from the environment
(``SHOAL_ZENOH_USER``, ``SHOAL_ZENOH_PASSWORD``, and the run's message key ``SHOAL_RUN_KEY``),
never from the command line (docs/zenoh.md §13). A sample without a valid authentication tag
(``channel.auth``) is kept apart in the log, with the reason (``runlog``), and never read as data;
every sample is opened in the Zenoh callback, so what fails never queues up, and past a rate per key
(``channel.flood``) a refused sample is only counted. ``--out`` must not exist yet: a run log is
never overwritten. A resumed run's recorder begins the new log with what the interrupted log
``--resume-from`` recorded before window ``--resume-window`` (``coordinator.recording.resume``),
before it declares itself ready.

The recorder only listens. It opens a client session, subscribes to
``shoal/<run>/**`` and to the run's liveliness tokens (with history). It declares its own token
``alive/recorder`` last, once the log's header is on disk, so the token means "ready". Zenoh
callbacks only put (wall time, key, payload, attachment) on a ``queue.SimpleQueue``. The main
thread writes, so a slow disk never stalls the Zenoh receive path. The layout of the log is in
``coordinator/recording/runlog.py``, which also holds the reader (``read_log``, re-exported here).

Flush policy: the file is flushed to the OS after every ``clock`` grant (one per lockstep
window) and at least every 0.5 s of wall time while anything is unflushed. It is fsynced about
every 0.5 s while data comes in, and at the end. A kill -9 loses at most the window in progress.

It ends:

* on a ``Control`` (``stop`` or ``abort``) on ``shoal/<run>/control``: it keeps writing until
  nothing has arrived for 0.2 s (at most 2 s). Telemetry is published at DATA priority and
  control at REAL_TIME, so the last telemetry blocks may arrive after the stop. Then it closes
  the session, writes what is still queued, finishes the file and exits 0;
* when the coordinator's token ``alive/coordinator`` disappears, or when the coordinator's sealed
  heartbeat (``channel.heartbeat``), once heard, has been missing for its deadline (2 s: a twin
  of the coordinator's token cannot hide its death): it keeps writing until nothing but
  heartbeats has arrived for 0.2 s (at most 1 s), finishes the file and exits 3, within 2 s of
  the token's going, 3 s of the last heartbeat. It does the same, without the wait, when the
  router has been unreachable for 1 s or when no coordinator token has appeared 30 s after
  startup;
* on SIGTERM or SIGINT: within 50 ms it closes the session, finishes the file and exits 0. The
  signal handler only sets a flag (``_Signals``), unlike docs/zenoh.md §10: an interrupt raised inside
  the MCAP writer would corrupt the file.

Any other failure is reported to the coordinator first, sealed on ``recorder/status``
(``Control("abort", why)``; a run log that cannot be written says ``cannot write RUN_DIR/run.mcap:
[Errno 28] No space left on device``, ``coordinator.errors.os_error_line``), then it finishes
the file if it can (a log that cannot be written stays cut at its first failing write,
``runlog``) and exits 1, having printed one line for a write error and the traceback for anything
else (what it prints may be lost too: its output goes to a file on the same disk). The file is
created only once the session is open, so a recorder that cannot connect leaves no file.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import queue
import signal
import sys
import threading
import time
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import IO, Any

from channel import auth, heartbeat, keys, wire
from channel.flood import RateGate
from channel.transport import Declared, Sealed, Transport
from coordinator.errors import os_error_line
from coordinator.recording.resume import ResumePoint, copy_prefix, last_checkpoint
from coordinator.recording.runlog import LogWriter, RunLog, closing_log, read_log

__all__ = ["LogWriter", "RecorderConfig", "Recorder", "RunLog", "main", "read_log"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_LOST_COORDINATOR = 0, 1, 2, 3
POLL_S = 0.05  # the main loop wakes at least this often to check its timers
FLUSH_EVERY_S = 0.5  # flush (and fsync) at least this often while anything is unflushed
STOP_QUIET_S = 0.2  # after a stop or the coordinator's loss: end once nothing arrived for this long …
STOP_MAX_S = 2.0  # … or this long after a stop at the latest
LOST_MAX_S = 1.0  # … or this long after the coordinator's token went (exit within 2 s)
ROUTER_GONE_S = 1.0  # no router for this long: the coordinator (its embedded router) is gone
ROUTER_CHECK_S = 0.25
COORDINATOR_WAIT_S = 30.0  # no coordinator token this long after startup: nobody is running us
LIMITS_KEPT = 4096  # keys whose payload limit is kept (a flood of new keys is only computed)

Prefix = tuple[RunLog, ResumePoint]  # what a resumed run's log begins with (recording.resume)

# ("d", wall ns, key, payload, attachment | None): a sample as received; "v" the same, found authentic;
# ("r", wall ns, key, (reason, payload), attachment | None): refused, to keep on record;
# ("l", wall ns, token key, appeared?, None)
Item = tuple[str, int, str, Any, Any]


@dataclass(frozen=True)
class RecorderConfig:
    connect: tuple[str, ...]
    run_id: str
    out: Path
    header: Path
    key: bytes = b""  # the run's message key (channel.auth)
    user: str | None = None
    password: str | None = None
    resume_from: Path | None = None  # an interrupted run log whose part before resume_window comes first
    resume_window: int = 0


class _Signals:
    """The SIGTERM/SIGINT received, if any. The handler only notes it and the main loop ends at
    its next wake-up (within ``POLL_S``): a KeyboardInterrupt raised at an arbitrary bytecode
    could land inside the MCAP writer between a record's start and its length, and the file
    would be corrupt from there on."""

    received: int | None = None


class Recorder:
    """The recorder's bookkeeping apart from Zenoh: feed it queue items, it writes the log and
    notes a stop command and the coordinator's liveliness."""

    def __init__(self, log: LogWriter, run_id: str, key: bytes | None) -> None:
        self.log = log
        self.verifier = auth.Verifier(key)
        self.s_prefix = keys.root(run_id) + "/auv/"
        self.clock_key = keys.clock(run_id)
        self.control_key = keys.control(run_id)
        self.coordinator_key = keys.alive(run_id, "coordinator")
        self.stop: tuple[str, str] | None = None  # (cmd, why) of the first stop/abort
        self.coordinator_seen = False
        self.coordinator_lost = False
        self.heartbeats = f"{keys.root(run_id)}/heartbeat/"  # recorded, but they never delay the end
        self.own_heartbeat = keys.heartbeat(run_id, "recorder")  # looped back by its own session: not kept
        self.flushes = 0
        self._last_flush = self._last_sync = time.monotonic()
        self._unsynced = False
        self.gate = RateGate()  # refused samples kept on record per key (channel.flood)
        self._throttled: dict[str, Counter[str]] = {}  # key → reason → refused and not kept
        self._throttle_dirty = False
        self._throttle_lock = threading.Lock()
        self._limits: dict[str, int] = {}  # key → _limit(key)

    def listen(self, bus: Transport, put: Callable[[Item], None]) -> list[Declared]:
        """Subscribe to everything of the run and to its liveliness tokens on ``bus``; each sample,
        stamped with the wall clock at receipt and opened where it arrives (``admit``), goes to
        ``put`` (the process: a queue; the in-process engine: ``handle``)."""
        run_id = self.log.run_id

        def on_sample(key: str, payload: bytes, attachment: bytes | None) -> None:
            item = self.admit(time.time_ns(), key, payload, attachment)
            if item is not None:
                put(item)

        def on_token(key: str, alive: bool) -> None:
            put(("l", time.time_ns(), key, alive, None))

        return [
            bus.subscribe(keys.everything(run_id), on_sample),
            bus.subscribe_presence(keys.alive(run_id, "**"), on_token),
        ]

    def admit(self, t_ns: int, key: str, payload: bytes, attachment: bytes | None) -> Item | None:
        """Open a sample (any thread): an authentic one becomes a "v" item to log; a refused one
        an "r" item to keep on record with its reason, while the key's ``gate`` admits it; past
        that it is only counted (``throttled``, written to the log now and then)."""
        try:
            self.verifier.open(key, payload, attachment, self._limit(key))
        except auth.Rejected as exc:
            if self.gate.admit(key):
                return ("r", t_ns, key, (exc.reason, payload), attachment)
            with self._throttle_lock:
                self._throttled.setdefault(key, Counter())[exc.reason] += 1
                self._throttle_dirty = True
            return None
        return ("v", t_ns, key, payload, attachment)

    def handle(self, item: Item) -> None:
        """Log one item (main thread): a sample as received ("d": opened here), one ``admit``
        opened ("v", "r"), or a liveliness change ("l")."""
        kind, t_ns, key, a, b = item
        if kind == "l":
            self.log.liveliness(key, bool(a), t_ns)
            if key == self.coordinator_key:
                self.coordinator_seen |= bool(a)
                self.coordinator_lost |= not a
            return
        if kind == "d":
            opened = self.admit(t_ns, key, a, b)
            if opened is not None:
                self.handle(opened)
            return
        if kind == "r":
            self.log.rejected(key, a[0], a[1], t_ns, b)
            return
        if key == self.own_heartbeat:  # authentic: its own, looped back by its session (a replay is kept)
            return
        self.log.message(key, a, t_ns, b)
        if key == self.clock_key:
            self.flush()
        elif key == self.control_key and self.stop is None:
            try:
                m = wire.decode_runtime(a)
            except wire.WireError:
                return  # recorded as received; it just isn't a command
            if isinstance(m, wire.Control):
                self.stop = (m.cmd, m.why)

    def write_throttled(self) -> None:
        """Write the counts of refused samples not kept on record, per key, if they changed."""
        with self._throttle_lock:
            if not self._throttle_dirty:
                return
            counts = {key: dict(c) for key, c in self._throttled.items()}
            self._throttle_dirty = False
        now = time.time_ns()
        for key, by_reason in counts.items():
            self.log.throttled(key, by_reason, now)

    def finish(self, reason: str, why: str = "") -> None:
        """The last counts, then the end of the log (``LogWriter.finish``)."""
        self.write_throttled()
        self.log.finish(reason, why)

    def _limit(self, key: str) -> int:
        """The largest payload a shoal process publishes on ``key`` (kept per key)."""
        limit = self._limits.get(key)
        if limit is None:
            kind = key.rsplit("/", 1)[-1]
            if key.startswith(self.s_prefix) and kind == "s":
                limit = wire.MAX_MESSAGE_BYTES
            elif kind in ("telemetry", "events", "checkpoint"):
                limit = wire.MAX_RUNTIME_BYTES
            else:
                limit = wire.MAX_COMMAND_BYTES
            if len(self._limits) < LIMITS_KEPT:  # keys are the run's, but anyone may publish any
                self._limits[key] = limit
        return limit

    def flush(self, sync: bool = False) -> None:
        self.log.flush(sync=sync)
        now = time.monotonic()
        self._last_flush = now
        self.flushes += 1
        if sync:
            self._last_sync, self._unsynced = now, False
        else:
            self._unsynced = True

    def tick(self, now: float) -> None:
        """Flush if anything has waited ``FLUSH_EVERY_S``; fsync at most that often."""
        if self._throttle_dirty and now - self._last_flush >= FLUSH_EVERY_S:
            self.write_throttled()
        if self.log.dirty and now - self._last_flush >= FLUSH_EVERY_S:
            self.flush(sync=now - self._last_sync >= FLUSH_EVERY_S)
        elif self._unsynced and now - self._last_sync >= FLUSH_EVERY_S:
            self.flush(sync=True)

    def drain(self, q: queue.SimpleQueue[Item]) -> None:
        while True:
            try:
                item = q.get_nowait()
            except queue.Empty:
                return
            self.handle(item)


def _record(
    bus: Transport, rec: Recorder, q: queue.SimpleQueue[Item], coordinator: heartbeat.Watch | None = None
) -> tuple[str, str, int]:
    """The main loop; returns (reason, why, exit status) once the run is over for the recorder.

    After a stop, or once the coordinator is gone (its token, or its heartbeat on ``coordinator``),
    it keeps recording until nothing but heartbeats has arrived for ``STOP_QUIET_S``: messages
    already in flight (other senders, other priorities) still land.
    """
    t0 = time.monotonic()
    ending: tuple[str, str, int] | None = None  # what ends the recording, once known
    end_by = math.inf  # … and the latest time to end
    last_item = t0
    router_gone: float | None = None
    next_router_check = t0
    while True:
        try:
            item: Item | None = q.get(timeout=POLL_S)
        except queue.Empty:
            item = None
        now = time.monotonic()
        if item is not None:
            rec.handle(item)
            if not item[2].startswith(rec.heartbeats):  # they go on while other processes stop
                last_item = now
        rec.tick(now)
        if _Signals.received is not None:
            return "signal", signal.Signals(_Signals.received).name, EXIT_OK
        if ending is None and rec.stop is not None:
            ending, end_by = (rec.stop[0], rec.stop[1], EXIT_OK), now + STOP_MAX_S
        gone = _coordinator_gone(rec, coordinator, now)
        if gone:
            end_by = min(end_by, now + LOST_MAX_S)
            if ending is None:
                ending = ("coordinator-lost", gone, EXIT_LOST_COORDINATOR)
        if ending is not None:
            if now - last_item >= STOP_QUIET_S or now >= end_by:
                return ending
            continue
        if now >= next_router_check:
            next_router_check = now + ROUTER_CHECK_S
            if bus.connected():
                router_gone = None
            elif router_gone is None:
                router_gone = now
            elif now - router_gone >= ROUTER_GONE_S:  # nothing can arrive any more: no lingering
                return "coordinator-lost", f"no router for {ROUTER_GONE_S:.1f} s", EXIT_LOST_COORDINATOR
        if not rec.coordinator_seen and now - t0 >= COORDINATOR_WAIT_S:
            why = f"no coordinator token after {COORDINATOR_WAIT_S:.0f} s"
            return "coordinator-lost", why, EXIT_LOST_COORDINATOR


def _coordinator_gone(rec: Recorder, coordinator: heartbeat.Watch | None, now: float) -> str:
    """Why the coordinator is gone ("" while it is there): its token went, or its heartbeat stopped."""
    if rec.coordinator_lost:
        return "the coordinator's liveliness token disappeared"
    if coordinator is None:
        return ""
    coordinator.awake(now)  # a stall of the recorder itself is not the coordinator's silence
    if coordinator.silent(now):
        return coordinator.timing.silence("the coordinator")
    return ""


class _Log:
    """The run log file, its writer and the recorder, once the file exists."""

    def __init__(self) -> None:
        self.file: IO[bytes] | None = None
        self.rec: Recorder | None = None

    def create(
        self, cfg: RecorderConfig, header: dict[str, Any], raw: bytes, prefix: Prefix | None = None
    ) -> Recorder:
        """The log file with its header and, for a resumed run, the interrupted log's ``prefix``."""
        self.file = open(cfg.out, "xb")  # noqa: SIM115 — closed by close(), after the session
        writer = LogWriter(self.file, header, raw, run_id=cfg.run_id)
        if prefix is not None:
            copy_prefix(prefix[0], writer, prefix[1])
            writer.flush(sync=True)
        self.rec = Recorder(writer, cfg.run_id, cfg.key)
        return self.rec

    def close(self, q: queue.SimpleQueue[Item], reason: str, why: str) -> int:
        """Write what is still queued, finish the file and close it; returns the message count."""
        if self.file is None:
            return 0
        with closing_log(self.file):  # a log cut by a write error: its close may fail again
            if self.rec is not None:
                self.rec.drain(q)  # the session is closed: nothing more will arrive
                self.rec.finish(reason, why)
                if self.rec.log.failed is not None:
                    raise self.rec.log.failed
                return self.rec.log.messages
            return 0


def _prefix(path: Path, window: int, header: dict[str, Any]) -> Prefix:
    """The interrupted log at ``path`` and its resume point, which must be at ``window``."""
    old = read_log(path)
    point = last_checkpoint(old, len(header.get("vehicles", [])))
    if point is None or point.window != window:
        at = "none" if point is None else f"window {point.window}"
        raise ValueError(
            f"{path}: the coordinator resumes at window {window}, the log's last checkpoint is {at}"
        )
    return old, point


def _session(
    cfg: RecorderConfig,
    header: dict[str, Any],
    raw: bytes,
    log: _Log,
    q: queue.SimpleQueue[Item],
    prefix: Prefix | None = None,
) -> tuple[str, str, int]:
    import zenoh

    from channel.transport import ZenohTransport
    from channel.zconfig import local_config

    conf = local_config("client", connect=list(cfg.connect), user=cfg.user, password=cfg.password)
    with zenoh.open(conf) as session:
        rec = log.create(cfg, header, raw, prefix)  # the header is on disk before anyone can see us ready
        bus = ZenohTransport(session)
        rec.listen(bus, q.put)  # the callbacks never block: SimpleQueue.put
        coordinator = heartbeat.Watch(cfg.key)
        coordinator.listen(bus, keys.heartbeat(cfg.run_id, "coordinator"))
        beat = heartbeat.Beat(bus, rec.own_heartbeat, cfg.key)
        try:
            bus.declare_token(keys.alive(cfg.run_id, "recorder"))  # last: "ready"
            _say(f"recorder: ready, run {cfg.run_id}, writing {cfg.out}")
            return _record(bus, rec, q, coordinator)
        except Exception as exc:
            _report(bus, cfg, exc)
            raise
        finally:
            beat.stop()
            bus.close()


def _report(bus: Transport, cfg: RecorderConfig, exc: Exception) -> None:
    """Tell the coordinator why the recorder stops, sealed on ``recorder/status`` (module docstring)."""
    why = os_error_line(exc) if isinstance(exc, OSError) else f"{type(exc).__name__}: {exc}"
    report = wire.Control("abort", why[:4096])
    Sealed(bus, auth.Signer(cfg.key)).put(keys.recorder_status(cfg.run_id), wire.encode_runtime(report))


def _say(line: str) -> None:
    """Print ``line`` on the recorder's output, a file that a full disk may refuse it."""
    with contextlib.suppress(OSError):
        print(line, flush=True)


def main(cfg: RecorderConfig) -> int:
    """Record run ``cfg.run_id`` into ``cfg.out``; returns the exit status (module docstring)."""
    import zenoh

    _Signals.received = None

    def on_signal(signum: int, frame: FrameType | None) -> None:
        _Signals.received = signum

    signal.signal(signal.SIGTERM, on_signal)  # the loop returns, the with block closes the session
    signal.signal(signal.SIGINT, on_signal)
    try:
        keys.root(cfg.run_id)
        auth.Verifier(cfg.key)  # a missing key is refused before anything is created
        raw = cfg.header.read_bytes()
        header = json.loads(raw)
        if not isinstance(header, dict):
            raise ValueError(f"{cfg.header}: the header must be a JSON object")
        if header.get("run_id", cfg.run_id) != cfg.run_id:
            raise ValueError(f"{cfg.header}: run_id {header['run_id']!r} is not --run-id {cfg.run_id!r}")
        prefix = None if cfg.resume_from is None else _prefix(cfg.resume_from, cfg.resume_window, header)
    except (OSError, ValueError) as exc:
        print(f"recorder: {exc}", file=sys.stderr, flush=True)
        return EXIT_FAILED
    q: queue.SimpleQueue[Item] = queue.SimpleQueue()
    log = _Log()
    reason, why, code = "error", "", EXIT_FAILED
    n = 0
    try:
        try:
            reason, why, code = _session(cfg, header, raw, log, q, prefix)
        except Exception as exc:  # reported; a log that exists is still finished
            why = os_error_line(exc) if isinstance(exc, OSError) else f"{type(exc).__name__}: {exc}"
            if isinstance(exc, OSError | zenoh.ZError):  # no session, no file or no room: one line
                _say(f"recorder: {why}")
            else:
                traceback.print_exc()
        finally:
            n = log.close(q, reason, why)
    except OSError as exc:  # the log could not be finished: it stays cut where writing stopped
        reason, why, code = "error", os_error_line(exc), EXIT_FAILED
    _say(f"recorder: {reason} ({why}), {n} messages, exit {code}")
    return code


def parse_args(argv: list[str] | None = None) -> RecorderConfig:
    p = argparse.ArgumentParser(
        prog="python -m coordinator.recording.recorder",
        description="Record one shoal run into an MCAP run log.",
    )
    p.add_argument("--connect", required=True, action="append", metavar="LOCATOR",
                   help="router locator, e.g. tcp/127.0.0.1:7447 (repeat for several)")  # fmt: skip
    p.add_argument("--run-id", required=True, help="the run's id: keys live under shoal/<run-id>/")
    p.add_argument("--out", required=True, type=Path, help="the run log to create (must not exist)")
    p.add_argument("--header", required=True, type=Path, help="the run header JSON (from the coordinator)")
    p.add_argument("--resume-from", type=Path, help="a resumed run: the interrupted run log to begin with")
    p.add_argument("--resume-window", type=int, default=0, help="… its part before this window")
    a = p.parse_args(argv)
    try:
        key = auth.key_from_env()
    except ValueError as exc:
        p.error(str(exc))
    return RecorderConfig(
        tuple(a.connect), a.run_id, a.out, a.header, key,
        os.environ.get("SHOAL_ZENOH_USER") or None, os.environ.get("SHOAL_ZENOH_PASSWORD"),
        a.resume_from, a.resume_window,
    )  # fmt: skip


if __name__ == "__main__":
    import zenoh

    zenoh.init_log_from_env_or("error")
    sys.exit(main(parse_args()))
