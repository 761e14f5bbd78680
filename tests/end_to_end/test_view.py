"""``view.mcap``: the viewer-ready log of a run, read back with the ``mcap`` library."""

from __future__ import annotations

import json
import struct
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from coordinator.cli import main

pytestmark = pytest.mark.timeout(300)
ROOT = Path(__file__).resolve().parents[2]
DURATION = 6.0


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("view") / "run"
    args = [
        "run",
        "case2_bursty",
        "--engine",
        "inprocess",
        "--set",
        f"run.duration={DURATION}",
        "-q",
        "--no-figures",
    ]
    assert main([*args, "-o", str(out)]) == 0
    return out


def _pb_fields(data: bytes) -> list[tuple[int, int, Any]]:
    """The fields of a Protobuf message as (number, wire type, value): an independent reading of
    the wire format (varints, 64-bit little-endian doubles, length-delimited bytes)."""

    def varint(at: int) -> tuple[int, int]:
        n = shift = 0
        while True:
            b = data[at]
            n, shift, at = n | (b & 0x7F) << shift, shift + 7, at + 1
            if not b & 0x80:
                return n, at

    out, at = [], 0
    while at < len(data):
        key, at = varint(at)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, at = varint(at)
        elif wire == 1:
            value, at = struct.unpack_from("<d", data, at)[0], at + 8
        elif wire == 2:
            size, at = varint(at)
            value, at = data[at : at + size], at + size
        else:
            raise AssertionError(f"wire type {wire}")
        out.append((number, wire, value))
    return out


def _signals_decoder(descriptor: bytes) -> dict[int, str]:
    """Field number → name of ``shoal.Signals`` from its FileDescriptorSet, every field a double."""
    (file,) = [v for n, _, v in _pb_fields(descriptor) if n == 1]
    f = {n: v for n, _, v in _pb_fields(file)}
    assert (f[2], f[12]) == (b"shoal", b"proto3")
    message = _pb_fields(f[4])
    assert message[0] == (1, 2, b"Signals")
    names = {}
    for n, _, field in message[1:]:
        assert n == 2
        d = {k: v for k, _, v in _pb_fields(field)}
        assert (d[4], d[5]) == (1, 1)  # optional, double
        names[d[3]] = d[1].decode()
    return names


def _read(path: Path) -> tuple[Any, dict[str, list[tuple[int, int, Any]]]]:
    """(summary, {topic: [(log_time, publish_time, decoded message)]}): JSON, or the signals'
    Protobuf as {field: value}."""
    by_topic: dict[str, list[tuple[int, int, Any]]] = defaultdict(list)
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            assert schema is not None
            if channel.topic.endswith("/signals"):
                assert (schema.name, schema.encoding, channel.message_encoding) == (
                    "shoal.Signals", "protobuf", "protobuf",
                )  # fmt: skip
                names = _signals_decoder(schema.data)
                fields = _pb_fields(message.data)
                assert all(wire == 1 for _, wire, _ in fields)
                decoded: Any = {names[n]: v for n, _, v in fields}
            else:
                assert schema.encoding == "jsonschema" and json.loads(schema.data)
                assert channel.message_encoding == "json"
                decoded = json.loads(message.data)
            by_topic[channel.topic].append((message.log_time, message.publish_time, decoded))
    return summary, by_topic


def test_every_channel_has_a_schema_and_the_file_is_chunked_and_indexed(run: Path) -> None:
    summary, by_topic = _read(run / "view.mcap")
    assert summary is not None and summary.chunk_indexes
    assert all(c.compression == "zstd" and c.message_index_offsets for c in summary.chunk_indexes)
    assert all(ch.schema_id != 0 for ch in summary.channels.values())
    names = {s.name for s in summary.schemas.values()}
    assert names == {"shoal.Signals", "foxglove.FrameTransform", "foxglove.SceneUpdate", "foxglove.Log"}
    assert set(by_topic) == {
        "/leader/signals",
        "/f1/signals",
        "/f2/signals",
        "/tf",
        "/scene",
        "/channel/events",
    }
    for topic, msgs in by_topic.items():
        times = [lt for lt, _, _ in msgs]
        assert times == sorted(times), topic  # monotone per channel
        assert all(lt == pt for lt, pt, _ in msgs), topic
        assert times[0] >= 0 and times[-1] <= DURATION * 1e9, topic  # simulated time, not the wall clock


