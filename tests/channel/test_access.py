"""The random-access schemes (channel.access, channel.medium; docs/channels.md §13) on the medium
alone, against their closed forms.

Many synthetic senders draw their transmit opportunities with ``medium.opportunities``, each
offering G/N of the load, so that together they offer a Poisson-like load of G frames per frame
time; one passive receiver, co-located with them, decides every frame with ``Medium.fate``. The
throughput S is the share of frame times (slotted: of slots) that carry a frame received intact.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from channel.medium import Medium, MediumSpec, opportunities

RATE = 1000  # steps per second
LOADS = (0.25, 0.5, 1.0)
Frame = tuple[int, int, int, int]  # on-air [start, end) in steps at the receiver, src, seq


def frames_of(medium: MediumSpec, n: int, period: int, steps: int, air: int, seed: int) -> list[Frame]:
    """Every synthetic sender's frames at a co-located receiver (no latency, no flight), by start."""
    out = []
    for i in range(n):
        opp = opportunities(medium, i, n, period, RATE, steps, seed, air)
        out += [(k, k + air, i, q) for q, k in enumerate(opp.tolist())]
    return sorted(out)


def survivors(frames: list[Frame], medium: MediumSpec, air: int) -> int:
    """How many of ``frames`` (sorted by start) the receiver gets intact: each is decided once every
    frame starting before it ends has been heard."""
    rx, j, intact = Medium(medium, air, 0), 0, 0
    for i, (start, end, src, seq) in enumerate(frames):
        while j < len(frames) and frames[j][0] < end:
            rx.hear(*frames[j])
            j += 1
        intact += rx.fate(start, end, src, seq) is None
        if i % 256 == 0:
            rx.forget(start)  # what ended before this start overlaps nothing still to decide
    return intact


@pytest.mark.parametrize("load", LOADS)
def test_slotted_aloha_carries_g_e_to_the_minus_g(load: float) -> None:
    """Slots of one frame (0.1 s, no flight to cover), 200 senders each transmitting in a slot with
    probability G/200: per slot, exactly one sender (S = G e^{−G}, up to the finite-N factor
    (1 − G/N)^{N−1} / e^{−G} − 1 < 0.3 %), a binomial count over the slots."""
    n, air, slots = 200, 100, 20_000
    medium = MediumSpec(access="slotted_aloha", slot_s=air / RATE, p_slot=load / n)
    frames = frames_of(medium, n, 1, slots * air, air, seed=11)
    assert all(start % air == 0 for start, *_ in frames)  # only at slot boundaries
    got = survivors(frames, medium, air) / slots
    want = load * math.exp(-load)
    sigma = math.sqrt(want * (1 - want) / slots)
    print(f"slotted ALOHA G = {load}: S = {got:.4f}, G e^-G = {want:.4f}, sigma {sigma:.4f}")
    assert got == pytest.approx(want, abs=4 * sigma)


@pytest.mark.parametrize("load", LOADS)
def test_pure_aloha_carries_g_e_to_the_minus_2g(load: float) -> None:
    """400 senders, frames of 1000 steps, each sender busy for a frame then idle for an exponential
    time (``opportunities``' ALOHA), together G frames per frame time: a frame survives iff no other
    starts within a frame time either side of its start, e^{−2G}, so S = G e^{−2G}. The finite-N
    renewal form (test_medium.py) and the whole-step starts move this by < 0.2 %; the binomial
    error is over the frames."""
    n, air = 400, 1000
    period = round(n * air / load)
    medium = MediumSpec(access="aloha")
    frames = frames_of(medium, n, period, 100 * period, air, seed=5)
    got = survivors(frames, medium, air) / len(frames)
    want = math.exp(-2 * load)
    sigma = math.sqrt(want * (1 - want) / len(frames))
    print(
        f"pure ALOHA G = {load}: S = {load * got:.4f}, G e^-2G = {load * want:.4f}, "
        f"sigma {load * sigma:.4f} ({len(frames)} frames)"
    )
    assert got == pytest.approx(want, abs=4 * sigma)


def test_slotted_aloha_decides_the_same_slots_for_the_same_seed() -> None:
    """The draws come from the vehicle's own stream: the same seed gives the same slots, another
    seed or vehicle other slots."""
    medium = MediumSpec(access="slotted_aloha", slot_s=0.25)
    args = (3, 1000, RATE, 600 * RATE)
    a = opportunities(medium, 1, *args, seed=4, busy=200)
    assert np.array_equal(a, opportunities(medium, 1, *args, seed=4, busy=200))
    assert not np.array_equal(a, opportunities(medium, 1, *args, seed=5, busy=200))
    assert not np.array_equal(a, opportunities(medium, 2, *args, seed=4, busy=200))
    assert np.all(a % 250 == 0)
    assert len(a) == pytest.approx(600, rel=0.15)  # p = slot / period: one frame per period
