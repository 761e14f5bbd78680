"""One run's record and how it ends, the same for both engines (docs/design.md §7, docs/outputs.md §5).

A ``RunSession`` keeps a run's ``run.json`` (``coordinator.recording.run_record``; none for a
scratch run) and its status. ``running()`` wraps the whole run: on leaving it, interrupted
(``KeyboardInterrupt``) or failed (``RunFailed``, whose message becomes ``why``; anything else)
unless the lockstep loop completed, and the record gets ``end``, ``status``, then what the engine
put in ``ended``, and ``start`` if it has none yet. ``lockstep(plane)`` wraps the lockstep loop: the
run is ok once the block completes, and if it does not, everyone is told to abort. ``read_back``
then reads the result from the run log (``coordinator.engines.readback``) and records the
completed status (ok, lost or errors) and the read-back's errors.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from coordinator.engines.lockstep import ControlPlane, LockstepOutcome
from coordinator.engines.readback import read_back
from coordinator.engines.results import FormationResult, RunFailed
from coordinator.recording.run_record import RunRecord, completed_status
from coordinator.recording.runlog import read_log
from coordinator.scenario.spec import Scenario


class RunSession:
    """The record and status of one run (module docstring)."""

    def __init__(self, record: RunRecord | None) -> None:
        self.record = record
        self.status = "failed"  # until the lockstep loop completes
        self.t_start = time.time()  # s, Unix: the start recorded if the engine recorded none
        self.ended: dict[str, Any] = {}  # what the record gets after end and status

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
            raise
        except RunFailed as exc:
            self.note(why=str(exc))
            raise
        finally:
            self.note(end=time.time(), status=self.status, **self.ended)
            if self.record is not None:
                self.record.data.setdefault("start", self.t_start)
            self.write()

    @contextmanager
    def lockstep(self, plane: ControlPlane) -> Iterator[None]:
        """The lockstep loop on ``plane``: ok once the block completes; if it does not, abort."""
        try:
            yield
        except BaseException:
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
