"""Faults and intruders in a real distributed run (docs/design.md §3, §4, §10; RELIABILITY.md).

Every test starts ``shoal run`` as an OS process with its router on 127.0.0.1, and acts on it
from outside: it kills a vehicle, the leader or the recorder with SIGKILL, or it joins the bus as
an intruder. An intruder that holds the run's Zenoh credentials (read, like an attacker on the
same account could, from a vehicle's /proc/<pid>/environ) but not its message key publishes
garbage, forgeries and replays on every key. Checked:

* without the credentials nobody can open a session with the run's router;
* the intruder changes nothing: trajectories equal the in-process run's bit for bit, and every
  process counted what it dropped;
* a follower killed mid-run is noticed within 1 s; with ``on_vehicle_loss = "continue"`` the
  others finish exactly as they would have, with ``"abort"`` the run stops; the log is readable;
* the leader killed: the followers go on extrapolating, and its age of information grows;
* the recorder killed: the run stops with a clear message and a readable partial log;
* two runs at once on one machine do not meet, each on its own router or both on one.
"""

from __future__ import annotations

import collections
import json
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pytest
import zenoh
from polling import running_record, until

from channel import auth, keys, wire
from channel.zconfig import listen_locators, local_config
from coordinator.engines.inprocess import run_formation
from coordinator.recording.runlog import read_log
from coordinator.scenario.spec import load

pytestmark = [pytest.mark.zenoh, pytest.mark.slow, pytest.mark.timeout(180)]

ROOT = Path(__file__).resolve().parents[2]
DURATION = 12.0  # s simulated: ~5 s of lockstep on two cores
WAIT_S = 60.0  # generous bound for "eventually"; never a sleep where a condition can be awaited


class Run:
    """``shoal run case2`` as a child process, and what it wrote."""

    def __init__(
        self, tmp: Path, name: str, overrides: list[str], args: tuple[str, ...] = (), figures: bool = False
    ) -> None:
        """``figures``: draw the figures too (only where the run's analysis is part of what is checked)."""
        self.out = tmp / name
        self.err = tmp / f"{name}.err"
        self.overrides = [f"run.duration={DURATION}", *overrides]
        cmd = [sys.executable, "-m", "coordinator.cli", "run", "case2", "-o", str(self.out), *args]
        cmd += [] if figures else ["--no-figures"]
        for o in self.overrides:
            cmd += ["--set", o]
        with self.err.open("wb") as f:
            self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=f)

    def stderr(self) -> str:
        return self.err.read_text(errors="replace")

    def running(self) -> dict[str, Any]:
        """run.json once every process is up (it is written then, before the first window)."""
        return until(
            lambda: running_record(self.out / "run.json"),
            WAIT_S,
            lambda: f"the run did not start (run.json never said running):\n{self.stderr()}",
            check=self._check_alive,
        )

    def _check_alive(self) -> None:
        assert self.proc.poll() is None, f"shoal run exited before the run started:\n{self.stderr()}"

    def wait(self) -> int:
        return self.proc.wait(timeout=WAIT_S * 2)

    def metrics(self) -> dict[str, Any]:
        m: dict[str, Any] = json.loads((self.out / "metrics.json").read_text())["variants"]["B-tanh"]
        return m

    def trajectory(self, vehicle: str) -> dict[str, np.ndarray]:
        with np.load(self.out / "trajectories" / "B-tanh" / f"{vehicle}.npz") as z:
            return {k: z[k] for k in z.files}

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def runs(tmp_path: Path) -> Iterator[list[Run]]:
    started: list[Run] = []
    yield started
    for r in started:
        r.kill()


def _environ(pid: int) -> dict[str, str]:
    raw = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(e.decode(errors="replace").split("=", 1) for e in raw if b"=" in e)


def _pid(run: dict[str, Any], name: str) -> int:
    return next(int(p["pid"]) for p in run["processes"] if p["name"] == f"run-{name}")


def _session(locator: str, env: dict[str, str] | None) -> zenoh.Session:
    user = None if env is None else env["SHOAL_ZENOH_USER"]
    password = None if env is None else env["SHOAL_ZENOH_PASSWORD"]
    return zenoh.open(local_config("client", connect=[locator], user=user, password=password))


