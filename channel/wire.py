"""The coordination message on the wire: msgpack, a schema version, strict validation.

The only module of shoal that imports msgpack (docs/design.md §4). A coordination message
carries **only** the sender's path parameter s_i plus a header: sender index, sequence number and
the simulated time of sending (s). Encoding uses a fixed key order, so the bytes are stable and
pinned by golden-byte tests; decoding rejects anything unexpected with ``WireError``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import msgpack

SCHEMA_VERSION = 1
KIND_PATH_PARAM = "s"
MAX_MESSAGE_BYTES = 64
MAX_SENDER = 1023
MAX_SEQ = 2**53


class WireError(ValueError):
    """A message failed validation; it is counted and dropped, never fatal (docs/design.md §4)."""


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
    """Strict inverse of ``encode``: size, map shape, version, kind, types, ranges, finiteness.

    Memoised on the bytes (a pure function: every receiver of one message decodes the same
    bytes, which in the in-process engine are all in one process); errors are not memoised.
    """
    if not isinstance(data, bytes | bytearray | memoryview):
        raise WireError(f"payload must be bytes, got {type(data).__name__}")
    if len(data) > MAX_MESSAGE_BYTES:
        raise WireError(f"payload too large: {len(data)} > {MAX_MESSAGE_BYTES} bytes")
    return _decode(bytes(data))


@functools.lru_cache(maxsize=1024)
def _decode(data: bytes) -> PathParam:
    try:
        obj = msgpack.unpackb(data, raw=False, strict_map_key=True, use_list=False)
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
    return PathParam(obj["src"], obj["seq"], obj["t"], obj["s"])  # checks types, ranges, finiteness


def encode_position(p: tuple[float, float, float]) -> bytes:
    """The sender's true position at sending (m, NED), for the receiver's channel layer only: it
    travels in the Zenoh attachment, never in the payload the controller reads (docs/design.md §4)."""
    out: bytes = msgpack.packb([float(p[0]), float(p[1]), float(p[2])], use_single_float=False)
    return out


def decode_position(data: bytes) -> tuple[float, float, float]:
    """The sender's position from its attachment (memoised on the bytes, like ``decode``)."""
    return _decode_position(bytes(data))


@functools.lru_cache(maxsize=1024)
def _decode_position(data: bytes) -> tuple[float, float, float]:
    try:
        obj = msgpack.unpackb(data, raw=False)
    except Exception as exc:
        raise WireError(f"position attachment: not msgpack: {exc}") from None
    if not (
        isinstance(obj, list)
        and len(obj) == 3
        and all(isinstance(x, float) and math.isfinite(x) for x in obj)
    ):
        raise WireError(f"position attachment: expected 3 finite floats, got {obj!r}")
    return (obj[0], obj[1], obj[2])


# --- runtime messages of a distributed run (docs/design.md §4, §5) ------------------------------

MAX_RUNTIME_BYTES = 4 * 2**20  # a telemetry or events block
MAX_COMMAND_BYTES = 2**16  # a grant, an ack or a control command (a grant's frontier: ~9 B per vehicle)
CONTROL_COMMANDS = ("stop", "abort")


@dataclass(frozen=True, slots=True)
class Grant:
    """Coordinator → all on ``clock``: simulate steps k0 ≤ k < k1 once you hold ``frontier[i]``
    messages of every sender i (its count of messages published before k0)."""

    w: int  # window index
    k0: int
    k1: int
    frontier: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class Ack:
    """Vehicle → coordinator on ``auv/<i>/ack`` at the end of a window, with its channel counts."""

    src: int
    w: int
    sent: int  # coordination messages published so far
    delivered: int = 0  # messages its channel layer delivered to its inbox so far
    superseded: int = 0
    invalid: int = 0


@dataclass(frozen=True, slots=True)
class Telemetry:
    """Vehicle → recorder on ``auv/<i>/telemetry``: the rows recorded in window w (float64, C order)."""

    src: int
    w: int
    k0: int
    k1: int
    n_fields: int
    rows: bytes  # little-endian float64, shape (len(rows) // (8 n_fields), n_fields)
    tau_abs_max: tuple[float, float, float]  # running maxima of |τ| since the start, N, N·m, N·m
    state: tuple[float, ...] = ()  # the vehicle's full state at the end of the window (header "state_fields")
    rejected: tuple[tuple[str, int], ...] = ()  # what the vehicle dropped so far, by reason (channel.auth)


@dataclass(frozen=True, slots=True)
class Control:
    """Coordinator → all on ``control``; vehicles → coordinator on ``auv/<i>/status`` (cmd ``abort``)."""

    cmd: str
    why: str = ""


@dataclass(frozen=True, slots=True)
class Events:
    """Vehicle → recorder on ``auv/<i>/events``: its channel layer's decisions in window w,
    rows of (src, seq, t_sent s, step, outcome code, delay s)."""

    dst: int
    w: int
    rows: tuple[tuple[int, int, float, int, int, float], ...]


