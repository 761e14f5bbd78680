"""A shortened Case 1 (PAPER.md §8) converges for each observer to the magnitudes of §13.1,
and the same scenario gives bit-identical trajectories twice."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coordinator.engine import run_single
from coordinator.scenario import load
from vehicle.runtime import FIELDS

pytestmark = pytest.mark.slow

# §13.1 reports 20–50 s maxima of 0.003 / 0.26 / 1.9 m (x_e, y_e, z_e) and, for 5–50 s, RMS estimation
# errors (u, q, r) FOSMO 0.0064/0.0035/0.0046, SMO 0.0087/0.0041/0.0059, NDO 0.0275/0.0627/0.0214.
# Bounds: twice those figures (the window here is shorter, 5–25 s, and starts nearer the transient).
RMS_BOUND = {"fosmo": (0.013, 0.008, 0.010), "smo": (0.018, 0.009, 0.012), "ndo": (0.06, 0.13, 0.045)}


@pytest.fixture(scope="module")
def short_runs(scenarios_dir: Path):
    sc = load(scenarios_dir / "case1.toml", ["run.duration=25"])
    return {name: run_single(sc, name) for name in ("fosmo", "smo", "ndo")}


@pytest.mark.parametrize("name", ["fosmo", "smo", "ndo"])
def test_short_case1_converges(short_runs, name: str) -> None:
    tr = short_runs[name].traj
    t = tr["t"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(24.99)
    start = t < 0.001
    assert tr["xe"][start][0] == pytest.approx(44.72, abs=0.01)  # e(0) = (44.73, 40.00, −4.97), §8
    assert tr["ye"][start][0] == pytest.approx(40.0, abs=0.01)
    late = t >= 20.0
    assert np.abs(tr["xe"][late]).max() < 0.01
    assert np.abs(tr["ye"][late]).max() < 0.35
    assert np.abs(tr["ze"][late]).max() < 2.5
    assert np.abs(tr["u"][late] - 2.55).max() < 0.002
    est = t >= 5.0
    for ch, bound in zip("uqr", RMS_BOUND[name], strict=True):
        rms = float(np.sqrt(np.mean((tr[f"G_{ch}"][est] - tr[f"Gh_{ch}"][est]) ** 2)))
        assert rms < bound, (name, ch, rms)


def test_same_scenario_gives_identical_trajectories(scenarios_dir: Path, short_runs) -> None:
    sc = load(scenarios_dir / "case1.toml", ["run.duration=25"])
    again = run_single(sc, "fosmo")
    for key in FIELDS:
        assert again.traj[key].tobytes() == short_runs["fosmo"].traj[key].tobytes(), key
    assert again.tau_abs_max == short_runs["fosmo"].tau_abs_max


@pytest.mark.timeout(300)
def test_cli_writes_the_run_directory(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "coordinator.cli",
        "run",
        "case1",
        "--engine",
        "inprocess",
        "--set",
        "run.duration=6",
    ]
    cmd += ["-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["observers"]) == {"fosmo", "smo", "ndo"}
    fosmo = metrics["observers"]["fosmo"]
    assert fosmo["path_error"]["0-20"]["x_e"]["max"] == pytest.approx(44.72, abs=0.01)
    assert (out / "scenario.toml").read_text().count("duration = 6.0") == 1
    assert (out / "comparison.md").read_text().startswith("#")
    pngs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert {
        "path_3d.png",
        "position_errors.png",
        "speed.png",
        "disturbance_estimates.png",
        "adaptive_angles.png",
    } <= set(pngs)
    for p in (out / "figures").glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with np.load(out / "trajectories" / "fosmo.npz") as z:
        assert set(z.files) == set(FIELDS)
    # a second run into the same, now non-empty directory is refused and changes nothing
    before = (out / "metrics.json").read_bytes()
    res2 = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res2.returncode == 2 and "not empty" in res2.stderr
    assert (out / "metrics.json").read_bytes() == before


def test_cli_refuses_a_bad_scenario_before_running(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "coordinator.cli", "run", "case1", "--set", "guidance.k1=-5", "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert "guidance.k1" in res.stderr and "> 0" in res.stderr
    assert not out.exists()
