"""The distributed engine over real localhost Zenoh (docs/design.md §3, §5, §7).

* a lockstep distributed run and an in-process run of the same scenario give bit-identical
  trajectories, and so does a run on the real-time clock (--clock realtime) at any speed;
* run.json names every process; none is left behind;
* SIGTERM of ``shoal run`` stops every child within 5 s and leaves a readable partial log;
* kill -9 of the coordinator: every vehicle and the recorder exit about one heartbeat deadline
  (2 s) later, and so does every other process it started (the figure workers).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from polling import log_now, running_record, until
from proctree import descendants

from channel import heartbeat
from channel.events import DROPPED, MEDIUM_LOSSES, Outcome
from coordinator.engines.clock import lockstep_windows
from coordinator.engines.distributed import run_distributed
from coordinator.engines.inprocess import run_formation
from coordinator.engines.options import EngineOptions
from coordinator.engines.results import FormationResult
from coordinator.scenario.spec import load
from coordinator.scenario.vehicles import vehicle_setups

pytestmark = [pytest.mark.zenoh, pytest.mark.slow, pytest.mark.timeout(180)]

ROOT = Path(__file__).resolve().parents[2]
# SIGKILL of the coordinator → its children gone. Measured 1.77, 1.94, 1.99, 2.53 s (they notice
# about one heartbeat deadline, 2 s, after it; a bound of 2 s would fail the last): 4 deadlines, 8 s,
# are 3x the slowest.
ORPHANS_GONE_S = 4 * heartbeat.TIMING.deadline
# The same for the worker processes of an in-process run: measured 0.30, 0.47, 0.55, 0.74 s; 4x the slowest.
WORKERS_GONE_S = 3.0
TELEMETRY_ROWS = 10  # rows of vehicle 0 in the log that show a run under way


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is gone for our purposes
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[-1][0] != "Z"
    except FileNotFoundError:
        return False


def _wait_gone(pids: list[int], timeout: float) -> list[int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        left = [p for p in pids if _alive(p)]
        if not left:
            return []
        time.sleep(0.02)
    return [p for p in pids if _alive(p)]


def _kill_and_time_gone(p: subprocess.Popen[bytes], pids: list[int], deadline: float = 30.0) -> float:
    """SIGKILL ``p``; the wall seconds until every process of ``pids`` is gone. Those still alive
    ``deadline`` s later are killed and fail the test."""
    t0 = time.monotonic()
    p.kill()
    p.wait(timeout=5)
    left = _wait_gone(pids, deadline)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == [], f"still running {deadline:g} s after the coordinator was killed: {left}"
    return time.monotonic() - t0


def test_distributed_lockstep_equals_inprocess_bit_for_bit(scenarios_dir: Path, tmp_path: Path) -> None:
    sc = load(scenarios_dir / "case2.toml", ["run.duration=3", "run.observers=['fosmo']"])
    ref = run_formation(sc, "fosmo")
    dist = run_distributed(sc, "fosmo", tmp_path)
    assert dist.errors == ()
    for name, r in ref.vehicles.items():
        d = dist.vehicles[name]
        assert set(d.traj) == set(r.traj)
        for key, arr in r.traj.items():
            assert d.traj[key].tobytes() == arr.tobytes(), (name, key)
        assert d.tau_abs_max == r.tau_abs_max
    assert dist.channel == ref.channel
    from coordinator.recording.runlog import read_log

    states = read_log(tmp_path / "run.mcap").states(2)  # the full state at every window boundary
    windows = [k1 for _, k1 in lockstep_windows(sc)]
    assert states["k"].tolist() == windows
    rt = vehicle_setups(sc, "fosmo")[2].runtime()  # the same vehicle, alone, first window
    rt.run(0, 1, lambda m, pos: None)
    assert tuple(v[0] for v in states.values()) == rt.state_vector()
    for name, ev in ref.events.items():  # every channel decision, identical and complete
        assert len(ev) == 2 * 30 and dist.events[name].tobytes() == ev.tobytes(), name
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["status"] == "ok" and len(run["processes"]) == 4
    assert {p["role"] for p in run["processes"]} == {"recorder", "auv"}
    assert all(p["returncode"] == 0 for p in run["processes"]), run["processes"]
    # run_distributed has reaped every child (their return codes above): none is left, at once
    assert [p["pid"] for p in run["processes"] if _alive(p["pid"])] == []


def _start_run(tmp_path: Path, duration: float) -> tuple[subprocess.Popen[bytes], Path]:
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "coordinator.cli",
        "run",
        "case2",
        "--set",
        f"run.duration={duration}",
        "-o",
        str(out),
    ]
    p = subprocess.Popen(  # SIGINT as at a terminal: a shell running us in the background ignores it
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=(tmp_path / "shoal.err").open("wb"),
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    return p, out


def _wait_running(p: subprocess.Popen[bytes], out: Path, timeout: float = 60.0) -> dict:
    """run.json once the processes are up (it says running then), and then a run log that reads
    with more than ``TELEMETRY_ROWS`` rows of vehicle 0: the run is under way."""

    def alive() -> None:
        assert p.poll() is None, f"shoal run exited early:\n{(out.parent / 'shoal.err').read_text()}"

    deadline = time.monotonic() + timeout
    run = until(lambda: running_record(out / "run.json"), timeout, "run.json never said running", alive)

    def under_way() -> bool | None:
        log = log_now(out / "run.mcap")
        return True if log is not None and len(log.telemetry(0)["t"]) > TELEMETRY_ROWS else None

    until(
        under_way,
        max(0.0, deadline - time.monotonic()),
        f"no {TELEMETRY_ROWS} telemetry rows in run.mcap",
        alive,
    )
    return run


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_stops_every_child_and_leaves_a_readable_log(tmp_path: Path, sig: signal.Signals) -> None:
    """SIGTERM, or Ctrl-C (SIGINT): a valid partial run directory that ``shoal export`` reads."""
    from coordinator.recording.export import export_csv
    from coordinator.recording.runlog import read_log

    p, out = _start_run(tmp_path, 300)
    try:
        run = _wait_running(p, out)
        pids = sorted({c["pid"] for c in run["processes"]} | set(descendants(p.pid)))
        assert len(pids) > len(run["processes"])  # the figure workers too
        p.send_signal(sig)
        p.wait(timeout=10)
        assert _wait_gone(pids, 5.0) == []
        assert p.returncode != 0
        log = read_log(out / "run.mcap")
        tel = log.telemetry(0)
        assert len(tel["t"]) > TELEMETRY_ROWS and tel["t"][0] == 0.0  # what _wait_running saw, still there
        final = json.loads((out / "run.json").read_text())
        assert final["status"] == "interrupted"  # SIGTERM is turned into KeyboardInterrupt, like SIGINT
        assert (out / "scenario.toml").is_file()
        assert all(c["returncode"] is not None for c in final["processes"])
        csvs = export_csv(out)
        assert len(csvs) == 3 and all(f.stat().st_size > 0 for f in csvs)
    finally:
        if p.poll() is None:
            p.kill()


def test_vehicles_and_recorder_exit_when_the_coordinator_is_killed(tmp_path: Path) -> None:
    p, out = _start_run(tmp_path, 300)
    try:
        run = _wait_running(p, out)
        pids = sorted({c["pid"] for c in run["processes"]} | set(descendants(p.pid)))
        assert len(pids) > len(run["processes"])  # the figure workers too
        took = _kill_and_time_gone(p, pids)
        print(f"coordinator killed → vehicles, recorder and figure workers gone in {took:.3f} s")
        assert took < ORPHANS_GONE_S, f"children outlived the coordinator by {took:.2f} s"
    finally:
        if p.poll() is None:
            p.kill()


@pytest.mark.parametrize("listen", ["all", "leader"])
def test_acoustic_channel_with_loss_is_identical_in_both_engines(
    scenarios_dir: Path, tmp_path: Path, listen: str
) -> None:
    """Delay from distance and serialization, Bernoulli loss on per-link streams: the same
    realisation of the channel and the same trajectories, whichever engine runs it; with
    ``listen = "leader"`` the followers subscribe to the leader's key alone and decide nothing else."""
    sets = [
        "run.duration=4",
        "channel.model='acoustic'",
        "channel.preset='short_range_fast_v1'",
        "channel.drop_prob=0.3",
        f"channel.listen='{listen}'",
    ]
    sc = load(scenarios_dir / "case2.toml", sets)
    assert sc.channel.min_delay_steps(sc.run.rate) > 50  # 5 ms preamble + 48 B at 4800 bps: longer windows
    ref = run_formation(sc, "fosmo")
    dist = run_distributed(sc, "fosmo", tmp_path)
    dropped = sum(int(np.isin(ev["outcome"], DROPPED).sum()) for ev in ref.events.values())
    if listen == "all":
        assert 40 < dropped < 110  # of 3 × 2 × 40 = 240 messages, about 30 % lost
    else:
        assert 10 < dropped < 45  # of 2 × 40 = 80 messages from the leader
        heard = {n: set(ev["src"].tolist()) for n, ev in dist.events.items()}
        assert heard == {"leader": set(), "f1": {0}, "f2": {0}}
    for name, ev in ref.events.items():
        assert dist.events[name].tobytes() == ev.tobytes(), name
        for key, arr in ref.vehicles[name].traj.items():
            assert dist.vehicles[name].traj[key].tobytes() == arr.tobytes(), (name, key)


