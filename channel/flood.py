"""Flood control: how much of what fails authentication a process keeps a record of.

docs/design.md §10. Every process of a run checks every message at the door, in the transport's
receive thread (``channel.auth``), so what fails never reaches its main loop, whatever the rate.
What remains is the record: the recorder keeps every refused sample in the run log, which a flood
would grow without bound. ``RateGate`` is a token bucket per key expression: up to ``burst``
samples at once and ``rate`` per second on average are recorded, the rest only counted.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

RECORD_RATE = 64.0  # refused samples recorded per second and key, on average …
RECORD_BURST = 1024.0  # … and at most this many at once


@dataclass
class RateGate:
    """A token bucket per key: ``admit(key)`` is True for at most ``burst`` calls at once and
    ``rate`` per second (of ``now``, s) on average, per key; ``refused`` counts the others by key."""

    rate: float = RECORD_RATE
    burst: float = RECORD_BURST
    now: Callable[[], float] = time.monotonic
    refused: Counter[str] = field(default_factory=Counter)
    _buckets: dict[str, tuple[float, float]] = field(default_factory=dict, repr=False)  # tokens, when
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def __post_init__(self) -> None:
        if not (self.rate > 0 and self.burst >= 1):
            raise ValueError(f"RateGate needs rate > 0 and burst >= 1, got {self.rate}, {self.burst}")

    def admit(self, key: str) -> bool:
        with self._lock:
            t = self.now()
            tokens, then = self._buckets.get(key, (self.burst, t))
            tokens = min(self.burst, tokens + (t - then) * self.rate)
            ok = tokens >= 1.0
            self._buckets[key] = (tokens - 1.0 if ok else tokens, t)
            if not ok:
                self.refused[key] += 1
            return ok
