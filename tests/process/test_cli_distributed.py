"""``shoal run`` on the distributed engine end to end: outputs, export, an external router, real time."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zenoh

from channel.zconfig import listen_locators, local_config

pytestmark = [pytest.mark.zenoh, pytest.mark.slow, pytest.mark.timeout(240)]


def shoal(*args: str, timeout: float = 200) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "coordinator.cli", *args], capture_output=True, text=True, timeout=timeout
    )


def test_distributed_run_writes_everything_and_exports_csv(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = shoal("run", "case2", "--set", "run.duration=2", "-o", str(out))
    assert res.returncode == 0, res.stderr
    said = [line for line in res.stderr.splitlines() if line.startswith("shoal: ")]  # no dead air
    assert said[1].startswith("shoal: starting the recorder and 3 vehicle processes on tcp/127.0.0.1:")
    assert said[2].startswith("shoal: every process ready after ") and said[2].endswith(f"{out}/run.mcap")
    assert said[-1] == f"shoal: wrote 7 figures into {out}/figures and view.mcap for Foxglove"
    metrics = json.loads((out / "metrics.json").read_text())
    m = metrics["variants"]["B-tanh"]
    assert m["engine"] == "distributed" and m["errors"] == []
    assert m["channel"]["f1"]["delivered"] == 2 * 20
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "ok" and run["startup_to_first_window_s"] > 0
    assert (out / "run.mcap").stat().st_size > 0 and (out / "figures" / "formation_3d.png").is_file()
    exp = shoal("export", str(out), "--format", "csv", timeout=60)
    assert exp.returncode == 0, exp.stderr
    with (out / "export" / "f2.csv").open() as f:
        rows = list(csv.reader(f))
    with np.load(out / "trajectories" / "B-tanh" / "f2.npz") as z:
        header, data = rows[0], np.array([[float(v) for v in r] for r in rows[1:]])
        for j, name in enumerate(header):
            assert data[:, j].tobytes() == z[name].tobytes(), name


def test_export_without_a_log_is_a_clear_error(tmp_path: Path) -> None:
    res = shoal("export", str(tmp_path), timeout=60)
    assert res.returncode == 2 and "no run log" in res.stderr


def test_run_joins_an_external_router(tmp_path: Path) -> None:
    with zenoh.open(
        local_config("router", listen=["tcp/127.0.0.1:0"], adminspace=True, lease_ms=None)
    ) as router:
        loc = listen_locators(router)[0]
        res = shoal(
            "run",
            "case2",
            "--set",
            "run.duration=1",
            "--connect",
            loc,
            "--no-figures",
            "-o",
            str(tmp_path / "run"),
        )
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "run" / "run.json").read_text())["router"] == loc


def grant_times(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(simulated start of each window, wall time the recorder received its first grant), both in
    s from the first grant, from the run log (a grant resent after 2 s is counted once)."""
    from channel import keys
    from coordinator.recording.runlog import read_log

    run_id = json.loads((run_dir / "run.json").read_text())["run_id"]
    first: dict[int, int] = {}
    for e in read_log(run_dir / "run.mcap").entries(keys.clock(run_id)):
        first.setdefault(e.publish_time, e.log_time)  # publish time: k0 / rate in ns; log time: wall ns
    sim = np.array(sorted(first), dtype=np.int64)
    wall = np.array([first[k] for k in sim], dtype=np.int64)
    return (sim - sim[0]) / 1e9, (wall - wall[0]) / 1e9


def test_realtime_clock_is_paced_by_the_wall_clock(tmp_path: Path) -> None:
    """At --speed 0.5 the grant of each window is received (k0 / rate) / 0.5 s after the first one.

    Measured: within −3 ms and +5 ms of that over the 3.8 s the grants span (2 s simulated); the
    band below is −50 ms (a grant is never sent early; this is the recorder's receipt jitter) to
    +0.5 s (a loaded machine). Unpaced, the same grants span 0.56 s and the last is 3.2 s early.
    """
    out = tmp_path / "r"
    res = shoal(
        "run",
        "case2",
        "--set",
        "run.duration=2",
        "--clock",
        "realtime",
        "--speed",
        "0.5",
        "--no-figures",
        "-o",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    sim, wall = grant_times(out)
    assert len(sim) == 21 and sim[-1] == pytest.approx(1.901)  # windows [0, 1), [1, 101), …, [1901, 2000)
    offset = wall - sim / 0.5
    assert offset.min() > -0.05 and offset.max() < 0.5, offset
    lag = json.loads((out / "metrics.json").read_text())["realtime"]["B-tanh"]
    assert lag["speed"] == 0.5 and lag["windows"] == 21 and lag["lag_max_s"] < 0.5, lag
    assert lag["lag_final_s"] is not None and lag["lag_final_s"] < 0.5


def test_a_realtime_run_that_cannot_keep_up_says_so(tmp_path: Path) -> None:
    """At --speed 20 with a message every step (1000 windows of one step, each a Zenoh round trip
    of about 2.7 ms here), 1 s of simulated time is due in 0.05 s and takes 2.8 s: the lag is in
    metrics.json and run.json, and one warning line on stderr says the run is behind real time."""
    out = tmp_path / "r"
    res = shoal("run", "case2", "--set", "run.duration=1", "--set", "channel.comm_period=0.001",
                "--clock", "realtime", "--speed", "20", "--no-figures", "-o", str(out))  # fmt: skip
    assert res.returncode == 0, res.stderr
    warnings = [line for line in res.stderr.splitlines() if "behind real time" in line]
    assert len(warnings) == 1 and "--speed 20" in warnings[0], res.stderr
    lag = json.loads((out / "metrics.json").read_text())["realtime"]["B-tanh"]
    assert lag == json.loads((out / "run.json").read_text())["realtime"]
    sim, wall = grant_times(out)
    assert len(sim) == lag["windows"] == 1000
    behind = wall[-1] - sim[-1] / 20  # how late the last grant went out, by the run log (2.72 s)
    assert lag["behind"] and behind > lag["lag_warn_s"] and lag["late_windows"] > 0
    assert lag["lag_max_s"] >= lag["lag_final_s"] == pytest.approx(behind, abs=0.1), (lag, behind)  # 6 ms


def test_inprocess_options_are_refused_with_realtime(tmp_path: Path) -> None:
    res = shoal(
        "run", "case2", "--engine", "inprocess", "--clock", "realtime", "-o", str(tmp_path / "r"), timeout=60
    )
    assert res.returncode == 2 and "distributed engine" in res.stderr
