"""A shortened Case 1 converges for each observer, with estimation errors that tell the observers
apart, and the same scenario gives bit-identical trajectories twice."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coordinator.engines.inprocess import run_single
from coordinator.scenario.spec import load
from vehicle.fields import FIELDS

pytestmark = pytest.mark.slow

SHORT = ["run.duration=25", "run.record_rate=1000"]  # every step recorded: the switching is resolved

# Estimation errors G − Ĝ over 5–25 s on the u, q, r channels, measured on this scenario: the RMS
# of every sample, and the RMS of its 0.2 s means (the error with the switching chatter of the two
# sliding-mode observers averaged out). Unchanged to 3 digits with the initial position moved by
# 1 mm or the initial surge by 1e-7 m/s. Each bound is a band of 1.5× either way around the measured
# value; the bands tell the observers apart (checked below): the NDO's errors are 5–25× larger, and
# the SMO's averaged error is 1.65× (u) and 2.5× (r) the FOSMO's.
MEASURED = {
    "fosmo": {"rms": (0.00735, 0.00334, 0.00455), "rms_0.2s": (0.000938, 0.000334, 0.000499)},
    "smo": {"rms": (0.00919, 0.00390, 0.00574), "rms_0.2s": (0.00155, 0.000326, 0.00124)},
    "ndo": {"rms": (0.0411, 0.0859, 0.0312), "rms_0.2s": (0.0408, 0.0858, 0.0312)},
}
BAND = 1.5


def estimation_errors(tr) -> dict[str, tuple[float, ...]]:
    """The two error figures of ``MEASURED`` for one trajectory (every step recorded)."""
    est = tr["t"] >= 5.0
    e = np.stack([tr[f"G_{c}"][est] - tr[f"Gh_{c}"][est] for c in "uqr"], axis=1)
    means = e.reshape(-1, 200, 3).mean(axis=1)  # 0.2 s blocks
    return {
        "rms": tuple(np.sqrt(np.mean(e**2, axis=0)).tolist()),
        "rms_0.2s": tuple(np.sqrt(np.mean(means**2, axis=0)).tolist()),
    }


def within_bands(got: dict[str, tuple[float, ...]], name: str) -> bool:
    return all(
        m / BAND < x < m * BAND
        for key, ms in MEASURED[name].items()
        for x, m in zip(got[key], ms, strict=True)
    )


@pytest.fixture(scope="module")
def short_runs(scenarios_dir: Path):
    sc = load(scenarios_dir / "case1.toml", SHORT)
    return {name: run_single(sc, name) for name in ("fosmo", "smo", "ndo")}


@pytest.mark.parametrize("name", ["fosmo", "smo", "ndo"])
def test_short_case1_converges(short_runs, name: str) -> None:
    tr = short_runs[name].traj
    t = tr["t"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(24.999)
    start = t < 0.001
    assert tr["xe"][start][0] == pytest.approx(44.72, abs=0.01)  # e(0) = (44.73, 40.00, −4.97)
    assert tr["ye"][start][0] == pytest.approx(40.0, abs=0.01)
    late = t >= 20.0
    assert np.abs(tr["xe"][late]).max() < 0.01
    assert np.abs(tr["ye"][late]).max() < 0.35
    assert np.abs(tr["ze"][late]).max() < 2.5
    assert np.abs(tr["u"][late] - 2.55).max() < 0.002
    got = estimation_errors(tr)
    assert within_bands(got, name), (name, got)


@pytest.mark.parametrize(
    ("name", "other"), [(a, b) for a in ("fosmo", "smo", "ndo") for b in ("fosmo", "smo", "ndo") if a != b]
)
def test_another_observers_errors_fail_the_bounds(short_runs, name: str, other: str) -> None:
    """The Case 1 bounds tell the observers apart: the SMO's numbers fail the FOSMO's, and vice versa."""
    got = estimation_errors(short_runs[other].traj)
    assert not within_bands(got, name), (other, got)


def test_same_scenario_gives_identical_trajectories(scenarios_dir: Path, short_runs) -> None:
    sc = load(scenarios_dir / "case1.toml", SHORT)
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
