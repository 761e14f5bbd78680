"""The sealed heartbeat of channel/heartbeat.py, and how the lockstep loop acts on a silent member.

Without Zenoh: the watch is driven with explicit receipt times (a fake clock), the beat over the
in-memory bus, the recorder's log with samples handed to it, and the loop over the in-memory bus
with members that say who went silent. Over real processes: tests/process/test_presence.py.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from channel import auth, heartbeat, keys, wire
from channel.heartbeat import BODY, Beat, Timing, Watch
from channel.transport import MemoryTransport
from coordinator.engines.clock import Lockstep, lockstep_windows
from coordinator.engines.inprocess import Hosted
from coordinator.engines.lockstep import RECORDER, ControlPlane, LockstepOutcome, Supervision
from coordinator.engines.results import RunFailed
from coordinator.recording.recorder import Recorder
from coordinator.recording.runlog import LogWriter, read_log
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import Scenario, load
from coordinator.scenario.vehicles import vehicle_setups
from vehicle.service import EXIT_OK, VehicleService

KEY = auth.new_key()
RUN = "heartbeat-test"
COORD = keys.heartbeat(RUN, "coordinator")
TIMING = Timing(period=0.25, deadline=2.0)


def _sealed(signer: auth.Signer, key: str = COORD) -> tuple[str, bytes, bytes]:
    return key, BODY, signer.seal(key, BODY)


# --- the watch, on a fake clock ------------------------------------------------------------


def test_the_deadline_runs_from_the_last_authentic_heartbeat_and_only_once_one_came() -> None:
    watch, signer = Watch(KEY, TIMING), auth.Signer(KEY)
    assert watch.silent(1e6) == [] and not watch.heard(COORD)  # never heard: no deadline runs
    assert watch.hear(*_sealed(signer), at=10.0)
    assert watch.silent(12.0) == []  # exactly the deadline: still there
    assert watch.silent(12.001) == [COORD]
    assert watch.hear(*_sealed(signer), at=12.5)  # a late one revives it
    assert watch.silent(14.4) == [] and watch.silent(14.6) == [COORD]
    assert watch.rejected() == {}


def test_forgeries_and_replays_keep_nobody_alive() -> None:
    watch, signer = Watch(KEY, TIMING), auth.Signer(KEY)
    first = _sealed(signer)
    assert watch.hear(*first, at=0.0)
    _, body, moved = _sealed(auth.Signer(KEY), keys.heartbeat(RUN, "auv", 1))  # a vehicle's
    forged = [
        (COORD, BODY, None),  # no tag
        (COORD, BODY, b"\x00" * auth.HEAD_BYTES),  # a made-up tag
        _sealed(auth.Signer(auth.new_key())),  # sealed under another run's key
        (COORD, body, moved),  # a vehicle's heartbeat, put on the coordinator's key
        first,  # the authentic one again
        (COORD, b"\x00" * (heartbeat.MAX_BYTES + 1), None),  # too large
    ]
    for t, (key, payload, att) in enumerate(forged, start=1):
        assert not watch.hear(key, payload, att, at=float(t))
    assert watch.silent(2.001) == [COORD]  # nothing after t = 0 counted
    assert watch.rejected() == {auth.UNAUTHENTICATED: 4, auth.REPLAYED: 1, auth.OVERSIZED: 1}


def test_each_sender_has_its_own_deadline() -> None:
    watch, signer = Watch(KEY, TIMING), auth.Signer(KEY)
    rec, auv = keys.heartbeat(RUN, "recorder"), keys.heartbeat(RUN, "auv", 0)
    assert watch.hear(*_sealed(signer, rec), at=0.0)
    assert watch.hear(*_sealed(signer, auv), at=1.0)
    assert watch.silent(2.5) == [rec]
    assert sorted(watch.silent(3.5)) == sorted([rec, auv])


def test_the_reason_names_the_deadline() -> None:
    assert TIMING.silence() == "no authenticated heartbeat for 2 s"
    assert Timing(deadline=0.5).silence("the coordinator") == (
        "no authenticated heartbeat from the coordinator for 0.5 s"
    )


# --- the beat, over the in-memory bus ------------------------------------------------------


def test_a_beat_publishes_sealed_fresh_heartbeats_until_stopped() -> None:
    bus = MemoryTransport()
    watch = Watch(KEY, TIMING)
    watch.listen(bus, keys.heartbeat(RUN, "*"))
    counters: list[int] = []
    five = threading.Event()

    def count(key: str, payload: bytes, att: bytes | None) -> None:
        assert att is not None and payload == BODY
        counters.append(int.from_bytes(att[auth.TAG_BYTES : auth.HEAD_BYTES], "big"))
        if len(counters) >= 5:
            five.set()

    bus.subscribe(COORD, count)
    beat = Beat(bus, COORD, KEY, Timing(period=0.001))
    try:
        deadline = time.monotonic() + 10.0
        while not five.wait(0.01) and time.monotonic() < deadline:
            bus.drain()  # the beat's thread only queues: deliveries run here
        assert five.is_set()
    finally:
        beat.stop()
    bus.drain()
    assert not beat.alive()  # joined: no thread left behind
    n = len(counters)
    assert counters == list(range(1, n + 1)) and beat.sent == n  # one counter, never reused
    assert watch.heard(COORD) and watch.rejected() == {}
    beat.stop()  # idempotent


# --- the run log ---------------------------------------------------------------------------


def test_the_log_keeps_the_others_heartbeats_and_every_refusal_but_not_the_recorders_own(
    tmp_path: Path,
) -> None:
    own = keys.heartbeat(RUN, "recorder")
    header = {"run_id": RUN, "scenario_toml": "", "fields": ["t"], "vehicles": ["leader"], "rate": 1000,
              "versions": {"shoal": "test"}}  # fmt: skip
    path = tmp_path / "run.mcap"
    with path.open("xb") as f:
        rec = Recorder(LogWriter(f, header), RUN, KEY)
        mine, theirs = auth.Signer(KEY), auth.Signer(KEY)
        first = _sealed(mine, own)
        samples = [first, _sealed(theirs), _sealed(theirs), first, (COORD, BODY, None)]
        for key, payload, att in samples:  # its own looped back, the coordinator's twice, then forgeries
            rec.handle(("d", time.time_ns(), key, payload, att))
        rec.log.finish("stop")
    log = read_log(path)
    assert log.counts == {COORD: 2}  # what the others said; readers look for other keys
    refused = sorted((k, r) for k, r, *_ in log.rejected())
    assert refused == [(COORD, auth.UNAUTHENTICATED), (own, auth.REPLAYED)]
    assert log.telemetry(0)["t"].size == 0 and log.windows(0).size == 0


# --- the lockstep loop and a silent member -------------------------------------------------


@pytest.fixture(scope="module")
def sc() -> Scenario:
    return load(resolve_scenario_path("case2"), ["run.duration=1"])


class Freezes(VehicleService):
    """Stops answering at window ``at`` and keeps its token, as a stopped process behind a twin
    token would: only its missing heartbeat tells."""

    at = 3
    frozen = False

    def on_command(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        msg = wire.decode_runtime(payload)
        if isinstance(msg, wire.Grant) and msg.w >= self.at:
            self.frozen = True
            return
        super().on_command(key, payload, attachment)


class Heartbeats(Hosted):
    """Hosted members that report a frozen vehicle, or the recorder, as silent."""

    recorder_silent = False

    def silent(self) -> dict[int, str]:
        out = {i: TIMING.silence() for i, s in enumerate(self.services) if getattr(s, "frozen", False)}
        return out | ({RECORDER: TIMING.silence()} if self.recorder_silent else {})


def _run(
    sc: Scenario, members_type: type[Heartbeats], policy: Supervision
) -> tuple[LockstepOutcome, list[VehicleService]]:
    bus = MemoryTransport()
    plane = ControlPlane(bus, RUN, KEY)
    services = [
        (Freezes if s.index == 1 else VehicleService)(s.runtime(), s.index, RUN, bus, KEY)
        for s in vehicle_setups(sc, "ndo")
    ]
    for s in services:
        s.open()
    try:
        out = plane.run(sc, Lockstep(), members_type(services), policy)
        plane.stop("done")
        return out, services
    finally:
        plane.close()


def test_a_silent_vehicle_is_lost_with_the_heartbeat_as_the_reason(sc: Scenario) -> None:
    out, services = _run(sc, Heartbeats, Supervision("continue", hang_timeout=300.0))
    (loss,) = out.lost
    assert (loss.index, loss.window, loss.reason) == (1, Freezes.at, "no authenticated heartbeat for 2 s")
    assert loss.t_s == lockstep_windows(sc)[Freezes.at][0] / sc.run.rate
    assert services[0].exit == services[2].exit == EXIT_OK  # the others flew on to the end


def test_a_silent_recorder_ends_the_run(sc: Scenario) -> None:
    class RecorderSilent(Heartbeats):
        recorder_silent = True

    with pytest.raises(RunFailed, match=r"the recorder died at t = 0.000 s \(no authenticated heartbeat"):
        _run(sc, RecorderSilent, Supervision("continue"))
