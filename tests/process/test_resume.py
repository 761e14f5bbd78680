"""``shoal run --resume``: a run killed or interrupted mid-way continues from its last checkpoint
and ends bit for bit where an uninterrupted run ends (docs/outputs.md §6, RELIABILITY.md).

The reference is one uninterrupted in-process run of Case 2. A distributed run of the same
scenario is killed with SIGKILL (the coordinator only: its vehicles and recorder must notice and
go by themselves) once its log holds the checkpoint at 20 s, and resumed; an in-process run is
interrupted with SIGINT and resumed the same way.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from coordinator.cli import main
from coordinator.recording.resume import last_checkpoint
from coordinator.recording.runlog import LogNotReady, read_log

pytestmark = [pytest.mark.zenoh, pytest.mark.slow, pytest.mark.timeout(300)]
RUN = ["run", "case2", "-q", "--no-figures", "--set", "run.duration=120"]  # checked: trajectories, metrics
WINDOW_AT_20_S = 200  # windows [0, 1), [1, 101), …: the one holding step 20 000 is window 200


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run"
    assert main([*RUN, "--engine", "inprocess", "-o", str(out)]) == 0
    return out


def _start(out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "coordinator.cli", *RUN, *extra, "-o", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _await_checkpoint(out: Path, proc: subprocess.Popen[str], window: int, timeout: float = 120.0) -> None:
    """Until the run log in ``out`` holds every vehicle's checkpoint at ``window`` or later."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, "the run ended before it could be interrupted"
        log = out / "run.mcap"
        with contextlib.suppress(LogNotReady):  # a log its writer has only begun
            point = None if not log.is_file() else last_checkpoint(read_log(log), 3)
            if point is not None and point.window >= window:
                return
        time.sleep(0.05)  # polling a file that another process writes
    raise AssertionError(f"no checkpoint at window {window} after {timeout:.0f} s")


def _await_gone(pids: list[int], timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while any(_alive(p) for p in pids):
        assert time.monotonic() < deadline, f"still running {timeout:.0f} s after the kill: {pids}"
        time.sleep(0.05)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie of ours is gone as far as the run goes
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _resume(out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "coordinator.cli", "run", "--resume", str(out), "--no-figures"],
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip


def _same_trajectories(a: Path, b: Path) -> None:
    files = sorted((a / "trajectories" / "B-tanh").glob("*.npz"))
    assert len(files) == 3
    for f in files:
        with np.load(f) as x, np.load(b / "trajectories" / "B-tanh" / f.name) as y:
            assert sorted(x.files) == sorted(y.files)
            for k in x.files:
                assert x[k].tobytes() == y[k].tobytes(), (f.name, k)


def _metrics(out: Path) -> dict[str, object]:
    m = json.loads((out / "metrics.json").read_text())["variants"]["B-tanh"]
    return {k: m[k] for k in ("distances", "channel", "links", "tau_max", "errors")}


def test_a_killed_distributed_run_resumes_bit_for_bit(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = _start(out)
    _await_checkpoint(out, proc, WINDOW_AT_20_S)
    pids = [p["pid"] for p in json.loads((out / "run.json").read_text())["processes"]]
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    _await_gone(pids)  # the embedded router went with the coordinator: every child ends by itself
    assert json.loads((out / "run.json").read_text())["status"] == "running"  # killed: never updated
    res = _resume(out)
    assert res.returncode == 0, res.stderr
    said = [line for line in res.stderr.splitlines() if "resuming from" in line]
    assert len(said) == 1 and f"the interrupted log is {out}/interrupted/run.1.mcap" in said[0]
    _same_trajectories(reference, out)
    assert _metrics(out) == _metrics(reference)
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "ok" and run["resumed"][0]["window"] >= WINDOW_AT_20_S
    assert (out / "interrupted" / "run.1.mcap").is_file() and (out / "view.mcap").is_file()


def test_an_interrupted_inprocess_run_resumes_bit_for_bit(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = _start(out, "--engine", "inprocess")
    _await_checkpoint(out, proc, WINDOW_AT_20_S)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and f"`shoal run --resume {out}` continues it" in err
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    res = _resume(out)
    assert res.returncode == 0, res.stderr
    _same_trajectories(reference, out)
    assert _metrics(out) == _metrics(reference)
    again = _resume(out)  # nothing left to run: the completed run is kept, the analysis redone
    assert again.returncode == 0 and "completed (ok), kept as it is" in again.stderr
    assert not (out / "interrupted" / "run.2.mcap").exists()
