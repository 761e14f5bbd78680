"""The Transport interface and its in-memory implementation (DESIGN.md §2, STYLE.md §8).

A transport moves opaque payloads (bytes) between publishers and subscribers by key; it knows
nothing of simulated time, delays or loss, which the receive-side channel layer
(``channel.emulation``) applies. The in-memory transport delivers synchronously, in publication
order, to subscribers in subscription order, which makes the in-process engine deterministic.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

Callback = Callable[[str, bytes], None]


class Transport(Protocol):
    def publish(self, key: str, payload: bytes) -> None: ...

    def subscribe(self, key_expr: str, callback: Callback) -> None: ...

    def close(self) -> None: ...


def key_matches(key_expr: str, key: str) -> bool:
    """Zenoh-style matching for the subset shoal uses: ``*`` is one chunk, a trailing ``**`` any rest."""
    exp, parts = key_expr.split("/"), key.split("/")
    for i, e in enumerate(exp):
        if e == "**":
            return i == len(exp) - 1
        if i >= len(parts) or (e != "*" and e != parts[i]):
            return False
    return len(exp) == len(parts)


class MemoryTransport:
    """All participants in one process; ``publish`` calls every matching subscriber at once."""

    def __init__(self) -> None:
        self._subs: list[tuple[str, Callback]] = []
        self._closed = False
        self.published = 0

    def publish(self, key: str, payload: bytes) -> None:
        if self._closed:
            raise RuntimeError("publish on a closed MemoryTransport")
        self.published += 1
        for expr, cb in self._subs:
            if key_matches(expr, key):
                cb(key, payload)

    def subscribe(self, key_expr: str, callback: Callback) -> None:
        self._subs.append((key_expr, callback))

    def close(self) -> None:
        self._closed = True
        self._subs.clear()
