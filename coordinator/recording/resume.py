"""Where an interrupted run log can be resumed from, and the part of it a resumed run keeps.

docs/outputs.md §6. Now and then (``run.checkpoint_every``) every vehicle publishes, at the start
of a window and before simulating it, a ``wire.Checkpoint``: its whole state as of the grant
(``vehicle.service.VehicleService.checkpoint``). The recorder logs it like everything else. The
last window for which the log holds the checkpoint of every vehicle, and the acks of the window
before, is where a resumed run starts (``last_checkpoint``): it grants that window again with the
same frontier, to vehicles restored from those states, so it continues bit for bit.

The resumed run writes a new run log. It begins with what the interrupted one recorded before that
window (``copy_prefix``): grants, telemetry, channel events, acks and checkpoints of the earlier
windows, and each vehicle's coordination messages up to the frontier, with their original receipt
times. What came after (a window in progress, messages sent inside it, the processes' liveliness)
is left out: the resumed run records it again.
"""

from __future__ import annotations

import secrets
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from channel import keys, wire
from coordinator.recording.header import run_header
from coordinator.recording.runlog import LogWriter, RunLog
from coordinator.scenario.spec import Scenario


@dataclass(frozen=True)
class ResumePoint:
    """A window a run can resume from: its index and first step, every vehicle's checkpoint
    state, the frontier of its grant (what each vehicle had sent before it) and each vehicle's
    ack of the window before."""

    window: int
    k0: int
    states: dict[int, dict[str, Any]]
    frontier: tuple[int, ...]
    acks: dict[int, wire.Ack]


@dataclass(frozen=True)
class Resume:
    """How a run continues an interrupted one: from ``point`` (None: from the start), with the
    interrupted log's ``header`` (same run id, scenario and observer) and the log itself (``source``)."""

    point: ResumePoint | None
    header: dict[str, Any]
    source: Path

    @property
    def window(self) -> int:
        return 0 if self.point is None else self.point.window


def run_identity(
    sc: Scenario, observer: str, engine: str, resume: Resume | None
) -> tuple[str, dict[str, Any]]:
    """(run id, header) of a run on ``engine``: a fresh id and header, or those of the interrupted
    run it resumes (``resumed_header``)."""
    if resume is None:
        run_id = secrets.token_hex(6)
        return run_id, run_header(sc, observer, run_id, engine)
    header = resumed_header(resume, engine)
    return str(header["run_id"]), header


def resumed_header(resume: Resume, engine: str) -> dict[str, Any]:
    """The header of the resumed run's log: the interrupted one's, its engine this run's, and
    ``resumed``: a list (one entry per resume) of the window and time it resumed at and the log
    and engine it continued."""
    point = resume.point
    rate = resume.header.get("rate", 1)
    entry = {"window": resume.window, "t_s": 0.0 if point is None else point.k0 / rate,
             "from": f"{resume.source.parent.name}/{resume.source.name}",
             "engine": resume.header.get("engine")}  # fmt: skip
    return {**resume.header, "engine": engine, "resumed": [*resume.header.get("resumed", []), entry]}


def _decoded(log: RunLog, key: str, kind: type) -> Iterator[Any]:
    """The messages of ``key`` that decode to a ``kind``, read from the log one at a time."""
    for e in log.iter_entries(key):
        try:
            m = wire.decode_runtime(e.data)
        except wire.WireError:
            continue
        if isinstance(m, kind):
            yield m


def last_checkpoint(log: RunLog, n: int) -> ResumePoint | None:
    """The last window of ``log`` with a checkpoint of each of its ``n`` vehicles and every
    vehicle's ack of the window before; None if there is none."""
    run = log.run_id
    by_window: dict[int, dict[int, wire.Checkpoint]] = {}
    for i in range(n):
        for c in _decoded(log, keys.checkpoint(run, i), wire.Checkpoint):
            if c.src == i and c.w > 0:
                by_window.setdefault(c.w, {}).setdefault(i, c)
    acks = {  # only those of a window before a checkpoint
        i: {a.w: a for a in _decoded(log, keys.ack(run, i), wire.Ack) if a.src == i and a.w + 1 in by_window}
        for i in range(n)
    }
    for w in sorted(by_window, reverse=True):
        got = by_window[w]
        if len(got) == n and all(w - 1 in acks[i] for i in range(n)):
            frontier = tuple(int(got[i].state["runtime"]["sent"]) for i in range(n))
            before = {i: acks[i][w - 1] for i in range(n)}
            if frontier == tuple(before[i].sent for i in range(n)):  # the grant's frontier
                return ResumePoint(w, got[0].k0, {i: got[i].state for i in range(n)}, frontier, before)
    return None


def _keep(log: RunLog, key: str, data: bytes, point: ResumePoint) -> bool:
    """Whether a message of the interrupted log belongs before ``point`` (module docstring)."""
    root = keys.root(log.run_id) + "/"
    parts = key[len(root) :].split("/") if key.startswith(root) else []
    if parts == ["clock"]:
        try:
            g = wire.decode_runtime(data)
        except wire.WireError:
            return False
        return isinstance(g, wire.Grant) and g.w < point.window
    if len(parts) != 3 or parts[0] != "auv" or not parts[1].isdigit():
        return False
    i, kind = int(parts[1]), parts[2]
    if i >= len(point.frontier):
        return False
    try:
        if kind == "s":
            return wire.decode(data).seq < point.frontier[i]
        m = wire.decode_runtime(data)
    except wire.WireError:
        return False
    if kind in ("telemetry", "events", "ack", "checkpoint"):
        return isinstance(m, wire.Telemetry | wire.Events | wire.Ack | wire.Checkpoint) and m.w < point.window
    return False


def copy_prefix(log: RunLog, writer: LogWriter, point: ResumePoint) -> int:
    """Write into ``writer`` what ``log`` recorded before ``point``, key by key, each message with
    its receipt time and attachment; returns the number of messages copied. The messages are read
    from the old log one at a time (``RunLog.iter_with_attachments``): nothing of it is held."""
    copied = 0
    for key in log.key_exprs():
        for e, att in log.iter_with_attachments(key):
            if _keep(log, key, e.data, point):
                writer.message(key, e.data, e.log_time, att)
                copied += 1
    return copied