def test_a_modem_that_replaces_messages_is_identical_in_both_engines(
    scenarios_dir: Path, tmp_path: Path
) -> None:
    """200 bps: a frame is on air for 1.925 s at 10 Hz, so the modem sends one in about 20 due
    messages and logs the others as replaced (``channel.modem``; a third frame, at 3.85 s, would
    outlast the run): the same in both engines."""
    sets = ["run.duration=5", "channel.model='acoustic'", "channel.preset='short_range_fast_v1'",
            "channel.bitrate_bps=200"]  # fmt: skip
    sc = load(scenarios_dir / "case2.toml", sets)
    ref = run_formation(sc, "fosmo")
    dist = run_distributed(sc, "fosmo", tmp_path)
    assert (ref.events["leader"]["outcome"] == Outcome.REPLACED).sum() == 36  # 18 per frame at 0, 1.925 s
    for name, ev in ref.events.items():
        assert dist.events[name].tobytes() == ev.tobytes(), name
        for key, arr in ref.vehicles[name].traj.items():
            assert dist.vehicles[name].traj[key].tobytes() == arr.tobytes(), (name, key)


@pytest.mark.parametrize(
    "medium",
    [
        ["channel.medium.access='tdma'", "channel.medium.slot_s=0.25", "trigger.rule='static'",
         "trigger.c0=0.05"],
        ["channel.medium.access='aloha'", "channel.comm_period=1.0", "trigger.rule='dynamic'",
         "trigger.sigma=0.05", "trigger.lam=0.4", "trigger.delta=0.5"],
        ["channel.medium.access='csma'", "channel.comm_period=1.0", "trigger.rule='static'",
         "trigger.c0=0.05"],
        ["channel.medium.access='tdma'", "channel.medium.slot_s=0.25", "channel.listen='leader'",
         "trigger.rule='static'", "trigger.c0=0.05"],
        ["channel.medium.access='aloha'", "channel.comm_period=1.0", "channel.medium.interference='sinr'",
         "channel.phy.fading='rayleigh'", "trigger.rule='static'", "trigger.c0=0.05"],
    ],
    ids=["tdma-static-trigger", "aloha-dynamic-trigger", "csma-static-trigger", "tdma-leader-only",
         "aloha-sinr-rayleigh"],
)  # fmt: skip
def test_a_shared_medium_and_triggers_are_identical_in_both_engines(
    scenarios_dir: Path, tmp_path: Path, medium: list[str]
) -> None:
    """A shared medium (slots or random access, collisions or interference by SINR with fading,
    and half-duplex) with event-triggered sending: the same transmissions, the same channel
    decisions and the same trajectories. With ``listen = "leader"`` only the leader transmits, once
    per 0.25 s slot, and nothing is lost on the medium."""
    sets = ["run.duration=10", "channel.model='acoustic'", "channel.preset='bursty_shallow_v1'", *medium]
    sc = load(scenarios_dir / "case2.toml", sets)
    ref = run_formation(sc, "fosmo")
    dist = run_distributed(sc, "fosmo", tmp_path)
    codes = np.concatenate([ev["outcome"] for ev in ref.events.values()])
    assert (codes == Outcome.DELIVERED).sum() > 3 and (
        codes == Outcome.WAITED
    ).sum() > 0  # delivered, and some waited for a slot …
    if "tdma" in medium[0]:  # slots that hold a frame: nothing lost on the medium
        assert not np.isin(codes, MEDIUM_LOSSES).any()
    if "channel.medium.interference='sinr'" in medium:  # overlaps decided by SINR, never as collisions
        assert (codes == Outcome.INTERFERED).sum() > 0 and not (codes == Outcome.COLLISION).any()
    if "channel.listen='leader'" in medium:
        received = np.concatenate([ev[ev["outcome"] != Outcome.WAITED] for ev in ref.events.values()])
        assert set(received["src"].tolist()) == {0} and np.all(np.rint(received["t_sent"] * 1000) % 250 == 0)
    for name, ev in ref.events.items():
        assert dist.events[name].tobytes() == ev.tobytes(), name
        for key, arr in ref.vehicles[name].traj.items():
            assert dist.vehicles[name].traj[key].tobytes() == arr.tobytes(), (name, key)