def _await_window(session: zenoh.Session, run_id: str, vehicle: int, w: int, run: Run) -> None:
    """Block until vehicle ``vehicle`` acks window ``w`` (acks are readable without the key)."""
    q: queue.SimpleQueue[int] = queue.SimpleQueue()
    sub = session.declare_subscriber(
        keys.ack(run_id, vehicle), lambda s: q.put(msgpack.unpackb(s.payload.to_bytes())["w"])
    )
    try:
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:
            assert run.proc.poll() is None, run.stderr()
            try:
                if q.get(timeout=0.05) >= w:
                    return
            except queue.Empty:
                continue
        raise TimeoutError(f"vehicle {vehicle} never acked window {w}")
    finally:
        sub.undeclare()


def _reference(overrides: list[str]) -> dict[str, dict[str, np.ndarray]]:
    sc = load(ROOT / "scenarios" / "case2.toml", overrides)
    return {n: r.traj for n, r in run_formation(sc, "fosmo").vehicles.items()}


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(") ", 1)[-1][0] != "Z"


def _gone_within(pids: list[int], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.02)
    return False


# --- intruders -----------------------------------------------------------------------------


Sample = tuple[str, bytes, bytes | None]  # key, payload, attachment


def _garbage(run_id: str, n: int, captured: list[Sample]) -> Iterator[Sample]:
    """Bad input for every key of the run, then the captured authentic messages again."""
    rng = np.random.default_rng(66)
    every = [keys.clock(run_id), keys.control(run_id)]
    for i in range(n):
        every += [keys.path_param(run_id, i), keys.ack(run_id, i), keys.telemetry(run_id, i),
                  keys.events(run_id, i), keys.status(run_id, i)]  # fmt: skip
    good_s = wire.encode(wire.PathParam(0, 10**6, 1.0, 1e3))  # well formed, not from the leader
    pos = wire.encode_position((0.0, 0.0, 0.0))
    pack = msgpack.packb
    payloads = [
        rng.bytes(40),
        good_s[:-3],  # truncated msgpack
        pack({"v": 2, "k": "s", "src": 0, "seq": 1, "t": 0.5, "s": 1.0}),  # wrong schema version
        pack({"v": 1, "k": "s", "src": "0", "seq": 1.5, "t": "x", "s": [1]}),  # wrong types
        pack({"v": 1, "k": "s", "src": 0, "seq": 1, "t": 0.5, "s": float("nan")}),
        pack({"v": 1, "k": "s", "src": 0, "seq": 1, "t": float("inf"), "s": 1.0}),
        pack({"v": 1, "k": "s", "src": 7, "seq": 1, "t": 0.5, "s": 1.0}),  # wrong sender id
        wire.encode_runtime(wire.Control("stop", "forged")),
        wire.encode_runtime(wire.Grant(10**6, 0, 10, (0,) * n)),
        good_s,
    ]
    for key in every:
        for p in payloads:
            yield key, p, None
            yield key, p, pos  # a position, but no tag
            yield key, p, rng.bytes(auth.HEAD_BYTES) + pos  # a random tag
        bulk = key.endswith(("/telemetry", "/events"))
        yield (
            key,
            b"\x00" * ((wire.MAX_RUNTIME_BYTES if bulk else wire.MAX_COMMAND_BYTES) + 1),
            None,
        )  # too large
    yield from captured  # replays of authentic messages, verbatim


