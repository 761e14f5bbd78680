"""Lockstep windows of simulated time (docs/design.md §5), and the real-time pacing of their grants.

The window length is the lookahead of conservative parallel simulation: no message sent inside a
window can be delivered inside it. With every vehicle transmitting only at its opportunities
(every send period, or its TDMA slots or ALOHA points, ``channel.medium``) and the smallest possible
delay ``min_delay`` steps, a window starting at k0 may end at ``next_send(k0) + min_delay``, never
less than one step after k0. On a shared medium the lookahead is one step.

With the real-time clock a window starting at step k0 is granted no earlier than
``k0 / rate / speed`` wall seconds after the first grant (``Pacer``). A run whose vehicles cannot
keep up falls behind that schedule; the pacer measures by how much (the lag).
"""

from __future__ import annotations

import math
import sys
import time
from array import array
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from coordinator.scenario.spec import Scenario

LAG_WARN_S = 0.25  # a real-time run more than this behind its wall-clock schedule is reported


def windows(
    steps: int, send_every: int | Sequence[int] | Sequence[np.ndarray], min_delay: int = 1
) -> Iterator[tuple[int, int]]:
    """Half-open step ranges [k0, k1) covering 0 ≤ k < steps (ideal channel: [0, 1), [1, 101), …).

    ``send_every``: one send period in steps for every vehicle, or one per vehicle, or each
    vehicle's transmit opportunities (increasing steps, ``channel.medium.opportunities``); the
    window ends at the earliest next opportunity of any vehicle plus ``min_delay`` (the lookahead).
    """
    given = [send_every] if isinstance(send_every, int) else list(send_every)
    periods = [p for p in given if isinstance(p, int)]
    if not given or min_delay < 1 or (periods and min(periods) < 1):
        raise ValueError(f"send periods and min_delay must be >= 1 step, got {given}, {min_delay}")
    opps = [
        np.arange(0, steps, p, dtype=np.int64) if isinstance(p, int) else np.asarray(p, dtype=np.int64)
        for p in given
    ]
    every = np.unique(np.concatenate(opps)).tolist() if opps else []  # sorted, each step once
    k0, i = 0, 0
    while k0 < steps:
        while i < len(every) and every[i] < k0:
            i += 1
        next_send = every[i] if i < len(every) else steps
        k1 = min(max(next_send + min_delay, k0 + 1), steps)
        yield k0, k1
        k0 = k1


def lockstep_windows(sc: Scenario) -> list[tuple[int, int]]:
    """The lockstep windows of a run of ``sc``: every vehicle's transmit opportunities and the
    channel's lookahead (its smallest delay, or one step on a shared medium)."""
    opps = [sc.opportunities(i) for i in range(len(sc.vehicles))]
    return list(windows(sc.run.steps, opps, sc.channel.lookahead_steps(sc.run.rate)))


class Clock(Protocol):
    """When the lockstep loop may grant a window: ``start(k)`` at the first grant (of the window
    starting at step k: 0, or where a run resumes), ``wait(k0)``
    before the grant of the window starting at step k0, ``finish(steps)`` at the end;
    ``figures()`` for run.json (None if there is nothing to report)."""

    def start(self, k: int = 0) -> None: ...

    def wait(self, k0: int) -> float: ...

    def finish(self, steps: int) -> float: ...

    def figures(self) -> dict[str, Any] | None: ...


class Lockstep:
    """The lockstep clock: a window is granted as soon as the one before it is complete."""

    def start(self, k: int = 0) -> None:
        pass

    def wait(self, k0: int) -> float:
        return 0.0

    def finish(self, steps: int) -> float:
        return 0.0

    def figures(self) -> dict[str, Any] | None:
        return None


def _warn_stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@dataclass
class Pacer:
    """The real-time clock of a distributed run: ``speed`` simulated seconds per wall second.

    ``start()`` at the first grant; ``wait(k0)`` before granting the window that starts at step
    k0: it sleeps until the window is due, ``k0 / rate / speed`` s after the start, and records how
    late the grant is; ``finish(steps)`` once the last window is acked. The lag of a grant is the
    wall time between when it was due and when it went out; the final lag is how much later than
    ``steps / rate / speed`` the run ended (0 if on time). The first time a lag exceeds
    ``warn_after_s``, one line goes to ``warn`` (stderr): the run is not keeping up with real time.
    """

    rate: int
    speed: float
    warn_after_s: float = LAG_WARN_S
    warn: Callable[[str], None] = _warn_stderr
    now: Callable[[], float] = time.monotonic
    sleep: Callable[[float], None] = time.sleep
    wall0: float = math.nan
    lag_max_s: float = 0.0
    lag_final_s: float | None = None
    late_windows: int = 0  # grants more than warn_after_s late
    warned: bool = False
    _lags: array[float] = field(default_factory=lambda: array("d"), repr=False)  # s, one per grant

    def start(self, k: int = 0) -> None:
        """The schedule starts now at step k (a resumed run is due from where it resumed)."""
        self.wall0 = self.now() - k / self.rate / self.speed

    def due(self, k: int) -> float:
        """The wall-clock time (of ``now``) at which step k is due."""
        return self.wall0 + k / self.rate / self.speed

    def wait(self, k0: int) -> float:
        """Sleep until the window starting at step k0 is due; returns its lag (s, >= 0)."""
        delay = self.due(k0) - self.now()
        if delay > 0:
            self.sleep(delay)  # pacing to the wall clock is the point of this mode
        lag = max(0.0, self.now() - self.due(k0))
        self._lags.append(lag)
        self.lag_max_s = max(self.lag_max_s, lag)
        if lag > self.warn_after_s:
            self.late_windows += 1
            self._behind(k0, lag, "window")
        return lag

    def finish(self, steps: int) -> float:
        """The final lag (s, >= 0), once the window ending at ``steps`` is complete."""
        self.lag_final_s = max(0.0, self.now() - self.due(steps))
        self.lag_max_s = max(self.lag_max_s, self.lag_final_s)
        if self.lag_final_s > self.warn_after_s:
            self._behind(steps, self.lag_final_s, "end")
        return self.lag_final_s

    def _behind(self, k: int, lag: float, what: str) -> None:
        if self.warned:
            return
        self.warned = True
        at = f"the window at t = {k / self.rate:.3f} s started" if what == "window" else "the run ended"
        self.warn(
            f"shoal: warning: the run is behind real time at --speed {self.speed:g}: {at} {lag:.3f} s "
            f"late (more than {self.warn_after_s:g} s); the vehicles cannot keep up"
        )

    def figures(self) -> dict[str, Any]:
        """The lag figures for run.json and metrics.json (seconds of wall time): the largest, the
        final, the median and the 99th percentile of the grants' lags (linear interpolation)."""
        lags = np.frombuffer(self._lags, dtype=np.float64) if self._lags else np.zeros(1)
        p50, p99 = np.percentile(lags, [50, 99]).tolist()
        return {
            "speed": self.speed,
            "lag_max_s": round(self.lag_max_s, 6),
            "lag_final_s": None if self.lag_final_s is None else round(self.lag_final_s, 6),
            "lag_p50_s": round(p50, 6),
            "lag_p99_s": round(p99, 6),
            "late_windows": self.late_windows,
            "windows": len(self._lags),
            "behind": self.lag_max_s > self.warn_after_s,
            "lag_warn_s": self.warn_after_s,
        }
