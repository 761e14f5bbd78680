"""The bus of a run: the Transport interface with its in-memory and Zenoh implementations (docs/design.md §2).

Every message of a run goes through a transport: the vehicles' path parameters, the clock's
grants, acks, telemetry, channel events, status and control, and the liveliness tokens that say
who is there. A transport moves opaque payloads (bytes) between publishers and subscribers by key;
it knows nothing of simulated time, delays or loss, which the receive-side channel layer
(``channel.emulation``) applies, nor of authentication, which the ends apply (``Sealed`` on the
way out, ``channel.auth.Verifier`` on the way in), so both implementations carry the same bytes.

The in-memory transport queues what is published and delivers it when its user drains it
(``drain``, on the draining thread): in publication order, to the subscribers matching when each
message is delivered, in subscription order, until the queue is empty (what a subscriber publishes
meanwhile joins the end of the queue). So a publish never runs a subscriber, and one run's
deliveries are always the same, which makes the in-process engine deterministic. The Zenoh
transport publishes reliably with blocking congestion control (docs/zenoh.md rule 2) and calls
subscribers on Zenoh's threads: a callback must only enqueue (docs/zenoh.md §9); its ``drain`` has
nothing to do.
"""

from __future__ import annotations

import functools
import time
from collections import deque
from collections.abc import Callable
from typing import Any, Protocol

from channel.auth import Signer

Callback = Callable[[str, bytes, bytes | None], None]  # (key, payload, attachment)
PresenceCallback = Callable[[str, bool], None]  # (token key, appeared?)


class Declared(Protocol):
    """A subscription or a liveliness token; ``undeclare`` ends it (idempotent)."""

    def undeclare(self) -> None: ...


class Transport(Protocol):
    def publish(self, key: str, payload: bytes, attachment: bytes | None = None, bulk: bool = False) -> None:
        """Publish reliably. ``bulk``: telemetry-class traffic, at a lower priority than the clock and
        the coordination messages (and everything a sender must keep in order with it)."""
        ...

    def subscribe(self, key_expr: str, callback: Callback) -> Declared: ...

    def declare_token(self, key: str) -> Declared:
        """A liveliness token: present while declared and while its process lives."""
        ...

    def subscribe_presence(self, key_expr: str, callback: PresenceCallback) -> Declared:
        """Calls ``callback(key, True)`` for every token present now and every one that appears,
        ``callback(key, False)`` for every one that goes."""
        ...

    def wait_subscribed(self, key: str, timeout: float) -> bool:
        """True once at least one subscriber would receive ``key`` (no startup loss, docs/zenoh.md §8)."""
        ...

    def connected(self) -> bool:
        """False once the router this end reaches the run through is gone."""
        ...

    def drain(self) -> None:
        """Deliver, on this thread, whatever was published and is not delivered yet (the in-memory
        bus's queue, until it is empty); nothing to do where the transport delivers on threads of
        its own (Zenoh)."""
        ...

    def close(self) -> None: ...


class Sealed:
    """Publishes on a transport with the run's authentication tag (``channel.auth``) in every
    attachment, after which ``extra`` bytes may follow; under ``auth.UNSEALED`` the attachment is
    ``extra`` alone, and none where that is empty."""

    def __init__(self, bus: Transport, signer: Signer) -> None:
        self.bus = bus
        self._signer = signer

    def put(self, key: str, payload: bytes, extra: bytes = b"", bulk: bool = False) -> None:
        self.bus.publish(key, payload, self._signer.seal(key, payload, extra) or None, bulk)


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


class _Entry:
    """One subscription, token or presence subscription of a ``MemoryTransport``."""

    def __init__(self, owner: list[Any], item: Any, on_end: Callable[[], None] | None = None) -> None:
        self._owner, self.item, self._on_end = owner, item, on_end
        self.live = True
        owner.append(self)

    def undeclare(self) -> None:
        if self.live:
            self.live = False
            self._owner.remove(self)
            if self._on_end is not None:
                self._on_end()