@pytest.mark.timeout(240)
def test_intruders_cannot_join_and_change_nothing(runs: list[Run], tmp_path: Path) -> None:
    run = Run(tmp_path, "attacked", [])
    runs.append(run)
    info = run.running()
    locator = info["router"]
    assert locator.startswith("tcp/127.0.0.1:")
    vehicle = _pid(info, "f1")
    env = _environ(vehicle)
    secret = (env["SHOAL_ZENOH_PASSWORD"], env[auth.KEY_ENV])
    for p in info["processes"]:  # never on a command line (ps shows those to every user)
        cmdline = Path(f"/proc/{p['pid']}/cmdline").read_bytes().decode(errors="replace")
        assert not any(x in cmdline for x in secret), p["name"]
    for f in Path(tempfile.gettempdir()).glob("shoal-*/credentials"):  # read by the router, then gone
        assert secret[0] not in f.read_text(), f
    with pytest.raises(zenoh.ZError):
        _session(locator, None).close()
    with pytest.raises(zenoh.ZError):
        _session(locator, {**env, "SHOAL_ZENOH_PASSWORD": env["SHOAL_ZENOH_PASSWORD"] + "x"}).close()

    run_id = info["run_id"]
    captured: list[Sample] = []
    per_key: collections.Counter[str] = collections.Counter()
    granted = threading.Event()  # a grant on record: every vehicle hears the clock, so each sees a replay

    def capture(s: zenoh.Sample) -> None:
        key = str(s.key_expr)
        if per_key[key] < 20:
            per_key[key] += 1
            att = s.attachment
            captured.append((key, s.payload.to_bytes(), None if att is None else att.to_bytes()))
        if key == keys.clock(run_id):
            granted.set()

    with _session(locator, env) as intruder:  # holds the credentials, not the message key
        sub = intruder.declare_subscriber(f"{keys.root(run_id)}/**", capture)
        assert granted.wait(WAIT_S), "no grant seen"
        _await_window(intruder, run_id, 0, 5, run)
        sub.undeclare()
        pubs: dict[str, zenoh.Publisher] = {}
        sent = 0
        for key, payload, att in _garbage(run_id, 3, list(captured)):
            if key not in pubs:
                pubs[key] = intruder.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
            if att is None:
                pubs[key].put(payload)
            else:
                pubs[key].put(payload, attachment=att)
            sent += 1
        _await_window(intruder, run_id, 0, 40, run)  # everything above has long arrived
    assert run.wait() == 0, run.stderr()
    for f in (x for x in run.out.rglob("*") if x.is_file()):  # nothing of the run keeps a secret
        data = f.read_bytes()
        assert not any(x.encode() in data for x in secret) and bytes.fromhex(secret[1]) not in data, f
    m = run.metrics()
    assert m["errors"] == []
    ref = _reference(run.overrides)
    for name, traj in ref.items():
        got = run.trajectory(name)
        for k, arr in traj.items():
            assert got[k].tobytes() == arr.tobytes(), (name, k)
    rej = m["rejected"]
    assert set(rej) == {"coordinator", "recorder", "leader", "f1", "f2"}
    for who in ("leader", "f1", "f2", "recorder"):  # each saw garbage on its own subscriptions
        assert rej[who].get("unauthenticated", 0) > 0 and rej[who].get("oversized", 0) > 0, (who, rej)
        assert rej[who].get("replayed", 0) > 0, (who, rej)
    assert rej["coordinator"].get("unauthenticated", 0) > 0
    assert sum(rej["recorder"].values()) == sent  # it hears every key: it refused every message
    kept = read_log(run.out / "run.mcap").rejected()  # on record, but cut short: a flood cannot fill the disk
    assert len(kept) == sent and max(size for _, _, size, _, _ in kept) > wire.MAX_RUNTIME_BYTES
    assert all(len(head) <= wire.REJECTED_KEEP_BYTES for _, _, _, head, _ in kept)


