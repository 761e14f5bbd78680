"""The coordination message on the wire: msgpack, a schema version, strict validation.

The only module of shoal that imports msgpack (DESIGN.md §4, STYLE.md §7). A coordination message
carries **only** the sender's path parameter s_i plus a header: sender index, sequence number and
the simulated time of sending (s). Encoding uses a fixed key order, so the bytes are stable and
pinned by golden-byte tests; decoding rejects anything unexpected with ``WireError``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import msgpack

SCHEMA_VERSION = 1
KIND_PATH_PARAM = "s"
MAX_MESSAGE_BYTES = 64
MAX_SENDER = 1023
MAX_SEQ = 2**53


class WireError(ValueError):
    """A message failed validation; it is counted and dropped, never fatal (DESIGN.md §4)."""


@dataclass(frozen=True, slots=True)
class PathParam:
    src: int  # sender index
    seq: int  # per-sender sequence number, from 0
    t: float  # simulated time of sending, s
    s: float  # the sender's path parameter s_i at t

    def __post_init__(self) -> None:
        _check(self.src, self.seq, self.t, self.s)


def _check(src: object, seq: object, t: object, s: object) -> None:
    for name, v in (("src", src), ("seq", seq)):
        if isinstance(v, bool) or not isinstance(v, int):
            raise WireError(f"{name}: must be an integer, got {type(v).__name__}")
    assert isinstance(src, int) and isinstance(seq, int)
    if not 0 <= src <= MAX_SENDER:
        raise WireError(f"src: must lie in [0, {MAX_SENDER}], got {src}")
    if not 0 <= seq < MAX_SEQ:
        raise WireError(f"seq: must lie in [0, 2**53), got {seq}")
    for name, v in (("t", t), ("s", s)):
        if not isinstance(v, float):
            raise WireError(f"{name}: must be a float, got {type(v).__name__}")
        if not math.isfinite(v):
            raise WireError(f"{name}: must be finite, got {v}")
    assert isinstance(t, float)
    if t < 0.0:
        raise WireError(f"t: must be >= 0, got {t}")


def encode(m: PathParam) -> bytes:
    """Fixed key order v, k, src, seq, t, s; floats as float64."""
    out: bytes = msgpack.packb(
        {"v": SCHEMA_VERSION, "k": KIND_PATH_PARAM, "src": m.src, "seq": m.seq, "t": m.t, "s": m.s},
        use_bin_type=True,
        use_single_float=False,
    )
    return out


_KEYS = ("v", "k", "src", "seq", "t", "s")


def decode(data: bytes) -> PathParam:
    """Strict inverse of ``encode``: size, map shape, version, kind, types, ranges, finiteness."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise WireError(f"payload must be bytes, got {type(data).__name__}")
    if len(data) > MAX_MESSAGE_BYTES:
        raise WireError(f"payload too large: {len(data)} > {MAX_MESSAGE_BYTES} bytes")
    try:
        obj = msgpack.unpackb(bytes(data), raw=False, strict_map_key=True, use_list=False)
    except Exception as exc:  # msgpack raises several exception types on garbage
        raise WireError(f"not msgpack: {exc}") from None
    if not isinstance(obj, dict):
        raise WireError(f"expected a map, got {type(obj).__name__}")
    if set(obj) != set(_KEYS):
        raise WireError(f"expected keys {list(_KEYS)}, got {sorted(map(str, obj))}")
    if obj["v"] != SCHEMA_VERSION or isinstance(obj["v"], bool):
        raise WireError(f"schema version {obj['v']!r} not supported (this shoal speaks {SCHEMA_VERSION})")
    if obj["k"] != KIND_PATH_PARAM:
        raise WireError(f"unknown message kind {obj['k']!r}")
    _check(obj["src"], obj["seq"], obj["t"], obj["s"])
    return PathParam(obj["src"], obj["seq"], obj["t"], obj["s"])
