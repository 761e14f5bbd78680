"""The bounds of message authentication (docs/design.md §10): ``max_bytes`` is the largest payload
that passes ("at most"), and a counter passes only if it is above every counter seen on its key,
so each authentic message is accepted once and its copies never."""

from __future__ import annotations

import pytest

from channel import auth

KEY = bytes(range(32))
TOPIC = "shoal/abc/auv/0/s"


@pytest.mark.parametrize("limit", [1, 64, 3000])
def test_a_payload_of_exactly_max_bytes_passes_and_one_more_does_not(limit: int) -> None:
    s, v = auth.Signer(KEY), auth.Verifier(KEY)
    ok = b"x" * limit
    assert v.open(TOPIC, ok, s.seal(TOPIC, ok), limit) == b""
    big = b"x" * (limit + 1)
    with pytest.raises(auth.Rejected, match="oversized"):
        v.open(TOPIC, big, s.seal(TOPIC, big), limit)
    assert v.counts() == {auth.OVERSIZED: 1}


def test_every_copy_of_an_authentic_message_is_refused_and_only_the_original_passes() -> None:
    s, v = auth.Signer(KEY), auth.Verifier(KEY)
    sealed = [(bytes([k]), s.seal(TOPIC, bytes([k]))) for k in range(5)]
    accepted = 0
    for payload, att in sealed + sealed[::-1] + sealed:  # originals, then copies in any order
        try:
            v.open(TOPIC, payload, att, 64)
            accepted += 1
        except auth.Rejected as exc:
            assert exc.reason == auth.REPLAYED
    assert accepted == 5 and v.counts() == {auth.REPLAYED: 10}
