"""A sweep's analysis window [settle_s, until_s): its bounds per point, its check against each
point's run, and how many of the leader's messages it can hold (docs/outputs.md §4).

Every windowed column of a sweep row is over this one window (``coordinator.sweep.metrics``). The
leader's messages are the ones the followers' speed laws use (docs/math.md §7.2), so they decide
how much a window can say: with fewer than ``MIN_MESSAGES`` of them in it the statistics rest on a
handful of exchanges, which the sweep says in one line on stderr before it runs (``sparse_warning``).
How many there are follows from the scenario alone under the periodic rule: one at each of the
leader's transmit opportunities (``Scenario.opportunities``: every comm period without a medium,
once per TDMA cycle, at its ALOHA points; ``channel.medium``). Under CSMA some are skipped, and
an event trigger (``vehicle.trigger``) has no maximum inter-event time, so there the
opportunities are only an upper bound and the count cannot be known ahead.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from coordinator.scenario.spec import Scenario
from coordinator.studies.statistics import T_EPS
from coordinator.sweep.spec import SweepError

if TYPE_CHECKING:
    from coordinator.sweep.grid import Point

#: Fewest of the leader's messages in the analysis window a sweep does not warn about.
MIN_MESSAGES = 10


@dataclass(frozen=True)
class AnalysisWindow:
    """[``settle_s``, ``until_s``) in s; ``until_s`` None: the run's end."""

    settle_s: float
    until_s: float | None = None

    def bounds(self, sc: Scenario) -> tuple[float, float]:
        """(start, end) of the window in a run of ``sc``, s."""
        return self.settle_s, sc.run.duration if self.until_s is None else self.until_s

    def reaches_end(self, sc: Scenario) -> bool:
        """Whether the window ends with the run (then messages under way at the end count too)."""
        return self.bounds(sc)[1] >= sc.run.duration - T_EPS

    def as_dict(self) -> dict[str, Any]:
        """The ``window`` entry of the sweep's summary: ``{"settle_s", "until_s"}`` (s; "end": each
        run's end)."""
        return {"settle_s": self.settle_s, "until_s": "end" if self.until_s is None else self.until_s}


def check_window(window: AnalysisWindow, pts: Sequence[Point], source: str) -> None:
    """Refuse, in one line naming the first such point, a window that ends after a point's run."""
    if window.until_s is None:
        return
    for i, p in enumerate(pts):
        duration = p.scenario.run.duration
        if window.until_s > duration + T_EPS:
            raise SweepError(
                f"{source}: grid point {i + 1} ({p.label}): analysis.until_s: {window.until_s:g} s is "
                f"past the run's end (run.duration = {duration:g} s); it must be at most that"
            )


@dataclass(frozen=True)
class LeaderExchange:
    """The leader's messages in a window: ``messages`` (exact if ``known``, else at most that many),
    and ``longest_s``, the longest interval between two of its transmit opportunities, s."""

    messages: int
    longest_s: float
    known: bool


def leader_exchange(sc: Scenario, window: AnalysisWindow) -> LeaderExchange:
    """The leader's messages in ``window`` of a run of ``sc`` (module docstring)."""
    rate = sc.run.rate
    opps = sc.opportunities(0) / rate
    a, b = window.bounds(sc)
    n = int(((opps >= a - T_EPS) & (opps < b - T_EPS)).sum())
    longest = float(np.diff(opps).max()) if len(opps) > 1 else sc.run.duration
    known = sc.trigger.rule == "periodic" and sc.channel.medium.access != "csma"
    return LeaderExchange(n, longest, known)


def sparse_warning(window: AnalysisWindow, pts: Sequence[Point]) -> str | None:
    """One line if a point's window holds fewer than ``MIN_MESSAGES`` of the leader's messages
    (or at most that many), or if some points' counts cannot be known ahead; None otherwise."""
    ex = [(p, leader_exchange(p.scenario, window)) for p in pts]
    few = [(p, x) for p, x in ex if x.messages < MIN_MESSAGES]
    unknown = [p for p, x in ex if not x.known and x.messages >= MIN_MESSAGES]
    parts = []
    if few:
        worst, x = min(few, key=lambda px: px[1].messages)
        a, b = window.bounds(worst.scenario)
        parts.append(
            f"the analysis window [{a:g}, {b:g}) s holds fewer than {MIN_MESSAGES} of the leader's "
            f"messages at {len(few)} of {len(pts)} point(s) (fewest: {worst.label}, "
            f"{'' if x.known else 'at most '}{x.messages}, up to {x.longest_s:.3g} s apart)"
        )
    if unknown:
        parts.append(
            f"at {len(unknown)} point(s) (event trigger or CSMA) the leader's messages in the window "
            "cannot be known ahead: no rule has a maximum inter-event time"
        )
    return "shoal: sweep warning: " + "; ".join(parts) if parts else None


def resolved_until(window: AnalysisWindow, pts: Sequence[Point]) -> AnalysisWindow:
    """The window with ``until_s`` stated: the runs' common end if ``until_s`` is the default and
    every point runs as long (else as it is: each run's own end)."""
    ends = {p.scenario.run.duration for p in pts}
    if window.until_s is None and len(ends) == 1:
        return AnalysisWindow(window.settle_s, float(next(iter(ends))))
    return window
