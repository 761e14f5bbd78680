"""docs/design.md §6: the receive-side channel layer in simulated time (ideal model), and the transport."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import pytest

from channel import keys
from channel.emulation import ChannelSpec, Inbox
from channel.transport import MemoryTransport, key_matches
from channel.wire import PathParam, encode

RATE = 1000
ORIGIN = (0.0, 0.0, 0.0)


def step(box: Inbox, k: int, position: tuple[float, float, float] = ORIGIN) -> None:
    """What an engine does at a window start k: decide what was sent before k, then deliver."""
    box.decide(k, position)
    box.advance(k)


def test_ideal_channel_delivers_one_step_after_sending() -> None:
    box = Inbox(1, RATE, ChannelSpec(), prior={0: 0.0})
    box.on_payload(encode(PathParam(0, 0, 0.1, 5.0)))  # sent at step 100
    step(box, 100)
    assert box.latest[0].seq == -1  # still the prior
    step(box, 101)
    assert box.latest[0] == (0, 0.1, 5.0)
    assert box.stats.delivered == 1


def test_newest_sequence_number_wins_over_late_arrivals() -> None:
    box = Inbox(1, RATE, ChannelSpec(), prior={0: 0.0})
    box.on_payload(encode(PathParam(0, 5, 0.5, 2.0)))
    box.on_payload(encode(PathParam(0, 4, 0.4, 1.0)))  # older, received later
    box.on_payload(encode(PathParam(0, 5, 0.5, 2.0)))  # a duplicate
    step(box, 1000)
    assert box.latest[0].seq == 5 and box.latest[0].s == 2.0
    assert box.stats.delivered == 2 and box.stats.superseded == 1


def test_invalid_payloads_are_counted_and_dropped() -> None:
    box = Inbox(1, RATE, ChannelSpec(), prior={0: 0.0})
    box.on_payload(b"\x00garbage")
    step(box, 10)
    assert box.stats.invalid == 1 and box.latest[0].seq == -1 and box.stats.last_error


def test_own_messages_are_ignored() -> None:
    box = Inbox(1, RATE, ChannelSpec(), prior={})
    box.on_payload(encode(PathParam(1, 0, 0.0, 1.0)))
    step(box, 5)
    assert 1 not in box.latest and box.stats.received == 0


def test_deliver_reports_each_newest_message_at_the_step_it_arrives() -> None:
    """``deliver(k0, k1)`` = ``advance`` at every arrival step: the (step, src, t, s) the vehicle
    holds from then on, in order of arrival (ideal channel: one step after sending)."""
    box = Inbox(2, RATE, ChannelSpec(), prior={0: 0.0, 1: 0.0})
    for m in (PathParam(0, 1, 0.01, 1.5), PathParam(1, 0, 0.005, 0.7), PathParam(0, 0, 0.0, 1.0)):
        box.on_payload(encode(m))
    box.decide(20, (0.0, 0.0, 0.0))
    assert box.deliver(0, 20) == [(1, 0, 0.0, 1.0), (6, 1, 0.005, 0.7), (11, 0, 0.01, 1.5)]
    assert box.stats.delivered == 3 and box.latest[0].seq == 1


def test_period_must_be_whole_steps() -> None:
    assert ChannelSpec(comm_period=0.1).period_steps(1000) == 100
    with pytest.raises(ValueError, match="whole number of steps"):
        ChannelSpec(comm_period=0.00015).period_steps(1000)
    with pytest.raises(ValueError, match="'ideal' or 'acoustic'"):
        ChannelSpec(model="optical")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="preset must be one of"):
        ChannelSpec(model="acoustic", preset="deep_v9")
    with pytest.raises(ValueError, match="drop_prob"):
        ChannelSpec(model="acoustic", drop_prob=1.5)


def test_memory_transport_delivers_to_matching_subscribers_in_order() -> None:
    bus = MemoryTransport()
    got: list[tuple[str, str, bytes]] = []
    bus.subscribe(keys.all_path_params("r1"), lambda k, p, a: got.append(("a", k, p)))
    bus.subscribe("shoal/r1/**", lambda k, p, a: got.append(("b", k, p)))
    bus.subscribe(keys.all_path_params("r2"), lambda k, p, a: got.append(("c", k, p)))
    bus.publish(keys.path_param("r1", 2), b"x")
    assert got == []  # queued: nothing runs inside publish
    bus.drain()
    assert got == [("a", "shoal/r1/auv/2/s", b"x"), ("b", "shoal/r1/auv/2/s", b"x")]
    bus.close()
    with pytest.raises(RuntimeError):
        bus.publish("shoal/r1/auv/0/s", b"y")


def test_memory_transport_routes_follow_subscriptions() -> None:
    """The subscribers of a key are cached once it is published: a later subscription must still
    receive it, and one undeclared (even by another subscriber's callback mid-delivery) must not."""
    bus = MemoryTransport()
    got: list[str] = []
    key = keys.path_param("r", 1)
    late: list[Any] = []
    first = bus.subscribe(key, lambda k, p, a: (got.append("first"), late and late[0].undeclare()))
    bus.publish(key, b"x")
    bus.drain()
    late.append(bus.subscribe(keys.all_path_params("r"), lambda k, p, a: got.append("second")))
    bus.publish(key, b"y")  # first's callback undeclares second before its turn
    bus.drain()
    assert got == ["first", "first"]
    bus.publish(key, b"y")
    bus.subscribe("shoal/r/**", lambda k, p, a: got.append("third"))
    bus.publish(key, b"z")
    bus.drain()
    assert got == ["first", "first", "first", "first", "third"]
    first.undeclare()
    bus.publish(key, b"z")
    bus.drain()
    assert got == ["first", "first", "first", "first", "third", "third"]


def test_memory_transport_delivers_what_subscribers_publish_after_what_was_queued_before() -> None:
    """A delivery never runs inside another: what a subscriber publishes joins the end of the
    queue, and the same ``drain`` delivers it (a nested ``drain`` returns at once)."""
    bus = MemoryTransport()
    got: list[bytes] = []

    def echo(k: str, p: bytes, a: bytes | None) -> None:
        got.append(p)
        if p in (b"1", b"2"):
            bus.publish("shoal/r/b", p + b"'")
            bus.drain()

    bus.subscribe("shoal/r/*", echo)
    bus.publish("shoal/r/a", b"1")
    bus.publish("shoal/r/a", b"2")
    bus.drain()
    assert got == [b"1", b"2", b"1'", b"2'"]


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
    from channel.events import Outcome

    box = Inbox(1, RATE, ChannelSpec(), prior={0: 0.0})
    box.on_payload(encode(PathParam(0, 0, 0.0, 1.0)))
    box.on_payload(encode(PathParam(0, 1, 0.1, 2.0)))
    box.on_payload(encode(PathParam(0, 0, 0.0, 1.0)))  # duplicate of seq 0
    step(box, 200)
    events = box.drain_events()
    assert [(e.seq, e.step, e.outcome) for e in events] == [
        (0, 200, Outcome.DELIVERED),
        (0, 200, Outcome.SUPERSEDED),
        (1, 200, Outcome.DELIVERED),
    ]
    assert box.drain_events() == []


ACOUSTIC = ChannelSpec(model="acoustic", preset="short_range_fast_v1", drop_prob=0.0)


def _send(box: Inbox, seq: int, t: float, pos: tuple[float, float, float], src: int = 0) -> None:
    from channel.wire import encode_position

    box.on_payload(encode(PathParam(src, seq, t, 1.0 + seq)), encode_position(pos))


def test_acoustic_delay_from_distance_and_serialization() -> None:
    from channel import links

    box = Inbox(1, RATE, ACOUSTIC, prior={0: 0.0})
    _send(box, 0, 1.0, (500.0, 0.0, 0.0))  # 500 m away from the receiver at the origin
    size = len(encode(PathParam(0, 0, 1.0, 1.0)))
    delay = 0.005 + (8 + size) * 8 / 4800 + 500 / 1500  # preamble, bits, flight (docs/channels.md §1)
    assert links.delay_s(ACOUSTIC.link_model(), 500.0, size, 0.0) == pytest.approx(delay)
    arrive = 1000 + int(-(-delay * RATE // 1))  # first step at or after the arrival
    box.decide(1001, ORIGIN)
    box.advance(arrive - 1)
    assert box.latest[0].seq == -1
    box.advance(arrive)
    assert box.latest[0].seq == 0
    (ev,) = box.drain_events()
    assert ev.step == arrive and ev.delay == pytest.approx(delay)


def test_acoustic_range_cutoff_outage_and_topology_drop_with_reasons() -> None:
    from channel.events import Outcome

    spec = ChannelSpec(
        model="acoustic",
        preset="short_range_fast_v1",
        drop_prob=0.0,
        outages=((2.0, 3.0),),
        topology=((2, 1),),
    )
    box = Inbox(1, RATE, spec, prior={0: 0.0, 2: 0.0})
    _send(box, 0, 1.0, (1500.0, 0.0, 0.0))  # beyond the 1000 m cut-off
    _send(box, 1, 2.5, (10.0, 0.0, 0.0))  # inside the outage
    _send(box, 0, 2.6, (10.0, 0.0, 0.0), src=2)  # vehicle 2 is heard, but in the outage too
    _send(box, 2, 4.0, (10.0, 0.0, 0.0))  # 0 -> 1 is not in the topology
    step(box, 5000)
    codes = [(e.src, e.seq, e.outcome) for e in box.drain_events()]
    assert codes == [
        (0, 0, Outcome.TOPOLOGY),
        (0, 1, Outcome.TOPOLOGY),
        (2, 0, Outcome.OUTAGE),
        (0, 2, Outcome.TOPOLOGY),
    ]
    box2 = Inbox(1, RATE, replace(spec, topology=()), prior={0: 0.0})
    _send(box2, 0, 1.0, (1500.0, 0.0, 0.0))
    _send(box2, 1, 2.5, (10.0, 0.0, 0.0))
    step(box2, 5000)
    assert [e.outcome for e in box2.drain_events()] == [Outcome.RANGE, Outcome.OUTAGE]
    assert box2.stats.dropped == 2


def test_per_link_streams_make_decisions_reproducible_and_independent() -> None:
    spec = ChannelSpec(model="acoustic", preset="short_range_fast_v1", drop_prob=0.3)

    def outcomes(dst: int, seed: int) -> list[int]:
        box = Inbox(dst, RATE, spec, prior={0: 0.0}, seed=seed)
        for i in range(200):
            _send(box, i, 0.1 * i, (100.0, 0.0, 0.0))
        step(box, 10**6)
        return [e.outcome for e in box.drain_events()]

    a = outcomes(1, 7)
    assert a == outcomes(1, 7)  # same seed, same link: the same realisation
    assert a != outcomes(2, 7) and a != outcomes(1, 8)  # another link or seed: another stream
    assert 0.2 < sum(o != 0 for o in a) / len(a) < 0.4  # about drop_prob of them lost


def test_decisions_wait_for_the_window_after_sending() -> None:
    box = Inbox(1, RATE, ChannelSpec(), prior={0: 0.0})
    box.on_payload(encode(PathParam(0, 0, 0.2, 3.0)))  # sent at step 200
    box.decide(200, ORIGIN)  # a window starting at 200 does not decide a message sent at 200
    box.advance(10**6)
    assert box.latest[0].seq == -1
    step(box, 201)
    assert box.latest[0].seq == 0


def test_acoustic_message_without_position_is_invalid() -> None:
    box = Inbox(1, RATE, ACOUSTIC, prior={0: 0.0})
    box.on_payload(encode(PathParam(0, 0, 0.0, 1.0)))
    assert box.stats.invalid == 1 and "position" in box.stats.last_error


def test_gilbert_elliott_overrides_give_bursts() -> None:
    from channel import links

    spec = ChannelSpec(model="acoustic", preset="short_range_fast_v1", p_good_to_bad=0.1, p_bad_to_good=0.25)
    loss = spec.link_model().loss
    assert isinstance(loss, links.GilbertElliott)
    assert links.mean_burst_length(spec.link_model()) == pytest.approx(4.0)  # 1 / p_bad_to_good
    with pytest.raises(ValueError, match="both or neither"):
        ChannelSpec(model="acoustic", p_good_to_bad=0.1)
    with pytest.raises(ValueError, match="choose one loss model"):
        ChannelSpec(model="acoustic", drop_prob=0.1, p_good_to_bad=0.1, p_bad_to_good=0.2)


def test_a_modem_with_small_frames_carries_the_message_packed() -> None:
    """micromodem_fsk_v1 carries 32 B frames, one per packet: the packed 16 B of the preset and its
    8 B header fill one frame (3.2 s at 80 bps); the encoded message (up to 50 B) would span two
    frames, hence two packets (6.4 s)."""
    from channel.emulation import MAX_PAYLOAD_BYTES, on_air_bytes
    from channel.links import PRESETS, airtime_s, packets

    m = ChannelSpec(model="acoustic", preset="micromodem_fsk_v1").link_model()
    assert on_air_bytes(m, MAX_PAYLOAD_BYTES) == 16 and airtime_s(m, 16) == pytest.approx(3.2)
    assert packets(m, MAX_PAYLOAD_BYTES) == 2 and airtime_s(m, MAX_PAYLOAD_BYTES) == pytest.approx(6.4)
    assert on_air_bytes(PRESETS["short_range_fast_v1"], 43) == 43  # no packing: the encoded size


def test_a_loss_override_replaces_the_state_loss_and_keeps_the_range_tiers() -> None:
    """``drop_prob`` (or the Gilbert keys, or a three-state table) on ``bursty_shallow_v1``
    replaces its Gilbert–Elliott chain and keeps its 2000 m tier, channel-wide and per link: a
    message at 2100 m is still out of range, one at 1000 m lost only at the override's rate."""
    from channel.emulation import LinkOverride
    from channel.links import Bernoulli, GilbertElliott, LinkState, RangeLoss, decide

    spec = ChannelSpec(
        model="acoustic", preset="bursty_shallow_v1", drop_prob=0.2,
        per_link=(LinkOverride(src=0, dst=1, p_good_to_bad=0.1, p_bad_to_good=0.5),),
    )  # fmt: skip
    wide, link = spec.link_model(1, 0), spec.link_model(0, 1)
    assert wide.loss == RangeLoss(
        comm_range_m=2000.0, detection_range_m=2500.0, interference_range_m=3000.0, base=Bernoulli(0.2)
    )
    assert isinstance(link.loss, RangeLoss) and link.loss.base == GilbertElliott(0.1, 0.5)
    assert link.loss.comm_range_m == 2000.0
    far = decide(wide, LinkState(), [0.0, 0.99, 0.5], 0.0, 2100.0, 16)[0]
    near = [decide(wide, LinkState(), [0.0, u, 0.5], 0.0, 1000.0, 16)[0].reason for u in (0.19, 0.21)]
    assert far.reason == "range" and near == ["loss", "delivered"]


def test_per_link_overrides_apply_to_their_link_only() -> None:
    from channel.emulation import MIN_PAYLOAD_BYTES, LinkOverride
    from channel.events import Outcome

    spec = ChannelSpec(
        model="acoustic", preset="short_range_fast_v1", drop_prob=0.0,
        per_link=(LinkOverride(src=0, dst=1, latency_s=2.0, outages=((5.0, 6.0),)),),
    )  # fmt: skip
    assert spec.link_model(0, 1).latency_s == 2.0 and spec.link_model(1, 0).latency_s == 0.0
    # the smallest over every link: the fast one, 5 ms preamble + 8 bit × (8 B header + the smallest
    # message) at 4800 bit/s (85 steps), not the 2 s slower link 0 -> 1 ...
    fast = math.floor((0.005 + 8 * (8 + MIN_PAYLOAD_BYTES) / 4800.0) * RATE + 1e-9)
    assert spec.min_delay_steps(RATE) == fast
    # ... and a per-link value is a candidate too: here the channel-wide latency is 2 s, link 0 -> 1 has none
    other = replace(spec, latency_s=2.0, per_link=(LinkOverride(src=0, dst=1, latency_s=0.0),))
    assert other.min_delay_steps(RATE) == fast
    assert replace(other, per_link=()).min_delay_steps(RATE) == fast + 2 * RATE
    slow, fast = Inbox(1, RATE, spec, prior={0: 0.0}), Inbox(0, RATE, spec, prior={1: 0.0})
    _send(slow, 0, 1.0, (10.0, 0.0, 0.0))
    _send(slow, 1, 5.5, (10.0, 0.0, 0.0))
    _send(fast, 0, 1.0, (10.0, 0.0, 0.0), src=1)
    _send(fast, 1, 5.5, (10.0, 0.0, 0.0), src=1)
    step(slow, 10_000)
    step(fast, 10_000)
    ev_slow = sorted(slow.drain_events(), key=lambda e: e.seq)
    ev_fast = sorted(fast.drain_events(), key=lambda e: e.seq)
    assert ev_slow[0].delay > 2.0 and ev_fast[0].delay < 0.2
    assert ev_slow[1].outcome == Outcome.OUTAGE and ev_fast[1].outcome == Outcome.DELIVERED
    with pytest.raises(ValueError, match="one entry per directed link"):
        ChannelSpec(per_link=(LinkOverride(0, 1), LinkOverride(0, 1)))
    with pytest.raises(ValueError, match="two different vehicles"):
        LinkOverride(2, 2)


def test_three_state_loss_from_the_scenario(scenarios_dir) -> None:
    from channel import links
    from coordinator.scenario.spec import ScenarioError, load

    sets = [
        "channel.model='acoustic'",
        "channel.three_state={p_good_to_medium=0.05, p_good_to_bad=0.02, p_medium_to_good=0.2, "
        "p_medium_to_bad=0.1, p_bad_to_good=0.3, p_bad_to_medium=0.1, loss_in_medium=0.5}",
    ]
    sc = load(scenarios_dir / "case2.toml", sets)
    loss = sc.channel.link_model().loss
    assert isinstance(loss, links.ThreeState) and loss.loss_in_medium == 0.5
    with pytest.raises(ScenarioError, match="choose one loss model"):
        load(scenarios_dir / "case2.toml", [*sets, "channel.drop_prob=0.1"])
    with pytest.raises(ScenarioError, match=r"channel.three_state.p_good_to_medium: .* must be <= 1"):
        load(
            scenarios_dir / "case2.toml",
            [
                "channel.three_state={p_good_to_medium=0.9, p_good_to_bad=0.5, "
                "p_medium_to_good=0.2, p_medium_to_bad=0.1, p_bad_to_good=0.3, p_bad_to_medium=0.1}"
            ],
        )