def test_signals_read_back_equal_the_trajectories_bit_for_bit_at_the_poses_rate(run: Path) -> None:
    """Every field of every fifth recorded sample (20 of the 100 per second, the last one too),
    bit for bit, at the instants of the poses; each field's unit in the channel's metadata."""
    summary, by_topic = _read(run / "view.mcap")
    tf = by_topic["/tf"]
    for name in ("leader", "f1", "f2"):
        msgs = by_topic[f"/{name}/signals"]
        with np.load(run / "trajectories" / "B-tanh" / f"{name}.npz") as z:
            n = len(z["t"])
            at = [*range(0, n, 5), *([n - 1] if (n - 1) % 5 else [])]
            assert len(msgs) == len(at) and 0.9 * 20 * DURATION <= len(at) <= 20 * DURATION + 2
            for field in z.files:
                back = np.array([m[field] for _, _, m in msgs], dtype=np.float64)
                assert back.tobytes() == z[field][at].tobytes(), (name, field)
            assert [lt for lt, _, _ in msgs] == [round(t * 1e9) for t in z["t"][at].tolist()]
            assert [lt for lt, _, m in tf[1:] if m["child_frame_id"] == name] == [lt for lt, _, _ in msgs]
        (meta,) = [c.metadata for c in summary.channels.values() if c.topic == f"/{name}/signals"]
        assert set(meta) == set(z.files) and meta["u"].endswith("[m/s]") and meta["t"].endswith("[s]")


def test_poses_stand_ned_right_way_up_and_follow_the_vehicles(run: Path) -> None:
    _, by_topic = _read(run / "view.mcap")
    tf = by_topic["/tf"]
    first = tf[0][2]
    assert (first["parent_frame_id"], first["child_frame_id"]) == ("world", "ned")
    assert first["rotation"] == {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0}  # a half turn about north
    with np.load(run / "trajectories" / "B-tanh" / "f2.npz") as z:
        poses = [(lt, m) for lt, _, m in tf[1:] if m["child_frame_id"] == "f2"]
        assert 0.9 * 20 * DURATION <= len(poses) <= 20 * DURATION + 2  # TF_HZ poses per second
        index = {round(t * 1e9): k for k, t in enumerate(z["t"].tolist())}
        for lt, m in poses:
            k = index[lt]
            assert m["parent_frame_id"] == "ned"
            assert [m["translation"][c] for c in "xyz"] == [z[c][k] for c in "xyz"]
            q = m["rotation"]
            yaw = np.arctan2(2 * (q["w"] * q["z"] + q["x"] * q["y"]), 1 - 2 * (q["y"] ** 2 + q["z"] ** 2))
            assert yaw == pytest.approx(np.arctan2(np.sin(z["psi"][k]), np.cos(z["psi"][k])), abs=1e-9)


def test_channel_events_are_all_there_with_their_reasons(run: Path) -> None:
    _, by_topic = _read(run / "view.mcap")
    logs = [m for _, _, m in by_topic["/channel/events"]]
    from coordinator.recording.runlog import read_log

    log = read_log(run / "run.mcap")
    expected = sum(len(log.events(i)) for i in range(3))
    assert len(logs) == expected > 0
    dropped = [m for m in logs if m["level"] == 3]
    assert dropped and all(
        any(w in m["message"] for w in ("lost", "out of range", "outage")) for m in dropped
    )
    own = (
        "waited for",
        "replaced by a newer",
    )  # the senders' events (bursty_shallow_v1's modem, 0.165 s a frame)
    assert all(
        "delivered after" in m["message"]
        for m in logs
        if m["level"] == 2 and "superseded" not in m["message"] and not any(w in m["message"] for w in own)
    )
    assert any(own[1] in m["message"] for m in logs) and any(own[0] in m["message"] for m in logs)


def test_the_scene_draws_vehicles_paths_and_the_formation(run: Path) -> None:
    _, by_topic = _read(run / "view.mcap")
    first = by_topic["/scene"][0][2]["entities"]
    ids = {e["id"] for e in first}
    assert ids == {f"{n}/{part}" for n in ("leader", "f1", "f2") for part in ("vehicle", "path")}
    shapes = [m for _, _, m in by_topic["/scene"][1:]]
    assert shapes and all(len(m["entities"][0]["lines"]) == 2 for m in shapes)


def test_the_shipped_layout_opens_topics_the_view_has(run: Path) -> None:
    layout = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text(encoding="utf-8"))
    text = json.dumps(layout["configById"])
    _, by_topic = _read(run / "view.mcap")
    for topic in ("/f1/signals", "/f2/signals", "/channel/events", "/scene"):
        assert topic in text and topic in by_topic
    kinds = {key.split("!")[0] for key in layout["configById"]}
    assert {"3D", "Plot", "RosOut"} <= kinds


def test_export_rebuilds_the_same_view_from_the_run_log(run: Path) -> None:
    assert main(["export", str(run), "--format", "mcap"]) == 0
    _, made = _read(run / "view.mcap")
    _, again = _read(run / "export" / "run.view.mcap")
    assert made == again
