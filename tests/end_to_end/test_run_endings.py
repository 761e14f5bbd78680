"""One truth about how a run ended: ``run.json``'s status, the exit status and ``metrics.json``'s
errors agree on every path (the table of docs/outputs.md §5). In-process runs; the distributed
engine writes its record through the same function (tests/process/test_faults.py)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from coordinator.cli import main

pytestmark = pytest.mark.timeout(300)
BASE = ["run", "case2", "--engine", "inprocess", "-q", "--set", "run.duration=3"]
LEADER_AT_ONCE = "vehicles.0.initial_velocity=[1e5, 0.0, 0.0, 0.0, 0.0]"  # not finite after one step
F2_MID_RUN = "vehicles.2.initial_velocity=[1000.0, 0.0, 0.0, 0.0, 0.0]"


def _ending(out: Path, *sets: str) -> tuple[int, dict[str, Any], dict[str, Any] | None]:
    args = [*BASE, *(x for s in sets for x in ("--set", s)), "-o", str(out)]
    rc = main(args)
    metrics = out / "metrics.json"
    return (
        rc,
        json.loads((out / "run.json").read_text()),
        json.loads(metrics.read_text()) if metrics.is_file() else None,
    )


def test_a_clean_run(tmp_path: Path) -> None:
    rc, run, metrics = _ending(tmp_path / "ok")
    assert (rc, run["status"], run["lost"], run["errors"]) == (0, "ok", [], [])
    assert metrics is not None and metrics["variants"]["B-tanh"]["errors"] == []


@pytest.mark.parametrize("diverge", [LEADER_AT_ONCE, F2_MID_RUN], ids=["leader-at-once", "follower-mid-run"])
def test_a_loss_is_lost_everywhere(tmp_path: Path, diverge: str) -> None:
    rc, run, metrics = _ending(tmp_path / "lost", diverge)
    (loss,) = run["lost"]
    assert rc == 1 and run["status"] == "lost" and "diverged" in loss["reason"]
    assert metrics is not None
    errors = metrics["variants"]["B-tanh"]["errors"]
    assert errors == [f"vehicle {loss['vehicle']} lost at t = {loss['t_s']:.3f} s: {loss['reason']}"]
    assert metrics["variants"]["B-tanh"]["vehicle_loss"]["lost"][0]["vehicle"] == loss["vehicle"]


def test_abort_fails_the_run_and_says_why(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, run, metrics = _ending(tmp_path / "abort", F2_MID_RUN, "run.on_vehicle_loss='abort'")
    assert (rc, run["status"], metrics) == (1, "failed", None)
    assert "'abort' stops the run" in run["why"] and "vehicle f2 lost" in run["why"]
    assert "shoal: run failed:" in capsys.readouterr().err


def test_losing_every_vehicle_fails_the_run(tmp_path: Path) -> None:
    every = [f"vehicles.{i}.initial_velocity=[1e5, 0.0, 0.0, 0.0, 0.0]" for i in range(3)]
    rc, run, metrics = _ending(tmp_path / "every", *every)
    assert (rc, run["status"], metrics) == (1, "failed", None)
    assert run["why"].startswith("every vehicle was lost")


def test_an_interrupted_run_is_interrupted_everywhere(tmp_path: Path) -> None:
    out = tmp_path / "int"
    cmd = [sys.executable, "-m", "coordinator.cli", *BASE[:-1], "run.duration=300", "-o", str(out)]
    cmd.remove("-q")
    p = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    assert p.stderr is not None
    for line in p.stderr:
        if "B-tanh" in line and "%" in line:  # the progress line: the run is under way
            p.send_signal(signal.SIGINT)
            break
    rest = p.stderr.read()
    assert p.wait(timeout=60) == 130, rest
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    assert not (out / "metrics.json").exists()
    assert f"what was recorded so far is in {out}" in rest