@pytest.mark.timeout(240)
def test_a_flood_is_counted_not_kept_and_changes_nothing(runs: list[Run], tmp_path: Path) -> None:
    """30 000 forgeries as fast as the intruder can publish them, on the leader's coordination key
    (every vehicle hears it), on the clock (every vehicle) and on an ack key (the coordinator): every
    process refuses and counts each one, the recorder keeps only its rate's worth per key on record
    (``channel.flood``), and the run ends as it would have, bit for bit."""
    run = Run(tmp_path, "flooded", [], ("--clock", "realtime", "--speed", "2"))  # 6 s: the flood lands
    runs.append(run)
    info = run.running()
    run_id = info["run_id"]
    env = _environ(_pid(info, "f1"))
    rng = np.random.default_rng(5)
    flood = {keys.path_param(run_id, 0): 20_000, keys.clock(run_id): 5_000, keys.ack(run_id, 1): 5_000}
    pos = wire.encode_position((0.0, 0.0, 0.0))
    with _session(info["router"], env) as intruder:
        _await_window(intruder, run_id, 0, 5, run)
        t0 = time.perf_counter()
        for key, n in flood.items():
            pub = intruder.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
            for _ in range(n):
                pub.put(rng.bytes(40), attachment=rng.bytes(auth.HEAD_BYTES) + pos)
        rate = sum(flood.values()) / (time.perf_counter() - t0)
        _await_window(intruder, run_id, 0, 100, run)  # the flood has long arrived
        print(f"flood: {sum(flood.values())} messages at {rate:.0f} per second")
    assert run.wait() == 0, run.stderr()
    m = run.metrics()
    assert m["errors"] == []
    for name, traj in _reference(run.overrides).items():
        got = run.trajectory(name)
        for k, arr in traj.items():
            assert got[k].tobytes() == arr.tobytes(), (name, k)
    rej, s_key, clock = m["rejected"], keys.path_param(run_id, 0), keys.clock(run_id)
    for who in ("leader", "f1", "f2"):  # each hears the leader's key and the clock
        assert rej[who]["unauthenticated"] == flood[s_key] + flood[clock], (who, rej[who], rate)
    assert rej["coordinator"]["unauthenticated"] == flood[keys.ack(run_id, 1)]
    assert rej["recorder"]["unauthenticated"] == sum(flood.values())  # kept on record or only counted
    log = read_log(run.out / "run.mcap")
    kept = [key for key, *_ in log.rejected()]
    wall = json.loads((run.out / "run.json").read_text())["wall_s"]
    for key, n in flood.items():
        assert kept.count(key) <= flood_gate_bound(wall), (key, kept.count(key))
        assert kept.count(key) + log.throttled()[key]["unauthenticated"] == n
    assert (run.out / "run.mcap").stat().st_size < 12 * 2**20  # about 9 MB without a flood


def flood_gate_bound(wall_s: float) -> float:
    """The most refused samples a key can keep on record over a run of ``wall_s`` (with margin)."""
    from channel.flood import RECORD_BURST, RECORD_RATE

    return RECORD_BURST + RECORD_RATE * (wall_s + 30.0)


# --- crashed processes ---------------------------------------------------------------------


def _kill_at_window(run: Run, name: str, w: int) -> tuple[dict[str, Any], float]:
    info = run.running()
    pid = _pid(info, name)
    with _session(info["router"], _environ(pid)) as s:
        _await_window(s, info["run_id"], 0, w, run)
    t_kill = time.time()
    os.kill(pid, signal.SIGKILL)
    return info, t_kill


