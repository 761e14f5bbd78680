"""The run log of a distributed run: an append-only MCAP file, its writer and its reader.

The recorder (``coordinator/recording/recorder.py``) writes everything it hears on ``shoal/<run>/**`` with
``LogWriter``; ``read_log`` reads it back, whole or cut short by a crash, and turns the telemetry
and coordination messages into numpy arrays with ``channel.wire``. This module imports no Zenoh.

Layout (MCAP, https://mcap.dev/spec; one file per run, ``RUN_DIR/run.mcap``):

* **Header record** with profile ``""`` and library ``shoal-runlog/1; mcap-python/<version>``.
* **Metadata "shoal"**, first after the header: ``format`` (``"shoal-runlog"``), ``format_version``
  (``"1"``), ``run_id``, ``publish_time`` (what the publish times mean, below) and ``header``: the
  run header as JSON text (at least run_id, scenario_toml, fields, vehicles, rate, versions).
* **Attachment "header.json"** (``application/json``): the header file's exact bytes, and
  **attachment "scenario.toml"** (``application/toml``) when the header holds ``scenario_toml``.
* **One channel per key expression** that published anything, registered at its first sample:
  topic = the key (e.g. ``shoal/<run>/auv/1/telemetry``), message encoding ``msgpack``, no schema.
  Each message holds the Zenoh payload exactly as received, valid or not. Its ``log_time`` is the
  wall clock (Unix ns) when the Zenoh callback received it. Its ``publish_time`` is the simulated
  time in ns when the payload carries one that decodes: ``t`` of a PathParam on ``auv/<i>/s``,
  ``k0 / rate`` of a Grant on ``clock`` or of a Telemetry block. Otherwise it is the log time (wall
  clock ns). Simulated times stay below 10**18 ns (31 years) and wall times above, so the two
  never mix up. ``sequence`` counts 0, 1, 2, … per channel.
* **Zenoh attachments** (the authentication tag and counter of ``channel.auth``, followed on
  ``auv/<i>/s`` by the sender's true position) go on a second channel with
  the same topic, encoding ``shoal-attachment`` and channel metadata ``{"part": "attachment"}``.
  Each carries the sequence number of the payload message it came with.
* **Rejected samples**: what failed the run's authentication (``channel.auth``: no or a bad tag,
  a replay, too large) goes on a channel with the same topic and encoding ``shoal-rejected``,
  each message ``wire.encode_rejected(reason, payload, attachment)`` (the reason, the payload's
  size and the first 256 bytes of payload and attachment), so every refusal is on record, a flood
  of huge payloads cannot fill the disk, and nothing unauthenticated is read as the run's data.
* **Throttled**: past a rate per key (``channel.flood``) refused samples are only counted; the
  counts so far (a JSON map of reason to count) go now and then on a channel with the key's topic
  and encoding ``shoal-throttled``; the last message of a key holds its totals.
* **Liveliness**: one channel per token key (``shoal/<run>/alive/...``), encoding
  ``shoal-liveliness``, data ``b"put"`` (token appeared) or ``b"delete"`` (process gone).
* **Metadata "shoal.end"** just before the summary: ``reason`` (stop, abort, coordinator-lost,
  signal, error), ``why`` and ``messages``.
* A finished file ends with DataEnd (CRC of the data section), the summary (channels,
  statistics, attachment and metadata indexes, summary offsets), the footer and the magic.

Crash safety: the file is **not chunked** and not compressed. Each record goes straight into the
file's buffer, and ``flush()`` hands it to the OS. Nothing is ever rewritten, so after a kill -9 the
file holds every record written before the last flush (and usually more). The reader stops at
the torn last record and reports ``complete == False``. Chunks would add a per-chunk CRC and an
index, but they keep unflushed messages in memory and need a chunk cut at every flush.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import struct
import time
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import IO, Any, NamedTuple

import mcap
import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.records import Attachment, Channel, Chunk, DataEnd, Message, Metadata
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

from channel import keys, wire

FORMAT = "shoal-runlog"
FORMAT_VERSION = 1
HEADER_METADATA = "shoal"
END_METADATA = "shoal.end"
PAYLOAD_ENCODING = "msgpack"
ATTACHMENT_ENCODING = "shoal-attachment"
LIVELINESS_ENCODING = "shoal-liveliness"
REJECTED_ENCODING = "shoal-rejected"
THROTTLED_ENCODING = "shoal-throttled"
PUBLISH_TIME_DOC = "sim ns if the payload carries a sim time (s: t; clock, telemetry: k0/rate), else wall ns"

_MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x04, 0x05, 0x06
_OP_ATTACHMENT, _OP_METADATA, _OP_DATA_END = 0x09, 0x0C, 0x0F
_MSG_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_REC_HEAD = struct.Struct("<BQ")  # opcode, length
_NS_MAX = 2**64 - 1


# --- writing -------------------------------------------------------------------------------


class LogWriter:
    """Appends Zenoh samples to an MCAP run log (layout in the module docstring).

    ``stream`` is a binary file opened for writing; the writer never closes it. The header and
    its attachments are written and flushed at construction, so a log that exists has a header.
    """

    def __init__(
        self,
        stream: IO[bytes],
        header: Mapping[str, Any],
        header_json: bytes | None = None,
        run_id: str | None = None,
    ) -> None:
        self._stream = stream
        self.run_id = str(run_id if run_id is not None else header["run_id"])
        self._root = keys.root(self.run_id) + "/"
        rate = header.get("rate")
        ok_rate = isinstance(rate, int | float) and not isinstance(rate, bool) and 0 < rate < math.inf
        self._rate: float | int | None = rate if ok_rate else None
        self._w = Writer(
            stream,
            compression=CompressionType.NONE,
            use_chunking=False,
            index_types=IndexType.ATTACHMENT | IndexType.METADATA,
            repeat_channels=True,
            repeat_schemas=True,
            use_statistics=True,
            use_summary_offsets=True,
            enable_crcs=True,
            enable_data_crcs=True,
        )
        self._channels: dict[tuple[str, str], int] = {}
        self._kinds: dict[str, str] = {}
        self._seq: dict[int, int] = {}
        self.messages = 0  # payload messages written
        self.dirty = False  # something written since the last flush
        self._finished = False
        text = json.dumps(dict(header), sort_keys=False)
        self._w.start(profile="", library=f"{FORMAT}/{FORMAT_VERSION}; mcap-python/{mcap.__version__}")
        self._w.add_metadata(
            HEADER_METADATA,
            {
                "format": FORMAT, "format_version": str(FORMAT_VERSION), "run_id": self.run_id,
                "publish_time": PUBLISH_TIME_DOC, "header": text,
            },
        )  # fmt: skip
        now = _wall_ns()
        raw = header_json if header_json is not None else text.encode()
        self._w.add_attachment(now, now, "header.json", "application/json", raw)
        toml = header.get("scenario_toml")
        if isinstance(toml, str):
            self._w.add_attachment(now, now, "scenario.toml", "application/toml", toml.encode())
        self.flush(sync=True)

    def _channel(self, topic: str, encoding: str, part: str = "") -> int:
        cid = self._channels.get((topic, encoding))
        if cid is None:
            meta = {"part": part} if part else {}
            cid = self._w.register_channel(topic, encoding, 0, meta)
            self._channels[(topic, encoding)] = cid
            self._seq[cid] = 0
        return cid

    def _next_seq(self, cid: int) -> int:
        seq = self._seq[cid]
        self._seq[cid] = seq + 1
        return seq & 0xFFFFFFFF

    def message(self, key: str, payload: bytes, log_time: int, attachment: bytes | None = None) -> int:
        """Record one sample; returns its sequence number on the key's channel."""
        cid = self._channel(key, PAYLOAD_ENCODING)
        seq = self._next_seq(cid)
        sim = self._sim_ns(key, payload)
        self._w.add_message(cid, log_time, payload, sim if sim is not None else log_time, seq)
        if attachment is not None:
            aid = self._channel(key, ATTACHMENT_ENCODING, "attachment")
            self._seq[aid] += 1
            self._w.add_message(aid, log_time, attachment, log_time, seq)
        self.messages += 1
        self.dirty = True
        return seq

    def rejected(
        self, key: str, reason: str, payload: bytes, log_time: int, attachment: bytes | None
    ) -> None:
        """Record a sample that failed authentication, with the reason (kept for the post-mortem)."""
        cid = self._channel(key, REJECTED_ENCODING, "rejected")
        data = wire.encode_rejected(reason, payload, attachment)
        self._w.add_message(cid, log_time, data, log_time, self._next_seq(cid))
        self.dirty = True

    def throttled(self, key: str, counts: Mapping[str, int], log_time: int) -> None:
        """Record how many refused samples of ``key`` were counted without being kept, by reason."""
        cid = self._channel(key, THROTTLED_ENCODING, "throttled")
        data = json.dumps(dict(counts), sort_keys=True).encode()
        self._w.add_message(cid, log_time, data, log_time, self._next_seq(cid))
        self.dirty = True

    def liveliness(self, key: str, alive: bool, log_time: int) -> None:
        """Record a liveliness token appearing (``alive``) or disappearing."""
        cid = self._channel(key, LIVELINESS_ENCODING)
        self._w.add_message(cid, log_time, b"put" if alive else b"delete", log_time, self._next_seq(cid))
        self.dirty = True

    def flush(self, sync: bool = False) -> None:
        """Hand everything written so far to the OS (enough for kill -9); ``sync`` also fsyncs."""
        self._stream.flush()
        if sync:
            with contextlib.suppress(AttributeError, OSError, ValueError):  # BytesIO, pipe: nothing to sync
                os.fsync(self._stream.fileno())
        self.dirty = False

    def finish(self, reason: str, why: str = "") -> None:
        """Write the end metadata and the summary; the file is complete afterwards. Idempotent."""
        if self._finished:
            return
        self._finished = True
        self._w.add_metadata(END_METADATA, {"reason": reason, "why": why, "messages": str(self.messages)})
        self._w.finish()
        self.flush(sync=True)

    def _kind(self, key: str) -> str:
        kind = self._kinds.get(key)
        if kind is None:
            kind = ""
            if key.startswith(self._root):
                parts = key[len(self._root) :].split("/")
                if parts == ["clock"]:
                    kind = "clock"
                elif len(parts) == 3 and parts[0] == "auv" and parts[2] in ("s", "telemetry"):
                    kind = parts[2]
            self._kinds[key] = kind
        return kind

    def _sim_ns(self, key: str, payload: bytes) -> int | None:
        """The simulated time the payload carries, in ns, or None (then publish_time = log_time)."""
        kind = self._kind(key)
        if not kind:
            return None
        try:
            if kind == "s":
                ns = round(wire.decode(payload).t * 1e9)
            else:
                m = wire.decode_runtime(payload)
                if self._rate is None or not isinstance(m, wire.Grant | wire.Telemetry):
                    return None
                rate = self._rate
                ns = m.k0 * 1_000_000_000 // rate if isinstance(rate, int) else round(m.k0 / rate * 1e9)
        except (wire.WireError, OverflowError, ValueError):
            return None
        return ns if 0 <= ns <= _NS_MAX else None


