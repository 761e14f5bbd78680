"""A run on a disk that fills up: one line on stderr, exit status 1, ``run.json`` failed with why,
the log kept up to its last whole record; once space is freed ``shoal run --resume`` ends bit for
bit where an uninterrupted run ends (docs/outputs.md §5, RELIABILITY.md).

The disk is a small tmpfs mounted for the test (root only; CI runs as root), grown afterwards
with ``mount -o remount,size=…``, which keeps its files.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]
RUN = ["run", "case2", "-q", "--allow-large", "--set", "run.duration=20"]
FULL_AT = "1800k"  # a 20 s Case 2 log is 2.4 MB: the disk fills at about 15 s, after the checkpoint at 10 s


def _mount(size: str, where: Path) -> None:
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], check=True)


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A tmpfs of ``FULL_AT`` at ``tmp_path/disk``, unmounted afterwards."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root (CI runs as root)")
    disk = tmp_path / "disk"
    disk.mkdir()
    try:
        _mount(FULL_AT, disk)
    except (subprocess.CalledProcessError, FileNotFoundError) as exc:
        pytest.skip(f"cannot mount a tmpfs here: {exc}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def _shoal(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "coordinator.cli", *args], capture_output=True, text=True, timeout=timeout
    )


def _trajectories(out: Path) -> dict[str, dict[str, bytes]]:
    files = sorted((out / "trajectories" / "B-tanh").glob("*.npz"))
    assert len(files) == 3
    res = {}
    for f in files:
        with np.load(f) as x:
            res[f.name] = {k: x[k].tobytes() for k in x.files}
    return res


def test_an_inprocess_run_on_a_full_disk_fails_in_one_line_then_resumes_bit_for_bit(
    small_disk: Path, tmp_path: Path
) -> None:
    out = small_disk / "run"
    res = _shoal(*RUN, "--engine", "inprocess", "-o", str(out))
    assert res.returncode == 1
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(
        f"shoal: run failed: cannot write {out}/run.mcap: [Errno 28] No space left on device, at t = "
    )
    assert "the log up to t = 9.901 s is kept" in lines[0], lines[0]  # the window holding 10 s
    assert lines[0].endswith(f"free space, then shoal run --resume {out}")
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "failed" and record["why"].startswith(f"cannot write {out}/run.mcap")
    subprocess.run(["mount", "-o", "remount,size=64m", str(small_disk)], check=True)
    resumed = _shoal("run", "--resume", str(out))
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming from t = 9.901 s" in resumed.stderr
    reference = tmp_path / "reference"
    assert _shoal(*RUN, "--engine", "inprocess", "-o", str(reference)).returncode == 0
    assert _trajectories(out) == _trajectories(reference)
    assert json.loads((out / "run.json").read_text())["status"] == "ok"


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.zenoh
def test_a_distributed_run_whose_recorder_fills_the_disk_fails_in_one_line(small_disk: Path) -> None:
    out = small_disk / "run"
    res = _shoal(*RUN, "--engine", "distributed", "-o", str(out))
    assert res.returncode == 1
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    full = f"the recorder cannot write {out}/run.mcap: [Errno 28] No space left on device, at t = "
    assert lines[0].startswith(f"shoal: run failed: {full}"), lines[0]
    assert lines[0].endswith(f"free space, then shoal run --resume {out}")
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "failed" and "the recorder cannot write" in record["why"]
    pids = [p["pid"] for p in record["processes"]]
    assert len(pids) == 4 and not [p for p in pids if _alive(p)]  # the recorder and 3 vehicles
    assert "is kept" in lines[0]  # the log, read back up to its last whole record
