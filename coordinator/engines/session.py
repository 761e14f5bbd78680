"""One run's record and how it ends, the same for both engines (docs/design.md §7, docs/outputs.md §5).

A ``RunSession`` keeps a run's ``run.json`` (``coordinator.recording.run_record``; none for a
scratch run) and its status. ``running()`` wraps the whole run: on leaving it, interrupted
(``KeyboardInterrupt``) or failed (``RunFailed``, whose message becomes ``why``; anything else)
unless the lockstep loop completed, and the record gets ``end``, ``status``, then what the engine
put in ``ended``, and ``start`` if it has none yet. A write error (an ``OSError``, or the
recorder's ``WriteFailed``) leaves as ``WriteFailed`` with one line: the file and the error, the
simulated time the loop had reached, the last checkpoint the log keeps (where ``shoal run
--resume`` continues) and, if ``run.json`` could not be written either, that. ``lockstep(plane)``
wraps the lockstep loop: the run is ok once the block completes, and if it does not, everyone is
told to abort. ``read_back`` then reads the result from the run log
(``coordinator.engines.readback``) and records the completed status (ok, lost or errors) and the
read-back's errors.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from coordinator.engines.lockstep import ControlPlane, LockstepOutcome
from coordinator.engines.readback import read_back
from coordinator.engines.results import FormationResult, RunFailed, WriteFailed
from coordinator.errors import os_error_line
from coordinator.recording.resume import last_checkpoint
from coordinator.recording.run_record import RunRecord, completed_status
from coordinator.recording.runlog import read_log
from coordinator.scenario.spec import Scenario


class RunSession:
    """The record and status of one run (module docstring); ``log_path``: its run log, if kept."""

    def __init__(self, record: RunRecord | None, log_path: Path | None = None) -> None:
        self.record = record
        self.log_path = log_path
        self.status = "failed"  # until the lockstep loop completes
        self.t_start = time.time()  # s, Unix: the start recorded if the engine recorded none
        self.ended: dict[str, Any] = {}  # what the record gets after end and status
        self.t_s: float | None = None  # simulated s the lockstep loop had reached if it stopped early

    def note(self, **fields: Any) -> None:
        """Put ``fields`` in the record (in this order, after what it holds)."""
        if self.record is not None:
            self.record.data.update(fields)

    def write(self) -> None:
        if self.record is not None:
            self.record.write()

    @contextmanager
    def running(self) -> Iterator[None]:
        """The whole run; on leaving, its end is recorded (module docstring)."""
        try:
            yield
        except KeyboardInterrupt:
            self.status = "interrupted"
            self._end()
            raise
        except (WriteFailed, OSError) as exc:
            why = os_error_line(exc) if isinstance(exc, OSError) else str(exc)
            raise WriteFailed(self._write_failed(why)) from None
        except RunFailed as exc:
            self.note(why=str(exc))
            if unwritten := self._end():
                raise RunFailed(f"{exc}; {unwritten}") from None
            raise
        except BaseException:
            self._end()
            raise
        if unwritten := self._end():
            raise WriteFailed(unwritten)

    def _end(self) -> str:
        """Record the end (module docstring); "" or why ``run.json`` could not be written."""
        self.note(end=time.time(), status=self.status, **self.ended)
        if self.record is not None:
            self.record.data.setdefault("start", self.t_start)
        try:
            self.write()
        except OSError as exc:
            return self._rewrite(exc)
        return ""

    def _rewrite(self, exc: OSError) -> str:
        """``run.json`` once more after its write failed with ``exc`` (a full disk), the previous
        one deleted first (it would say ``running`` after the coordinator has gone, and its room is
        what the new one needs); "" once written, else why it could not be, and that it is gone."""
        assert self.record is not None
        self.record.path.unlink(missing_ok=True)
        try:
            self.record.write()
        except OSError:
            return f"{os_error_line(exc)}, and it was removed rather than left saying running"
        return ""

    def _write_failed(self, why: str) -> str:
        """The one line of a run stopped by the write error ``why``, its end recorded if it can be."""
        at = "" if self.t_s is None else f", at t = {self.t_s:.1f} s"
        line = f"{why}{at}"
        self.note(why=line)
        kept = "" if self.record is None or self.log_path is None else _kept(self.log_path)
        unwritten = self._end()
        return line + (f"; {kept}" if kept else "") + (f"; {unwritten}" if unwritten else "")

    @contextmanager
    def lockstep(self, plane: ControlPlane) -> Iterator[None]:
        """The lockstep loop on ``plane``: ok once the block completes; if it does not, abort."""
        try:
            yield
        except BaseException:
            self.t_s = plane.reached
            plane.abort("coordinator stopping")
            raise
        self.status = "ok"

    def read_back(
        self, sc: Scenario, observer: str, log_path: Path, outcome: LockstepOutcome, rejected: dict[str, int]
    ) -> FormationResult:
        """The result of the run of ``sc`` logged at ``log_path``, its completed status recorded."""
        result = read_back(sc, observer, read_log(log_path), outcome, rejected)
        self.note(status=completed_status(len(result.lost), len(result.errors)), errors=list(result.errors))
        self.write()
        return result


def _kept(log_path: Path) -> str:
    """What of the run log at ``log_path`` a resumed run continues from, in words ("" if unreadable)."""
    try:
        log = read_log(log_path)
        point = last_checkpoint(log, len(log.header.get("vehicles", [])))
    except (OSError, ValueError):
        return ""
    if point is None:
        return f"{log_path} is kept, with no checkpoint yet (a resumed run starts over)"
    return f"the log up to t = {point.k0 / log.header.get('rate', 1):g} s is kept"
