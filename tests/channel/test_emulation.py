"""DESIGN.md §6: the receive-side channel layer in simulated time (ideal model), and the transport."""

from __future__ import annotations

import pytest

from channel import keys
from channel.emulation import ChannelSpec, Inbox
from channel.transport import MemoryTransport, key_matches
from channel.wire import PathParam, encode

RATE = 1000


def test_ideal_channel_delivers_one_step_after_sending() -> None:
    box = Inbox(1, RATE, ChannelSpec(), prior={0: 0.0})
    box.on_payload(encode(PathParam(0, 0, 0.1, 5.0)))  # sent at step 100
    box.advance(100)
    assert box.latest[0].seq == -1  # still the prior
    box.advance(101)
    assert box.latest[0] == (0, 0.1, 5.0)
    assert box.stats.delivered == 1


def test_newest_sequence_number_wins_over_late_arrivals() -> None:
    box = Inbox(1, RATE, ChannelSpec(), prior={0: 0.0})
    box.on_payload(encode(PathParam(0, 5, 0.5, 2.0)))
    box.on_payload(encode(PathParam(0, 4, 0.4, 1.0)))  # older, received later
    box.on_payload(encode(PathParam(0, 5, 0.5, 2.0)))  # a duplicate
    box.advance(1000)
    assert box.latest[0].seq == 5 and box.latest[0].s == 2.0
    assert box.stats.delivered == 2 and box.stats.superseded == 1


def test_invalid_payloads_are_counted_and_dropped() -> None:
    box = Inbox(1, RATE, ChannelSpec(), prior={0: 0.0})
    box.on_payload(b"\x00garbage")
    box.advance(10)
    assert box.stats.invalid == 1 and box.latest[0].seq == -1 and box.stats.last_error


def test_own_messages_are_ignored() -> None:
    box = Inbox(1, RATE, ChannelSpec(), prior={})
    box.on_payload(encode(PathParam(1, 0, 0.0, 1.0)))
    box.advance(5)
    assert 1 not in box.latest and box.stats.received == 0


@pytest.mark.parametrize(("mode", "expected"), [("extrapolate", 5.0 + 0.2 * 0.3), ("hold", 5.0)])
def test_estimate_extrapolates_with_the_nominal_rate_or_holds(mode: str, expected: float) -> None:
    box = Inbox(1, RATE, ChannelSpec(estimate=mode), prior={0: 0.0})  # type: ignore[arg-type]
    box.on_payload(encode(PathParam(0, 0, 1.0, 5.0)))
    box.advance(1001)
    s_hat, age = box.estimate(0, 1.3, lambda s: 0.2)
    assert s_hat == pytest.approx(expected) and age == pytest.approx(0.3)


def test_period_must_be_whole_steps() -> None:
    assert ChannelSpec(comm_period=0.1).period_steps(1000) == 100
    with pytest.raises(ValueError, match="whole number of steps"):
        ChannelSpec(comm_period=0.00015).period_steps(1000)
    with pytest.raises(ValueError, match="only 'ideal'"):
        ChannelSpec(model="acoustic")  # type: ignore[arg-type]


def test_memory_transport_delivers_to_matching_subscribers_in_order() -> None:
    bus = MemoryTransport()
    got: list[tuple[str, str, bytes]] = []
    bus.subscribe(keys.all_path_params("r1"), lambda k, p: got.append(("a", k, p)))
    bus.subscribe("shoal/r1/**", lambda k, p: got.append(("b", k, p)))
    bus.subscribe(keys.all_path_params("r2"), lambda k, p: got.append(("c", k, p)))
    bus.publish(keys.path_param("r1", 2), b"x")
    assert got == [("a", "shoal/r1/auv/2/s", b"x"), ("b", "shoal/r1/auv/2/s", b"x")]
    bus.close()
    with pytest.raises(RuntimeError):
        bus.publish("shoal/r1/auv/0/s", b"y")


@pytest.mark.parametrize(
    ("expr", "key", "ok"),
    [
        ("shoal/r/auv/*/s", "shoal/r/auv/3/s", True),
        ("shoal/r/auv/*/s", "shoal/r/auv/3/ack", False),
        ("shoal/r/**", "shoal/r/auv/3/s", True),
        ("shoal/r/**", "shoal/q/auv/3/s", False),
        ("shoal/r/clock", "shoal/r/clock/x", False),
    ],
)
def test_key_matching(expr: str, key: str, ok: bool) -> None:
    assert key_matches(expr, key) is ok


def test_run_id_must_be_one_chunk() -> None:
    with pytest.raises(ValueError, match="run_id"):
        keys.path_param("a/b", 0)


def test_every_decision_is_an_event_in_order() -> None:
    from channel.emulation import DELIVERED, SUPERSEDED

    box = Inbox(1, RATE, ChannelSpec(), prior={0: 0.0})
    box.on_payload(encode(PathParam(0, 0, 0.0, 1.0)))
    box.on_payload(encode(PathParam(0, 1, 0.1, 2.0)))
    box.on_payload(encode(PathParam(0, 0, 0.0, 1.0)))  # duplicate of seq 0
    box.advance(200)
    events = box.drain_events()
    assert [(e.seq, e.step, e.outcome) for e in events] == [
        (0, 200, DELIVERED),
        (0, 200, SUPERSEDED),
        (1, 200, DELIVERED),
    ]
    assert box.drain_events() == []
