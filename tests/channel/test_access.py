"""The random-access schemes (channel.access, channel.medium; docs/channels.md §13) on the medium
alone: slotted and pure ALOHA against their closed forms, CSMA against pure ALOHA.

Many synthetic senders draw their transmit opportunities with ``medium.opportunities``, each
offering G/N of the load, so that together they offer a Poisson-like load of G frames per frame
time; one passive receiver, co-located with them, decides every frame with ``Medium.fate``. The
throughput S is the share of frame times (slotted: of slots) that carry a frame received intact.
"""

from __future__ import annotations

import itertools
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


def csma_and_aloha_losses(load: float, seed: int) -> tuple[float, float, int, int]:
    """50 senders on a circle of 75 m radius around a receiver (flight between senders up to 0.1 s,
    to the receiver 0.05 s), frames of 0.2 s, together G frames per frame time at the points of
    CSMA's process. Pure ALOHA sends at every point; CSMA only where the sender's own medium
    (``Medium.clear``) hears no other frame arriving, having heard every frame sent at an earlier
    step (what a window's start knows). Returns the shares of frames lost to collisions at the
    receiver under CSMA and ALOHA, and the numbers of frames sent."""
    n, air, c = 50, 200, 1.5  # c: metres per step (1500 m/s)
    ang = 2 * math.pi * np.arange(n) / n
    pos = np.stack([75 * np.cos(ang), 75 * np.sin(ang)], axis=1)
    flight = np.rint(np.linalg.norm(pos[:, None] - pos[None], axis=2) / c).astype(int)
    to_rx = round(75 / c)
    medium = MediumSpec(access="csma")
    period = round(n * air / load)
    points = sorted(
        (k, i)
        for i in range(n)
        for k in opportunities(medium, i, n, period, RATE, 60 * period, seed, air).tolist()
    )
    aloha = [(k + to_rx, k + to_rx + air, i, q) for q, (k, i) in enumerate(points)]
    senses = [Medium(medium, air, 0) for _ in range(n)]
    csma: list[Frame] = []
    for k, group in itertools.groupby(points, key=lambda point: point[0]):
        going = [i for _, i in group if senses[i].clear(np.array([k], dtype=np.int64)).size]
        for i in going:  # the others hear it only after this step's senses: sent at the same step
            seq = len(csma)
            csma.append((k + to_rx, k + to_rx + air, i, seq))
            for j in range(n):
                if j != i:
                    senses[j].hear(k + flight[i, j], k + flight[i, j] + air, i, seq)
        if going and seq % 64 == 0:
            for m in senses:
                m.forget(k)
    lost_csma = 1 - survivors(sorted(csma), medium, air) / len(csma)
    lost_aloha = 1 - survivors(aloha, medium, air) / len(aloha)
    return lost_csma, lost_aloha, len(csma), len(aloha)


def test_csma_loses_fewer_frames_to_collisions_than_pure_aloha_at_the_same_load() -> None:
    """At G = 0.5 pure ALOHA loses 1 − e^{−2G} ≈ 63 %; CSMA's vulnerable period is the flight
    between senders (≤ half a frame) instead of two frames, so it loses far fewer, and it sends
    less (a busy sense sends nothing)."""
    lost_csma, lost_aloha, sent_csma, sent_aloha = csma_and_aloha_losses(0.5, seed=3)
    print(
        f"G = 0.5: lost to collisions, CSMA {lost_csma:.3f} of {sent_csma} frames, "
        f"pure ALOHA {lost_aloha:.3f} of {sent_aloha}"
    )
    assert lost_aloha == pytest.approx(1 - math.exp(-1.0), abs=0.03)
    assert lost_csma < lost_aloha / 2 and sent_csma < sent_aloha


def test_csma_wants_to_send_at_the_same_points_for_the_same_seed_apart_from_aloha() -> None:
    """CSMA's points come from the vehicle's own stream: the same seed gives the same points, and
    pure ALOHA's points of the same seed and vehicle are other ones."""
    args = (3, 1000, RATE, 600 * RATE)
    a = opportunities(MediumSpec(access="csma"), 1, *args, seed=4, busy=200)
    assert np.array_equal(a, opportunities(MediumSpec(access="csma"), 1, *args, seed=4, busy=200))
    assert not np.array_equal(
        a[:10], opportunities(MediumSpec(access="aloha"), 1, *args, seed=4, busy=200)[:10]
    )
