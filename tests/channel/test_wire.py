"""docs/design.md §4: the coordination message on the wire — golden bytes and strict decoding."""

from __future__ import annotations

import math

import msgpack
import pytest

from channel.wire import MAX_MESSAGE_BYTES, PathParam, WireError, decode, encode

# msgpack by hand: fixmap(6); "v": 1; "k": "s"; "src": 3; "seq": 7; "t": float64 0.5; "s": float64 12.25
GOLDEN = "86a17601a16ba173a373726303a373657107a174cb3fe0000000000000a173cb4028800000000000"


def test_golden_bytes() -> None:
    assert encode(PathParam(src=3, seq=7, t=0.5, s=12.25)).hex() == GOLDEN


def test_round_trip_is_exact() -> None:
    m = PathParam(src=2, seq=123456, t=149.9, s=math.pi * 1e3)
    data = encode(m)
    assert decode(data) == m
    assert len(data) <= MAX_MESSAGE_BYTES


def _raw(**changes: object) -> bytes:
    d: dict[str, object] = {"v": 1, "k": "s", "src": 1, "seq": 2, "t": 0.5, "s": 1.0}
    d.update(changes)
    for k in [k for k, v in d.items() if v is ...]:
        del d[k]
    return msgpack.packb(d, use_bin_type=True)


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        (_raw(v=2), "schema version 2 not supported"),
        (_raw(v=True), "schema version"),
        (_raw(k="x"), "unknown message kind"),
        (_raw(extra=1), "expected keys"),
        (_raw(s=...), "expected keys"),
        (_raw(s=float("nan")), "s: must be finite"),
        (_raw(t=float("inf")), "t: must be finite"),
        (_raw(t=-1.0), "t: must be >= 0"),
        (_raw(s=3), "s: must be a float, got int"),
        (_raw(src=True), "src: must be an integer, got bool"),
        (_raw(src=5000), "src: must lie in [0, 1023]"),
        (_raw(seq=-1), "seq: must lie in"),
        (_raw(src="1"), "src: must be an integer, got str"),
        (msgpack.packb([1, 2, 3]), "expected a map"),
        (b"\xc1\xc1", "not msgpack"),
        (b"\x92", "not msgpack"),
        (b"x" * (MAX_MESSAGE_BYTES + 1), "payload too large"),
    ],
)
def test_decode_rejects(payload: bytes, message: str) -> None:
    with pytest.raises(WireError, match=message.replace("[", r"\[").replace("]", r"\]")):
        decode(payload)


def test_the_message_refuses_bad_values_at_construction() -> None:
    with pytest.raises(WireError, match="s: must be finite"):
        PathParam(0, 0, 0.0, float("nan"))


def test_runtime_messages_round_trip_and_reject_garbage() -> None:
    from channel.wire import Ack, Control, Events, Grant, Telemetry, decode_runtime, encode_runtime

    for m in (
        Grant(3, 101, 201, (2, 5, 0)),
        Ack(1, 3, 9, 18, 1, 0),
        Telemetry(2, 3, 101, 201, 2, b"\x00" * 32, (1.0, 2.0, 3.0)),
        Telemetry(2, 3, 101, 201, 2, b"\x00" * 32, (1.0, 2.0, 3.0), (0.5,), (("unauthenticated", 4),)),
        Control("stop", "done"),
        Events(1, 4, ((0, 7, 0.7, 701, 0, 0.001), (2, 7, 0.7, 701, 1, 0.34))),
    ):
        assert decode_runtime(encode_runtime(m)) == m
    bad = [
        msgpack.packb({"v": 1, "k": "clock", "w": 0, "k0": 5, "k1": 5, "front": []}),  # empty window
        msgpack.packb({"v": 1, "k": "tel", "src": 0, "w": 0, "k0": 0, "k1": 1, "nf": 3, "rows": b"\x00" * 16,
                       "tmax": [0.0, 0.0, 0.0], "st": [], "rej": {}}),  # not whole rows
        msgpack.packb({"v": 1, "k": "tel", "src": 0, "w": 0, "k0": 0, "k1": 1, "nf": 2, "rows": b"\x00" * 16,
                       "tmax": [0.0, 0.0, 0.0], "st": [], "rej": {"replayed": -1}}),  # negative count
        msgpack.packb({"v": 1, "k": "ctl", "cmd": "reboot", "why": ""}),
        msgpack.packb({"v": 1, "k": "ev", "dst": 0, "w": 0, "rows": [[0, 1, 2, 3, 4, 0.5]]}),  # int t_sent
    ]  # fmt: skip
    for payload in bad:
        with pytest.raises(WireError):
            decode_runtime(payload)


def test_peek_start_reads_k0_of_grants_and_telemetry_only() -> None:
    """The log's simulated-time stamp: k0 of a grant or telemetry block from the first bytes,
    exactly what a full decode gives; nothing for other messages, truncated or foreign bytes."""
    from channel.wire import Ack, Events, Grant, Telemetry, decode_runtime, encode_runtime, peek_start

    for m in (
        Grant(3, 101, 201, (2, 5, 0)),
        Grant(2**31, 2**52, 2**53 - 1, tuple(range(1024))),
        Telemetry(1023, 2**40, 7, 8, 2, b"\x00" * 4096, (1.0, 2.0, 3.0), (0.5,) * 40),
    ):
        data = encode_runtime(m)
        assert peek_start(data) == decode_runtime(data).k0  # type: ignore[union-attr]
    for data in (
        encode_runtime(Ack(1, 3, 9, 18, 1, 0)),
        encode_runtime(Events(1, 4, ())),
        encode_runtime(Grant(3, 101, 201, (2,)))[:12],  # cut before k0
        msgpack.packb({"v": 2, "k": "clock", "w": 0, "k0": 5}),  # another schema
        msgpack.packb({"v": True, "k": "tel", "src": 0, "w": 0, "k0": 5}),
        msgpack.packb({"v": 1, "k": "tel", "src": 0, "w": 0, "k0": -1}),
        msgpack.packb({"v": 1, "k": "tel", "src": 0, "w": 0, "k0": 1.5}),
        msgpack.packb([1, "clock", 0, 5]),
        b"",
        b"\xc1" * 64,
    ):
        assert peek_start(data) is None, data
