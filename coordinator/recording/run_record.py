"""``run.json``: what a run was and how it ended, next to its log, for both engines.

It holds the run id, the engine, start and end (Unix s), the status (``STATUSES``), why a run
failed (``why``), the vehicles lost (``Loss.as_dict``), what the read-back found wrong
(``errors``), the wall time of the lockstep windows (``wall_s``) and what the coordinator refused
(``rejected``); a distributed run adds its router, clock, processes and start-up time. How each
way a run can end shows in ``run.json``, the exit status and ``metrics.json`` is tabled in
docs/outputs.md §5. It is written whole each time (a temporary file beside it, fsynced, then
renamed over it), so a reader never sees half of it, and a write that fails (a full disk) leaves
the previous one as it was and raises its ``OSError`` naming ``run.json``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from coordinator.errors import named

#: running (not ended yet, or killed), ok (every vehicle to the end, nothing wrong), lost (it ran
#: to the end without a vehicle or more), errors (the read-back found the log short of what was
#: acked), failed (stopped early: abort, every vehicle lost, the recorder lost), interrupted (Ctrl-C
#: or SIGTERM). A completed run is one of ok, lost, errors: it has a result to analyse.
STATUSES = ("running", "ok", "lost", "errors", "failed", "interrupted")
COMPLETED = ("ok", "lost", "errors")


def completed_status(lost: int, errors: int) -> str:
    """The status of a run that reached its end with ``lost`` vehicles lost and ``errors`` problems."""
    return "errors" if errors else "lost" if lost else "ok"


def record_path(log_path: Path) -> Path:
    """``RUN_DIR/run.json`` for ``run.mcap``, ``RUN_DIR/<name>.run.json`` for ``<name>.mcap``."""
    return log_path.with_name("run.json" if log_path.stem == "run" else f"{log_path.stem}.run.json")


@dataclass
class RunRecord:
    """The contents of one ``run.json`` (module docstring) and where it goes."""

    path: Path
    data: dict[str, Any] = field(default_factory=dict)

    def write(self) -> None:
        """Replace the file with ``data`` atomically (module docstring)."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            with tmp.open("w", encoding="utf-8") as f:
                f.write(json.dumps(self.data, indent=2) + "\n")
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise named(exc, self.path) from None


def read_record(path: Path) -> dict[str, Any]:
    """The ``run.json`` at ``path``; ``ValueError`` naming it if it is missing or not a JSON object."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{path}: no run record there") from None
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a run record ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a run record (a JSON {type(data).__name__})")
    return data
