"""The recorder process and its run log (docs/design.md §3, §8; coordinator/recording/runlog.py).

Over a real in-process Zenoh router on ``tcp/127.0.0.1:0`` (docs/zenoh.md §14), with the recorder as a
separate OS process:

* it records exactly what was published (byte-equal telemetry, counts per key, attachments,
  invalid payloads too) and exits 0 with a complete log on ``Control("stop")``; what is not
  sealed with the run's key, or replayed, or too large, is kept apart with its reason;
* after kill -9 the log is readable up to the last flush: every window flushed before the kill;
* it exits by itself with status 3 within 2 s when the coordinator's token disappears;
* SIGTERM in the middle of a stream leaves a complete log;
* it takes its credentials from the environment, and never overwrites a log.

Every test kills the recorders it started by PID in a finaliser and checks none is left.

Without Zenoh: the reader survives a file cut anywhere; a grant flushes the file; a corrupt log is
refused; ``export_csv`` round-trips every float exactly.
"""

from __future__ import annotations

import csv
import json
import os
import queue
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from polling import log_now, until

from channel import auth, keys, wire
from channel.zconfig import is_matched, listen_locators, local_config, reliable_publisher
from coordinator.recording.export import export_csv
from coordinator.recording.recorder import Recorder
from coordinator.recording.runlog import LogNotReady, LogWriter, RunLog, read_log
from vehicle.fields import FORMATION_FIELDS

ROOT = Path(__file__).resolve().parents[2]
FIELDS = list(FORMATION_FIELDS)
VEHICLES = ["leader", "f1", "f2"]
RATE = 1000  # steps per second
STEPS = 100  # steps per window (0.1 s: the ideal channel's comm period)
ROWS = 10  # telemetry rows per window (100 Hz)
DEADLINE_S = 15.0  # generous bound for "eventually"; never a sleep
KEY = auth.new_key()  # the message key of every synthetic run here

# --- synthetic run -------------------------------------------------------------------------


