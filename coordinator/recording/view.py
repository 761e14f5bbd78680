"""The viewer-ready log of a run: ``RUN_DIR/view.mcap`` (``view-<name>.mcap`` beside ``run-<name>.mcap``).

The run log (``runlog``) is the crash-safe record of what travelled on the bus, in shoal's own
msgpack messages, which no viewer decodes. This file is made from it after the run, for Foxglove,
Lichtblick and PlotJuggler. It is an MCAP file, zstd-compressed in chunks, with a message index
and a summary. Every channel has a schema, and the log time and publish time of every message are
the simulated time (ns) it describes:

* ``/<vehicle>/signals`` (schema ``shoal.Signals``, Protobuf): every recorded field of the samples
  at most ``SIGNAL_HZ`` per second, the instants of the poses in ``/tf`` (docs/outputs.md §1; every
  recorded sample, 100 per second, stays in the run log and the trajectories). The schema is
  proto3 ``package shoal; message Signals { double <field> = <n>; … }``, one double per field in
  the order of the trajectories, numbered from 1 (``signals_descriptor``); the channel's metadata
  gives each field's meaning and unit. The values are the trajectories' float64 values bit for
  bit. A message is a fixed-size row (a field's key, then its 8 bytes) made for all samples at
  once with numpy, so no Python runs per value.
* ``/tf`` (``foxglove.FrameTransform``, JSON like the two below): ``world`` → ``ned`` once (a
  half turn about x, so that NED's down is down in a z-up 3-D view), then every vehicle's pose
  ``ned`` → ``<vehicle>`` (position x, y, z; attitude from pitch θ and yaw ψ, roll 0), at most
  ``TF_HZ`` per second.
* ``/scene`` (``foxglove.SceneUpdate``): each vehicle as a box in its own frame and the path it
  followed (its path points x_f, y_f, z_f) at the start; the formation's shape (lines from
  the leader to each follower) at most ``SHAPE_HZ`` per second.
* ``/channel/events`` (``foxglove.Log``): every channel decision, at the step it was taken:
  delivered (info, with the delay) or dropped (warning, with the reason).

``write_view`` takes plain arrays, so the figure workers can make it while the figures are drawn.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, IndexType, Writer

from channel.events import SENDER, Outcome
from vehicle.fields import BY_NAME

TF_HZ = 20.0  # poses per second in /tf (the recorded rate is 100 Hz)
SIGNAL_HZ = TF_HZ  # samples per second in /<vehicle>/signals: at the poses' instants
SHAPE_HZ = 2.0  # formation shapes per second in /scene
PATH_POINTS = 2000  # at most this many points per path line
SIGNAL_ROWS = 4096  # samples encoded at a time (bounds the memory of a block)
VEHICLE_SIZE = (1.6, 0.3, 0.3)  # m, the box drawn for a vehicle (length, width, height)
PHRASES = {
    Outcome.DELIVERED: "delivered",
    Outcome.SUPERSEDED: "superseded",
    Outcome.RANGE: "out of range",
    Outcome.LOSS: "lost",
    Outcome.OUTAGE: "outage",
    Outcome.TOPOLOGY: "no link",
    Outcome.COLLISION: "lost to a collision",
    Outcome.HALF_DUPLEX: "lost to half-duplex",
    Outcome.INTERFERED: "lost to interference",
    Outcome.WAITED: "waited for its transmit opportunity",
    Outcome.REPLACED: "was replaced by a newer message while it waited for the modem",
}  # what the log line says of each outcome
INFO, WARNING = 2, 3  # foxglove.Log levels

_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}
SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.FrameTransform": {
        "type": "object", "title": "foxglove.FrameTransform",
        "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"}, "translation": _VEC3, "rotation": _QUAT},
    },
    "foxglove.SceneUpdate": {
        "type": "object", "title": "foxglove.SceneUpdate",
        "properties": {
            "deletions": {"type": "array"},
            "entities": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
                "frame_locked": {"type": "boolean"},
                "cubes": {"type": "array", "items": {"type": "object", "properties": {
                    "pose": _POSE, "size": _VEC3, "color": _COLOR}}},
                "lines": {"type": "array", "items": {"type": "object", "properties": {
                    "type": {"type": "integer"}, "pose": _POSE, "thickness": {"type": "number"},
                    "scale_invariant": {"type": "boolean"}, "points": {"type": "array", "items": _VEC3},
                    "color": _COLOR}}},
            }}},
        },
    },
    "foxglove.Log": {
        "type": "object", "title": "foxglove.Log",
        "properties": {"timestamp": _TIME, "level": {"type": "integer"}, "message": {"type": "string"},
                       "name": {"type": "string"}, "file": {"type": "string"}, "line": {"type": "integer"}},
    },
}  # fmt: skip
COLOURS = ((0.0, 0.0, 0.0), (0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16))


def signals_schema(fields: Sequence[str]) -> dict[str, Any]:
    """The JSON schema of the live view's ``/<vehicle>/signals`` (``live``; the file's are Protobuf,
    ``signals_descriptor``): one number per field, described with its unit."""
    props = {}
    for f in fields:
        rec = BY_NAME[f]
        props[f] = {"type": "number", "description": f"{rec.description} [{rec.unit}]"}
    return {"type": "object", "title": "shoal.Signals", "properties": props}


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _ns(t: float) -> int:
    return max(0, round(t * 1e9))


def _attitude(theta: float, psi: float) -> dict[str, float]:
    """The quaternion of yaw ψ then pitch θ (roll 0): q = q_z(ψ) q_y(θ) (docs/math.md §1)."""
    ct, st, cp, sp = math.cos(theta / 2), math.sin(theta / 2), math.cos(psi / 2), math.sin(psi / 2)
    return {"x": -sp * st, "y": cp * st, "z": sp * ct, "w": cp * ct}


def _colour(i: int, a: float = 1.0) -> dict[str, float]:
    r, g, b = COLOURS[i % len(COLOURS)]
    return {"r": r, "g": g, "b": b, "a": a}


def _point(x: float, y: float, z: float) -> dict[str, float]:
    return {"x": x, "y": y, "z": z}


class _View:
    """The MCAP writer with one channel per topic, each registered with its schema once."""

    def __init__(self, stream: Any) -> None:
        self.w = Writer(
            stream, compression=CompressionType.ZSTD, index_types=IndexType.ALL, use_chunking=True
        )
        self.w.start(profile="", library="shoal-view/1")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}

    def channel(
        self, topic: str, schema_name: str, schema: dict[str, Any] | bytes, meta: dict[str, str] | None = None
    ) -> int:
        """The channel of ``topic``: JSON messages under a JSON ``schema``, or Protobuf messages
        under a ``schema`` that is a serialized FileDescriptorSet."""
        if topic not in self._channels:
            binary = isinstance(schema, bytes)
            sid = self._schemas.get(schema_name)
            if sid is None:
                data = schema if isinstance(schema, bytes) else json.dumps(schema).encode()
                encoding = "protobuf" if binary else "jsonschema"
                sid = self._schemas[schema_name] = self.w.register_schema(schema_name, encoding, data)
            self._channels[topic] = self.w.register_channel(
                topic, "protobuf" if binary else "json", sid, meta or {}
            )
        return self._channels[topic]

    def put(self, cid: int, ns: int, msg: dict[str, Any] | bytes) -> None:
        data = msg if isinstance(msg, bytes) else json.dumps(msg, separators=(",", ":")).encode()
        self.w.add_message(cid, log_time=ns, data=data, publish_time=ns)


def write_view(
    trajs: Mapping[str, Mapping[str, np.ndarray]],
    events: Mapping[str, np.ndarray],
    rate: int,
    path: Path,
) -> Path:
    """Write the view of a run (module docstring) to ``path``: ``trajs`` per vehicle, the leader
    first; ``events`` per receiver, rows (src, seq, t_sent, step, outcome, delay); ``rate`` the
    control rate (steps/s) that turns an event's step into its time. Returns ``path``."""
    names = list(trajs)
    tmp = path.with_suffix(".mcap.tmp")
    with tmp.open("wb") as f:
        view = _View(f)
        _signals(view, trajs)
        _transforms(view, trajs)
        _scene(view, trajs)
        _events(view, events, names, rate)
        view.w.finish()
    tmp.replace(path)
    return path


