"""channel/auth.py: the keyed MAC in the attachment (docs/design.md §4, §10), what passes and what fails."""

from __future__ import annotations

import hashlib

import pytest

from channel import auth

KEY = bytes(range(32))
TOPIC = "shoal/abc/auv/1/s"


def test_a_sealed_message_opens_with_its_extra_bytes() -> None:
    att = auth.Signer(KEY).seal(TOPIC, b"payload", b"position")
    assert len(att) == auth.HEAD_BYTES + len(b"position")
    assert auth.Verifier(KEY).open(TOPIC, b"payload", att, 64) == b"position"


def test_the_tag_is_keyed_blake2b_of_every_field_length_prefixed() -> None:
    """An independent computation of the tag from the module docstring's layout."""
    att = auth.Signer(KEY).seal(TOPIC, b"p", b"xy")
    counter = (1).to_bytes(8, "big")
    t = TOPIC.encode()
    msg = len(t).to_bytes(4, "big") + t + counter + (2).to_bytes(4, "big") + b"xy" + b"p"
    assert att == hashlib.blake2b(msg, key=KEY, digest_size=16).digest() + counter + b"xy"


@pytest.mark.parametrize(
    "change",
    ["payload", "topic", "counter", "extra", "tag", "key", "none", "short"],
)
def test_any_change_makes_it_unauthenticated(change: str) -> None:
    att = auth.Signer(KEY).seal(TOPIC, b"payload", b"position")
    topic, payload, key = TOPIC, b"payload", KEY
    if change == "payload":
        payload = b"paylaod"
    elif change == "topic":
        topic = "shoal/abc/auv/2/s"  # a message moved to another vehicle's key
    elif change == "counter":
        att = att[: auth.TAG_BYTES] + (5).to_bytes(8, "big") + att[auth.HEAD_BYTES :]
    elif change == "extra":
        att = att[:-1] + b"X"
    elif change == "tag":
        att = bytes([att[0] ^ 1]) + att[1:]
    elif change == "key":
        key = bytes(32)
    elif change == "none":
        att = None  # type: ignore[assignment]
    else:
        att = att[: auth.HEAD_BYTES - 1]
    v = auth.Verifier(key)
    with pytest.raises(auth.Rejected) as exc:
        v.open(topic, payload, att, 64)
    assert exc.value.reason == auth.UNAUTHENTICATED
    assert v.counts() == {auth.UNAUTHENTICATED: 1}


def test_a_replay_is_refused_but_the_next_message_passes() -> None:
    s, v = auth.Signer(KEY), auth.Verifier(KEY)
    first = s.seal(TOPIC, b"a")
    second = s.seal(TOPIC, b"b")
    assert v.open(TOPIC, b"a", first, 64) == b""
    assert v.open(TOPIC, b"b", second, 64) == b""
    for payload, att in ((b"a", first), (b"b", second)):
        with pytest.raises(auth.Rejected, match="replayed"):
            v.open(TOPIC, payload, att, 64)
    assert v.open(TOPIC, b"c", s.seal(TOPIC, b"c"), 64) == b""
    other = "shoal/abc/clock"  # counters are per key: another key starts at 1
    assert v.open(other, b"g", s.seal(other, b"g"), 64) == b""
    assert v.counts() == {auth.REPLAYED: 2}


def test_a_refused_message_does_not_advance_the_counter() -> None:
    s, v = auth.Signer(KEY), auth.Verifier(KEY)
    forged = bytes(auth.TAG_BYTES) + (10**6).to_bytes(8, "big")
    with pytest.raises(auth.Rejected):
        v.open(TOPIC, b"x", forged, 64)
    assert v.open(TOPIC, b"x", s.seal(TOPIC, b"x"), 64) == b""  # counter 1 still fresh


def test_size_is_checked_before_anything_else() -> None:
    v = auth.Verifier(KEY)
    with pytest.raises(auth.Rejected) as exc:
        v.open(TOPIC, b"x" * 65, None, 64)
    assert exc.value.reason == auth.OVERSIZED
    v.count(auth.MALFORMED)
    assert v.counts() == {auth.OVERSIZED: 1, auth.MALFORMED: 1}


def test_the_key_comes_from_the_environment_or_a_clear_error() -> None:
    assert auth.key_from_env({auth.KEY_ENV: KEY.hex()}) == KEY
    for bad in ({}, {auth.KEY_ENV: "zz"}, {auth.KEY_ENV: KEY.hex()[:-2]}):
        with pytest.raises(ValueError, match=auth.KEY_ENV):
            auth.key_from_env(bad)
    with pytest.raises(ValueError, match="32 bytes"):
        auth.Signer(b"short")
    assert auth.new_key() != auth.new_key() and len(auth.new_key()) == auth.KEY_BYTES


def test_unsealed_signer_adds_nothing_but_the_extra_bytes() -> None:
    s = auth.Signer(auth.UNSEALED)
    assert s.seal("shoal/r/clock", b"payload") == b""
    assert s.seal("shoal/r/auv/0/s", b"payload", b"position") == b"position"


def test_unsealed_verifier_checks_only_the_size() -> None:
    v = auth.Verifier(auth.UNSEALED)
    assert v.open("shoal/r/auv/0/s", b"p" * 8, b"position", 8) == b"position"
    assert v.open("shoal/r/clock", b"p", None, 8) == b""
    with pytest.raises(auth.Rejected) as exc:
        v.open("shoal/r/clock", b"p" * 9, None, 8)
    assert exc.value.reason == auth.OVERSIZED and v.counts() == {auth.OVERSIZED: 1}


def test_a_key_of_the_wrong_length_is_still_refused() -> None:
    with pytest.raises(ValueError, match="32 bytes"):
        auth.Verifier(b"")
    with pytest.raises(ValueError, match="32 bytes"):
        auth.Signer(b"short")