def _rows(rng: np.random.Generator, w: int, i: int, n: int = ROWS, nf: int = len(FIELDS)) -> np.ndarray:
    """Rows of awkward float64 values: wide exponents, -0.0, subnormals, nan, inf, 1/3."""
    a = rng.standard_normal((n, nf)) * 10.0 ** rng.integers(-300, 300, (n, nf))
    a[:, 0] = (w * STEPS + np.arange(n) * (STEPS // n)) / RATE  # t
    a[0, 1:8] = [-0.0, 5e-324, 2.2250738585072014e-308, np.nan, np.inf, -np.inf, 1 / 3]
    a[-1, 1] = i + 0.1
    return a


@dataclass
class Synth:
    """What a test published, per key, in order."""

    run_id: str
    sent: dict[str, list[bytes]] = field(default_factory=dict)
    attachments: dict[str, list[bytes | None]] = field(default_factory=dict)
    rows: dict[int, list[np.ndarray]] = field(default_factory=dict)  # vehicle -> one array per window
    tmax: dict[int, tuple[float, float, float]] = field(default_factory=dict)
    s: dict[int, list[wire.PathParam]] = field(default_factory=dict)

    def add(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        self.sent.setdefault(key, []).append(payload)
        self.attachments.setdefault(key, []).append(attachment)

    def window(self, w: int, rng: np.random.Generator) -> list[tuple[str, bytes, bytes | None]]:
        """The messages of window w, in publishing order: grant, then per vehicle s and telemetry."""
        k0, k1 = w * STEPS, (w + 1) * STEPS
        out: list[tuple[str, bytes, bytes | None]] = [
            (keys.clock(self.run_id), wire.encode_runtime(wire.Grant(w, k0, k1, (w, w, w))), None)
        ]
        for i in range(len(VEHICLES)):
            m = wire.PathParam(i, w, k0 / RATE, float(rng.standard_normal()))
            att = struct.pack("<3d", *rng.standard_normal(3))
            out.append((keys.path_param(self.run_id, i), wire.encode(m), att))
            self.s.setdefault(i, []).append(m)
            rows = _rows(rng, w, i)
            tmax = (float(w + 1), float(w + 2) + 0.5, float(i) + 1e-3 * w)
            tel = wire.Telemetry(i, w, k0, k1, len(FIELDS), rows.astype("<f8").tobytes(), tmax)
            out.append((keys.telemetry(self.run_id, i), wire.encode_runtime(tel), None))
            self.rows.setdefault(i, []).append(rows)
            self.tmax[i] = tmax
        for key, payload, attachment in out:
            self.add(key, payload, attachment)
        return out


def _sim_ns(run_id: str, key: str, payload: bytes, log_time: int) -> int:
    """The publish time the run log promises (coordinator/recording/runlog.py), computed independently."""
    try:
        if key.endswith("/s"):
            return round(wire.decode(payload).t * 1e9)
        if key == keys.clock(run_id) or key.endswith("/telemetry"):
            m = wire.decode_runtime(payload)
            assert isinstance(m, wire.Grant | wire.Telemetry)
            return m.k0 * 10**9 // RATE
    except wire.WireError:
        pass
    assert log_time > 10**18
    return log_time


def _header(run_id: str) -> dict[str, Any]:
    return {
        "run_id": run_id, "scenario_toml": '[run]\nduration = 2.0\nname = "synthetic ✓"\n', "fields": FIELDS,
        "vehicles": VEHICLES, "rate": RATE, "versions": {"shoal": "test", "numpy": np.__version__},
    }  # fmt: skip


def _expected_rows(synth: Synth, i: int, n_windows: int | None = None) -> np.ndarray:
    return np.concatenate(synth.rows[i][:n_windows], axis=0)


def _assert_telemetry_equal(got: dict[str, np.ndarray], want: np.ndarray) -> None:
    assert len(got[FIELDS[0]]) == len(want)
    for j, f in enumerate(FIELDS):
        assert got[f].dtype == np.float64
        assert got[f].tobytes() == np.ascontiguousarray(want[:, j]).tobytes(), f


# --- Zenoh fixtures --------------------------------------------------------------------------


@pytest.fixture
def router() -> Iterator[tuple[zenoh.Session, str]]:
    """An in-process router on an OS-assigned loopback port (docs/zenoh.md §14), always closed."""
    s = zenoh.open(local_config("router", listen=["tcp/127.0.0.1:0"], adminspace=True, lease_ms=None))
    try:
        yield s, listen_locators(s)[0]
    finally:
        s.close()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(") ", 1)[-1][0] != "Z"
    except FileNotFoundError:
        return False


def _my_recorders() -> list[int]:
    """PIDs of live recorder processes whose parent is this test process."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text().rsplit(") ", 1)[-1].split()
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        if stat[0] != "Z" and int(stat[1]) == os.getpid() and b"coordinator.recording.recorder" in cmd:
            found.append(int(d.name))
    return found


@pytest.fixture
def children() -> Iterator[list[subprocess.Popen[bytes]]]:
    """Processes a test starts; the finaliser kills leftovers by PID and checks none is left."""
    procs: list[subprocess.Popen[bytes]] = []
    yield procs
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=10)
    assert [p.pid for p in procs if _alive(p.pid)] == []
    assert _my_recorders() == []


@dataclass
class Rec:
    proc: subprocess.Popen[bytes]
    out: Path
    stdout: Path
    header: dict[str, Any]

    def output(self) -> str:
        return self.stdout.read_text(errors="replace")


def _start(
    children: list[subprocess.Popen[bytes]],
    locator: str,
    run_id: str,
    tmp: Path,
    env: dict[str, str] | None = None,
    out: Path | None = None,
) -> Rec:
    header = _header(run_id)
    hpath = tmp / "run.header.json"
    hpath.write_text(json.dumps(header, indent=2), encoding="utf-8")
    out, stdout = out or tmp / "run.mcap", tmp / "recorder.log"
    cmd = [sys.executable, "-m", "coordinator.recording.recorder", "--connect", locator, "--run-id", run_id,
           "--out", str(out), "--header", str(hpath)]  # fmt: skip
    full_env = {k: v for k, v in os.environ.items() if not k.startswith("SHOAL_ZENOH_")}
    full_env[auth.KEY_ENV] = KEY.hex()
    full_env.update(env or {})
    with stdout.open("wb") as f:
        p = subprocess.Popen(
            cmd, cwd=ROOT, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=full_env
        )
    children.append(p)
    return Rec(p, out, stdout, header)


def _wait_token(session: zenoh.Session, key: str, rec: Rec, timeout: float = DEADLINE_S) -> None:
    """Wait for liveliness token ``key`` (history included) with a deadline; no sleeps."""
    q: queue.SimpleQueue[tuple[str, bool]] = queue.SimpleQueue()
    sub = session.liveliness().declare_subscriber(
        key, lambda s: q.put((str(s.key_expr), s.kind == zenoh.SampleKind.PUT)), history=True
    )
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if rec.proc.poll() is not None:
                pytest.fail(
                    f"recorder exited with {rec.proc.returncode} before it was ready:\n{rec.output()}"
                )
            try:
                k, put = q.get(timeout=0.05)
            except queue.Empty:
                continue
            if k == key and put:
                return
        pytest.fail(f"no token {key} after {timeout} s:\n{rec.output()}")
    finally:
        sub.undeclare()


class Publishers:
    """One declared publisher per key (BLOCK congestion control), created on first use; every
    message sealed with ``KEY`` (``attachment`` travels as the extra bytes), unless ``raw``."""

    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self.pubs: dict[str, zenoh.Publisher] = {}
        self.signer = auth.Signer(KEY)

    def put(self, key: str, payload: bytes, attachment: bytes | None = None, raw: bool = False) -> None:
        pub = self.pubs.get(key)
        if pub is None:
            pub = self.pubs[key] = reliable_publisher(self.session, key, bulk=key.endswith("/telemetry"))
            deadline = time.monotonic() + DEADLINE_S
            while not is_matched(pub):  # the recorder's subscriber reached the router
                assert time.monotonic() < deadline, f"no subscriber for {key}"
                time.sleep(0.001)
        if not raw:
            attachment = self.signer.seal(key, payload, attachment or b"")
        if attachment is None:
            pub.put(payload)
        else:
            pub.put(payload, attachment=attachment)

    def close(self) -> None:
        for pub in self.pubs.values():
            pub.undeclare()


def _wait_exit(rec: Rec, timeout: float = DEADLINE_S) -> int:
    try:
        return rec.proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"recorder still running after {timeout} s:\n{rec.output()}")


# --- over Zenoh ----------------------------------------------------------------------------


@pytest.mark.zenoh
@pytest.mark.timeout(60)
def test_records_exactly_what_was_published(
    router: tuple[zenoh.Session, str], children: list[subprocess.Popen[bytes]], tmp_path: Path
) -> None:
    session, locator = router
    run_id = "rec" + os.urandom(4).hex()
    coordinator = session.liveliness().declare_token(keys.alive(run_id, "coordinator"))
    rec = _start(children, locator, run_id, tmp_path)
    _wait_token(session, keys.alive(run_id, "recorder"), rec)
    pubs, synth, rng = Publishers(session), Synth(run_id), np.random.default_rng(7)
    n_windows = 20
    try:
        for w in range(n_windows):
            for key, payload, att in synth.window(w, rng):
                pubs.put(key, payload, att)
            if w == 5:  # a resent window: the reader keeps the first copy
                key = keys.telemetry(run_id, 1)
                pubs.put(key, synth.sent[key][-1])
                synth.add(key, synth.sent[key][-1])
        extra = [  # not valid, or not decoded by the recorder: still recorded as received
            (keys.path_param(run_id, 0), b"\xc1 not msgpack"),
            (keys.telemetry(run_id, 2), b"garbage"),
            (f"{keys.root(run_id)}/auv/1/events", b"\x93\x01\x02\x03"),
            (keys.status(run_id, 2), wire.encode_runtime(wire.Control("abort", "not for the recorder"))),
            (keys.control(run_id), b"\xa4junk"),
        ]
        for key, payload in extra:
            pubs.put(key, payload)
            synth.add(key, payload)
        s_key, s_payload = keys.path_param(run_id, 2), synth.sent[keys.path_param(run_id, 2)][-1]
        forged = [  # not sealed with the run's key, or sealed but replayed: kept apart, never data
            (s_key, s_payload, None, auth.UNAUTHENTICATED),
            (s_key, s_payload, b"\x00" * (auth.HEAD_BYTES + 24), auth.UNAUTHENTICATED),
            (
                keys.clock(run_id),
                wire.encode_runtime(wire.Grant(99, 0, 1, (0, 0, 0))),
                None,
                auth.UNAUTHENTICATED,
            ),
            (s_key, s_payload, auth.Signer(KEY).seal(s_key, s_payload), auth.REPLAYED),  # counter 1 again
            (keys.telemetry(run_id, 0), b"\x00" * (wire.MAX_RUNTIME_BYTES + 1), None, auth.OVERSIZED),
        ]
        for key, payload, att, _ in forged:
            pubs.put(key, payload, att, raw=True)
        stop = wire.encode_runtime(wire.Control("stop", "run complete"))
        pubs.put(keys.control(run_id), stop)
        synth.add(keys.control(run_id), stop)
        assert _wait_exit(rec) == 0, rec.output()
    finally:
        pubs.close()
        coordinator.undeclare()

    log = read_log(rec.out)
    assert log.complete
    assert log.end is not None and log.end["reason"] == "stop" and log.end["why"] == "run complete"
    assert log.header == rec.header
    assert log.counts == {k: len(v) for k, v in synth.sent.items()}
    for key, payloads in synth.sent.items():
        assert log.messages(key) == payloads, key
        assert [e.sequence for e in log.entries(key)] == list(range(len(payloads)))
        got = [a[auth.HEAD_BYTES :] if a is not None else None for a in log.attachments(key)]
        assert got == [a or b"" for a in synth.attachments[key]], key
    for i in range(len(VEHICLES)):
        tel = log.telemetry(i)
        _assert_telemetry_equal(tel, _expected_rows(synth, i))
        assert tel["tau_abs_max"].tolist() == list(synth.tmax[i])
        assert log.windows(i).tolist() == list(range(n_windows))
        pp = log.path_params(i)
        assert pp["seq"].tolist() == [m.seq for m in synth.s[i]]
        assert pp["t"].tobytes() == np.array([m.t for m in synth.s[i]]).tobytes()
        assert pp["s"].tobytes() == np.array([m.s for m in synth.s[i]]).tobytes()
    # publish_time is the simulated time where the payload carries one, else the (wall) log time
    for key in synth.sent:
        for e in log.entries(key):
            assert e.publish_time == _sim_ns(run_id, key, e.data, e.log_time), (key, e.sequence)
    assert [e.publish_time for e in log.entries(keys.clock(run_id))] == [
        w * STEPS * 10**9 // RATE for w in range(n_windows)
    ]
    wall = time.time_ns()
    assert all(wall - 120 * 10**9 < e.log_time <= wall for k in synth.sent for e in log.entries(k))
    assert sorted((k, r) for k, r, *_ in log.rejected()) == sorted((k, r) for k, _, _, r in forged)
    oversized = next(x for x in log.rejected() if x[1] == auth.OVERSIZED)
    assert oversized[2] == wire.MAX_RUNTIME_BYTES + 1 and len(oversized[3]) == wire.REJECTED_KEEP_BYTES
    assert log.rejected_counts() == {"unauthenticated": 3, "replayed": 1, "oversized": 1}
    tokens = {(k, up) for _, k, up in log.liveliness}
    assert (keys.alive(run_id, "coordinator"), True) in tokens
    assert (keys.alive(run_id, "recorder"), True) in tokens
    assert "ready" in rec.output()


@pytest.mark.zenoh
@pytest.mark.timeout(60)
def test_kill_9_keeps_every_flushed_window(
    router: tuple[zenoh.Session, str], children: list[subprocess.Popen[bytes]], tmp_path: Path
) -> None:
    session, locator = router
    run_id = "kill" + os.urandom(4).hex()
    coordinator = session.liveliness().declare_token(keys.alive(run_id, "coordinator"))
    rec = _start(children, locator, run_id, tmp_path)
    _wait_token(session, keys.alive(run_id, "recorder"), rec)
    pubs, synth, rng = Publishers(session), Synth(run_id), np.random.default_rng(11)
    flushed, more = 10, 5
    try:
        for w in range(flushed):
            for key, payload, att in synth.window(w, rng):
                pubs.put(key, payload, att)

        # evidence of a flush: the file, read while the recorder runs, holds every window so far
        def all_flushed() -> RunLog | None:
            now = log_now(rec.out)
            ok = now is not None and all(len(now.windows(i)) == flushed for i in range(len(VEHICLES)))
            return now if ok else None

        def seen() -> str:
            now = log_now(rec.out)
            return f"windows not flushed: {None if now is None else [now.windows(i) for i in range(3)]}"

        live = until(all_flushed, DEADLINE_S, seen)
        assert not live.complete
        for w in range(flushed, flushed + more):  # in flight when the kill comes
            for key, payload, att in synth.window(w, rng):
                pubs.put(key, payload, att)
        rec.proc.send_signal(signal.SIGKILL)
        assert rec.proc.wait(timeout=DEADLINE_S) == -signal.SIGKILL
        t_killed = time.monotonic()
        log = read_log(rec.out)
        t_read = time.monotonic() - t_killed
    finally:
        pubs.close()
        coordinator.undeclare()

    assert not log.complete and log.end is None
    assert log.header == rec.header
    for i in range(len(VEHICLES)):
        got = log.windows(i).tolist()
        assert got == list(range(len(got))) and len(got) >= flushed  # a prefix holding every flushed window
        _assert_telemetry_equal(log.telemetry(i), _expected_rows(synth, i, len(got)))
        assert log.telemetry(i)["tau_abs_max"].tolist() == list(_tmax(synth, i, len(got)))
    for key, payloads in synth.sent.items():
        got_msgs = log.messages(key)
        assert got_msgs == payloads[: len(got_msgs)], key
        assert len(got_msgs) >= flushed, key
    print(f"kill -9 → log read in {t_read * 1e3:.1f} ms; {log.valid_bytes} bytes; windows {len(got)}")


def _wait_flushed(rec: Rec, synth: Synth) -> None:
    """Wait (deadline, no fixed sleep) until the live log holds everything published so far."""
    want = {k: len(v) for k, v in synth.sent.items()}

    def counts() -> dict[str, int] | None:
        now = log_now(rec.out)
        return None if now is None else now.counts

    until(
        lambda: True if counts() == want else None, DEADLINE_S, lambda: f"not flushed: {counts()} != {want}"
    )


def _tmax(synth: Synth, i: int, n_windows: int) -> tuple[float, float, float]:
    w = n_windows - 1
    return (float(w + 1), float(w + 2) + 0.5, float(i) + 1e-3 * w)


@pytest.mark.zenoh
@pytest.mark.timeout(60)
def test_exits_3_within_2_s_when_the_coordinator_token_goes(
    router: tuple[zenoh.Session, str], children: list[subprocess.Popen[bytes]], tmp_path: Path
) -> None:
    session, locator = router
    run_id = "lost" + os.urandom(4).hex()
    coordinator = session.liveliness().declare_token(keys.alive(run_id, "coordinator"))
    rec = _start(children, locator, run_id, tmp_path)
    _wait_token(session, keys.alive(run_id, "recorder"), rec)
    pubs, synth, rng = Publishers(session), Synth(run_id), np.random.default_rng(3)
    try:
        for w in range(3):
            for key, payload, att in synth.window(w, rng):
                pubs.put(key, payload, att)
        _wait_flushed(rec, synth)
    finally:
        pubs.close()
    t0 = time.monotonic()
    coordinator.undeclare()
    code = _wait_exit(rec, timeout=5.0)
    elapsed = time.monotonic() - t0
    assert code == 3, rec.output()
    assert elapsed < 2.0, f"took {elapsed:.2f} s"  # measured 0.32, 0.32, 0.48, 0.49 s: 4x the slowest
    log = read_log(rec.out)
    assert log.complete and log.end is not None and log.end["reason"] == "coordinator-lost"
    assert log.counts == {k: len(v) for k, v in synth.sent.items()}
    assert (keys.alive(run_id, "coordinator"), False) in {(k, up) for _, k, up in log.liveliness}
    print(f"coordinator token gone → recorder exited 3 in {elapsed * 1e3:.0f} ms")


@pytest.mark.zenoh
@pytest.mark.timeout(60)
def test_sigterm_while_recording_leaves_a_complete_log(
    router: tuple[zenoh.Session, str], children: list[subprocess.Popen[bytes]], tmp_path: Path
) -> None:
    """SIGTERM lands while the recorder writes: the log is complete and a prefix of what was sent."""
    session, locator = router
    run_id = "term" + os.urandom(4).hex()
    coordinator = session.liveliness().declare_token(keys.alive(run_id, "coordinator"))
    rec = _start(children, locator, run_id, tmp_path)
    _wait_token(session, keys.alive(run_id, "recorder"), rec)
    pubs, synth, rng = Publishers(session), Synth(run_id), np.random.default_rng(13)
    try:
        for w in range(60):
            for key, payload, att in synth.window(w, rng):
                pubs.put(key, payload, att)
            if w == 20:
                rec.proc.send_signal(signal.SIGTERM)
        assert _wait_exit(rec) == 0, rec.output()
    finally:
        pubs.close()
        coordinator.undeclare()
    log = read_log(rec.out)
    assert log.complete and log.end is not None and log.end["reason"] == "signal", rec.output()
    for key, payloads in synth.sent.items():
        got = log.messages(key)
        assert got == payloads[: len(got)], key


@pytest.mark.zenoh
@pytest.mark.timeout(60)
def test_credentials_come_from_the_environment(
    children: list[subprocess.Popen[bytes]], tmp_path: Path
) -> None:
    creds = tmp_path / "credentials.txt"
    creds.write_text("rec:recpw\n", encoding="utf-8")
    cfg = local_config("router", listen=["tcp/127.0.0.1:0"], adminspace=True, lease_ms=None,
                       user="router", password="routerpw", dictionary_file=str(creds))  # fmt: skip
    good = {"SHOAL_ZENOH_USER": "rec", "SHOAL_ZENOH_PASSWORD": "recpw"}
    dirs = {name: tmp_path / name for name in ("bad", "good", "again")}
    for d in dirs.values():
        d.mkdir()
    with zenoh.open(cfg) as session:
        locator = listen_locators(session)[0]
        run_id = "auth" + os.urandom(4).hex()
        coordinator = session.liveliness().declare_token(keys.alive(run_id, "coordinator"))
        bad = _start(children, locator, run_id, dirs["bad"], {**good, "SHOAL_ZENOH_PASSWORD": "wrong"})
        assert _wait_exit(bad) == 1, bad.output()
        assert not bad.out.exists()  # no session, no file
        rec = _start(children, locator, run_id, dirs["good"], good)
        _wait_token(session, keys.alive(run_id, "recorder"), rec)
        assert "recpw" not in " ".join(map(str, rec.proc.args))  # type: ignore[arg-type]
        rec.proc.send_signal(signal.SIGTERM)  # SIGTERM: finish the file, exit 0
        assert _wait_exit(rec) == 0, rec.output()
        before = rec.out.read_bytes()
        again = _start(children, locator, run_id, dirs["again"], good, out=rec.out)
        assert _wait_exit(again) == 1 and "exists" in again.output()  # a run log is never overwritten
        assert rec.out.read_bytes() == before
        coordinator.undeclare()
    log = read_log(rec.out)
    assert log.complete and log.end is not None and log.end["reason"] == "signal", rec.output()


# --- without Zenoh -------------------------------------------------------------------------


def _write_log(path: Path, n_windows: int, rng: np.random.Generator, finish: bool = True) -> Synth:
    """A log written by the recorder's writer directly, as if these windows had been received."""
    synth = Synth("unit" + os.urandom(3).hex())
    with path.open("xb") as f:
        log = LogWriter(f, _header(synth.run_id))
        t = time.time_ns()
        for w in range(n_windows):
            for key, payload, att in synth.window(w, rng):
                t += 1000
                log.message(key, payload, t, att)
            log.flush()
        log.liveliness(keys.alive(synth.run_id, "coordinator"), False, t + 1)
        if finish:
            log.finish("stop", "unit test")
    return synth


def test_reader_survives_a_torn_tail(tmp_path: Path) -> None:
    full_path = tmp_path / "full.mcap"
    synth = _write_log(full_path, 3, np.random.default_rng(1), finish=False)
    data = full_path.read_bytes()
    full = read_log(full_path)
    assert not full.complete and full.valid_bytes == len(data)
    header_end = data.index(b"header.json") + 400  # past the header metadata and attachments
    cut_path = tmp_path / "cut.mcap"
    previous = -1
    bounds, pos = [], 8  # every record boundary, and the bytes either side of it
    while pos < len(data) - 8:
        bounds.append(pos)
        pos += 9 + int.from_bytes(data[pos + 1 : pos + 9], "little")
    near = {b + d for b in bounds for d in (-1, 0, 1, 9, 10)}
    cuts = sorted(c for c in near | set(range(header_end, len(data), 53)) if header_end <= c <= len(data))
    for cut in cuts:
        cut_path.write_bytes(data[:cut])
        log = read_log(cut_path)
        assert not log.complete and log.header == full.header
        assert log.valid_bytes <= cut
        total = sum(log.counts.values())
        assert total >= previous
        previous = total
        for key in log.key_exprs():
            got = log.messages(key)
            assert got == synth.sent[key][: len(got)]
        for i in range(len(VEHICLES)):
            n = len(log.windows(i))
            if n:
                _assert_telemetry_equal(log.telemetry(i), _expected_rows(synth, i, n))
    assert previous == sum(len(v) for v in synth.sent.values())
    cut_path.write_bytes(data[:20])
    with pytest.raises(LogNotReady, match="no header yet"):  # cut before its header: a young log
        read_log(cut_path)


def test_a_grant_flushes_the_file(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with path.open("xb") as f:
        run_id = "flush1"
        rec = Recorder(LogWriter(f, _header(run_id)), run_id, KEY)
        signer = auth.Signer(KEY)

        def sample(key: str, payload: bytes) -> tuple[str, int, str, bytes, bytes]:
            return ("d", time.time_ns(), key, payload, signer.seal(key, payload))

        size0 = path.stat().st_size
        tel = wire.Telemetry(
            0, 0, 0, STEPS, len(FIELDS), _rows(np.random.default_rng(0), 0, 0).tobytes(), (1.0, 2.0, 3.0)
        )
        rec.handle(sample(keys.telemetry(run_id, 0), wire.encode_runtime(tel)))
        assert path.stat().st_size == size0  # still in the file's buffer
        grant = wire.encode_runtime(wire.Grant(1, STEPS, 2 * STEPS, (0,)))
        rec.handle(sample(keys.clock(run_id), grant))
        assert path.stat().st_size > size0
        assert read_log(path).windows(0).tolist() == [0]
        forged_stop = wire.encode_runtime(wire.Control("stop", "forged"))
        rec.handle(("d", time.time_ns(), keys.control(run_id), forged_stop, None))
        assert rec.stop is None  # an unauthenticated command is not obeyed
        rec.handle(sample(keys.control(run_id), wire.encode_runtime(wire.Control("abort", "x"))))
        assert rec.stop == ("abort", "x")
        rec.handle(("l", time.time_ns(), keys.alive(run_id, "coordinator"), False, None))
        assert rec.coordinator_lost


def test_a_corrupt_or_missing_log_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    synth = _write_log(path, 2, np.random.default_rng(2))
    assert read_log(path).complete
    data = bytearray(path.read_bytes())
    payload = synth.sent[keys.telemetry(synth.run_id, 1)][0]
    at = bytes(data).index(payload) + len(payload) // 2
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="corrupt"):
        read_log(path)
    with pytest.raises(ValueError, match="no run log"):
        export_csv(tmp_path / "nowhere")
    (tmp_path / "other.mcap").write_bytes(b"PK\x03\x04 not an mcap file")
    with pytest.raises(ValueError, match="not an MCAP"):
        export_csv(tmp_path, "other.mcap")


def test_export_csv_round_trips_every_float(tmp_path: Path) -> None:
    synth = _write_log(tmp_path / "run.mcap", 4, np.random.default_rng(5))
    paths = export_csv(tmp_path)
    assert paths == [tmp_path / "export" / f"{n}.csv" for n in VEHICLES]
    for i, p in enumerate(paths):
        with p.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
        assert rows[0] == FIELDS
        back = np.array([[float(x) for x in r] for r in rows[1:]], dtype=np.float64)
        want = _expected_rows(synth, i)
        assert back.shape == want.shape
        assert back.tobytes() == want.tobytes()  # bit for bit, nan, inf, -0.0 and subnormals included
    assert not list((tmp_path / "export").glob("*.tmp"))


def test_export_of_a_crashed_log(tmp_path: Path) -> None:
    synth = _write_log(tmp_path / "run.mcap", 2, np.random.default_rng(6), finish=False)
    data = (tmp_path / "run.mcap").read_bytes()
    (tmp_path / "run.mcap").write_bytes(data[:-7])  # kill -9 in the middle of the last record
    assert not read_log(tmp_path / "run.mcap").complete
    for i, p in enumerate(export_csv(tmp_path)):
        with p.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
        back = np.array([[float(x) for x in r] for r in rows[1:]], dtype=np.float64)
        assert back.tobytes() == _expected_rows(synth, i).tobytes()


def test_a_missing_telemetry_window_is_an_error_not_a_silent_gap(tmp_path: Path) -> None:
    """``readback.read_back``: a vehicle whose log lacks an acked window ends there, and says so."""
    from coordinator.engines.clock import lockstep_windows
    from coordinator.engines.lockstep import LockstepOutcome
    from coordinator.engines.readback import read_back
    from coordinator.scenario.spec import load

    sc = load(ROOT / "scenarios" / "case2.toml", ["run.duration=0.5"])
    windows = lockstep_windows(sc)
    run_id, every = "gap" + os.urandom(3).hex(), sc.run.rate // sc.run.record_rate
    path = tmp_path / "run.mcap"
    with path.open("xb") as f:
        log = LogWriter(f, {**_header(run_id), "vehicles": [v.name for v in sc.vehicles]})
        for i in range(3):
            for w, (k0, k1) in enumerate(windows):
                if (i, w) == (1, 2):
                    continue  # lost on the way to the recorder
                rows = np.full((-(-k1 // every) - -(-k0 // every), len(FIELDS)), float(w))
                tel = wire.Telemetry(i, w, k0, k1, len(FIELDS), rows.tobytes(), (0.0, 0.0, 0.0))
                log.message(keys.telemetry(run_id, i), wire.encode_runtime(tel), time.time_ns())
        log.finish("stop")
    last = {i: wire.Ack(i, len(windows) - 1, 0) for i in range(3)}
    res = read_back(sc, "fosmo", read_log(path), LockstepOutcome(last, (), 0.0, 0.0), {})
    assert res.errors == ("vehicle f1: the log lacks its telemetry from window 2 on, which it acked; "
                          "its trajectory ends there",)  # fmt: skip
    assert (
        len(res.vehicles["f1"].traj["t"])
        < len(res.vehicles["f2"].traj["t"])
        == round(0.5 * sc.run.record_rate)
    )
