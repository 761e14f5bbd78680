"""The shared medium (channel.medium, docs/channels.md §13) on fixed geometries, against closed forms.

A receiver's channel layer (``Inbox``) is fed messages as the transport would deliver them;
positions are fixed, so every arrival and on-air interval is known in closed form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from channel.emulation import MAX_PAYLOAD_BYTES, ChannelSpec, Inbox, on_air_bytes
from channel.events import Outcome  # fmt: skip
from channel.medium import MediumSpec, airtime_s, airtime_steps, check_tdma, opportunities
from channel.wire import PathParam, encode, encode_position

RATE = 1000
LINK = dict(model="acoustic", preset="bursty_shallow_v1", drop_prob=0.0, range_m=10_000.0)  # 2400 bps
Pos = tuple[float, float, float]


def spec(**medium: object) -> ChannelSpec:
    return ChannelSpec(**LINK, medium=MediumSpec(**{"access": "aloha", **medium}))  # type: ignore[arg-type]


def feed(box: Inbox, src: int, seq: int, t: float, pos: Pos) -> PathParam:
    m = PathParam(src, seq, t, 1.0 + seq)
    box.on_payload(encode(m), encode_position(pos), src)
    return m


def outcomes(box: Inbox, at: Pos, until: int) -> dict[tuple[int, int], tuple[int, int]]:
    """Decide and deliver step by step up to ``until``: {(src, seq): (outcome, step)}."""
    for k0 in range(1, until):
        box.decide(k0, at)
        box.deliver(k0, k0 + 1)
    return {(int(e.src), int(e.seq)): (e.outcome, e.step) for e in box.drain_events()}


def test_airtime_and_arrival_equal_the_formulas() -> None:
    sp = spec()
    model = sp.link_model()
    m = PathParam(0, 0, 0.5, 3.0)
    size = on_air_bytes(model, len(encode(m)))
    air = airtime_s(model, size)
    assert air == pytest.approx(0.005 + 8 * (8 + size) / 2400)
    box = Inbox(1, RATE, sp, {0: 0.0})
    feed(box, 0, 0, 0.5, (0.0, 0.0, 0.0))
    got = outcomes(box, (600.0, 0.0, 0.0), 1500)
    assert got[(0, 0)] == (Outcome.DELIVERED, math.ceil((0.5 + air + 600.0 / 1500.0) * RATE))


def test_two_senders_at_once_collide_where_their_arrivals_overlap_and_nowhere_else() -> None:
    """Vehicles 0 and 1 send at t = 1 s from x = 0 and x = 1500 m. Halfway (x = 750 m) the two
    frames arrive together: both are lost. At x = −400 m the second arrives 1 s after the first,
    longer than a frame (0.19 s): both are delivered (from 1900 m, inside the preset's 2000 m tier)."""
    sp, a, b = spec(), (0.0, 0.0, 0.0), (1500.0, 0.0, 0.0)
    for where, lost in (((750.0, 0.0, 0.0), True), ((-400.0, 0.0, 0.0), False)):
        box = Inbox(2, RATE, sp, {0: 0.0, 1: 0.0})
        feed(box, 0, 0, 1.0, a)
        feed(box, 1, 0, 1.0, b)
        got = outcomes(box, where, 4000)
        want = Outcome.COLLISION if lost else Outcome.DELIVERED
        assert got[(0, 0)][0] == got[(1, 0)][0] == want, where
    box = Inbox(2, RATE, spec(collisions=False), {0: 0.0, 1: 0.0})  # switched off: both arrive
    feed(box, 0, 0, 1.0, a)
    feed(box, 1, 0, 1.0, b)
    assert {o for o, _ in outcomes(box, (750.0, 0.0, 0.0), 4000).values()} == {Outcome.DELIVERED}


def test_a_half_duplex_receiver_loses_exactly_what_arrives_while_it_transmits() -> None:
    """Vehicle 1 transmits at t = 2 s (on air [2, 2 + T)); frames from vehicle 0, 150 m away (0.1 s
    of flight), sent so that they arrive ending before, overlapping, and starting after it."""
    sp = spec()
    model = sp.link_model()
    own = PathParam(1, 0, 2.0, 0.0)
    air = airtime_s(model, on_air_bytes(model, len(encode(own))))
    flight = 0.1
    sends = [
        2.0 - flight - air - 0.01,  # its reception ends 10 ms before the transmission starts
        2.0 - flight - air / 2,  # overlaps the first half
        2.0 + air - flight - 0.05,  # starts arriving 50 ms before the transmission ends
        2.0 + air - flight + 0.01,  # starts arriving 10 ms after it
    ]
    got = []
    for t in sends:  # one receiver each: a sender's own frames never overlap
        box = Inbox(1, RATE, sp, {0: 0.0})
        box.transmitted(own)
        feed(box, 0, 0, t, (150.0, 0.0, 0.0))
        got.append(outcomes(box, (0.0, 0.0, 0.0), 3500)[(0, 0)][0])
        assert box.stats.collided == 0 and box.stats.half_duplex == (got[-1] == Outcome.HALF_DUPLEX)
    assert got == [Outcome.DELIVERED, Outcome.HALF_DUPLEX, Outcome.HALF_DUPLEX, Outcome.DELIVERED]


def test_tdma_slots_that_hold_a_frame_never_collide() -> None:
    """Three vehicles on a line 0, 400, 800 m, TDMA slots of 0.8 s (frame 0.19 s + 0.53 s of
    flight + guard), every vehicle transmitting in its slot for 200 s: nothing collides, nothing
    is lost to half-duplex, everything is delivered."""
    sp = spec(access="tdma", slot_s=0.8, guard_s=0.05)
    check_tdma(sp.medium, sp.link_model(), 50, 800.0)
    pos = [(0.0, 0.0, 0.0), (400.0, 0.0, 0.0), (800.0, 0.0, 0.0)]
    steps = 200 * RATE
    opp = [opportunities(sp.medium, i, 3, 100, RATE, steps, 1, 0) for i in range(3)]
    assert [int(o[0]) for o in opp] == [0, 800, 1600] and all(np.all(np.diff(o) == 2400) for o in opp)
    boxes = [Inbox(j, RATE, sp, {0: 0.0, 1: 0.0, 2: 0.0}) for j in range(3)]
    pending = sorted((int(k), i) for i in range(3) for k in opp[i])
    seqs = [0, 0, 0]
    p = 0
    for k0 in range(steps):  # one-step windows: the lookahead on a shared medium
        while p < len(pending) and pending[p][0] < k0:
            k, i = pending[p]
            m = PathParam(i, seqs[i], k / RATE, 0.0)
            seqs[i] += 1
            for j, box in enumerate(boxes):
                if j == i:
                    box.transmitted(m)
                else:
                    box.on_payload(encode(m), encode_position(pos[i]), i)
            p += 1
        if k0 % 100 == 0:  # deciding less often changes nothing: nothing arrives within 0.1 s
            for j, box in enumerate(boxes):
                box.decide(k0, pos[j])
                box.deliver(k0, k0 + 100)
    for box in boxes:
        assert box.stats.collided == box.stats.half_duplex == 0
        assert box.stats.delivered >= 2 * (len(opp[0]) - 2)


def test_a_slot_too_short_for_the_formation_is_refused_with_the_numbers() -> None:
    sp = spec(access="tdma", slot_s=0.5, guard_s=0.1)
    with pytest.raises(ValueError, match=r"a 0.5 s slot cannot hold a frame: .* over the formation's extent "
                       r"of 800 m \+ guard 0.1 s = 0.8\d* s"):  # fmt: skip
        check_tdma(sp.medium, sp.link_model(), 50, 800.0)


def test_aloha_loses_what_its_analytic_vulnerable_period_predicts() -> None:
    """Three co-located vehicles under ALOHA: each transmits, is busy for D (its longest frame),
    then waits an exponential time, so its starts are a renewal process of rate λ = 1/s with gaps
    D + Exp(1/β), 1/β = 1/λ − D. A reception of duration T survives iff no other vehicle the
    receiver hears, and the receiver itself, starts a frame within T of its start. For one such
    process the chance of no start in a window of 2T ≥ D is e^{−β(2T − D)} / (1 + βD) (the
    stationary renewal process seen at an independent instant), so P = that to the power N − 1."""
    sp = ChannelSpec(
        model="acoustic", preset="short_range_fast_v1", drop_prob=0.0, bitrate_bps=2000.0,
        medium=MediumSpec(access="aloha"),
    )  # fmt: skip
    model = sp.link_model()
    here = (0.0, 0.0, 0.0)
    steps, n = 2000 * RATE, 3
    busy = airtime_steps(model, on_air_bytes(model, MAX_PAYLOAD_BYTES), RATE)
    opp = [opportunities(sp.medium, i, n, RATE, RATE, steps, 7, busy) for i in range(n)]
    assert abs(np.mean([len(o) for o in opp]) / 2000 - 1.0) < 0.05  # the offered rate
    assert min(int(np.diff(o).min()) for o in opp) >= busy  # never twice at once
    boxes = [Inbox(j, RATE, sp, dict.fromkeys(range(n), 0.0)) for j in range(n)]
    air = []
    sends = sorted((int(k), i) for i in range(n) for k in opp[i])
    seqs = [0] * n
    for k, i in sends:
        m = PathParam(i, seqs[i], k / RATE, 0.0)
        seqs[i] += 1
        air.append(airtime_s(model, on_air_bytes(model, len(encode(m)))))
        for j, box in enumerate(boxes):
            if j == i:
                box.transmitted(m)
            else:
                box.on_payload(encode(m), encode_position(here), i)
    for k0 in range(0, steps, 100):  # frames take 0.2 s: nothing arrives within 0.1 s of its sending
        for box in boxes:
            box.decide(k0, here)
            box.deliver(k0, k0 + 100)
    t, d = float(np.mean(air)), busy / RATE
    assert 0.2 < t <= d < 0.24
    received = sum(b.stats.delivered + b.stats.collided + b.stats.half_duplex for b in boxes)
    survived = sum(b.stats.delivered for b in boxes) / received
    beta = 1.0 / (1.0 - d)
    want = (math.exp(-beta * (2 * t - d)) / (1 + beta * d)) ** (n - 1)
    sigma = math.sqrt(want * (1 - want) / received)
    assert survived == pytest.approx(want, abs=6 * sigma), (survived, want, received)
    assert all(b.stats.half_duplex > 0 and b.stats.collided > 0 for b in boxes)


def test_a_restored_medium_decides_like_the_original() -> None:
    sp = spec()
    a = Inbox(2, RATE, sp, {0: 0.0, 1: 0.0})
    feed(a, 0, 0, 1.0, (0.0, 0.0, 0.0))
    feed(a, 1, 0, 1.0, (1500.0, 0.0, 0.0))
    a.transmitted(PathParam(2, 0, 1.2, 0.0))
    a.decide(1100, (750.0, 0.0, 0.0))  # both decided, in flight
    b = Inbox(2, RATE, sp, {0: 0.0, 1: 0.0})
    b.restore(a.snapshot((1, 1, 0)))
    assert outcomes(a, (750.0, 0.0, 0.0), 3000) == outcomes(b, (750.0, 0.0, 0.0), 3000)