@dataclass(frozen=True, slots=True)
class Checkpoint:
    """Vehicle → recorder on ``auv/<i>/checkpoint``: its whole state at the start of window w
    (step k0), before it runs, as plain data (``vehicle.service.VehicleService.checkpoint``); the
    state is checked when a run resumes from it, not here."""

    src: int
    w: int
    k0: int
    state: dict[str, Any]


RuntimeMessage = Grant | Ack | Telemetry | Control | Events | Checkpoint


def _int(obj: dict[str, object], key: str, lo: int = 0, hi: int = MAX_SEQ) -> int:
    v = obj.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v < hi:
        raise WireError(f"{key}: must be an integer in [{lo}, {hi}), got {v!r}")
    return v


def encode_runtime(m: RuntimeMessage) -> bytes:
    """Fixed key order per kind, like ``encode``."""
    body: dict[str, object]
    if isinstance(m, Grant):
        body = {"k": "clock", "w": m.w, "k0": m.k0, "k1": m.k1, "front": list(m.frontier)}
    elif isinstance(m, Ack):
        body = {
            "k": "ack", "src": m.src, "w": m.w, "sent": m.sent,
            "dl": m.delivered, "sup": m.superseded, "inv": m.invalid,
        }  # fmt: skip
    elif isinstance(m, Telemetry):
        body = {
            "k": "tel", "src": m.src, "w": m.w, "k0": m.k0, "k1": m.k1, "nf": m.n_fields, "rows": m.rows,
            "tmax": [float(x) for x in m.tau_abs_max], "st": [float(x) for x in m.state],
            "rej": dict(m.rejected),
        }  # fmt: skip
    elif isinstance(m, Events):
        body = {"k": "ev", "dst": m.dst, "w": m.w, "rows": [list(r) for r in m.rows]}
    elif isinstance(m, Checkpoint):
        body = {"k": "ckpt", "src": m.src, "w": m.w, "k0": m.k0, "st": m.state}
    else:
        body = {"k": "ctl", "cmd": m.cmd, "why": m.why}
    out: bytes = msgpack.packb({"v": SCHEMA_VERSION, **body}, use_bin_type=True, use_single_float=False)
    return out


_RUNTIME_KEYS = {
    "clock": frozenset({"v", "k", "w", "k0", "k1", "front"}),
    "ack": frozenset({"v", "k", "src", "w", "sent", "dl", "sup", "inv"}),
    "tel": frozenset({"v", "k", "src", "w", "k0", "k1", "nf", "rows", "tmax", "st", "rej"}),
    "ctl": frozenset({"v", "k", "cmd", "why"}),
    "ev": frozenset({"v", "k", "dst", "w", "rows"}),
    "ckpt": frozenset({"v", "k", "src", "w", "k0", "st"}),
}