def test_inprocess_worker_processes_end_with_a_killed_coordinator(tmp_path: Path) -> None:
    """An in-process Case 1 runs its observers and draws its figures in worker processes; a
    SIGKILL of ``shoal run`` leaves none of them behind (they watch their parent)."""
    out = tmp_path / "c1"
    cmd = [sys.executable, "-m", "coordinator.cli", "run", "case1", "--engine", "inprocess", "-o", str(out)]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60.0
        while len(descendants(p.pid)) < 4 and time.monotonic() < deadline:  # 2 run + 2 figure workers
            assert p.poll() is None
            time.sleep(0.05)
        pids = descendants(p.pid)
        assert len(pids) >= 4, pids
        took = _kill_and_time_gone(p, pids)
        print(f"coordinator killed → in-process workers gone in {took:.3f} s")
        assert took < WORKERS_GONE_S, f"worker processes outlived the coordinator by {took:.2f} s"
    finally:
        if p.poll() is None:
            p.kill()


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory: pytest.TempPathFactory) -> FormationResult:
    sc = load(ROOT / "scenarios" / "case2.toml", ["run.duration=2", "run.observers=['fosmo']"])
    return run_distributed(sc, "fosmo", tmp_path_factory.mktemp("lockstep"))


@pytest.mark.parametrize("speed", [20.0, 1.0])
def test_realtime_clock_gives_the_lockstep_trajectories_bit_for_bit(
    lockstep_run: FormationResult, tmp_path: Path, speed: float
) -> None:
    """Pacing only delays the grants (``Pacer``): the windows, and so every result, are those of
    lockstep. At --speed 20 the 2 s run is due in 0.1 s and the vehicles set the pace; at --speed 1
    every grant waits for the wall clock. What differs is the wall time and run.json's figures."""
    sc = load(ROOT / "scenarios" / "case2.toml", ["run.duration=2", "run.observers=['fosmo']"])
    t0 = time.monotonic()
    paced = run_distributed(sc, "fosmo", tmp_path, EngineOptions(clock="realtime", speed=speed))
    wall = time.monotonic() - t0
    assert paced.errors == () and lockstep_run.errors == ()
    for name, r in lockstep_run.vehicles.items():
        d = paced.vehicles[name]
        assert set(d.traj) == set(r.traj), name
        for key, arr in r.traj.items():
            assert d.traj[key].tobytes() == arr.tobytes(), (name, key)
        assert d.tau_abs_max == r.tau_abs_max, name
    for name, ev in lockstep_run.events.items():
        assert paced.events[name].tobytes() == ev.tobytes(), name
    assert paced.channel == lockstep_run.channel
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["status"] == "ok" and run["clock"] == "realtime" and run["speed"] == speed
    assert run["realtime"]["speed"] == speed and run["realtime"]["windows"] == 21  # [0, 1), [1, 101), …
    assert wall > 1.901 / speed  # paced: the last window, at 1.901 s, is not granted before 1.901 / speed s
