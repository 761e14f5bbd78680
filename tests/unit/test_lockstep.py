"""The lockstep loop's supervision over the in-memory bus, without Zenoh: loss, continue, abort, hang.

The vehicles are the real ``VehicleService`` on a ``MemoryTransport``; a misbehaving one is a
subclass that stops answering, leaves, reports a failure or raises at a chosen window. The same loop
drives the distributed engine (tests/process/test_faults.py checks these cases over Zenoh).
"""

from __future__ import annotations

import time

import pytest

from channel import auth, keys, wire
from channel.transport import MemoryTransport
from coordinator.engines.clock import Lockstep, lockstep_windows
from coordinator.engines.inprocess import Hosted
from coordinator.engines.lockstep import ControlPlane, LockstepOutcome, Supervision
from coordinator.engines.results import RunFailed
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import Scenario, load
from coordinator.scenario.vehicles import vehicle_setups
from vehicle.service import EXIT_ABORTED, EXIT_FAILED, EXIT_OK, VehicleService

KEY = auth.new_key()
RUN = "lockstep-test"


@pytest.fixture(scope="module")
def sc() -> Scenario:
    return load(resolve_scenario_path("case2"), ["run.duration=1"])


class Hangs(VehicleService):
    """Answers no grant from window ``at`` on, but stays on the bus (its token stays)."""

    at = 3

    def on_command(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        msg = wire.decode_runtime(payload)
        if isinstance(msg, wire.Grant) and msg.w >= self.at:
            return
        super().on_command(key, payload, attachment)


class Leaves(VehicleService):
    """Undeclares everything (its token goes) when granted window ``at``."""

    at = 3

    def on_command(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        msg = wire.decode_runtime(payload)
        if isinstance(msg, wire.Grant) and msg.w == self.at:
            self.close()
            return
        super().on_command(key, payload, attachment)


class Fails(VehicleService):
    """Reports a failure on its status key instead of simulating window ``at``, then leaves."""

    at = 3

    def on_command(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        msg = wire.decode_runtime(payload)
        if isinstance(msg, wire.Grant) and msg.w == self.at:
            self._out.put(
                keys.status(self.run_id, self.index), wire.encode_runtime(wire.Control("abort", "boom"))
            )
            self.close()
            return
        super().on_command(key, payload, attachment)


class Raises(VehicleService):
    """Raises inside its handling of grant ``at`` (a bug in its window, say)."""

    at = 3

    def on_command(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        msg = wire.decode_runtime(payload)
        if isinstance(msg, wire.Grant) and msg.w == self.at:
            raise ValueError("no such thing")
        super().on_command(key, payload, attachment)


def _run(
    sc: Scenario, odd: dict[int, type[VehicleService]], policy: Supervision
) -> tuple[LockstepOutcome, list[VehicleService]]:
    bus = MemoryTransport()
    plane = ControlPlane(bus, RUN, KEY)
    services = [
        odd.get(s.index, VehicleService)(s.runtime(), s.index, RUN, bus, KEY)
        for s in vehicle_setups(sc, "ndo")
    ]
    for s in services:
        s.open()
    try:
        out = plane.run(sc, Lockstep(), Hosted(services), policy)
        plane.stop("done")
        return out, services
    finally:
        plane.close()


def test_every_vehicle_acks_every_window_and_stops_on_command(sc: Scenario) -> None:
    out, services = _run(sc, {}, Supervision())
    n_windows = len(lockstep_windows(sc))
    assert out.lost == ()
    assert {i: a.w for i, a in out.acks.items()} == {0: n_windows - 1, 1: n_windows - 1, 2: n_windows - 1}
    assert all(a.sent == services[a.src].rt.sent > 0 for a in out.acks.values())
    assert [s.exit for s in services] == [EXIT_OK] * 3


def test_a_hung_vehicle_is_lost_after_the_hang_timeout_and_the_others_go_on(sc: Scenario) -> None:
    t0 = time.monotonic()
    out, services = _run(sc, {2: Hangs}, Supervision("continue", hang_timeout=0.3))
    (loss,) = out.lost
    assert (loss.index, loss.window) == (2, Hangs.at)
    assert "hung" in loss.reason
    k0 = lockstep_windows(sc)[Hangs.at][0]
    assert loss.t_s == k0 / sc.run.rate
    assert out.acks[2].w == Hangs.at - 1  # its frontier stays at its last ack
    assert out.acks[0].w == out.acks[1].w == len(lockstep_windows(sc)) - 1
    assert time.monotonic() - t0 >= 0.3  # it waited the hang timeout, no less
    assert services[2].exit is None and services[0].exit == EXIT_OK


def test_a_vehicle_whose_token_goes_is_lost_at_once(sc: Scenario) -> None:
    out, _ = _run(sc, {1: Leaves}, Supervision("continue", hang_timeout=30.0))
    (loss,) = out.lost
    assert (loss.index, loss.window, loss.reason) == (1, Leaves.at, "its liveliness token went")


def test_a_failure_report_names_its_reason(sc: Scenario) -> None:
    out, _ = _run(sc, {0: Fails}, Supervision("continue", hang_timeout=30.0))
    (loss,) = out.lost
    assert (loss.index, loss.window, loss.reason) == (0, Fails.at, "boom")


def test_a_vehicle_whose_handler_raises_is_lost_with_the_exception_and_the_others_go_on(sc: Scenario) -> None:
    out, services = _run(sc, {1: Raises}, Supervision("continue", hang_timeout=30.0))
    (loss,) = out.lost
    assert (loss.index, loss.window, loss.reason) == (1, Raises.at, "raised ValueError: no such thing")
    assert services[1].exit == EXIT_FAILED and isinstance(services[1].error, ValueError)
    assert services[0].exit == services[2].exit == EXIT_OK


def test_abort_ends_the_run_at_the_first_loss(sc: Scenario) -> None:
    with pytest.raises(
        RunFailed, match=r"vehicle f1 lost at t = .*its liveliness token went.*'abort' stops the run"
    ):
        _run(sc, {1: Leaves}, Supervision("abort"))


def test_losing_every_vehicle_fails_the_run(sc: Scenario) -> None:
    with pytest.raises(RunFailed, match="every vehicle was lost"):
        _run(sc, {0: Leaves, 1: Leaves, 2: Leaves}, Supervision("continue"))


def test_a_vehicle_ends_when_the_coordinator_goes_or_says_abort(sc: Scenario) -> None:
    bus = MemoryTransport()
    plane = ControlPlane(bus, RUN, KEY)
    a, b = (VehicleService(s.runtime(), s.index, RUN, bus, KEY) for s in vehicle_setups(sc, "ndo")[:2])
    a.open()
    b.open()
    plane.abort("test")
    assert (a.exit, b.exit) == (EXIT_ABORTED, EXIT_ABORTED)
    c = VehicleService(vehicle_setups(sc, "ndo")[2].runtime(), 2, RUN, bus, KEY)
    c.open()
    plane.close()  # its token goes
    bus.drain()
    assert c.exit == 3 and "coordinator" in c.why


def test_forged_and_replayed_commands_are_refused_and_counted(sc: Scenario) -> None:
    bus = MemoryTransport()
    plane = ControlPlane(bus, RUN, KEY)
    v = VehicleService(vehicle_setups(sc, "ndo")[1].runtime(), 1, RUN, bus, KEY)
    v.open()
    stop = wire.encode_runtime(wire.Control("stop", "forged"))
    bus.publish(keys.control(RUN), stop, auth.Signer(auth.new_key()).seal(keys.control(RUN), stop))
    bus.drain()
    assert v.exit is None and v.verifier.counts() == {auth.UNAUTHENTICATED: 1}
    grant = wire.encode_runtime(wire.Grant(0, 0, 1, (0, 0, 0)))
    sealed = auth.Signer(KEY).seal(keys.clock(RUN), grant)
    bus.publish(keys.clock(RUN), grant, sealed)
    bus.publish(keys.clock(RUN), grant, sealed)  # the same bytes again: a replay
    bus.drain()
    assert v.verifier.counts() == {auth.UNAUTHENTICATED: 1, auth.REPLAYED: 1}
    assert v.rt.k == 1  # the authentic grant was served once
    plane.close()


def test_a_vehicle_simulates_a_window_only_once_it_holds_the_whole_frontier(sc: Scenario) -> None:
    """docs/design.md §5: granted window 1 with frontier (2, 1, 0), vehicle 2 waits for two messages
    of vehicle 0 and one of vehicle 1, whatever order they come in, and acks as soon as the last one
    is there (the senders still short are kept per grant, ``VehicleService._holds``)."""
    bus = MemoryTransport()
    acks: list[int] = []
    bus.subscribe(keys.ack(RUN, 2), lambda _k, payload, _a: acks.append(wire.decode_runtime(payload).w))
    setup = vehicle_setups(sc, "ndo")[2]
    svc = VehicleService(setup.runtime(), 2, RUN, bus, KEY)
    (w0, w1), clock = lockstep_windows(sc)[:2], keys.clock(RUN)
    svc.on_command(clock, wire.encode_runtime(wire.Grant(0, *w0, (0, 0, 0))), b"")
    bus.drain()
    assert acks == [0]
    svc.on_command(clock, wire.encode_runtime(wire.Grant(1, *w1, (2, 1, 0))), b"")
    arrivals = [(1, 0), (0, 0), (0, 1)]  # (sender, seq): the last one completes the frontier
    for n, (src, seq) in enumerate(arrivals, start=1):
        bus.drain()
        assert acks == [0], f"simulated window 1 holding only {arrivals[: n - 1]}"
        payload = wire.encode(wire.PathParam(src, seq, 0.0, 0.0))
        svc.on_path_param(keys.path_param(RUN, src), payload, wire.encode_position((0.0, 0.0, 0.0)))
    bus.drain()
    assert acks == [0, 1]
