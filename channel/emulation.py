"""The receive-side channel layer: between a vehicle's subscriber and its controller's inbox.

DESIGN.md §6. Every received payload is decoded (an invalid one is counted and dropped), given a
delivery step in simulated time by the channel model, and queued; ``advance(k)`` delivers what has
arrived by step k, the newest sequence number of each sender winning over late arrivals. The
follower's estimate of a neighbour's parameter is the last delivered value extrapolated with a
nominal rate (or held), and its age of information is reported.

Time is counted in integer control steps (t_k = k / rate), so delivery decisions never depend on
floating-point rounding and are identical in every engine. This issue ships the ``ideal`` model
(every message delivered one step after sending); delay and loss models come with CHANNELS.md.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

from channel.wire import PathParam, WireError, decode

Estimate = Literal["extrapolate", "hold"]


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """Channel parameters (DESIGN.md §6: the ``ideal`` channel is a 10 Hz exchange, one-step delay)."""

    model: Literal["ideal"] = "ideal"
    comm_period: float = 0.1  # s, every vehicle's send period
    estimate: Estimate = "extrapolate"  # ŝ_j = s_j + ṡ_j,nom (t − t_sent), or hold the last value

    def __post_init__(self) -> None:
        if self.model != "ideal":
            raise ValueError(f"ChannelSpec.model: only 'ideal' is implemented, got {self.model!r}")
        if not self.comm_period > 0:
            raise ValueError(f"ChannelSpec.comm_period must be > 0 s, got {self.comm_period}")
        if self.estimate not in ("extrapolate", "hold"):
            raise ValueError(f"ChannelSpec.estimate must be 'extrapolate' or 'hold', got {self.estimate!r}")

    def period_steps(self, rate: int) -> int:
        """The send period in control steps; it must be a whole number of steps."""
        n = round(self.comm_period * rate)
        if n < 1 or abs(n - self.comm_period * rate) > 1e-9 * rate:
            raise ValueError(
                f"comm_period {self.comm_period} s is not a whole number of steps at {rate} steps/s"
            )
        return n


@dataclass
class ChannelStats:
    received: int = 0
    received_from: dict[int, int] = field(default_factory=dict)  # per sender, valid messages received
    delivered: int = 0
    superseded: int = 0  # arrived after a newer message of the same sender
    invalid: int = 0
    last_error: str = ""


DELIVERED, SUPERSEDED = 0, 1  # outcome codes of a channel event


class ChannelEvent(NamedTuple):
    """One decision of the channel layer about one message (DESIGN.md §6: logged for the recorder)."""

    src: int
    seq: int
    t_sent: float  # s
    step: int  # control step at which it was decided (delivered or dropped)
    outcome: int  # DELIVERED or SUPERSEDED


class _Known(NamedTuple):
    seq: int  # −1 for the prior
    t: float  # time of sending, s
    s: float


@dataclass(order=True)
class _Pending:
    step: int
    src: int
    seq: int
    msg: PathParam = field(compare=False)


class Inbox:
    """One receiver's channel layer and inbox (owned by its vehicle)."""

    def __init__(self, dst: int, rate: int, spec: ChannelSpec, prior: dict[int, float] | None = None) -> None:
        """``prior`` = {src: s_src(0)}: what every vehicle knows before any message (the initial s)."""
        self.dst = dst
        self.rate = rate
        self.spec = spec
        self.latest: dict[int, _Known] = {src: _Known(-1, 0.0, s0) for src, s0 in (prior or {}).items()}
        self.stats = ChannelStats()
        self._pending: list[_Pending] = []
        self._events: list[ChannelEvent] = []

    def on_payload(self, payload: bytes) -> None:
        """A payload arrived from the transport: decode, apply the channel model, queue it."""
        try:
            m = decode(payload)
        except WireError as exc:
            self.stats.invalid += 1
            self.stats.last_error = str(exc)
            return
        if m.src == self.dst:
            return
        self.stats.received += 1
        self.stats.received_from[m.src] = self.stats.received_from.get(m.src, 0) + 1
        sent_step = round(m.t * self.rate)
        heapq.heappush(self._pending, _Pending(sent_step + 1, m.src, m.seq, m))  # ideal: one step

    def advance(self, k: int) -> None:
        """Deliver every message whose delivery step is ≤ k (in (step, src, seq) order)."""
        pend = self._pending
        while pend and pend[0].step <= k:
            p = heapq.heappop(pend)
            old = self.latest.get(p.src)
            if old is not None and old.seq >= p.seq:
                self.stats.superseded += 1
                self._events.append(ChannelEvent(p.src, p.seq, p.msg.t, k, SUPERSEDED))
                continue
            self.latest[p.src] = _Known(p.seq, p.msg.t, p.msg.s)
            self.stats.delivered += 1
            self._events.append(ChannelEvent(p.src, p.seq, p.msg.t, k, DELIVERED))

    def drain_events(self) -> list[ChannelEvent]:
        """The channel decisions taken since the last call, in the order they were taken."""
        out, self._events = self._events, []
        return out

    def estimate(self, src: int, t: float, nominal_rate: Callable[[float], float]) -> tuple[float, float]:
        """(ŝ_src at t, age of information t − t_sent in s) from the last delivered message."""
        m = self.latest[src]
        age = t - m.t
        if self.spec.estimate == "hold":
            return m.s, age
        return m.s + nominal_rate(m.s) * age, age
