"""Shared fixtures: the Case 1 scenario, loaded from the repository's scenarios/ folder."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def scenarios_dir() -> Path:
    return ROOT / "scenarios"


def _shoal_children() -> set[int]:
    """PIDs of live shoal vehicle and recorder processes (what a distributed run starts)."""
    found = set()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ")
            state = (d / "stat").read_text().rsplit(") ", 1)[-1][:1]
        except OSError:
            continue
        if state != "Z" and (b"coordinator.cli vehicle" in cmd or b"coordinator.recorder" in cmd):
            found.add(int(d.name))
    return found


@pytest.fixture(autouse=True, scope="session")
def no_process_left_behind() -> Iterator[None]:
    """Fail the session if a test left a vehicle or recorder process running (DESIGN.md §10)."""
    before = _shoal_children()
    yield
    left = _shoal_children() - before
    for pid in left:
        os.kill(pid, 9)
    assert not left, f"processes left behind by the tests: {sorted(left)}"
