"""The size of a run before it starts, and the refusal of one beyond the machine."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from coordinator.errors import ScenarioError
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.size import BYTES_PER_SAMPLE, READ_BACK_FACTOR, STEP_S, check, estimate
from coordinator.scenario.spec import load


def test_the_estimate_counts_what_the_scenario_asks_for() -> None:
    sc = load(resolve_scenario_path("case2"), ["run.duration=300"])
    size = estimate(sc, "inprocess")
    assert (size.vehicles, size.steps, size.samples) == (3, 300_000, 30_000)
    assert size.log_bytes == pytest.approx(3 * 30_000 * BYTES_PER_SAMPLE)
    assert size.memory_bytes == pytest.approx(READ_BACK_FACTOR * size.log_bytes)
    assert size.seconds == pytest.approx(3 * 300_000 * STEP_S["inprocess"])
    assert 25e6 < size.log_bytes < 40e6  # the measured run.mcap of this run: 36.4 MB
    assert estimate(sc, "distributed", runs=2).seconds > 2 * size.seconds


def test_a_run_beyond_the_machine_is_refused_with_the_numbers(tmp_path: Path) -> None:
    sc = load(resolve_scenario_path("case2"), ["run.duration=300"])
    size = estimate(sc, "inprocess")
    check(sc, size, tmp_path, memory=1e12, disk=1e12)  # fits
    with pytest.raises(ScenarioError) as info:
        check(sc, size, tmp_path, memory=60e6, disk=1e12)
    msg = str(info.value)
    assert msg.startswith("case2: this run is too large for this machine: 3 vehicle(s) × 3e+05 steps")
    assert "more than half of this machine's 60 MB of memory" in msg and "--allow-large" in msg
    with pytest.raises(ScenarioError, match="more than the 10 MB free on disk"):
        check(sc, size, tmp_path, memory=1e12, disk=10e6)
    long = load(resolve_scenario_path("case2"), ["run.duration=1e7"])  # 62 h in-process
    with pytest.raises(ScenarioError, match="it would take more than 24 h"):
        check(long, estimate(long, "inprocess"), tmp_path, memory=1e15, disk=1e15)


def test_shoal_run_refuses_a_31_year_run_in_one_line_and_leaves_nothing(tmp_path: Path) -> None:
    out = tmp_path / "big"
    cmd = [
        sys.executable,
        "-m",
        "coordinator.cli",
        "run",
        "case1",
        "--set",
        "run.duration=1e9",
        "-o",
        str(out),
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert "too large for this machine" in res.stderr and "417 days" in res.stderr
    assert not out.exists()


def test_a_sweep_beyond_the_machine_is_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from coordinator.cli import main
    from coordinator.scenario.size import sweep_size

    short, long = (load(resolve_scenario_path("case2"), [f"run.duration={d}"]) for d in (10, 300))
    size = sweep_size([short, long, short], "inprocess", jobs=2)
    one = estimate(long, "inprocess")
    assert (size.runs, size.steps, size.log_bytes) == (3, 300_000, 0.0)  # in-process logs: scratch files
    assert size.memory_bytes == pytest.approx(2 * one.memory_bytes)
    assert size.seconds == pytest.approx((2 * estimate(short, "inprocess").seconds + one.seconds) / 2)
    dist = sweep_size([short, long], "distributed", jobs=1)
    assert 2 * dist.log_bytes == pytest.approx(estimate(short, "distributed").log_bytes + one.log_bytes)
    sweep = tmp_path / "big.toml"
    sweep.write_text('base = "case2"\n[set]\n"run.duration" = 1e7\n[grid]\n"run.seed" = [1, 2]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert ": this sweep is too large for this machine: 2 run(s) of 3 vehicle(s)" in err
    assert "it would take more than 24 h" in err and "--allow-large" in err and err.count("\n") == 1
    assert not out.exists()