def test_a_killed_follower_is_noticed_within_1_s_and_the_others_finish(
    runs: list[Run], tmp_path: Path
) -> None:
    run = Run(tmp_path, "lost_f2", [], figures=True)  # the analysis of a span without f2, figures too
    runs.append(run)
    _, t_kill = _kill_at_window(run, "f2", 30)
    assert run.wait() == 1, run.stderr()  # the run completes; the loss is an error of the run
    assert "vehicle f2 lost" in run.stderr() and "the others go on" in run.stderr()
    m = run.metrics()
    (loss,) = m["vehicle_loss"]["lost"]
    assert loss["vehicle"] == "f2" and 2.9 <= loss["t_s"] < DURATION
    noticed = loss["detected_at"] - t_kill
    print(f"f2 killed → lost in {noticed:.3f} s")
    assert 0 <= noticed < 1.0, loss  # measured 0.035, 0.044, 0.098, 0.176 s: 5x the slowest
    assert any("f2 lost" in e for e in m["errors"])
    assert m["vehicle_loss"]["analysed_span"]["vehicles"] == ["leader", "f1"]
    ref = _reference(run.overrides)
    for name in ("leader", "f1"):  # followers use only the leader's s: f2's death changes nothing
        got = run.trajectory(name)
        assert got["t"][-1] == ref[name]["t"][-1] == DURATION - 0.01
        assert all(got[k].tobytes() == ref[name][k].tobytes() for k in ref[name]), name
    f2 = run.trajectory("f2")  # everything up to its last completed window
    rows = len(f2["t"])
    assert rows == -(-round(loss["t_s"] * 1000) // 10)  # rows every 10 steps, up to the lost window
    assert all(f2[k].tobytes() == ref["f2"][k][:rows].tobytes() for k in ref["f2"])
    assert read_log(run.out / "run.mcap").telemetry(2)["t"].size >= rows


def test_a_hung_follower_is_lost_when_its_heartbeat_stops(runs: list[Run], tmp_path: Path) -> None:
    """SIGSTOP: the process is there but silent; its sealed heartbeat stops, and after the 2 s
    deadline it is lost (long before the 10 s lease would have the router drop it)."""
    run = Run(tmp_path, "hung_f1", [])
    runs.append(run)
    info = run.running()
    pid = _pid(info, "f1")
    with _session(info["router"], _environ(pid)) as s:
        _await_window(s, info["run_id"], 0, 20, run)
    t_stop = time.time()
    os.kill(pid, signal.SIGSTOP)
    assert run.wait() == 1, run.stderr()
    assert time.time() - t_stop < 20.0  # the coordinator killed it: nothing waits for it at the end
    (loss,) = run.metrics()["vehicle_loss"]["lost"]
    assert loss["vehicle"] == "f1" and "no authenticated heartbeat" in loss["reason"]
    noticed = loss["detected_at"] - t_stop
    print(f"f1 stopped → lost in {noticed:.3f} s")
    # the deadline is 2 s: 8 s is 4x that (and below the 10 s lease and the 60 s hang timeout, the
    # other ways it could be lost)
    assert 1.5 < noticed < 8.0, loss
    assert not _alive(pid)


def test_a_vehicle_that_does_not_ack_in_time_is_lost_as_hung(runs: list[Run], tmp_path: Path) -> None:
    """A main loop that answers no more (its Zenoh threads renewing the lease) is only seen by
    its missing ack. Here every window takes ~15 ms of computing (5 s of latency: 5000 steps per
    window) against a 2 ms ``--hang-timeout``; an ack that comes after the timeout is too late, so
    every vehicle counts as hung and is killed."""
    run = Run(
        tmp_path, "slow", ["channel.model='acoustic'", "channel.latency_s=5.0"], ("--hang-timeout", "0.002")
    )
    runs.append(run)
    info = run.running()
    assert run.wait() == 1
    err = run.stderr()
    assert "every vehicle was lost" in err and "no ack 0.002 s after its grant: hung" in err, err
    assert _gone_within([int(p["pid"]) for p in info["processes"]], 5.0)


def test_with_abort_a_killed_follower_stops_the_run(runs: list[Run], tmp_path: Path) -> None:
    run = Run(tmp_path, "abort", ["run.on_vehicle_loss='abort'"])
    runs.append(run)
    info, _ = _kill_at_window(run, "f1", 20)
    assert run.wait() == 1
    assert "vehicle f1 lost" in run.stderr() and "'abort' stops the run" in run.stderr()
    assert _gone_within([int(p["pid"]) for p in info["processes"]], 5.0)
    assert json.loads((run.out / "run.json").read_text())["status"] == "failed"
    log = read_log(run.out / "run.mcap")
    assert log.telemetry(0)["t"].size >= 200  # window 20 = 2 s at 100 Hz, recorded and readable


def test_a_killed_leader_leaves_the_followers_extrapolating(runs: list[Run], tmp_path: Path) -> None:
    run = Run(tmp_path, "lost_leader", [])
    runs.append(run)
    _kill_at_window(run, "leader", 30)
    assert run.wait() == 1, run.stderr()
    loss = run.metrics()["vehicle_loss"]
    (lost,) = loss["lost"]
    assert lost["vehicle"] == "leader"
    for f in ("f1", "f2"):
        traj = run.trajectory(f)
        assert traj["t"][-1] == DURATION - 0.01  # they ran to the end
        after = traj["t"] >= lost["t_s"] + 0.2
        assert np.all(np.diff(traj["aoi"][after]) > 0)  # nothing arrives any more: the age only grows
        assert loss["leader_aoi_at_end_s"][f] == pytest.approx(DURATION - 0.01 - lost["t_s"], abs=0.15)
        # ŝ_l = s_m + (u_l / ρ(s_m)) (t − t_m) from the last message (t_m, s_m) = (t − aoi, ŝ_l − rate·aoi):
        # a straight line in t with the nominal rate at s_m ("hold" would keep ŝ_l at s_m)
        t, s_hat, aoi = traj["t"][after], traj["s_hat_l"][after], traj["aoi"][after]
        rate = np.diff(s_hat) / np.diff(t)
        assert np.ptp(rate) < 1e-9 * rate.mean()
        s_m = s_hat - rate.mean() * aoi
        assert np.ptp(s_m) < 1e-9 * abs(s_m.mean())  # the same last message throughout
        sc = load(ROOT / "scenarios" / "case2.toml", run.overrides)
        u_l, rho = sc.vehicles[0].speed, sc.path.build().geometry(float(s_m[0])).rho  # before the switch
        assert rate.mean() == pytest.approx(u_l / rho, rel=1e-9)
    assert loss["analysed_span"]["until_s"] < lost["t_s"]


def test_a_killed_recorder_ends_the_run_with_a_readable_log(runs: list[Run], tmp_path: Path) -> None:
    run = Run(tmp_path, "lost_recorder", [])
    runs.append(run)
    info, _ = _kill_at_window(run, "recorder", 20)
    assert run.wait() == 1
    err = run.stderr()
    assert "the recorder" in err and "run log up to then" in err and "Traceback" not in err, err
    assert _gone_within([int(p["pid"]) for p in info["processes"]], 5.0)
    log = read_log(run.out / "run.mcap")
    assert not log.complete and log.telemetry(0)["t"].size >= 100  # up to its last flush (a grant)


def test_a_diverging_vehicle_stops_alone_exactly_as_in_process(runs: list[Run], tmp_path: Path) -> None:
    run = Run(tmp_path, "diverged", ["vehicles.2.initial_velocity=[1000.0, 0.0, 0.0, 0.0, 0.0]"])
    runs.append(run)
    assert run.wait() == 1, run.stderr()
    (loss,) = run.metrics()["vehicle_loss"]["lost"]
    assert loss["vehicle"] == "f2" and "diverged" in loss["reason"]
    assert (
        "shoal vehicle 2: stopped: vehicle f2 (fosmo): diverged"
        in (run.out / "logs" / "run-f2.log").read_text()
    )
    ref = run_formation(load(ROOT / "scenarios" / "case2.toml", run.overrides), "fosmo")
    assert [x.as_dict()["t_s"] for x in ref.lost] == [loss["t_s"]]
    for name, r in ref.vehicles.items():  # f2 cut at the same window, the others untouched
        got = run.trajectory(name)
        assert all(got[k].tobytes() == r.traj[k].tobytes() for k in r.traj), name


# --- concurrency ---------------------------------------------------------------------------


@pytest.mark.parametrize("router", ["embedded", "shared"])
def test_two_runs_at_once_do_not_meet(runs: list[Run], tmp_path: Path, router: str) -> None:
    """Each with its own router, or both on one external router (``--connect``), where anything
    of one run that reached the other would be refused under the other's key and counted."""
    shared = None
    if router == "shared":
        shared = zenoh.open(local_config("router", listen=["tcp/127.0.0.1:0"], adminspace=True))
    try:
        args = () if shared is None else ("--connect", listen_locators(shared)[0])
        _two_runs(runs, tmp_path, args)
    finally:
        if shared is not None:
            shared.close()


def _two_runs(runs: list[Run], tmp_path: Path, args: tuple[str, ...]) -> None:
    paced = (*args, "--clock", "realtime", "--speed", "2")  # 6 s each: both still run while they are read
    a, b = Run(tmp_path, "a", [], paced), Run(tmp_path, "b", [], paced)
    runs += [a, b]
    ia = a.running()
    key_a = _environ(_pid(ia, "f1"))[auth.KEY_ENV]
    ib = b.running()
    assert ia["run_id"] != ib["run_id"] and (args or ia["router"] != ib["router"])
    assert key_a != _environ(_pid(ib, "f1"))[auth.KEY_ENV]
    assert a.wait() == 0, a.stderr()
    assert b.wait() == 0, b.stderr()
    for name in ("leader", "f1", "f2"):  # the same scenario and seed: the same trajectories
        ta, tb = a.trajectory(name), b.trajectory(name)
        assert all(ta[k].tobytes() == tb[k].tobytes() for k in ta), name
    for r in (a, b):
        m = r.metrics()
        assert m["errors"] == [] and all(not v for v in m["rejected"].values()), m["rejected"]
