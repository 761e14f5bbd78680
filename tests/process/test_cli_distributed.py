"""``shoal run`` on the distributed engine end to end: outputs, export, an external router, real time."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time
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
        res = shoal("run", "case2", "--set", "run.duration=1", "--connect", loc, "-o", str(tmp_path / "run"))
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "run" / "run.json").read_text())["router"] == loc


def test_realtime_clock_is_paced_by_the_wall_clock(tmp_path: Path) -> None:
    t0 = time.monotonic()
    res = shoal(
        "run",
        "case2",
        "--set",
        "run.duration=2",
        "--clock",
        "realtime",
        "--speed",
        "2",
        "-o",
        str(tmp_path / "r"),
    )
    assert res.returncode == 0, res.stderr
    assert time.monotonic() - t0 >= 1.0  # 2 simulated seconds at 2x cannot take less than 1 s


def test_inprocess_options_are_refused_with_realtime(tmp_path: Path) -> None:
    res = shoal(
        "run", "case2", "--engine", "inprocess", "--clock", "realtime", "-o", str(tmp_path / "r"), timeout=60
    )
    assert res.returncode == 2 and "distributed engine" in res.stderr