class MemoryTransport:
    """All participants in one process: ``publish`` queues (key, payload, attachment) for the
    subscribers matching then, ``drain`` delivers the queue in order, what is published meanwhile
    included, until it is empty.

    A subscriber may publish, subscribe or undeclare from inside its callback: each delivery goes
    to the subscribers there when it was published, except those undeclared since. A ``drain``
    called from inside a delivery returns at once (the outer one goes on with the queue). Any
    thread may publish (the queue is a ``deque``); deliveries run on the thread that drains.

    Tokens queue like messages, in the same queue: a presence watcher is told of the tokens there
    when it subscribes, then of every token declared or undeclared after that, in order with the
    messages. So a vehicle that reports a failure on ``status`` and then leaves is heard in that
    order, as it did it (Zenoh promises no order between the two; ``lockstep.Members.last_words``
    covers that).
    """

    def __init__(self) -> None:
        self._subs: list[_Entry] = []
        self._routes: dict[str, tuple[_Entry, ...]] = {}  # key → its subscribers, until they change
        self._tokens: list[_Entry] = []
        self._watchers: list[_Entry] = []
        self._queue: deque[tuple[tuple[_Entry, ...], tuple[Any, ...]]] = deque()  # (to whom, what)
        self._draining = False
        self._closed = False
        self.published = 0

    def publish(self, key: str, payload: bytes, attachment: bytes | None = None, bulk: bool = False) -> None:
        if self._closed:
            raise RuntimeError("publish on a closed MemoryTransport")
        self.published += 1
        route = self._routes.get(key)
        if route is None:
            route = self._routes[key] = tuple(e for e in self._subs if key_matches(e.item[0], key))
        if route:
            self._queue.append((route, (key, payload, attachment)))

    def drain(self) -> None:
        """Deliver the queue, first queued first, until it is empty (class docstring)."""
        if self._draining:
            return
        self._draining = True
        try:
            while self._queue:
                targets, args = self._queue.popleft()
                for e in targets:
                    if e.live:
                        e.item[1](*args)
        finally:
            self._draining = False

    def subscribe(self, key_expr: str, callback: Callback) -> Declared:
        self._routes.clear()
        return _Entry(self._subs, (key_expr, callback), self._routes.clear)

    def declare_token(self, key: str) -> Declared:
        entry = _Entry(self._tokens, key, lambda: self._presence(key, False))
        self._presence(key, True)
        return entry

    def subscribe_presence(self, key_expr: str, callback: PresenceCallback) -> Declared:
        entry = _Entry(self._watchers, (key_expr, callback))
        for t in self._tokens:
            if key_matches(key_expr, t.item):
                self._queue.append(((entry,), (t.item, True)))
        return entry

    def _presence(self, key: str, alive: bool) -> None:
        watchers = tuple(e for e in self._watchers if key_matches(e.item[0], key))
        if watchers:
            self._queue.append((watchers, (key, alive)))

    def wait_subscribed(self, key: str, timeout: float) -> bool:
        return any(key_matches(e.item[0], key) for e in self._subs)

    def connected(self) -> bool:
        return not self._closed

    def close(self) -> None:
        self._closed = True
        self._queue.clear()
        self._routes.clear()
        self._subs.clear()
        self._watchers.clear()
        self._tokens.clear()


class ZenohTransport:
    """Over an open Zenoh session (which the caller owns and closes); one publisher per key."""

    def __init__(self, session: Any) -> None:
        from channel import zconfig  # imports zenoh; the in-memory transport must not need it

        self._zc = zconfig
        self._session = session
        self._pubs: dict[str, Any] = {}
        self._declared: list[Any] = []
        self.published = 0

    def _publisher(self, key: str, bulk: bool = False) -> Any:
        pub = self._pubs.get(key)
        if pub is None:
            pub = self._pubs[key] = self._zc.reliable_publisher(self._session, key, bulk)
        return pub

    def publish(self, key: str, payload: bytes, attachment: bytes | None = None, bulk: bool = False) -> None:
        if attachment is None:
            self._publisher(key, bulk).put(payload)
        else:
            self._publisher(key, bulk).put(payload, attachment=attachment)
        self.published += 1

    def subscribe(self, key_expr: str, callback: Callback) -> Declared:
        return self._keep(self._session.declare_subscriber(key_expr, lambda smp: callback(*_sample(smp))))

    def declare_token(self, key: str) -> Declared:
        return self._keep(self._session.liveliness().declare_token(key))

    def subscribe_presence(self, key_expr: str, callback: PresenceCallback) -> Declared:
        put = self._zc.zenoh.SampleKind.PUT
        return self._keep(
            self._session.liveliness().declare_subscriber(
                key_expr, lambda smp: callback(str(smp.key_expr), smp.kind == put), history=True
            )
        )

    def _keep(self, entity: Any) -> _Once:
        once = _Once(entity)
        self._declared.append(once)
        return once

    def wait_subscribed(self, key: str, timeout: float) -> bool:
        pub = self._publisher(key)
        deadline = time.monotonic() + timeout
        while not self._zc.is_matched(pub):
            if time.monotonic() > deadline:
                return False
            time.sleep(0.001)  # Zenoh offers no matching-status wait in Python that times out
        return True

    def connected(self) -> bool:
        return bool(list(self._session.info.routers_zid()))

    def drain(self) -> None:
        """Nothing to deliver here: Zenoh calls the subscribers on its own threads."""

    def close(self) -> None:
        for d in reversed(self._declared):
            d.undeclare()
        for pub in self._pubs.values():
            pub.undeclare()
        self._declared.clear()
        self._pubs.clear()


class _Once:
    """A Zenoh entity that may be undeclared by its user and again by the transport's ``close``."""

    def __init__(self, entity: Any) -> None:
        self._entity: Any = entity

    def undeclare(self) -> None:
        if self._entity is not None:
            entity, self._entity = self._entity, None
            entity.undeclare()


def _sample(smp: Any) -> tuple[str, bytes, bytes | None]:
    att = smp.attachment
    return str(smp.key_expr), smp.payload.to_bytes(), None if att is None else att.to_bytes()
