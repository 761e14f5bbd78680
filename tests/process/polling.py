"""Polling the files another process writes (``run.json``, the run log) until they say what a
test waits for, with a deadline: there is nothing to wait on but the file itself.

A run log whose writer has only begun (fewer bytes than the magic, no header yet) raises
``LogNotReady`` and is polled again. ``run.json`` is written whole (a temporary file renamed over
it, coordinator/recording/run_record.py), so one that is there but not a JSON object is a bug the
poll reports, not a state it waits out.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from coordinator.recording.runlog import LogNotReady, RunLog, read_log

T = TypeVar("T")


def until(
    ready: Callable[[], T | None],
    timeout: float,
    what: str | Callable[[], str],
    check: Callable[[], None] | None = None,
    every: float = 0.01,
) -> T:
    """``ready()``'s first result that is not None, polled every ``every`` s for ``timeout`` s.
    ``check()`` runs before each poll (e.g. asserting the writer is still running); past the
    deadline an ``AssertionError`` says ``what`` was awaited (``what()`` if callable)."""
    deadline = time.monotonic() + timeout
    while True:
        if check is not None:
            check()
        got = ready()
        if got is not None:
            return got
        if time.monotonic() >= deadline:
            text = what() if callable(what) else what
            raise AssertionError(f"not within {timeout:g} s: {text}")
        time.sleep(every)  # a file another process writes: nothing to wait on but the file


def record_now(path: Path) -> dict[str, Any] | None:
    """``run.json`` at ``path`` as it is now, or None while it does not exist."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise AssertionError(f"{path} is not whole JSON although it is written atomically: {exc}") from None
    assert isinstance(data, dict), f"{path}: a JSON {type(data).__name__}, not an object"
    return data


def log_now(path: Path) -> RunLog | None:
    """The run log at ``path`` as it is now, or None while it does not exist or its writer has
    only begun it (``LogNotReady``)."""
    if not path.is_file():
        return None
    try:
        return read_log(path)
    except LogNotReady:
        return None


def running_record(path: Path) -> dict[str, Any] | None:
    """``run.json`` once it says ``"status": "running"`` (every process is up), else None."""
    run = record_now(path)
    return run if run is not None and run.get("status") == "running" else None