def _wall_ns() -> int:
    return time.time_ns()


# --- reading -------------------------------------------------------------------------------


Chosen = tuple[int, "Entry", int, int]  # (window, entry, fields per row, bytes of rows)


class Entry(NamedTuple):
    """One recorded message: times in ns (see the module docstring) and the raw payload."""

    log_time: int
    publish_time: int
    sequence: int
    data: bytes


@dataclass
class RunLog:
    """What ``read_log`` found in a run log.

    ``header``: the run header (dict). ``complete``: the file was finished (summary and footer
    present, data CRC checked); False after a crash. ``end``: the "shoal.end" metadata (reason,
    why, messages) of a finished file, else None. ``counts``: messages per key. ``liveliness``:
    (wall ns, token key, appeared?) in receipt order. ``valid_bytes``: the length of the prefix
    of whole records that was read; on a crashed file the rest is the torn tail.
    """

    path: Path
    header: dict[str, Any]
    complete: bool
    end: dict[str, str] | None
    counts: dict[str, int]
    liveliness: list[tuple[int, str, bool]]
    valid_bytes: int
    attachments_raw: dict[str, bytes] = field(default_factory=dict, repr=False)
    _entries: dict[str, list[Entry]] = field(default_factory=dict, repr=False)
    _zattach: dict[str, dict[int, bytes]] = field(default_factory=dict, repr=False)
    _rejected: dict[str, list[Entry]] = field(default_factory=dict, repr=False)
    _throttled: dict[str, bytes] = field(default_factory=dict, repr=False)  # key: its last counts
    _chosen_cache: dict[int, list[Chosen]] = field(default_factory=dict, repr=False)

    @property
    def run_id(self) -> str:
        return str(self.header.get("run_id", ""))

    def key_exprs(self) -> list[str]:
        """Every key that published at least one message, in order of first receipt."""
        return list(self._entries)

    def entries(self, key: str) -> list[Entry]:
        """The messages of ``key`` with their times and sequence numbers, in receipt order."""
        return list(self._entries.get(key, ()))

    def messages(self, key: str) -> list[bytes]:
        """The raw payloads received on ``key``, in receipt order (empty if none)."""
        return [e.data for e in self._entries.get(key, ())]

    def attachments(self, key: str) -> list[bytes | None]:
        """The Zenoh attachment of each message of ``key`` (aligned with ``messages``), or None."""
        att = self._zattach.get(key, {})
        return [att.get(e.sequence) for e in self._entries.get(key, ())]

    def _vehicle(self, vehicle: int) -> None:
        names = self.header.get("vehicles")
        n = len(names) if isinstance(names, list) else None
        ok = isinstance(vehicle, int) and not isinstance(vehicle, bool) and vehicle >= 0
        if not ok or (n is not None and vehicle >= n):
            raise ValueError(f"vehicle must be an index in [0, {n}), got {vehicle!r}")

    def _chosen(self, vehicle: int, until_window: int | None = None) -> list[Chosen]:
        """(window, entry, fields per row, bytes of rows) of the telemetry blocks that count, in
        window order: the first copy of each window that decodes (a resent grant repeats a block), up to
        ``until_window`` (excluded). Decoded one at a time and dropped, so a long run is never
        held twice; the choice (entries and sizes only) is kept per vehicle."""
        self._vehicle(vehicle)
        chosen = self._chosen_cache.get(vehicle)
        if chosen is None:
            first: dict[int, tuple[Entry, int, int]] = {}
            for e in self._entries.get(keys.telemetry(self.run_id, vehicle), ()):
                m = _telemetry(e)
                if m is not None and m.src == vehicle and m.w not in first:
                    first[m.w] = (e, m.n_fields, len(m.rows))
            chosen = self._chosen_cache[vehicle] = [(w, *first[w]) for w in sorted(first)]
        return [c for c in chosen if until_window is None or c[0] < until_window]

    def _blocks(self, vehicle: int, until_window: int | None = None) -> list[wire.Telemetry]:
        return [b for _, e, _, _ in self._chosen(vehicle, until_window) if (b := _telemetry(e)) is not None]

    def windows(self, vehicle: int) -> np.ndarray:
        """Window indices of the telemetry blocks ``telemetry(vehicle)`` concatenates, in order."""
        return np.array([c[0] for c in self._chosen(vehicle)], dtype=np.int64)

    def telemetry(self, vehicle: int, until_window: int | None = None) -> dict[str, np.ndarray]:
        """Vehicle ``vehicle``'s recorded rows as one float64 array per ``header["fields"]`` entry.

        Every Telemetry block of ``auv/<vehicle>/telemetry`` that decodes is used once per window
        index (the first copy wins), in window order, up to window ``until_window`` (excluded).
        ``"tau_abs_max"`` is the running maximum of |τ| (3 floats) from the last window, or zeros
        if there is none.
        """
        fields = self.header.get("fields")
        if not isinstance(fields, list) or not fields or not all(isinstance(f, str) for f in fields):
            raise ValueError(f"{self.path}: the header has no list of telemetry field names")
        nf = len(fields)
        chosen = self._chosen(vehicle, until_window)
        for w, _, n_fields, _ in chosen:
            if n_fields != nf:
                raise ValueError(
                    f"{self.path}: vehicle {vehicle}, window {w}: {n_fields} fields per row, "
                    f"the header names {nf}"
                )
        sizes = [n_bytes // (8 * nf) for _, _, _, n_bytes in chosen]
        cols = np.empty((nf, sum(sizes)))  # C order: every column is contiguous
        r, tmax = 0, (0.0, 0.0, 0.0)
        for (_, e, _, _), n in zip(chosen, sizes, strict=True):  # decoded again, one block at a time
            b = _telemetry(e)
            assert b is not None  # it decoded in _chosen
            cols[:, r : r + n] = np.frombuffer(b.rows, dtype="<f8").reshape(n, nf).T
            r, tmax = r + n, b.tau_abs_max
        out = {name: cols[j] for j, name in enumerate(fields)}
        out["tau_abs_max"] = np.array(tmax, dtype=np.float64)
        return out

    def states(self, vehicle: int) -> dict[str, np.ndarray]:
        """The vehicle's full state at the end of every window, one array per ``header["state_fields"]``."""
        names = self.header.get("state_fields")
        if not isinstance(names, list):
            raise ValueError(f"{self.path}: the header has no list of state field names")
        rows = [b.state for b in self._blocks(vehicle) if len(b.state) == len(names)]
        arr = np.array(rows, dtype=np.float64).reshape(-1, len(names))
        return {name: arr[:, j].copy() for j, name in enumerate(names)}

    def events(
        self, vehicle: int, until_window: int | None = None
    ) -> list[tuple[int, int, float, int, int, float]]:
        """Vehicle ``vehicle``'s channel events (src, seq, t_sent, step, outcome, delay), in window order,
        up to window ``until_window`` (excluded); the first copy of a repeated window wins."""
        self._vehicle(vehicle)
        seen: dict[int, wire.Events] = {}
        for e in self._entries.get(keys.events(self.run_id, vehicle), ()):
            try:
                m = wire.decode_runtime(e.data)
            except wire.WireError:
                continue
            if isinstance(m, wire.Events) and m.dst == vehicle and m.w not in seen:
                seen[m.w] = m
        return [row for w in sorted(seen) if until_window is None or w < until_window for row in seen[w].rows]

    def rejections(self, vehicle: int) -> dict[str, int]:
        """What vehicle ``vehicle`` had dropped by its last telemetry block, by reason (``channel.auth``)."""
        chosen = self._chosen(vehicle)
        last = _telemetry(chosen[-1][1]) if chosen else None
        return dict(last.rejected) if last is not None else {}

    def rejected(self) -> list[tuple[str, str, int, bytes, bytes | None]]:
        """Every sample the recorder refused, in order per key: (key, reason, payload size, the
        payload's first bytes, the attachment's first bytes or None; ``wire.REJECTED_KEEP_BYTES``)."""
        out = []
        for key, entries in self._rejected.items():
            for e in entries:
                with contextlib.suppress(wire.WireError):
                    out.append((key, *wire.decode_rejected(e.data)))
        return out

    def throttled(self) -> dict[str, dict[str, int]]:
        """Per key, the refused samples the recorder only counted (past its rate), by reason."""
        out: dict[str, dict[str, int]] = {}
        for key, data in self._throttled.items():
            with contextlib.suppress(ValueError):
                counts = json.loads(data)
                if isinstance(counts, dict):
                    out[key] = {str(r): int(n) for r, n in counts.items() if isinstance(n, int)}
        return out

    def rejected_counts(self) -> dict[str, int]:
        """How many samples the recorder refused, by reason (kept on record or only counted)."""
        counts: dict[str, int] = {}
        for _key, reason, *_ in self.rejected():
            counts[reason] = counts.get(reason, 0) + 1
        for by_reason in self.throttled().values():
            for reason, n in by_reason.items():
                counts[reason] = counts.get(reason, 0) + n
        return counts

    def path_params(self, vehicle: int) -> dict[str, np.ndarray]:
        """The coordination messages of vehicle ``vehicle`` that decode, in receipt order:
        ``seq`` (int64), ``t`` and ``s`` (float64), and ``log_time`` (wall ns at receipt, int64)."""
        self._vehicle(vehicle)
        seq, t, s, lt = [], [], [], []
        for e in self._entries.get(keys.path_param(self.run_id, vehicle), ()):
            try:
                m = wire.decode(e.data)
            except wire.WireError:
                continue
            if m.src != vehicle:
                continue
            seq.append(m.seq)
            t.append(m.t)
            s.append(m.s)
            lt.append(e.log_time)
        return {
            "seq": np.array(seq, dtype=np.int64), "t": np.array(t, dtype=np.float64),
            "s": np.array(s, dtype=np.float64), "log_time": np.array(lt, dtype=np.int64),
        }  # fmt: skip


def _telemetry(e: Entry) -> wire.Telemetry | None:
    """The Telemetry block an entry holds, or None if it holds anything else."""
    try:
        m = wire.decode_runtime(e.data)
    except wire.WireError:
        return None
    return m if isinstance(m, wire.Telemetry) else None


def run_logs(run_dir: Path) -> list[Path]:
    """The run logs of a run directory: ``run.mcap``, or ``run-<name>.mcap`` per run of one command
    (``view*.mcap`` and exports are not run logs)."""
    return sorted(p for p in run_dir.glob("run*.mcap") if p.stem == "run" or p.stem.startswith("run-"))


def read_log(path: str | os.PathLike[str]) -> RunLog:
    """Read a run log written by ``LogWriter``; a file cut short by a crash is read up to its
    last whole record (``complete == False``). Raises ``ValueError`` when the file is missing,
    is not MCAP, has no shoal header, or is complete but fails its data CRC."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ValueError(f"{p}: no run log there") from None
    except OSError as exc:
        raise ValueError(f"{p}: cannot read the run log: {exc}") from None
    return parse_log(data, p)


def parse_log(data: bytes, p: Path) -> RunLog:
    """``read_log`` of a run log held in memory; ``p`` names it in errors and in ``RunLog.path``."""
    if data[:8] != _MAGIC:
        raise ValueError(f"{p}: not an MCAP run log (bad magic)")
    mv = memoryview(data)
    n = len(data)
    pos = 8
    channels: dict[int, tuple[str, str]] = {}
    entries: dict[str, list[Entry]] = {}
    zattach: dict[str, dict[int, bytes]] = {}
    rejected: dict[str, list[Entry]] = {}
    throttled: dict[str, bytes] = {}
    liveliness: list[tuple[int, str, bool]] = []
    metadata: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    data_end: tuple[int, int] | None = None  # (offset, crc)
    footer = False

    def on_message(cid: int, seq: int, log_time: int, pub: int, payload: bytes) -> None:
        ch = channels.get(cid)
        if ch is None:
            return  # a message before its channel: not written by LogWriter; ignored
        topic, enc = ch
        if enc == ATTACHMENT_ENCODING:
            zattach.setdefault(topic, {})[seq] = payload
        elif enc == LIVELINESS_ENCODING:
            liveliness.append((log_time, topic, payload == b"put"))
        elif enc == REJECTED_ENCODING:
            rejected.setdefault(topic, []).append(Entry(log_time, pub, seq, payload))
        elif enc == THROTTLED_ENCODING:
            throttled[topic] = payload
        else:
            entries.setdefault(topic, []).append(Entry(log_time, pub, seq, payload))

    while pos + 9 <= n:
        op, length = _REC_HEAD.unpack_from(data, pos)
        start, stop = pos + 9, pos + 9 + length
        if stop > n:
            break  # torn last record
        try:
            if op == _OP_MESSAGE:
                cid, seq, log_time, pub = _MSG_HEAD.unpack_from(data, start)
                on_message(cid, seq, log_time, pub, bytes(mv[start + _MSG_HEAD.size : stop]))
            elif op == _OP_CHANNEL:
                ch = Channel.read(_stream(mv[start:stop]))
                channels[ch.id] = (ch.topic, ch.message_encoding)
            elif op == _OP_METADATA:
                md = Metadata.read(_stream(mv[start:stop]))
                metadata.setdefault(md.name, md.metadata)
            elif op == _OP_ATTACHMENT:
                at = Attachment.read(_stream(mv[start:stop]))
                attachments.setdefault(at.name, at.data)
            elif op == _OP_CHUNK:
                chunk = Chunk.read(_stream(mv[start:stop]))
                for rec in breakup_chunk(chunk, validate_crc=True):
                    if isinstance(rec, Channel):
                        channels[rec.id] = (rec.topic, rec.message_encoding)
                    elif isinstance(rec, Message):
                        on_message(rec.channel_id, rec.sequence, rec.log_time, rec.publish_time, rec.data)
            elif op == _OP_DATA_END:
                data_end = (pos, DataEnd.read(_stream(mv[start:stop])).data_section_crc)
            elif op == _OP_FOOTER:
                footer = True
        except Exception:  # a record that does not parse: treat it as the end of the readable log
            break
        pos = stop
        if footer:
            break
    complete = footer and data_end is not None and data[pos : pos + 8] == _MAGIC
    if complete and data_end is not None and data_end[1] not in (0, zlib.crc32(mv[: data_end[0]])):
        raise ValueError(f"{p}: the run log is corrupt (data section CRC mismatch)")
    header = _header(p, metadata, attachments)
    end = metadata.get(END_METADATA)
    counts = {k: len(v) for k, v in entries.items()}
    return RunLog(
        p, header, complete, dict(end) if end is not None else None, counts, liveliness,
        pos if not complete else n, attachments, entries, zattach, rejected, throttled,
    )  # fmt: skip


def _stream(buf: memoryview) -> ReadDataStream:
    return ReadDataStream(BytesIO(buf))


def _header(p: Path, metadata: dict[str, dict[str, str]], attachments: dict[str, bytes]) -> dict[str, Any]:
    text: str | bytes | None = metadata.get(HEADER_METADATA, {}).get("header")
    if text is None:
        text = attachments.get("header.json")
    if text is None:
        raise ValueError(f"{p}: not a shoal run log (no '{HEADER_METADATA}' header metadata)")
    try:
        header = json.loads(text)
    except ValueError as exc:
        raise ValueError(f"{p}: the run log's header is not JSON: {exc}") from None
    if not isinstance(header, dict):
        raise ValueError(f"{p}: the run log's header is not a JSON object")
    return header
