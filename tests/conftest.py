"""Shared fixtures: the directory of the built-in scenarios (scenarios/), and a check
that no test leaves a shoal process behind."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def scenarios_dir() -> Path:
    return ROOT / "scenarios"


SESSION_MARK = f"SHOAL_TEST_SESSION={uuid.uuid4().hex}"
os.environ["SHOAL_TEST_SESSION"] = SESSION_MARK.split("=", 1)[1]  # inherited by every child process


def _shoal_children() -> set[int]:
    """PIDs of live shoal vehicle and recorder processes started by this test session (they carry
    its marker in their environment, even once orphaned), so concurrent runs are not counted."""
    found = set()
    mark = SESSION_MARK.encode()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ")
            state = (d / "stat").read_text().rsplit(") ", 1)[-1][:1]
            env = (d / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if (
            state != "Z"
            and mark in env
            and (b"-m vehicle " in cmd or b"-m coordinator.recording.recorder " in cmd)
        ):
            found.add(int(d.name))
    return found


@pytest.fixture(autouse=True, scope="session")
def no_process_left_behind() -> Iterator[None]:
    """Fail the session if a test left a vehicle or recorder process running (docs/design.md §10)."""
    yield
    left = _shoal_children()
    for pid in left:
        os.kill(pid, 9)
    assert not left, f"processes left behind by the tests: {sorted(left)}"