def _signals(view: _View, trajs: Mapping[str, Mapping[str, np.ndarray]]) -> None:
    """One message per vehicle and sample at ``SIGNAL_HZ``, made ``SIGNAL_ROWS`` samples at a time."""
    for name, tr in trajs.items():
        fields = [f for f in tr if f in BY_NAME]
        meta = {f: f"{BY_NAME[f].description} [{BY_NAME[f].unit}]" for f in fields}
        cid = view.channel(f"/{name}/signals", "shoal.Signals", signals_descriptor(fields), meta)
        at = np.asarray(_every(np.asarray(tr["t"], np.float64), SIGNAL_HZ), np.int64)
        for a in range(0, len(at), SIGNAL_ROWS):
            k = at[a : a + SIGNAL_ROWS]
            rows = signal_rows([np.asarray(tr[f], np.float64)[k] for f in fields])
            size = rows.shape[1]
            data = rows.tobytes()
            for j, t in enumerate(np.asarray(tr["t"], np.float64)[k].tolist()):
                view.put(cid, _ns(t), data[j * size : (j + 1) * size])


def _varint(n: int) -> bytes:
    """Protobuf's base-128 varint of n ≥ 0."""
    out = bytearray()
    while True:
        low, n = n & 0x7F, n >> 7
        out.append(low | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _field(number: int, value: bytes | str | int) -> bytes:
    """One Protobuf field: a varint (an int) or a length-delimited one (bytes, text)."""
    if isinstance(value, int):
        return _varint(number << 3) + _varint(value)
    data = value.encode() if isinstance(value, str) else value
    return _varint(number << 3 | 2) + _varint(len(data)) + data


def signals_descriptor(fields: Sequence[str]) -> bytes:
    """The serialized ``google.protobuf.FileDescriptorSet`` of ``shoal.Signals``: proto3, one
    optional double per field, numbered from 1 (FieldDescriptorProto name = 1, number = 3,
    label = 4 (1: optional), type = 5 (1: double); DescriptorProto name = 1, field = 2;
    FileDescriptorProto name = 1, package = 2, message_type = 4, syntax = 12; the set's file = 1)."""
    message = _field(1, "Signals") + b"".join(
        _field(2, _field(1, f) + _field(3, n) + _field(4, 1) + _field(5, 1)) for n, f in enumerate(fields, 1)
    )
    file = _field(1, "shoal/signals.proto") + _field(2, "shoal") + _field(4, message) + _field(12, "proto3")
    return _field(1, file)


def signal_rows(cols: Sequence[np.ndarray]) -> np.ndarray:
    """The ``shoal.Signals`` messages of len(cols[0]) samples, one row of bytes each: for the n-th
    column (from 1), the key (n << 3 | 1: a 64-bit field) and the value's 8 bytes, little-endian."""
    keys = [_varint(n << 3 | 1) for n in range(1, len(cols) + 1)]
    rows = np.empty((len(cols[0]), sum(len(k) + 8 for k in keys)), np.uint8)
    at = 0
    for key, col in zip(keys, cols, strict=True):
        rows[:, at : at + len(key)] = np.frombuffer(key, np.uint8)
        rows[:, at + len(key) : at + len(key) + 8] = (
            np.ascontiguousarray(col, "<f8").view(np.uint8).reshape(-1, 8)
        )
        at += len(key) + 8
    return rows


def _transforms(view: _View, trajs: Mapping[str, Mapping[str, np.ndarray]]) -> None:
    cid = view.channel("/tf", "foxglove.FrameTransform", SCHEMAS["foxglove.FrameTransform"])
    view.put(cid, 0, world_to_ned())
    lead_t = np.asarray(next(iter(trajs.values()))["t"], np.float64)
    for k in _every(lead_t, TF_HZ):
        for name, tr in trajs.items():
            if k < len(tr["t"]):
                ns = _ns(float(tr["t"][k]))
                view.put(cid, ns, pose(name, ns, *(float(tr[c][k]) for c in ("x", "y", "z", "theta", "psi"))))


def world_to_ned() -> dict[str, Any]:
    """The ``foxglove.FrameTransform`` ``world`` → ``ned``: a half turn about north, so that NED's
    down is the z-up world's −z."""
    half_turn_x = {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0}
    return {"timestamp": _stamp(0), "parent_frame_id": "world", "child_frame_id": "ned",
            "translation": _point(0.0, 0.0, 0.0), "rotation": half_turn_x}  # fmt: skip


def pose(name: str, ns: int, x: float, y: float, z: float, theta: float, psi: float) -> dict[str, Any]:
    """The ``foxglove.FrameTransform`` ``ned`` → ``name`` at ``ns``: position and attitude (roll 0)."""
    return {"timestamp": _stamp(ns), "parent_frame_id": "ned", "child_frame_id": name,
            "translation": _point(x, y, z), "rotation": _attitude(theta, psi)}  # fmt: skip


def signal_template(fields: Sequence[str]) -> str:
    """``template % tuple(row)``: one JSON object per recorded row, with the shortest exact decimal
    of every float (``%r``); only for rows of finite values (JSON has no inf or nan)."""
    return "{" + ",".join(f'"{f}":%r' for f in fields) + "}"


def _every(t: np.ndarray, hz: float) -> list[int]:
    """Indices of the samples of ``t`` at most ``hz`` per second, the first and the last included."""
    if not len(t):
        return []
    step = max(1, round(1.0 / (hz * float(np.median(np.diff(t))))) if len(t) > 1 else 1)
    out = list(range(0, len(t), step))
    return out if out[-1] == len(t) - 1 else [*out, len(t) - 1]


def _scene(view: _View, trajs: Mapping[str, Mapping[str, np.ndarray]]) -> None:
    cid = view.channel("/scene", "foxglove.SceneUpdate", SCHEMAS["foxglove.SceneUpdate"])
    names = list(trajs)
    entities = []
    origin = {"position": _point(0.0, 0.0, 0.0), "orientation": _attitude(0.0, 0.0)}
    for i, (name, tr) in enumerate(trajs.items()):
        stride = max(1, math.ceil(len(tr["t"]) / PATH_POINTS))
        xs, ys, zs = (np.asarray(tr[k])[::stride].tolist() for k in ("xf", "yf", "zf"))
        pts = [_point(x, y, z) for x, y, z in zip(xs, ys, zs, strict=True)]
        box = {"pose": origin, "size": _point(*VEHICLE_SIZE), "color": _colour(i)}
        path_line = {"type": 0, "pose": origin, "thickness": 2.0, "scale_invariant": True, "points": pts,
                     "color": _colour(i, 0.6)}  # fmt: skip
        entities.append({"timestamp": _stamp(0), "frame_id": name, "id": f"{name}/vehicle",
                         "frame_locked": True, "cubes": [box]})  # fmt: skip
        entities.append({"timestamp": _stamp(0), "frame_id": "ned", "id": f"{name}/path",
                         "frame_locked": False, "lines": [path_line]})  # fmt: skip
    view.put(cid, 0, {"deletions": [], "entities": entities})
    if len(names) < 2:
        return
    lead = trajs[names[0]]
    origin = {"position": _point(0.0, 0.0, 0.0), "orientation": _attitude(0.0, 0.0)}
    for k in _every(np.asarray(lead["t"], np.float64), SHAPE_HZ):
        ns = _ns(float(lead["t"][k]))
        at = _point(float(lead["x"][k]), float(lead["y"][k]), float(lead["z"][k]))
        lines = [
            {"type": 0, "pose": origin, "thickness": 1.0, "scale_invariant": True, "color": _colour(j),
             "points": [at, _point(float(tr["x"][k]), float(tr["y"][k]), float(tr["z"][k]))]}
            for j, (n, tr) in enumerate(trajs.items()) if j > 0 and k < len(tr["t"])
        ]  # fmt: skip
        entity = {
            "timestamp": _stamp(ns),
            "frame_id": "ned",
            "id": "formation",
            "frame_locked": False,
            "lines": lines,
        }
        view.put(cid, ns, {"deletions": [], "entities": [entity]})


def _events(view: _View, events: Mapping[str, np.ndarray], names: Sequence[str], rate: int) -> None:
    cid = view.channel("/channel/events", "foxglove.Log", SCHEMAS["foxglove.Log"])
    rows = []
    for dst, ev in events.items():
        for src, seq, t_sent, step, outcome, delay in ev.tolist():
            rows.append((step, dst, src, seq, t_sent, outcome, delay))
    rows.sort(key=lambda r: r[0])
    for row in rows:
        view.put(cid, *event_log(*row, names, rate))


def event_log(
    step: int,
    dst: str,
    src: int,
    seq: int,
    t_sent: float,
    outcome: int,
    delay: float,
    names: Sequence[str],
    rate: int,
) -> tuple[int, dict[str, Any]]:
    """(time in ns, ``foxglove.Log``) of one channel decision of receiver ``dst`` at ``step``."""
    ns = step * 1_000_000_000 // rate
    link = f"{names[src] if 0 <= src < len(names) else src} -> {dst}"
    what = PHRASES.get(outcome, f"outcome {outcome}")  # type: ignore[call-overload]  # an int finds its Outcome
    text = f"{link}: message {seq} sent at t = {t_sent:.3f} s {what}"
    if outcome == Outcome.DELIVERED:
        text += f" after {delay:.3f} s"
    elif outcome == Outcome.WAITED:
        text = f"{link.split(' ->')[0]}: message {seq} sent at t = {t_sent:.3f} s {what} for {delay:.3f} s"
    elif outcome == Outcome.REPLACED:
        text = f"{link.split(' ->')[0]}: the message due at t = {t_sent:.3f} s {what} ({delay:.3f} s)"
    level = INFO if outcome in (Outcome.DELIVERED, Outcome.SUPERSEDED, *SENDER) else WARNING
    return ns, {"timestamp": _stamp(ns), "level": level, "message": text,
                "name": f"channel {link}", "file": "", "line": 0}  # fmt: skip
