"""The run log's reader streams: the same results as a plain reading of the file, in memory that
does not grow with the log (coordinator/recording/runlog.py, the comment above ``Entry``).

The reference reading is built here from the ``mcap`` library's own reader (every message with
its channel's topic and encoding), decoded the way the module docstring says: the first copy of
each window wins, in window order. It holds the whole log; the reader under test must not.
"""

from __future__ import annotations

import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from channel import keys, wire
from channel.events import events_array
from coordinator.engines.readback import file_backed
from coordinator.recording import runlog
from coordinator.recording.runlog import LogWriter, read_log

RUN = "streamtest01"
FIELDS = ["t", "x", "y", "z"]
STATE = ["k", "x"]
RATE = 100
STEPS = 10  # steps per window


def _header() -> dict[str, Any]:
    return {"run_id": RUN, "fields": FIELDS, "state_fields": STATE, "vehicles": ["a", "b"], "rate": RATE}


def write_log(path: Path, windows: int, rows: int = 10, finish: bool = True) -> None:
    """A run log of ``windows`` windows of two vehicles: grants, coordination messages with
    attachments, telemetry of ``rows`` rows (window 3 sent twice, the second copy different and
    ignored), events, a payload that does not decode, liveliness, a refusal and throttle counts."""
    rng = np.random.default_rng(7)
    with path.open("wb") as f:
        log = LogWriter(f, _header())
        t = 1_700_000_000_000_000_000
        log.liveliness(keys.alive(RUN, "auv/0"), True, t)
        for w in range(windows):
            k0 = w * STEPS
            t += 100_000_000
            log.message(keys.clock(RUN), wire.encode_runtime(wire.Grant(w, k0, k0 + STEPS, (w, w))), t)
            for i in range(2):
                pp = wire.PathParam(i, w, k0 / RATE, float(rng.standard_normal()))
                log.message(
                    keys.path_param(RUN, i), wire.encode(pp), t + 1, attachment=bytes([i, w % 256]) * 8
                )
                for copy in range(2 if w == 3 else 1):
                    data = rng.standard_normal((rows, len(FIELDS))) + copy
                    rows_bytes, tmax = data.astype("<f8").tobytes(), (float(w), 1.0, 2.0)
                    tel = wire.Telemetry(i, w, k0, k0 + STEPS, len(FIELDS), rows_bytes, tmax,
                                         (float(k0), float(i)), (("replayed", w),))  # fmt: skip
                    log.message(keys.telemetry(RUN, i), wire.encode_runtime(tel), t + 2)
                ev = wire.Events(i, w, ((1 - i, w, k0 / RATE, k0, w % 3, 0.01 * w),) * (1 + w % 2))
                log.message(keys.events(RUN, i), wire.encode_runtime(ev), t + 3)
            if w == 2:
                log.message(keys.telemetry(RUN, 1), b"not msgpack", t + 4)
                log.rejected(keys.path_param(RUN, 0), "unauthenticated", b"forged", t + 5, None)
                log.throttled(keys.path_param(RUN, 0), {"unauthenticated": 4}, t + 6)
            log.flush()
        log.liveliness(keys.alive(RUN, "auv/0"), False, t + 7)
        if finish:
            log.finish("stop")


def rechunk(src: Path, dst: Path, chunk_size: int, compression: CompressionType) -> None:
    """``src`` written again as a chunked MCAP file: same metadata, attachments and messages."""
    with src.open("rb") as f:
        reader = make_reader(f)
        with dst.open("wb") as out:
            w = Writer(out, chunk_size=chunk_size, compression=compression)
            w.start(profile="", library="test")
            for md in reader.iter_metadata():
                w.add_metadata(md.name, md.metadata)
            for a in reader.iter_attachments():
                w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
            ids: dict[int, int] = {}
            for _, ch, m in reader.iter_messages(log_time_order=False):
                if ch.id not in ids:
                    ids[ch.id] = w.register_channel(ch.topic, ch.message_encoding, 0, dict(ch.metadata))
                w.add_message(ids[ch.id], m.log_time, m.data, m.publish_time, m.sequence)
            w.finish()


def reference(path: Path) -> dict[tuple[str, str], list[runlog.Entry]]:
    """Every message of a whole file, by (topic, encoding), read with the ``mcap`` library."""
    out: dict[tuple[str, str], list[runlog.Entry]] = {}
    with path.open("rb") as f:
        for _, ch, m in make_reader(f).iter_messages(log_time_order=False):
            e = runlog.Entry(m.log_time, m.publish_time, m.sequence, m.data)
            out.setdefault((ch.topic, ch.message_encoding), []).append(e)
    return out


