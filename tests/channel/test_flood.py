"""The rate gate of refused samples kept on record (channel.flood): a token bucket per key."""

from __future__ import annotations

import pytest

from channel.flood import RateGate


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_a_burst_then_the_rate_per_key() -> None:
    clock = Clock()
    gate = RateGate(rate=10.0, burst=5.0, now=clock)
    assert [gate.admit("a") for _ in range(7)] == [True] * 5 + [False] * 2
    assert gate.admit("b")  # every key has its own bucket
    clock.t += 0.25  # 2.5 tokens back
    assert [gate.admit("a") for _ in range(3)] == [True, True, False]
    clock.t += 100.0  # refilled up to the burst, not beyond
    assert sum(gate.admit("a") for _ in range(20)) == 5
    assert gate.refused == {"a": 2 + 1 + 15}


def test_over_a_long_flood_it_keeps_the_burst_plus_the_rate() -> None:
    clock = Clock()
    gate = RateGate(rate=64.0, burst=1024.0, now=clock)
    kept = 0
    for _ in range(100_000):  # 10 000 per second for 10 s
        clock.t += 1e-4
        kept += gate.admit("k")
    assert kept == pytest.approx(1024 + 64 * 10, abs=2)
    assert kept + gate.refused["k"] == 100_000


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="rate > 0 and burst >= 1"):
        RateGate(rate=0.0)
