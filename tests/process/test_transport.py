"""One test suite, both Transport implementations: in-memory and real localhost Zenoh."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
import zenoh

from channel.transport import MemoryTransport, Transport, ZenohTransport
from channel.zconfig import listen_locators, local_config

pytestmark = pytest.mark.timeout(60)


class Pair:
    """A publishing side and a subscribing side (the same object for the in-memory transport)."""

    def __init__(self, pub: Transport, sub: Transport, closers: list[Any]) -> None:
        self.pub, self.sub, self._closers = pub, sub, closers

    def close(self) -> None:
        for c in self._closers:
            c.close()


@pytest.fixture(params=["memory", "zenoh"])
def pair(request: pytest.FixtureRequest) -> Iterator[Pair]:
    if request.param == "memory":
        t = MemoryTransport()
        p = Pair(t, t, [t])
    else:
        router = zenoh.open(
            local_config("router", listen=["tcp/127.0.0.1:0"], adminspace=True, lease_ms=None)
        )
        loc = listen_locators(router)
        a = zenoh.open(local_config("client", connect=loc))
        b = zenoh.open(local_config("client", connect=loc))
        ta, tb = ZenohTransport(a), ZenohTransport(b)
        p = Pair(ta, tb, [ta, tb, a, b, router])
    try:
        yield p
    finally:
        p.close()


class Inbox:
    def __init__(self) -> None:
        self.items: list[tuple[str, bytes]] = []
        self.attachments: list[bytes | None] = []
        self.cond = threading.Condition()

    def __call__(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        with self.cond:
            self.items.append((key, payload))
            self.attachments.append(attachment)
            self.cond.notify_all()

    def wait(self, n: int, timeout: float = 10.0) -> list[tuple[str, bytes]]:
        deadline = time.monotonic() + timeout
        with self.cond:
            while len(self.items) < n:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self.cond.wait(left)
            return list(self.items)


def test_payloads_arrive_byte_exact_and_in_order(pair: Pair) -> None:
    got = Inbox()
    pair.sub.subscribe("shoal/r/auv/*/s", got)
    assert pair.pub.wait_subscribed("shoal/r/auv/1/s", 10.0)
    payloads = [bytes([i % 256]) * (1 + i % 70) for i in range(200)]
    for p in payloads:
        pair.pub.publish("shoal/r/auv/1/s", p)
    pair.sub.drain()  # the in-memory bus delivers here; Zenoh already does
    items = got.wait(200)
    assert [p for _, p in items] == payloads
    assert {k for k, _ in items} == {"shoal/r/auv/1/s"}


def test_only_matching_keys_are_delivered(pair: Pair) -> None:
    got = Inbox()
    pair.sub.subscribe("shoal/r/auv/*/s", got)
    assert pair.pub.wait_subscribed("shoal/r/auv/2/s", 10.0)
    pair.pub.publish("shoal/r/auv/2/ack", b"no")
    pair.pub.publish("shoal/other/auv/2/s", b"no")
    pair.pub.publish("shoal/r/auv/2/s", b"yes")
    pair.sub.drain()  # the in-memory bus delivers here; Zenoh already does
    items = got.wait(1)
    assert items == [("shoal/r/auv/2/s", b"yes")]


def test_no_subscriber_means_not_subscribed(pair: Pair) -> None:
    assert not pair.pub.wait_subscribed("shoal/nobody/auv/0/s", 0.2)


def test_attachments_travel_beside_the_payload(pair: Pair) -> None:
    got = Inbox()
    pair.sub.subscribe("shoal/r/auv/*/s", got)
    assert pair.pub.wait_subscribed("shoal/r/auv/3/s", 10.0)
    pair.pub.publish("shoal/r/auv/3/s", b"p1", b"pos")
    pair.pub.publish("shoal/r/auv/3/s", b"p2")
    pair.sub.drain()  # the in-memory bus delivers here; Zenoh already does
    got.wait(2)
    assert got.attachments == [b"pos", None]