def ref_blocks(ref: dict[tuple[str, str], list[runlog.Entry]], key: str, kind: type) -> list[Any]:
    """The blocks of a per-window key that count: the first that decodes of each window, in order."""
    first: dict[int, Any] = {}
    for e in ref.get((key, runlog.PAYLOAD_ENCODING), []):
        try:
            m = wire.decode_runtime(e.data)
        except wire.WireError:
            continue
        if isinstance(m, kind):
            first.setdefault(m.w, m)
    return [first[w] for w in sorted(first)]


def check_against(log: runlog.RunLog, ref: dict[tuple[str, str], list[runlog.Entry]]) -> None:
    payload = {t: es for (t, enc), es in ref.items() if enc == runlog.PAYLOAD_ENCODING}
    assert log.key_exprs() == list(payload)
    assert log.counts == {k: len(v) for k, v in payload.items()}
    for key, es in payload.items():
        assert log.entries(key) == es, key
        att = {e.sequence: e.data for e in ref.get((key, runlog.ATTACHMENT_ENCODING), [])}
        assert log.attachments(key) == [att.get(e.sequence) for e in es], key
    live = ref[(keys.alive(RUN, "auv/0"), runlog.LIVELINESS_ENCODING)]
    assert log.liveliness == [(e.log_time, keys.alive(RUN, "auv/0"), e.data == b"put") for e in live]
    for i in range(2):
        tel = ref_blocks(ref, keys.telemetry(RUN, i), wire.Telemetry)
        got = log.telemetry(i)
        rows = np.concatenate([np.frombuffer(b.rows, "<f8").reshape(-1, len(FIELDS)) for b in tel])
        for j, name in enumerate(FIELDS):
            assert np.array_equal(got[name], rows[:, j])
        assert got["tau_abs_max"].tolist() == list(tel[-1].tau_abs_max)
        assert log.windows(i).tolist() == [b.w for b in tel]
        assert log.states(i)["k"].tolist() == [b.state[0] for b in tel]
        assert log.rejections(i) == dict(tel[-1].rejected)
        ev = ref_blocks(ref, keys.events(RUN, i), wire.Events)
        assert log.events(i) == [r for b in ev for r in b.rows]
        assert log.events(i, 4) == [r for b in ev if b.w < 4 for r in b.rows]
        assert np.array_equal(log.events_array(i, 5), events_array(log.events(i, 5)))
        pp = [wire.decode(e.data) for e in ref[(keys.path_param(RUN, i), runlog.PAYLOAD_ENCODING)]]
        got_pp = log.path_params(i)
        assert got_pp["seq"].tolist() == [m.seq for m in pp] and got_pp["s"].tolist() == [m.s for m in pp]


def test_the_reader_gives_what_the_mcap_library_reads(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_log(path, 12)
    log = read_log(path)
    assert log.complete and log.end is not None and log.end["reason"] == "stop"
    check_against(log, reference(path))
    assert [k for k, *_ in log.rejected()] == [keys.path_param(RUN, 0)]
    assert log.rejected_counts() == {"unauthenticated": 5}
    assert log.telemetry(0, 3)["t"].size == 3 * 10


@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE])
def test_a_chunked_log_reads_the_same(tmp_path: Path, compression: CompressionType) -> None:
    plain, chunked = tmp_path / "plain.mcap", tmp_path / "chunked.mcap"
    write_log(plain, 12)
    rechunk(plain, chunked, 2048, compression)  # many chunks, some messages of a key in each
    log = read_log(chunked)
    assert log.complete and len(log._chunks) > 5
    check_against(log, reference(plain))