def decode_runtime(data: bytes) -> RuntimeMessage:
    """Strict inverse of ``encode_runtime``; raises ``WireError`` naming what is wrong."""
    if len(data) > MAX_RUNTIME_BYTES:
        raise WireError(f"payload too large: {len(data)} > {MAX_RUNTIME_BYTES} bytes")
    try:
        obj = msgpack.unpackb(bytes(data), raw=False, strict_map_key=True, use_list=True)
    except Exception as exc:
        raise WireError(f"not msgpack: {exc}") from None
    if not isinstance(obj, dict) or obj.get("v") != SCHEMA_VERSION or isinstance(obj.get("v"), bool):
        raise WireError(f"expected a schema-{SCHEMA_VERSION} map, got {str(obj)[:60]}")
    kind = obj.get("k")
    expected = _RUNTIME_KEYS
    if kind not in expected:
        raise WireError(f"unknown message kind {kind!r}")
    if set(obj) != expected[kind]:
        raise WireError(f"{kind}: expected keys {sorted(expected[kind])}, got {sorted(map(str, obj))}")
    if kind == "clock":
        front = obj["front"]
        # type(x) is int: msgpack gives plain ints, and it excludes bool; checked by every receiver
        if not isinstance(front, list) or not all(type(x) is int for x in front) or min(front, default=0) < 0:
            raise WireError("front: must be a list of non-negative integers")
        k0, k1 = _int(obj, "k0"), _int(obj, "k1")
        if k1 <= k0:
            raise WireError(f"k1 must exceed k0, got [{k0}, {k1})")
        return Grant(_int(obj, "w"), k0, k1, tuple(front))
    if kind == "ack":
        return Ack(
            _int(obj, "src", 0, MAX_SENDER + 1), _int(obj, "w"), _int(obj, "sent"),
            _int(obj, "dl"), _int(obj, "sup"), _int(obj, "inv"),
        )  # fmt: skip
    if kind == "tel":
        rows, nf, tmax = obj["rows"], _int(obj, "nf", 1, 4096), obj["tmax"]
        if not isinstance(rows, bytes) or len(rows) % (8 * nf):
            raise WireError(f"rows: must be bytes holding whole rows of {nf} float64")
        if not isinstance(tmax, list) or len(tmax) != 3 or not all(isinstance(x, float) for x in tmax):
            raise WireError("tmax: must be a list of 3 floats")
        st = obj["st"]
        if not isinstance(st, list) or len(st) > 4096 or not all(type(x) is float for x in st):
            raise WireError("st: must be a list of floats")
        rej = obj["rej"]
        if (
            not isinstance(rej, dict)
            or len(rej) > 16
            or not all(
                isinstance(r, str) and isinstance(c, int) and not isinstance(c, bool) and c >= 0
                for r, c in rej.items()
            )
        ):
            raise WireError("rej: must map at most 16 reasons to non-negative counts")
        return Telemetry(
            _int(obj, "src", 0, MAX_SENDER + 1), _int(obj, "w"), _int(obj, "k0"), _int(obj, "k1"), nf, rows,
            (tmax[0], tmax[1], tmax[2]), tuple(st), tuple(rej.items()),
        )  # fmt: skip
    if kind == "ev":
        rows = obj["rows"]
        ok = isinstance(rows, list) and all(
            type(r) is list and len(r) == 6 and type(r[2]) is float and type(r[5]) is float
            and type(r[0]) is int and type(r[1]) is int and type(r[3]) is int and type(r[4]) is int
            for r in rows
        )  # fmt: skip
        if not ok:
            raise WireError(
                "ev: rows must be [src, seq, t_sent, step, outcome, delay] (floats t_sent, delay)"
            )
        return Events(_int(obj, "dst", 0, MAX_SENDER + 1), _int(obj, "w"), tuple(tuple(r) for r in rows))
    if kind == "ckpt":
        if not isinstance(obj["st"], dict):
            raise WireError("st: must be a map")
        return Checkpoint(_int(obj, "src", 0, MAX_SENDER + 1), _int(obj, "w"), _int(obj, "k0"), obj["st"])
    cmd, why = obj["cmd"], obj["why"]
    if cmd not in CONTROL_COMMANDS or not isinstance(why, str):
        raise WireError(
            f"ctl: cmd must be one of {list(CONTROL_COMMANDS)} and why a string, got {cmd!r}, {why!r}"
        )
    return Control(cmd, why)


# --- a message the recorder refused, as kept for the post-mortem (coordinator/recording/runlog.py) ---


REJECTED_KEEP_BYTES = 256  # of a refused payload and attachment: enough to tell what it was


_PEEK_BYTES = 64  # a grant's or telemetry block's entries up to k0 take at most 48 bytes
_PEEK_KINDS = ("clock", "tel")


def peek_start(data: bytes) -> int | None:
    """The first step k0 of a grant or telemetry block, read from the first entries of its map
    without decoding or checking the rest; None for any other message or for garbage.

    For stamping a run log with simulated time, where a full ``decode_runtime`` of every telemetry
    block would cost more than writing it; nothing may act on a message seen only through this."""
    u = msgpack.Unpacker(raw=False, strict_map_key=True, max_buffer_size=_PEEK_BYTES)
    u.feed(bytes(data[:_PEEK_BYTES]))
    head: dict[object, object] = {}
    try:
        for _ in range(min(u.read_map_header(), 6)):
            key = u.unpack()
            head[key] = u.unpack()
            if key == "k0":
                break
    except Exception:  # truncated, not msgpack, not a map: msgpack raises several kinds
        return None
    k0 = head.get("k0")
    ok = head.get("v") == SCHEMA_VERSION and type(head.get("v")) is int and head.get("k") in _PEEK_KINDS
    return k0 if ok and type(k0) is int and 0 <= k0 < MAX_SEQ else None


def encode_rejected(reason: str, payload: bytes, attachment: bytes | None) -> bytes:
    """[reason, payload size, its first bytes, the attachment's first bytes or None]: a flood of
    huge payloads cannot fill the log."""
    keep = REJECTED_KEEP_BYTES
    head = None if attachment is None else attachment[:keep]
    out: bytes = msgpack.packb([reason, len(payload), payload[:keep], head], use_bin_type=True)
    return out


def decode_rejected(data: bytes) -> tuple[str, int, bytes, bytes | None]:
    """(reason, payload size in bytes, its first bytes, the attachment's first bytes or None)."""
    try:
        obj = msgpack.unpackb(bytes(data), raw=False, use_list=True)
    except Exception as exc:
        raise WireError(f"rejected record: not msgpack: {exc}") from None
    if not (
        isinstance(obj, list) and len(obj) == 4 and isinstance(obj[0], str) and isinstance(obj[1], int)
        and isinstance(obj[2], bytes) and (obj[3] is None or isinstance(obj[3], bytes))
    ):  # fmt: skip
        raise WireError("rejected record: expected [reason, size, payload head, attachment head]")
    return obj[0], obj[1], obj[2], obj[3]
