"""A stall during start-up is ridden out (channel/zconfig.py, docs/zenoh.md §1, RELIABILITY.md).

``shoal run case2`` (distributed) starts its vehicles through a ``--launch`` prefix that holds
each one until a gate file exists, so the test decides when start-up ends: f2 is held, so no
window can be granted. f1, started, is awaited by its liveliness token (it is then in its start-up
phase: its session open, nothing granted yet) and two of the coordinator's heartbeats after it
(so that f1 watches the coordinator's), stopped with SIGSTOP for 3 s, and continued. A client
lease shorter than the stall would have the router drop f1's session, and f1 exit on SIGCONT for
having lost its router (as it did with the 1 s lease); a watch that held its own stall against
the coordinator would have f1 exit for the coordinator's missing heartbeat (as it did, 1 run in 2,
before ``Watch.awake``). With both, the run completes, and its trajectories equal the in-process
run's bit for bit.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from polling import until

from channel import keys
from channel.zconfig import LEASE_MS, local_config
from coordinator.engines.inprocess import run_formation
from coordinator.scenario.spec import load

pytestmark = [pytest.mark.zenoh, pytest.mark.slow, pytest.mark.timeout(180)]

ROOT = Path(__file__).resolve().parents[2]
STALL_S = 3.0  # how long f1 stays stopped: the stall ridden out (a sleep: the stall itself)
OVERRIDES = ["run.duration=4.0", "run.observers=['fosmo']"]
WAIT_S = 60.0
GATE = 'while [ ! -e {gates}/{{name}} ]; do sleep 0.02; done; exec "$@"'


def _vehicle_pid(out: Path, name: str) -> int | None:
    """The pid of vehicle ``name`` of the run in ``out`` (held at its gate or running)."""
    setup = f"{out}/vehicles/run-{name}.setup".encode()
    for d in Path("/proc").iterdir():
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if d.name.isdigit() and setup in cmd:
            return int(d.name)
    return None


def _argument(pid: int, flag: str) -> str:
    cmd = Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
    return cmd[cmd.index(flag) + 1]


def _token_present(session: zenoh.Session, key: str) -> bool | None:
    return True if any(r.ok is not None for r in session.liveliness().get(key, timeout=1)) else None


def test_a_vehicle_stopped_for_3_s_during_start_up_is_ridden_out(tmp_path: Path) -> None:
    assert LEASE_MS > 2 * STALL_S * 1000, "the lease must outlast a stall of a few seconds"
    gates, out = tmp_path / "gates", tmp_path / "out"
    gates.mkdir()
    for name in ("recorder", "leader", "f1"):
        (gates / name).touch()
    launch = f"sh -c '{GATE.format(gates=gates)}' gate"
    cmd = [sys.executable, "-m", "coordinator.cli", "run", "case2", "-o", str(out), "--launch", launch]
    for o in OVERRIDES:
        cmd += ["--set", o]
    err = tmp_path / "err"
    with err.open("wb") as f:
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=f)
    try:

        def running() -> None:
            assert proc.poll() is None, err.read_text()

        pid = until(lambda: _vehicle_pid(out, "f1"), WAIT_S, "f1 started", check=running)
        env = dict(e.split("=", 1) for e in Path(f"/proc/{pid}/environ").read_text().split("\0") if "=" in e)
        router, run_id = _argument(pid, "--connect"), _argument(pid, "--run-id")
        cfg = local_config("client", connect=[router], user=env["SHOAL_ZENOH_USER"],
                           password=env["SHOAL_ZENOH_PASSWORD"])  # fmt: skip
        beats: list[int] = []
        with zenoh.open(cfg) as s:
            sub = s.declare_subscriber(keys.heartbeat(run_id, "coordinator"), lambda _: beats.append(1))
            f1_token = keys.alive(run_id, "auv", 1)
            until(lambda: _token_present(s, f1_token), WAIT_S, "f1's token", check=running)
            heard = len(beats)  # f1 subscribed to them before its token: it hears these two too
            until(lambda: True if len(beats) >= heard + 2 else None, WAIT_S, "2 heartbeats", check=running)
            sub.undeclare()
        os.kill(pid, signal.SIGSTOP)
        time.sleep(STALL_S)
        os.kill(pid, signal.SIGCONT)
        assert not (out / "trajectories").exists() and proc.poll() is None, err.read_text()
        (gates / "f2").touch()  # start-up may end now
        assert proc.wait(timeout=WAIT_S * 2) == 0, err.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    sc = load(ROOT / "scenarios" / "case2.toml", OVERRIDES)
    for name, ref in run_formation(sc, "fosmo").vehicles.items():
        with np.load(out / "trajectories" / "B-tanh" / f"{name}.npz") as z:
            assert set(z.files) == set(ref.traj)
            assert all(z[k].tobytes() == ref.traj[k].tobytes() for k in z.files), name