def test_a_torn_log_reads_every_whole_record_before_the_cut(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_log(path, 8, finish=False)
    data = path.read_bytes()
    full = reference_prefix(data)
    for cut in (len(data) - 1, len(data) * 2 // 3 + 5, len(data) // 3 + 1):
        torn = tmp_path / f"cut{cut}.mcap"
        torn.write_bytes(data[:cut])
        log = read_log(torn)
        assert not log.complete and log.valid_bytes <= cut
        whole = reference_prefix(data[:cut])
        assert sum(log.counts.values()) == sum(len(v) for (_, enc), v in whole.items() if enc == "msgpack")
        for (key, enc), es in whole.items():
            if enc == runlog.PAYLOAD_ENCODING:
                assert log.entries(key) == es == full[(key, enc)][: len(es)]
        n = len(log.windows(0))
        assert np.array_equal(log.telemetry(0)["x"], read_log(path).telemetry(0, n)["x"])


def reference_prefix(data: bytes) -> dict[tuple[str, str], list[runlog.Entry]]:
    """The messages of every whole record of an unfinished log, walked record by record."""
    channels: dict[int, tuple[str, str]] = {}
    out: dict[tuple[str, str], list[runlog.Entry]] = {}
    pos = 8
    while pos + 9 <= len(data):
        op, length = runlog._REC_HEAD.unpack_from(data, pos)
        body = data[pos + 9 : pos + 9 + length]
        if len(body) < length:
            break
        if op == runlog._OP_CHANNEL:
            ch = runlog.Channel.read(runlog._stream(memoryview(body)))
            channels[ch.id] = (ch.topic, ch.message_encoding)
        elif op == runlog._OP_MESSAGE:
            cid, seq, lt, pub = runlog._MSG_HEAD.unpack_from(body)
            out.setdefault(channels[cid], []).append(
                runlog.Entry(lt, pub, seq, body[runlog._MSG_HEAD.size :])
            )
        pos += 9 + length
    return out


def _peaks(path: Path) -> tuple[int, int]:
    """(peak bytes traced while indexing the log, peak beyond the result while reading every
    vehicle's telemetry, events and coordination messages)."""
    tracemalloc.start()
    try:
        log = read_log(path)
        indexing = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        results = [(log.telemetry(i), log.events_array(i), log.path_params(i)) for i in range(2)]
        kept = tracemalloc.get_traced_memory()[0] - base
        reading = tracemalloc.get_traced_memory()[1] - base - kept
    finally:
        tracemalloc.stop()
    assert results
    return indexing, reading


def test_reading_takes_memory_that_does_not_grow_with_the_log(tmp_path: Path) -> None:
    """A log four times longer costs the reader at most 3 % of the extra file size (its index:
    16 bytes a message, here about 0.2 %); the old reader, which held every payload, took more
    than all of it. Memory is counted with tracemalloc, so the load on the machine cannot matter."""
    small, big = tmp_path / "small.mcap", tmp_path / "big.mcap"
    write_log(small, 100, rows=1000)  # 6.5 MB: well past the reader's blocks
    write_log(big, 400, rows=1000)
    grown = big.stat().st_size - small.stat().st_size
    (index_s, read_s), (index_b, read_b) = _peaks(small), _peaks(big)
    assert index_b - index_s < 0.03 * grown, (index_s, index_b, grown)
    assert read_b - read_s < 0.03 * grown, (read_s, read_b, grown)
    assert index_b < 4 * runlog._BLOCK + 0.03 * big.stat().st_size  # a few blocks and the index


def test_file_backed_columns_hold_the_same_values_and_leave_no_file(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_log(path, 6)
    log = read_log(path)
    mapped = log.telemetry(1, empty=file_backed(tmp_path))
    assert isinstance(mapped["x"].base, np.memmap)
    plain = log.telemetry(1)
    assert all(np.array_equal(mapped[k], plain[k]) for k in plain)
    assert log.telemetry(1, 0, empty=file_backed(tmp_path))["t"].size == 0
    assert list(tmp_path.iterdir()) == [path]  # the file is unlinked as soon as it is mapped


def test_a_log_only_begun_is_not_ready_and_a_foreign_file_is_refused(tmp_path: Path) -> None:
    """A log its writer has only begun (fewer bytes than the magic, or no header record yet) is
    ``LogNotReady``, a ``ValueError`` to read again later; a foreign file stays a plain error."""
    path = tmp_path / "run.mcap"
    write_log(path, 2, finish=False)
    data = path.read_bytes()
    header_end = data.index(b"header") + 1  # inside the header record: not whole yet
    for cut in (0, 3, 8, header_end):
        young = tmp_path / f"young{cut}.mcap"
        young.write_bytes(data[:cut])
        with pytest.raises(runlog.LogNotReady, match="still being started"):
            read_log(young)
    foreign = tmp_path / "foreign.mcap"
    foreign.write_bytes(b"PK\x03\x04" + data[4:])
    with pytest.raises(ValueError, match="bad magic") as exc:
        read_log(foreign)
    assert not isinstance(exc.value, runlog.LogNotReady)
    assert read_log(path).header["run_id"] == RUN  # the whole header: ready


def test_a_record_cut_by_an_interrupt_leaves_the_log_torn_not_finished_with_a_bad_crc(tmp_path: Path) -> None:
    """A Ctrl-C inside a record's write: nothing more is written, ``finish`` included, so the log
    reads as torn up to its last whole record (and resumes) instead of complete but corrupt."""
    path = tmp_path / "run.mcap"
    with path.open("wb") as f:
        log = LogWriter(f, _header())
        for w in range(3):
            log.message(
                keys.clock(RUN), wire.encode_runtime(wire.Grant(w, w * STEPS, (w + 1) * STEPS, (w, w))), w
            )
        real = log._records._write

        def cut(*args: Any) -> None:
            f.write(b"\x05\x00\x00")  # the first bytes of a record, then the interrupt
            raise KeyboardInterrupt

        log._records._write = cut
        with pytest.raises(KeyboardInterrupt):
            log.message(keys.clock(RUN), wire.encode_runtime(wire.Grant(3, 30, 40, (3, 3))), 3)
        log._records._write = real
        assert log.message(keys.clock(RUN), wire.encode_runtime(wire.Grant(4, 40, 50, (4, 4))), 4) == -1
        log.finish("abort")
    read = read_log(path)
    assert not read.complete and read.counts[keys.clock(RUN)] == 3
