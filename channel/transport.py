"""The Transport interface with its in-memory and Zenoh implementations (docs/design.md §2).

A transport moves opaque payloads (bytes) between publishers and subscribers by key; it knows
nothing of simulated time, delays or loss, which the receive-side channel layer
(``channel.emulation``) applies. The in-memory transport delivers synchronously, in publication
order, to subscribers in subscription order, which makes the in-process engine deterministic.
The Zenoh transport publishes reliably with blocking congestion control (docs/zenoh.md rule 2) and
calls subscribers on Zenoh's threads: a callback must only enqueue (docs/zenoh.md §9).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any, Protocol

Callback = Callable[[str, bytes, bytes | None], None]  # (key, payload, attachment)


class Transport(Protocol):
    def publish(self, key: str, payload: bytes, attachment: bytes | None = None) -> None: ...

    def subscribe(self, key_expr: str, callback: Callback) -> None: ...

    def wait_subscribed(self, key: str, timeout: float) -> bool:
        """True once at least one subscriber would receive ``key`` (no startup loss, docs/zenoh.md §8)."""
        ...

    def close(self) -> None: ...


@functools.lru_cache(maxsize=4096)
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

    def publish(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        if self._closed:
            raise RuntimeError("publish on a closed MemoryTransport")
        self.published += 1
        for expr, cb in self._subs:
            if key_matches(expr, key):
                cb(key, payload, attachment)

    def subscribe(self, key_expr: str, callback: Callback) -> None:
        self._subs.append((key_expr, callback))

    def wait_subscribed(self, key: str, timeout: float) -> bool:
        return any(key_matches(expr, key) for expr, _ in self._subs)

    def close(self) -> None:
        self._closed = True
        self._subs.clear()


class ZenohTransport:
    """Over an open Zenoh session (which the caller owns and closes); one publisher per key."""

    def __init__(self, session: Any) -> None:
        from channel import zconfig  # imports zenoh; the in-memory transport must not need it

        self._zc = zconfig
        self._session = session
        self._pubs: dict[str, Any] = {}
        self._subs: list[Any] = []
        self.published = 0

    def _publisher(self, key: str) -> Any:
        pub = self._pubs.get(key)
        if pub is None:
            pub = self._zc.reliable_publisher(self._session, key)
            self._pubs[key] = pub
        return pub

    def publish(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        if attachment is None:
            self._publisher(key).put(payload)
        else:
            self._publisher(key).put(payload, attachment=attachment)
        self.published += 1

    def subscribe(self, key_expr: str, callback: Callback) -> None:
        self._subs.append(self._session.declare_subscriber(key_expr, lambda smp: callback(*_sample(smp))))

    def wait_subscribed(self, key: str, timeout: float) -> bool:
        pub = self._publisher(key)
        deadline = time.monotonic() + timeout
        while not self._zc.is_matched(pub):
            if time.monotonic() > deadline:
                return False
            time.sleep(0.001)
        return True

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        for pub in self._pubs.values():
            pub.undeclare()
        self._subs.clear()
        self._pubs.clear()


def _sample(smp: Any) -> tuple[str, bytes, bytes | None]:
    att = smp.attachment
    return str(smp.key_expr), smp.payload.to_bytes(), None if att is None else att.to_bytes()
