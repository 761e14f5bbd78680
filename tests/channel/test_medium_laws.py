"""The shared medium's schedule and sensing against closed forms and each other (docs/channels.md §13).

* TDMA with a slot map: vehicle i transmits at the start of its slot s_i in every cycle of
  (max s + 1) slots (an unused slot index leaves a gap, it does not shorten the cycle), so no two
  vehicles ever start in the same slot.
* Carrier sense and the collision rule describe one medium: CSMA senses the medium busy at step k
  exactly when a reception occupying the step [k, k + 1) would overlap a frame it heard.
* A medium restored from a snapshot still knows its own transmissions: what arrives while it
  transmits is lost to half-duplex as in the original.
* A frame occupies the medium for its whole airtime (rounded up to steps); a modem is deaf while
  its own frame is on air, which begins after its latency T_fix, not when it is handed the message.
"""

from __future__ import annotations

import numpy as np

from channel import links
from channel.access import carrier_busy
from channel.emulation import ChannelSpec, Inbox
from channel.events import Outcome
from channel.interference import Heard
from channel.medium import COLLISION, Medium, MediumSpec, airtime_steps, opportunities
from channel.wire import PathParam, encode, encode_position

RATE = 1000
LINK = dict(model="acoustic", preset="bursty_shallow_v1", drop_prob=0.0, range_m=10_000.0)  # 2400 bps


