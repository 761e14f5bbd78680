"""Lockstep windows and the real-time pacer (``coordinator.engines.clock``), on a simulated wall clock."""

from __future__ import annotations

import pytest

from coordinator.engines.clock import Pacer, windows


def test_windows_end_at_the_next_send_plus_the_minimum_delay() -> None:
    assert list(windows(250, 100)) == [(0, 1), (1, 101), (101, 201), (201, 250)]
    assert list(windows(250, [100, 60], 10)) == [(0, 10), (10, 70), (70, 110), (110, 130), (130, 190),
                                                 (190, 210), (210, 250)]  # fmt: skip
    with pytest.raises(ValueError, match=">= 1 step"):
        list(windows(10, 0))


class FakeClock:
    """A wall clock that advances only when slept on, or when work is done (``spend``)."""

    def __init__(self) -> None:
        self.t = 100.0
        self.slept: list[float] = []

    def now(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.t += s

    def spend(self, s: float) -> None:
        self.t += s


def pacer(clock: FakeClock, speed: float, lines: list[str]) -> Pacer:
    return Pacer(1000, speed, warn=lines.append, now=clock.now, sleep=clock.sleep)


def test_a_run_that_keeps_up_is_granted_on_schedule_and_reports_no_lag() -> None:
    """At speed 0.5, window k0 is granted k0 / rate / 0.5 s after the start; work that takes a
    quarter of that is slept off, so the grants never lag."""
    clock, lines = FakeClock(), []
    p = pacer(clock, 0.5, lines)
    p.start()
    granted = []
    for k0, k1 in windows(301, 100):
        assert p.wait(k0) == 0.0
        granted.append(clock.t - 100.0)
        clock.spend(0.25 * (k1 - k0) / 1000 / 0.5)  # the window's work
    assert granted == pytest.approx([0.0, 0.002, 0.202, 0.402])
    assert clock.slept == pytest.approx([0.0015, 0.15, 0.15])
    assert p.finish(301) == 0.0  # done at 0.452 s, due at 0.602 s
    assert lines == [] and p.figures() == {
        "speed": 0.5, "lag_max_s": 0.0, "lag_final_s": 0.0, "lag_p50_s": 0.0, "lag_p99_s": 0.0,
        "late_windows": 0, "windows": 4,
        "behind": False, "lag_warn_s": p.warn_after_s,
    }  # fmt: skip


def test_a_run_that_cannot_keep_up_reports_its_lag_once() -> None:
    """At speed 10 a window of 100 steps is due every 10 ms; 100 ms of work per window puts the run
    90 ms further behind at every window: the lag figures say by how much, and one warning line
    says it at the first window more than ``warn_after_s`` late."""
    clock, lines = FakeClock(), []
    p = pacer(clock, 10.0, lines)
    p.start()
    lags = []
    for k0 in range(0, 1000, 100):
        lags.append(p.wait(k0))
        clock.spend(0.1)
    assert clock.slept == []  # never ahead: nothing to sleep
    assert lags == pytest.approx([0.09 * w for w in range(10)])
    assert p.finish(1000) == pytest.approx(1.0 - 0.1)  # done at 1.0 s, due at 0.1 s
    f = p.figures()
    assert f["behind"] and f["lag_max_s"] == pytest.approx(0.9) and f["lag_final_s"] == pytest.approx(0.9)
    assert f["late_windows"] == sum(lag > p.warn_after_s for lag in lags) == 7
    assert f["lag_p50_s"] == pytest.approx(0.405) and f["lag_p99_s"] == pytest.approx(0.8019)  # 0.09 w
    assert len(lines) == 1
    assert "behind real time at --speed 10" in lines[0] and "t = 0.300 s" in lines[0], lines


def test_a_run_late_only_at_its_end_is_reported() -> None:
    clock, lines = FakeClock(), []
    p = pacer(clock, 1.0, lines)
    p.start()
    p.wait(0)
    clock.spend(2.0)  # one window of 1 s of simulated time that takes 2 s
    assert p.finish(1000) == pytest.approx(1.0)
    assert p.figures()["behind"] and p.figures()["late_windows"] == 0
    assert len(lines) == 1 and "the run ended 1.000 s late" in lines[0]
