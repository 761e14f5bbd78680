"""Message authentication of a distributed run: a keyed MAC under a per-run key, in the Zenoh attachment.

docs/design.md §4 and §10. The router keeps out processes without the run's credentials; this layer
keeps out messages that no process of the run wrote, from whoever reached the bus anyway. Every
message a shoal process publishes on ``shoal/<run>/**`` carries, in its attachment::

    tag (16 bytes) | counter (8 bytes, big-endian) | extra (the sender's position on auv/<i>/s, or nothing)

``tag`` is keyed BLAKE2b with a 128-bit output (RFC 7693 §2.5, BLAKE2's own MAC mode) of the key
expression, the counter, the extra bytes and the payload, each length-prefixed, so no byte can move
between fields. It is one call into the hash library: for the small messages that make most of the
traffic (path parameters, grants, acks, heartbeats; every receiver checks each) it costs a third of
HMAC-SHA256, for a 3 kB telemetry block about the same (BENCHMARKS.md §11). The
counter counts the messages of one publisher on one key from 1, so a receiver refuses a replayed
copy of an authentic message: each key has exactly one publisher in a run, and Zenoh delivers the
messages of one publisher in order (docs/zenoh.md §12). The key is 32 random bytes per run, handed to
the children in the environment (``SHOAL_RUN_KEY``, hex) like the Zenoh credentials, never on a
command line (docs/zenoh.md §13).

A rejected message is counted by reason and dropped; it never stops a process (docs/design.md §4).

The key ``UNSEALED`` (None) is that of a bus no other process can reach, the in-process engine's
in-memory bus (docs/design.md §7): a ``Signer`` under it seals nothing (the attachment is the
extra bytes alone) and a ``Verifier`` checks only sizes. What travels there was published by the
process itself, so a tag would authenticate nothing.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import threading
from collections import Counter

KEY_BYTES = 32
TAG_BYTES = 16
COUNTER_BYTES = 8
HEAD_BYTES = TAG_BYTES + COUNTER_BYTES
KEY_ENV = "SHOAL_RUN_KEY"

# why a message was dropped before anyone read it (the order is the order of the checks)
OVERSIZED, UNAUTHENTICATED, REPLAYED, WRONG_SENDER, MALFORMED = (
    "oversized", "unauthenticated", "replayed", "wrong_sender", "malformed",
)  # fmt: skip
REASONS = (OVERSIZED, UNAUTHENTICATED, REPLAYED, WRONG_SENDER, MALFORMED)
UNSEALED = None  # the key of a bus only this process reaches: nothing sealed, nothing verified


class Rejected(ValueError):
    """A message failed a check; ``reason`` is one of ``REASONS``."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


def new_key() -> bytes:
    return secrets.token_bytes(KEY_BYTES)


def key_from_env(environ: dict[str, str] | None = None) -> bytes:
    """The run key from ``SHOAL_RUN_KEY``; a missing or malformed one is an error naming the variable."""
    text = (os.environ if environ is None else environ).get(KEY_ENV, "")
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise ValueError(
            f"{KEY_ENV}: needs the run's {KEY_BYTES}-byte message key as hex (`shoal run` sets it for "
            f"its children; to join by hand, copy the coordinator's), got {len(text)} characters"
        )
    return key


def _tag(key: bytes, topic: str, counter: bytes, extra: bytes, payload: bytes) -> bytes:
    t = topic.encode()
    msg = b"".join((len(t).to_bytes(4, "big"), t, counter, len(extra).to_bytes(4, "big"), extra, payload))
    return hashlib.blake2b(msg, key=key, digest_size=TAG_BYTES).digest()


def _checked(key: bytes | None) -> bytes | None:
    if key is not UNSEALED and len(key) != KEY_BYTES:
        raise ValueError(f"the run key must be {KEY_BYTES} bytes, got {len(key)}")
    return key


class Signer:
    """Seals what one process publishes: one counter per key expression (``UNSEALED``: nothing)."""

    def __init__(self, key: bytes | None) -> None:
        self._key = _checked(key)
        self._counters: dict[str, int] = {}

    def seal(self, topic: str, payload: bytes, extra: bytes = b"") -> bytes:
        """The attachment that authenticates ``payload`` (with ``extra``) on ``topic``; unsealed,
        ``extra`` alone."""
        if self._key is None:
            return extra
        n = self._counters.get(topic, 0) + 1
        self._counters[topic] = n
        counter = n.to_bytes(COUNTER_BYTES, "big")
        return _tag(self._key, topic, counter, extra, payload) + counter + extra


class Verifier:
    """Opens what one process receives; keeps the last counter seen per key expression and counts
    every rejection by reason (``rejected``). Safe to call from several threads (the transport's
    receive threads open, the main thread counts). Under ``UNSEALED`` it checks only the size,
    and the whole attachment is the extra bytes."""

    def __init__(self, key: bytes | None) -> None:
        self._key = _checked(key)
        self._last: dict[str, int] = {}
        self.rejected: Counter[str] = Counter()
        self._lock = threading.Lock()

    def open(self, topic: str, payload: bytes, attachment: bytes | None, max_bytes: int) -> bytes:
        """The extra bytes of an authentic, fresh message of at most ``max_bytes``; raises ``Rejected``
        (and counts it) otherwise."""
        if self._key is None:
            if len(payload) <= max_bytes:
                return attachment or b""
            self.count(OVERSIZED)
            raise Rejected(OVERSIZED, f"{len(payload)} bytes on {topic}, at most {max_bytes}")
        with self._lock:
            return self._open(topic, payload, attachment, max_bytes)

    def _open(self, topic: str, payload: bytes, attachment: bytes | None, max_bytes: int) -> bytes:
        assert self._key is not None
        try:
            if len(payload) > max_bytes:
                raise Rejected(OVERSIZED, f"{len(payload)} bytes on {topic}, at most {max_bytes}")
            if attachment is None or len(attachment) < HEAD_BYTES:
                raise Rejected(UNAUTHENTICATED, f"no authentication tag on {topic}")
            tag, counter, extra = (
                attachment[:TAG_BYTES], attachment[TAG_BYTES:HEAD_BYTES], attachment[HEAD_BYTES:],
            )  # fmt: skip
            if not hmac.compare_digest(tag, _tag(self._key, topic, counter, extra, payload)):
                raise Rejected(UNAUTHENTICATED, f"bad authentication tag on {topic}")
            n = int.from_bytes(counter, "big")
            if n <= self._last.get(topic, 0):
                raise Rejected(REPLAYED, f"counter {n} on {topic}, already saw {self._last[topic]}")
        except Rejected as exc:
            self.rejected[exc.reason] += 1
            raise
        self._last[topic] = n
        return extra

    def count(self, reason: str) -> None:
        """Count a rejection found after ``open`` (a wrong sender, a payload that does not decode)."""
        with self._lock:
            self.rejected[reason] += 1

    def counts(self) -> dict[str, int]:
        """Rejections so far, by reason (reasons never seen are left out)."""
        with self._lock:
            return {r: self.rejected[r] for r in REASONS if self.rejected[r]}