def test_a_tdma_slot_map_gives_each_vehicle_its_slot_of_every_cycle() -> None:
    slots, slot_s, steps = (0, 3, 1), 0.25, 20 * RATE  # slot 2 unused: a cycle of 4 slots, 1 s
    medium = MediumSpec(access="tdma", slot_s=slot_s, slots=slots)
    slot, cycle = round(slot_s * RATE), (max(slots) + 1) * round(slot_s * RATE)
    got = [opportunities(medium, i, len(slots), 100, RATE, steps, 0, 0) for i in range(len(slots))]
    for i, s in enumerate(slots):
        assert np.array_equal(got[i], np.arange(s * slot, steps, cycle)), i
    starts = np.concatenate(got)
    assert len(np.unique(starts // slot)) == len(starts)  # never two vehicles in one slot


def test_carrier_sense_is_busy_exactly_where_a_reception_would_collide() -> None:
    heard = [Heard(100, 140, 0, 0), Heard(139, 170, 1, 0), Heard(200, 201, 2, 5)]  # [start, end)
    medium = Medium(MediumSpec(access="csma"), longest=50, own_latency=0)
    for h in heard:
        medium.hear(*h[:4])
    for k in range(90, 215):
        would_collide = medium.fate(k, k + 1, 9, 9) == COLLISION  # a one-step reception of another
        assert carrier_busy(heard, k) == would_collide, k
    wanted = np.arange(90, 215, dtype=np.int64)
    clear = medium.clear(wanted)
    assert set(clear.tolist()) == {k for k in range(90, 215) if not (100 <= k < 170 or k == 200)}


def _send(box: Inbox, src: int, seq: int, t: float, pos: tuple[float, float, float]) -> None:
    box.on_payload(encode(PathParam(src, seq, t, 1.0)), encode_position(pos), src)


def test_a_restored_medium_still_loses_what_arrives_while_it_transmits() -> None:
    """Vehicle 1 sends at t = 1 s from 750 m; vehicle 2 itself transmits at 1.55 s, while that frame
    arrives (0.5 s of flight, 0.19 s on air): lost to half-duplex, in the original and in a copy
    restored after the transmission and before the arrival."""
    sp = ChannelSpec(**LINK, medium=MediumSpec(access="aloha"))  # type: ignore[arg-type]

    def fresh() -> Inbox:
        return Inbox(2, RATE, sp, {0: 0.0, 1: 0.0})

    a = fresh()
    _send(a, 1, 0, 1.0, (750.0, 0.0, 0.0))
    a.transmitted(PathParam(2, 0, 1.55, 0.0))
    a.decide(1100, (0.0, 0.0, 0.0))
    b = fresh()
    b.restore(a.snapshot((0, 1, 1)))
    for box in (a, b):
        for k0 in range(1100, 2500, 100):
            box.decide(k0, (0.0, 0.0, 0.0))
            box.deliver(k0, k0 + 100)
        (event,) = box.drain_events()
        assert event.outcome == Outcome.HALF_DUPLEX and box.stats.half_duplex == 1


def test_frames_back_to_back_share_no_instant_and_overlapping_ones_collide() -> None:
    """On-air intervals are half-open: a frame over [100, 140) and the next over [140, 180) are
    both received; moved one step closer they overlap and both are lost."""
    for second, lost in ((140, False), (139, True)):
        medium = Medium(MediumSpec(access="aloha"), longest=50, own_latency=0)
        medium.hear(100, 140, 0, 0)
        medium.hear(second, second + 40, 1, 0)
        fates = {medium.fate(100, 140, 0, 0), medium.fate(second, second + 40, 1, 0)}
        assert fates == ({COLLISION} if lost else {None}), second


def test_on_an_instantaneous_channel_a_frame_sent_with_ones_own_is_lost_to_half_duplex() -> None:
    """Zero delay and unlimited bit rate: every frame is on air for its one step, arriving at the
    end of it. Vehicle 1 transmits at step 500; vehicle 0's frame of the same step arrives while it
    does (lost to half-duplex), the one of the next step after it (received)."""
    sp = ChannelSpec(model="acoustic", preset="ideal_v1", medium=MediumSpec(access="aloha"))
    box = Inbox(1, RATE, sp, {0: 0.0})
    box.transmitted(PathParam(1, 0, 0.5, 0.0))
    for seq, k in enumerate((500, 501)):
        _send(box, 0, seq, k / RATE, (0.0, 0.0, 0.0))
    for k0 in range(490, 520):
        box.decide(k0, (0.0, 0.0, 0.0))
        box.deliver(k0, k0 + 1)
    got = {e.seq: (e.outcome, e.step) for e in box.drain_events()}
    assert got == {0: (Outcome.HALF_DUPLEX, 501), 1: (Outcome.DELIVERED, 502)}


def test_a_frame_occupies_the_medium_for_its_whole_airtime_rounded_up_to_steps() -> None:
    """T_pre + T_ser in whole control steps is never shorter than the frame (a reception that
    overlaps another by part of a step still collides) and at most one step longer."""
    for bitrate in (80.0, 333.0, 2400.0, 4800.0, 12_345.0):
        model = links.LinkModel(preamble_s=0.0037, header_bytes=8, bitrate_bps=bitrate)
        for size in range(1, 40):
            air = 0.0037 + 8 * (8 + size) / bitrate
            for rate in (100, 1000):
                steps = airtime_steps(model, size, rate)
                assert steps >= 1 and air * rate - 1e-9 <= steps < air * rate + 1, (bitrate, size, rate)


def test_a_modem_is_deaf_while_its_frame_is_on_air_after_its_latency() -> None:
    """T_fix = 0.3 s: vehicle 2's frame sent at 1.0 s is on air over [1.3, 1.3 + T_air). Vehicle 1,
    150 m away, sends at 0.7 s and 0.95 s: those frames reach vehicle 2 over [1.1, 1.1 + T_air),
    before its own frame leaves (received), and over [1.35, 1.35 + T_air), while it is on air
    (lost to half-duplex)."""
    sp = ChannelSpec(**{**LINK, "latency_s": 0.3}, medium=MediumSpec(access="aloha"))  # type: ignore[arg-type]
    box = Inbox(2, RATE, sp, {0: 0.0, 1: 0.0})
    box.transmitted(PathParam(2, 0, 1.0, 0.0))
    for seq, t in enumerate((0.7, 0.95)):
        _send(box, 1, seq, t, (150.0, 0.0, 0.0))
    for k0 in range(700, 2500, 10):
        box.decide(k0, (0.0, 0.0, 0.0))
        box.deliver(k0, k0 + 10)
    got = {e.seq: e.outcome for e in box.drain_events()}
    assert got == {0: Outcome.DELIVERED, 1: Outcome.HALF_DUPLEX}
