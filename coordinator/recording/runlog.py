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
the torn last record and reports ``complete == False``. A write that fails (a full disk, any
``OSError``) is raised once, naming the file, and the writer writes nothing after it: the file
stays what was written before, read like a killed writer's, up to its last whole record. Chunks
would add a per-chunk CRC and an index, but they keep unflushed messages in memory and need a
chunk cut at every flush. The reader reads chunked files too (zstd, lz4 or uncompressed chunks,
as other MCAP tools write them).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import struct
import time
import weakref
import zlib
from array import array
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import partial
from io import BytesIO
from pathlib import Path
from typing import IO, Any, NamedTuple, NoReturn

import mcap
import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.records import Attachment, Channel, Chunk, DataEnd, Metadata
from mcap.stream_reader import get_chunk_data_stream
from mcap.writer import CompressionType, IndexType, Writer

from channel import keys, wire
from channel.events import EVENT_DTYPE, events_array
from coordinator.errors import named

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


class _Guarded:
    """The stream a ``LogWriter`` writes to, stopped at its first failing write or flush: that
    ``OSError`` is raised naming the file (``failed`` keeps it) and nothing is written after it,
    so the file stays a prefix of the log (module docstring)."""

    def __init__(self, stream: IO[bytes]) -> None:
        self.stream = stream
        self.failed: OSError | None = None

    def write(self, data: bytes) -> int:
        if self.failed is None:
            try:
                self.stream.write(data)
            except OSError as exc:
                self._failed(exc)
        return len(data)

    def flush(self) -> None:
        if self.failed is None:
            self._do(self.stream.flush)

    def _do(self, op: Callable[..., Any], *args: Any) -> None:
        try:
            op(*args)
        except OSError as exc:
            self._failed(exc)

    def _failed(self, exc: OSError) -> NoReturn:
        self.failed = named(exc, getattr(self.stream, "name", "the run log"))
        raise self.failed from None

    def tell(self) -> int:
        return self.stream.tell()

    def fileno(self) -> int:
        return self.stream.fileno()


class LogWriter:
    """Appends Zenoh samples to an MCAP run log (layout in the module docstring).

    ``stream`` is a binary file opened for writing; the writer never closes it. The header and
    its attachments are written and flushed at construction, so a log that exists has a header.
    ``durable``: fsync where ``flush`` is asked to (a scratch log that is read back and deleted
    within the same process need not be). The first write that fails raises its ``OSError``,
    named, and is kept in ``failed``; every call after it writes nothing. So does every call after
    a record whose write never returned (a Ctrl-C inside it): the writer can no longer vouch for
    that record's bytes or for the data CRC, so the log stays torn there, read up to its last
    whole record as after kill -9, instead of finished with a CRC that does not match.
    """

    def __init__(
        self,
        stream: IO[bytes],
        header: Mapping[str, Any],
        header_json: bytes | None = None,
        run_id: str | None = None,
        durable: bool = True,
    ) -> None:
        self._stream = _Guarded(stream)
        self._durable = durable
        self.run_id = str(run_id if run_id is not None else header["run_id"])
        self._root = keys.root(self.run_id) + "/"
        rate = header.get("rate")
        ok_rate = isinstance(rate, int | float) and not isinstance(rate, bool) and 0 < rate < math.inf
        self._rate: float | int | None = rate if ok_rate else None
        self._w = Writer(
            self._stream,  # type: ignore[arg-type]  # a stream: write, flush, tell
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
        self._records = _MessageRecords(self._w, self._stream)
        self._channels: dict[tuple[str, str], int] = {}
        self._kinds: dict[str, str] = {}
        self._seq: dict[int, int] = {}
        self.messages = 0  # payload messages written
        self.dirty = False  # something written since the last flush
        self._finished = False
        self._in_record = False  # a record's write under way
        self._cut = False  # a record's write never returned: write nothing more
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
            self._records.flush_writer()  # the channel record, before any message of it
            self._channels[(topic, encoding)] = cid
            self._seq[cid] = 0
        return cid

    def _open_record(self) -> bool:
        """Whether a record may be written now (the class docstring: not after a cut one)."""
        if self._in_record:  # the previous record's write never returned
            self._cut = True
        self._in_record = not self._cut
        return not self._cut

    def _close_record(self) -> None:
        self._in_record = False

    def _next_seq(self, cid: int) -> int:
        seq = self._seq[cid]
        self._seq[cid] = seq + 1
        return seq & 0xFFFFFFFF

    def message(self, key: str, payload: bytes, log_time: int, attachment: bytes | None = None) -> int:
        """Record one sample; returns its sequence number on the key's channel (-1: not written,
        the log was cut)."""
        if not self._open_record():
            return -1
        cid = self._channel(key, PAYLOAD_ENCODING)
        seq = self._next_seq(cid)
        sim = self._sim_ns(key, payload)
        self._records.add(cid, seq, log_time, sim if sim is not None else log_time, payload)
        if attachment is not None:
            aid = self._channel(key, ATTACHMENT_ENCODING, "attachment")
            self._seq[aid] += 1
            self._records.add(aid, seq, log_time, log_time, attachment)
        self.messages += 1
        self.dirty = True
        self._close_record()
        return seq

    def rejected(
        self, key: str, reason: str, payload: bytes, log_time: int, attachment: bytes | None
    ) -> None:
        """Record a sample that failed authentication, with the reason (kept for the post-mortem)."""
        if not self._open_record():
            return
        cid = self._channel(key, REJECTED_ENCODING, "rejected")
        data = wire.encode_rejected(reason, payload, attachment)
        self._records.add(cid, self._next_seq(cid), log_time, log_time, data)
        self.dirty = True
        self._close_record()

    def throttled(self, key: str, counts: Mapping[str, int], log_time: int) -> None:
        """Record how many refused samples of ``key`` were counted without being kept, by reason."""
        if not self._open_record():
            return
        cid = self._channel(key, THROTTLED_ENCODING, "throttled")
        data = json.dumps(dict(counts), sort_keys=True).encode()
        self._records.add(cid, self._next_seq(cid), log_time, log_time, data)
        self.dirty = True
        self._close_record()

    def liveliness(self, key: str, alive: bool, log_time: int) -> None:
        """Record a liveliness token appearing (``alive``) or disappearing."""
        if not self._open_record():
            return
        cid = self._channel(key, LIVELINESS_ENCODING)
        self._records.add(cid, self._next_seq(cid), log_time, log_time, b"put" if alive else b"delete")
        self.dirty = True
        self._close_record()

    @property
    def failed(self) -> OSError | None:
        """The write error that stopped this writer, if one did."""
        return self._stream.failed

    def flush(self, sync: bool = False) -> None:
        """Hand everything written so far to the OS (enough for kill -9); ``sync`` also fsyncs."""
        self._stream.flush()
        if sync and self._durable and self.failed is None:
            with contextlib.suppress(AttributeError, OSError, ValueError):  # BytesIO, pipe: nothing to sync
                os.fsync(self._stream.fileno())
        self.dirty = False

    def finish(self, reason: str, why: str = "") -> None:
        """Write the end metadata and the summary; the file is complete afterwards. Idempotent;
        nothing once a write has failed or was cut (the file stays cut there)."""
        if self._finished or self.failed is not None or not self._open_record():
            return
        self._finished = True
        self._w.add_metadata(END_METADATA, {"reason": reason, "why": why, "messages": str(self.messages)})
        self._records.count_into_statistics()
        self._w.finish()
        self._close_record()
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
                k0 = wire.peek_start(payload)  # a telemetry block is checked when it is read back
                if self._rate is None or k0 is None:
                    return None
                rate = self._rate
                ns = k0 * 1_000_000_000 // rate if isinstance(rate, int) else round(k0 / rate * 1e9)
        except (wire.WireError, OverflowError, ValueError):
            return None
        return ns if 0 <= ns <= _NS_MAX else None


class _MessageRecords:
    """The message records of a log, written to its stream directly rather than through
    ``mcap.Writer.add_message``, whose Python per message (a record object, a record builder, the
    statistics) cost the recorder more than the rest of its work (BENCHMARKS.md §3): one
    ``struct`` pack and one write per record. The records are those the ``mcap`` writer writes
    (opcode, length, channel id, sequence, log time, publish time, data), and so are the data
    section's CRC, kept in the writer as it goes, since the writer writes the other records in
    between (channels, metadata), and its statistics, handed to it before its summary
    (``count_into_statistics``). Both live in the writer's private attributes (mcap 1.x); the
    tests read every log back with the ``mcap`` reader, CRCs checked."""

    _HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time

    def __init__(self, w: Writer, stream: _Guarded) -> None:
        self._w = w
        self._write = stream.write
        self.count = 0
        self.start, self.end = 0, 0  # ns, the smallest and largest log time
        self.per_channel: dict[int, int] = {}

    def add(self, cid: int, seq: int, log_time: int, publish_time: int, data: bytes) -> None:
        rec = self._HEAD.pack(_OP_MESSAGE, 22 + len(data), cid, seq, log_time, publish_time) + data
        w = self._w
        w._Writer__data_section_crc = zlib.crc32(rec, w._Writer__data_section_crc)  # type: ignore[attr-defined]
        self._write(rec)
        self.start = log_time if not self.count or log_time < self.start else self.start
        self.end = log_time if log_time > self.end else self.end
        self.count += 1
        self.per_channel[cid] = self.per_channel.get(cid, 0) + 1

    def flush_writer(self) -> None:
        """Write what the writer holds back (it keeps a channel record until its next message)."""
        self._w._Writer__flush()  # type: ignore[attr-defined]

    def count_into_statistics(self) -> None:
        """The messages written here into the writer's statistics record (before ``finish``)."""
        st = self._w._Writer__statistics  # type: ignore[attr-defined]
        st.message_start_time = self.start if not st.message_count else min(self.start, st.message_start_time)
        st.message_end_time = max(self.end, st.message_end_time)
        st.message_count += self.count
        for cid, n in self.per_channel.items():
            st.channel_message_counts[cid] += n
        self.count, self.per_channel = 0, {}


@contextlib.contextmanager
def closing_log(stream: IO[bytes]) -> Iterator[IO[bytes]]:
    """``stream``, a run log's file, closed on leaving. A close that fails (it flushes what is
    buffered) raises naming the file, unless the block failed already: that error says why, and
    the file keeps what reached it (module docstring)."""
    ok = False
    try:
        yield stream
        ok = True
    finally:
        try:
            stream.close()
        except OSError as exc:
            if ok:
                raise named(exc, getattr(stream, "name", "the run log")) from None


def _wall_ns() -> int:
    return time.time_ns()


# --- reading -------------------------------------------------------------------------------
#
# ``read_log`` makes one pass over the file in blocks of ``_BLOCK`` bytes and keeps an index, not
# the payloads: per key and per message the payload's offset and size (and its chunk, for a
# chunked file), 16 bytes a message in ``array`` buffers. Every method of ``RunLog`` then reads
# the payloads it needs from the file (``os.pread``), one at a time, so what it holds is its
# result plus one message (or one decompressed chunk); telemetry goes block by block straight into
# preallocated columns.

_BLOCK = 1 << 20  # bytes read at a time while indexing (about three of them in memory while the buffer grows)


class Entry(NamedTuple):
    """One recorded message: times in ns (see the module docstring) and the raw payload."""

    log_time: int
    publish_time: int
    sequence: int
    data: bytes


class _Refs:
    """Where the messages of one channel are, in receipt order: per message the offset of its
    payload (in the file, or in the uncompressed records of chunk ``chunk``), its size in bytes
    and its chunk (-1: not in a chunk)."""

    __slots__ = ("chunk", "pos", "size")

    def __init__(self) -> None:
        self.pos = array("q")
        self.size = array("I")
        self.chunk = array("i")

    def add(self, pos: int, size: int, chunk: int) -> None:
        self.pos.append(pos)
        self.size.append(size)
        self.chunk.append(chunk)

    def __len__(self) -> int:
        return len(self.pos)


class _Source:
    """Random reads from a run log's open file (``os.pread``; it stays readable if the file is
    renamed or removed). ``size``: its length in bytes when it was opened."""

    def __init__(self, path: Path) -> None:
        try:
            self._fd = os.open(path, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
        except FileNotFoundError:
            raise ValueError(f"{path}: no run log there") from None
        except OSError as exc:
            raise ValueError(f"{path}: cannot read the run log: {exc}") from None
        weakref.finalize(self, os.close, self._fd)
        self.size = os.fstat(self._fd).st_size

    def read(self, offset: int, n: int) -> bytes:
        """``n`` bytes at ``offset`` (fewer at the end of the source)."""
        return os.pread(self._fd, n, offset)


class _Cursor:
    """Reads a source front to back in blocks, keeping the CRC-32 of everything before its buffer."""

    def __init__(self, src: _Source) -> None:
        self._src = src
        self.buf = b""
        self.base = 0  # file offset of buf[0]
        self.crc = 0  # CRC-32 of the bytes before base

    def need(self, pos: int, n: int) -> memoryview | None:
        """The bytes [pos, pos + n) (pos at or after ``base``), or None past the end of the source.
        Bytes before ``pos`` are dropped from the buffer once it must grow."""
        end = self.base + len(self.buf)
        while pos + n > end:
            if end >= self._src.size:
                return None
            drop = min(pos, end) - self.base
            self.crc = zlib.crc32(memoryview(self.buf)[:drop], self.crc)
            more = self._src.read(end, max(_BLOCK, pos + n - end))
            self.buf = self.buf[drop:] + more
            self.base += drop
            end = self.base + len(self.buf)
        return memoryview(self.buf)[pos - self.base : pos - self.base + n]

    def take(self, pos: int, n: int) -> bytes:
        """A copy of the bytes [pos, pos + n), or b"" past the end of the source."""
        got = self.need(pos, n)
        return bytes(got) if got is not None else b""

    def crc_to(self, pos: int) -> int:
        """The CRC-32 of the bytes before ``pos`` (which must be in the buffer)."""
        return zlib.crc32(memoryview(self.buf)[: pos - self.base], self.crc)


Empty = Callable[[tuple[int, int]], np.ndarray]  # allocates a float64 array of that shape


class _Chosen(NamedTuple):
    """The blocks of a per-window key that count, in window order: window, index of the message
    in the key's ``_Refs`` (``at``), and for telemetry the fields per row, the bytes of rows and
    where the rows begin in the payload (for events the number of rows, and zeros)."""

    window: np.ndarray
    at: np.ndarray
    n_fields: np.ndarray
    n_bytes: np.ndarray
    rows_at: np.ndarray


@dataclass
class RunLog:
    """What ``read_log`` found in a run log.

    ``header``: the run header (dict). ``complete``: the file was finished (summary and footer
    present, data CRC checked); False after a crash. ``end``: the "shoal.end" metadata (reason,
    why, messages) of a finished file, else None. ``counts``: messages per key. ``liveliness``:
    (wall ns, token key, appeared?) in receipt order. ``valid_bytes``: the length of the prefix
    of whole records that was read; on a crashed file the rest is the torn tail.

    Payloads are not held: each method reads what it needs from the file (module comment above
    ``Entry``), so a ``RunLog`` costs 16 bytes per message plus the header and attachments.
    """

    path: Path
    header: dict[str, Any]
    complete: bool
    end: dict[str, str] | None
    counts: dict[str, int]
    liveliness: list[tuple[int, str, bool]]
    valid_bytes: int
    attachments_raw: dict[str, bytes] = field(default_factory=dict, repr=False)
    _src: _Source | None = field(default=None, repr=False)
    _chunks: list[tuple[int, int]] = field(default_factory=list, repr=False)  # (start, stop) of each body
    _index: dict[str, _Refs] = field(default_factory=dict, repr=False)
    _zattach: dict[str, tuple[_Refs, array[int]]] = field(default_factory=dict, repr=False)  # + sequences
    _rejected: dict[str, _Refs] = field(default_factory=dict, repr=False)
    _throttled: dict[str, _Refs] = field(default_factory=dict, repr=False)  # the last message of each key
    _chosen_cache: dict[tuple[str, int], _Chosen] = field(default_factory=dict, repr=False)

    @property
    def run_id(self) -> str:
        return str(self.header.get("run_id", ""))

    def key_exprs(self) -> list[str]:
        """Every key that published at least one message, in order of first receipt."""
        return list(self._index)

    def iter_entries(self, key: str) -> Iterator[Entry]:
        """The messages of ``key`` with their times and sequence numbers, in receipt order, read
        from the file one at a time."""
        refs = self._index.get(key)
        return self._read(refs, range(len(refs))) if refs is not None else iter(())

    def entries(self, key: str) -> list[Entry]:
        """``iter_entries`` as a list (every payload of ``key`` in memory at once)."""
        return list(self.iter_entries(key))

    def messages(self, key: str) -> list[bytes]:
        """The raw payloads received on ``key``, in receipt order (empty if none)."""
        return [e.data for e in self.iter_entries(key)]

    def iter_with_attachments(self, key: str) -> Iterator[tuple[Entry, bytes | None]]:
        """Each message of ``key`` (as ``iter_entries``) with its Zenoh attachment, or None: the
        last attachment recorded with the message's sequence number."""
        refs, seqs = self._zattach.get(key, (_Refs(), array("I")))
        seq = np.array(seqs, dtype=np.uint32)
        order = np.argsort(seq, kind="stable")
        ordered = seq[order]
        for e in self.iter_entries(key):
            j = int(np.searchsorted(ordered, e.sequence, side="right")) - 1
            found = j >= 0 and ordered[j] == e.sequence
            yield e, next(self._read(refs, [int(order[j])])).data if found else None

    def attachments(self, key: str) -> list[bytes | None]:
        """The Zenoh attachment of each message of ``key`` (aligned with ``messages``), or None."""
        return [att for _, att in self.iter_with_attachments(key)]

    def _read(self, refs: _Refs, which: Iterable[int]) -> Iterator[Entry]:
        """The messages ``which`` (indices into ``refs``), read one at a time; a chunk is
        decompressed when its first message is read and kept until a message of another one."""
        assert self._src is not None
        src, head = self._src, _MSG_HEAD.size
        chunk_no, chunk = -1, b""
        for j in which:
            pos, size, c = refs.pos[j], refs.size[j], refs.chunk[j]
            if c < 0:
                raw = src.read(pos - head, head + size)
            else:
                if c != chunk_no:
                    chunk_no, chunk = c, self._chunk_records(c)
                raw = chunk[pos - head : pos + size]
            _, seq, log_time, pub = _MSG_HEAD.unpack_from(raw)
            yield Entry(log_time, pub, seq, raw[head:])

    def _chunk_records(self, c: int) -> bytes:
        """The uncompressed records of chunk ``c``."""
        assert self._src is not None
        start, stop = self._chunks[c]
        return _chunk_data(Chunk.read(_stream(memoryview(self._src.read(start, stop - start)))), False)

    def _vehicle(self, vehicle: int) -> None:
        names = self.header.get("vehicles")
        n = len(names) if isinstance(names, list) else None
        ok = isinstance(vehicle, int) and not isinstance(vehicle, bool) and vehicle >= 0
        if not ok or (n is not None and vehicle >= n):
            raise ValueError(f"vehicle must be an index in [0, {n}), got {vehicle!r}")

    def _chosen(self, key: str, vehicle: int, until_window: int | None = None) -> _Chosen:
        """The blocks of ``key`` (``auv/<vehicle>/telemetry`` or ``auv/<vehicle>/events``) that
        count, up to window ``until_window`` (excluded): the first copy of each window that decodes
        to a block of ``vehicle`` (a resent grant repeats a block). Each message is decoded once
        and dropped; the choice (four integers per window) is kept per key."""
        self._vehicle(vehicle)
        chosen = self._chosen_cache.get((key, vehicle))
        if chosen is None:
            chosen = self._chosen_cache[(key, vehicle)] = self._choose(key, vehicle)
        if until_window is None:
            return chosen
        m = int(np.searchsorted(chosen.window, until_window, side="left"))
        return _Chosen(*(a[:m] for a in chosen))

    def _choose(self, key: str, vehicle: int) -> _Chosen:
        events = key == keys.events(self.run_id, vehicle)
        cols: list[array[int]] = [array("q") for _ in range(5)]  # as _Chosen
        refs = self._index.get(key, _Refs())
        for j, e in enumerate(self._read(refs, range(len(refs)))):
            try:
                m = wire.decode_runtime(e.data)
            except wire.WireError:
                continue
            if not events and isinstance(m, wire.Telemetry) and m.src == vehicle:
                # where these bytes are in the payload (any place holding them is as good)
                _append(cols, (m.w, j, m.n_fields, len(m.rows), e.data.rindex(m.rows)))
            elif events and isinstance(m, wire.Events) and m.dst == vehicle:
                _append(cols, (m.w, j, len(m.rows), 0, 0))
        arrays = [np.array(a, dtype=np.int64) for a in cols]
        _, first = np.unique(arrays[0], return_index=True)  # sorted windows, the first copy of each
        return _Chosen(*(a[first] for a in arrays))

    def _blocks(self, key: str, chosen: _Chosen) -> Iterator[wire.RuntimeMessage]:
        """The chosen blocks of ``key``, decoded again one at a time, in window order."""
        for e in self._read(self._index.get(key, _Refs()), chosen.at.tolist()):
            yield wire.decode_runtime(e.data)  # it decoded in _choose

    def windows(self, vehicle: int) -> np.ndarray:
        """Window indices of the telemetry blocks ``telemetry(vehicle)`` concatenates, in order."""
        return self._chosen(keys.telemetry(self.run_id, vehicle), vehicle).window.copy()

    def telemetry(
        self, vehicle: int, until_window: int | None = None, empty: Empty = np.empty
    ) -> dict[str, np.ndarray]:
        """Vehicle ``vehicle``'s recorded rows as one float64 array per ``header["fields"]`` entry.

        Every Telemetry block of ``auv/<vehicle>/telemetry`` that decodes is used once per window
        index (the first copy wins), in window order, up to window ``until_window`` (excluded).
        ``"tau_abs_max"`` is the running maximum of |τ| (3 floats) from the last window, or zeros
        if there is none. The blocks are read one at a time into the columns, rows of one float64
        array of shape (fields, samples) that ``empty`` allocates, from where the choice of blocks
        found their rows: each block is decoded once, when chosen (the last one twice).
        """
        fields = self.header.get("fields")
        if not isinstance(fields, list) or not fields or not all(isinstance(f, str) for f in fields):
            raise ValueError(f"{self.path}: the header has no list of telemetry field names")
        nf = len(fields)
        key = keys.telemetry(self.run_id, vehicle)
        chosen = self._chosen(key, vehicle, until_window)
        bad = np.flatnonzero(chosen.n_fields != nf)
        if len(bad):
            w, n_fields = chosen.window[bad[0]], chosen.n_fields[bad[0]]
            raise ValueError(
                f"{self.path}: vehicle {vehicle}, window {w}: {n_fields} fields per row, "
                f"the header names {nf}"
            )
        sizes = chosen.n_bytes // (8 * nf)
        cols = empty((nf, int(sizes.sum())))  # C order: every column is contiguous
        r = 0
        refs = self._index.get(key, _Refs())
        blocks = zip(
            self._read(refs, chosen.at.tolist()), sizes.tolist(), chosen.rows_at.tolist(), strict=True
        )
        for e, n, at in blocks:  # the rows where _choose found them: no second decoding
            cols[:, r : r + n] = np.frombuffer(e.data, dtype="<f8", count=n * nf, offset=at).reshape(n, nf).T
            r += n
        last = next(self._blocks(key, _Chosen(*(a[-1:] for a in chosen))), None)
        assert last is None or isinstance(last, wire.Telemetry)
        out = {name: cols[j] for j, name in enumerate(fields)}
        out["tau_abs_max"] = np.array((0.0, 0.0, 0.0) if last is None else last.tau_abs_max, dtype=np.float64)
        return out

    def states(self, vehicle: int) -> dict[str, np.ndarray]:
        """The vehicle's full state at the end of every window, one array per ``header["state_fields"]``."""
        names = self.header.get("state_fields")
        if not isinstance(names, list):
            raise ValueError(f"{self.path}: the header has no list of state field names")
        key = keys.telemetry(self.run_id, vehicle)
        chosen = self._chosen(key, vehicle)
        arr = np.empty((len(chosen.window), len(names)))
        k = 0
        for b in self._blocks(key, chosen):
            assert isinstance(b, wire.Telemetry)
            if len(b.state) == len(names):
                arr[k] = b.state
                k += 1
        return {name: arr[:k, j].copy() for j, name in enumerate(names)}

    def events(
        self, vehicle: int, until_window: int | None = None
    ) -> list[tuple[int, int, float, int, int, float]]:
        """Vehicle ``vehicle``'s channel events (src, seq, t_sent, step, outcome, delay), in window order,
        up to window ``until_window`` (excluded); the first copy of a repeated window wins."""
        key = keys.events(self.run_id, vehicle)
        chosen = self._chosen(key, vehicle, until_window)
        return [row for b in self._blocks(key, chosen) if isinstance(b, wire.Events) for row in b.rows]

    def events_array(self, vehicle: int, until_window: int | None = None) -> np.ndarray:
        """``events`` as a structured array of ``channel.events.EVENT_DTYPE``, filled block by block."""
        key = keys.events(self.run_id, vehicle)
        chosen = self._chosen(key, vehicle, until_window)
        out = np.empty(int(chosen.n_fields.sum()), dtype=EVENT_DTYPE)
        r = 0
        for b, n in zip(self._blocks(key, chosen), chosen.n_fields.tolist(), strict=True):
            assert isinstance(b, wire.Events)
            out[r : r + n] = events_array(b.rows)
            r += n
        return out

    def rejections(self, vehicle: int) -> dict[str, int]:
        """What vehicle ``vehicle`` had dropped by its last telemetry block, by reason (``channel.auth``)."""
        key = keys.telemetry(self.run_id, vehicle)
        chosen = self._chosen(key, vehicle)
        last = next(self._blocks(key, _Chosen(*(a[-1:] for a in chosen))), None)
        return dict(last.rejected) if isinstance(last, wire.Telemetry) else {}

    def rejected(self) -> list[tuple[str, str, int, bytes, bytes | None]]:
        """Every sample the recorder refused, in order per key: (key, reason, payload size, the
        payload's first bytes, the attachment's first bytes or None; ``wire.REJECTED_KEEP_BYTES``)."""
        out = []
        for key, refs in self._rejected.items():
            for e in self._read(refs, range(len(refs))):
                with contextlib.suppress(wire.WireError):
                    out.append((key, *wire.decode_rejected(e.data)))
        return out

    def throttled(self) -> dict[str, dict[str, int]]:
        """Per key, the refused samples the recorder only counted (past its rate), by reason."""
        out: dict[str, dict[str, int]] = {}
        for key, refs in self._throttled.items():
            data = next(self._read(refs, [len(refs) - 1])).data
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
        key = keys.path_param(self.run_id, vehicle)
        n = self.counts.get(key, 0)
        seq, lt = np.empty(n, np.int64), np.empty(n, np.int64)
        t, s = np.empty(n), np.empty(n)
        k = 0
        for e in self.iter_entries(key):
            try:
                m = wire.decode(e.data)
            except wire.WireError:
                continue
            if m.src == vehicle:
                seq[k], t[k], s[k], lt[k] = m.seq, m.t, m.s, e.log_time
                k += 1
        return {"seq": seq[:k].copy(), "t": t[:k].copy(), "s": s[:k].copy(), "log_time": lt[:k].copy()}


def _append(cols: list[array[int]], values: tuple[int, ...]) -> None:
    for col, v in zip(cols, values, strict=True):
        col.append(v)


def run_logs(run_dir: Path) -> list[Path]:
    """The run logs of a run directory: ``run.mcap``, or ``run-<name>.mcap`` per run of one command
    (``view*.mcap`` and exports are not run logs)."""
    return sorted(p for p in run_dir.glob("run*.mcap") if p.stem == "run" or p.stem.startswith("run-"))


class LogNotReady(ValueError):
    """A run log that another process has only begun to write: shorter than its magic bytes, or
    without its header yet. It is not a foreign file: read it again once it has grown."""


def read_log(path: str | os.PathLike[str]) -> RunLog:
    """Read a run log written by ``LogWriter``; a file cut short by a crash is read up to its
    last whole record (``complete == False``). Raises ``LogNotReady`` for a log whose writer has
    not yet written its magic bytes and header, and ``ValueError`` when the file is missing, is
    not MCAP, is complete without a shoal header, or is complete but fails its data CRC. The file
    is read once in blocks and indexed; the ``RunLog`` keeps it open and reads payloads from it
    on demand."""
    p = Path(path)
    return _index_log(_Source(p), p)


Data = Callable[[], bytes]  # reads a payload while the index is built


class _Indexer:
    """The index ``read_log`` builds while it goes through the records (``RunLog``'s fields)."""

    def __init__(self) -> None:
        self.channels: dict[int, tuple[str, str]] = {}
        self.index: dict[str, _Refs] = {}
        self.zattach: dict[str, tuple[_Refs, array[int]]] = {}
        self.rejected: dict[str, _Refs] = {}
        self.throttled: dict[str, _Refs] = {}
        self.liveliness: list[tuple[int, str, bool]] = []
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments: dict[str, bytes] = {}
        self.chunks: list[tuple[int, int]] = []

    def message(self, cid: int, seq: int, log_time: int, pos: int, size: int, chunk: int, data: Data) -> None:
        """One message record: payload at ``pos`` (``size`` bytes, in ``chunk`` or the file);
        ``data()`` reads it (only liveliness needs it now)."""
        ch = self.channels.get(cid)
        if ch is None:
            return  # a message before its channel: not written by LogWriter; ignored
        topic, enc = ch
        if enc == ATTACHMENT_ENCODING:
            refs, seqs = self.zattach.setdefault(topic, (_Refs(), array("I")))
            refs.add(pos, size, chunk)
            seqs.append(seq)
        elif enc == LIVELINESS_ENCODING:
            self.liveliness.append((log_time, topic, data() == b"put"))
        elif enc == REJECTED_ENCODING:
            self.rejected.setdefault(topic, _Refs()).add(pos, size, chunk)
        elif enc == THROTTLED_ENCODING:
            self.throttled[topic] = last = _Refs()
            last.add(pos, size, chunk)
        else:
            self.index.setdefault(topic, _Refs()).add(pos, size, chunk)

    def chunk(self, body: memoryview, start: int, stop: int) -> None:
        """A chunk record (body at file offsets [start, stop)): its channels and messages, all or
        none (a chunk that does not parse or fails its CRC raises)."""
        data = _chunk_data(Chunk.read(_stream(body)), True)
        c = len(self.chunks)
        mv, n, pos = memoryview(data), len(data), 0
        found: list[tuple[int, ...] | Channel] = []
        while pos + 9 <= n:
            op, length = _REC_HEAD.unpack_from(data, pos)
            start_r, stop_r = pos + 9, pos + 9 + length
            if stop_r > n:
                raise ValueError("a chunk's record runs past its end")
            if op == _OP_CHANNEL:
                found.append(Channel.read(_stream(mv[start_r:stop_r])))
            elif op == _OP_MESSAGE:
                cid, seq, log_time, _ = _MSG_HEAD.unpack_from(data, start_r)
                found.append(
                    (cid, seq, log_time, start_r + _MSG_HEAD.size, stop_r - start_r - _MSG_HEAD.size)
                )
            pos = stop_r
        self.chunks.append((start, stop))
        for rec in found:
            if isinstance(rec, Channel):
                self.channels[rec.id] = (rec.topic, rec.message_encoding)
            else:
                cid, seq, log_time, at, size = rec
                self.message(cid, seq, log_time, at, size, c, partial(_cut, data, at, size))


def _check_magic(p: Path, magic: bytes, size: int) -> None:
    """Raise unless the log starts with MCAP's magic: ``LogNotReady`` for the first bytes of one."""
    if magic != _MAGIC:
        if _MAGIC.startswith(magic) and size < len(_MAGIC):
            raise LogNotReady(f"{p}: a run log still being started ({size} bytes, no header yet)")
        raise ValueError(f"{p}: not an MCAP run log (bad magic)")


def _index_log(src: _Source, p: Path) -> RunLog:
    """One pass over ``src`` (module comment above ``Entry``): the ``RunLog`` with its index."""
    cur = _Cursor(src)
    _check_magic(p, cur.take(0, 8), src.size)
    ix = _Indexer()
    pos = 8
    data_end: tuple[int, int] | None = None  # (data section CRC recorded, CRC of the bytes before DataEnd)
    footer = False
    while (head := cur.need(pos, 9)) is not None:
        op, length = _REC_HEAD.unpack_from(head)
        start, stop = pos + 9, pos + 9 + length
        if stop > src.size:
            break  # torn last record
        try:
            if op == _OP_MESSAGE:
                mhead = cur.need(start, _MSG_HEAD.size)
                assert mhead is not None  # within the record
                cid, seq, log_time, _ = _MSG_HEAD.unpack_from(mhead)
                at, size = start + _MSG_HEAD.size, length - _MSG_HEAD.size
                ix.message(cid, seq, log_time, at, size, -1, partial(cur.take, at, size))
            elif op in (_OP_CHANNEL, _OP_METADATA, _OP_ATTACHMENT, _OP_CHUNK, _OP_DATA_END):
                whole = cur.need(pos, 9 + length)  # from the record's start: crc_to(pos) needs it
                assert whole is not None  # within the file
                body = whole[9:]
                if op == _OP_CHANNEL:
                    ch = Channel.read(_stream(body))
                    ix.channels[ch.id] = (ch.topic, ch.message_encoding)
                elif op == _OP_METADATA:
                    md = Metadata.read(_stream(body))
                    ix.metadata.setdefault(md.name, md.metadata)
                elif op == _OP_ATTACHMENT:
                    at_rec = Attachment.read(_stream(body))
                    ix.attachments.setdefault(at_rec.name, at_rec.data)
                elif op == _OP_CHUNK:
                    ix.chunk(body, start, stop)
                else:
                    data_end = (DataEnd.read(_stream(body)).data_section_crc, cur.crc_to(pos))
            elif op == _OP_FOOTER:
                footer = True
        except Exception:  # a record that does not parse: treat it as the end of the readable log
            break
        pos = stop
        if footer:
            break
    complete = footer and data_end is not None and cur.take(pos, 8) == _MAGIC
    if complete and data_end is not None and data_end[0] not in (0, data_end[1]):
        raise ValueError(f"{p}: the run log is corrupt (data section CRC mismatch)")
    if not complete and HEADER_METADATA not in ix.metadata and "header.json" not in ix.attachments:
        raise LogNotReady(f"{p}: a run log still being started ({src.size} bytes, no header yet)")
    header = _header(p, ix.metadata, ix.attachments)
    end = ix.metadata.get(END_METADATA)
    counts = {k: len(v) for k, v in ix.index.items()}
    return RunLog(
        p, header, complete, dict(end) if end is not None else None, counts, ix.liveliness,
        pos if not complete else src.size, ix.attachments, src, ix.chunks, ix.index, ix.zattach,
        ix.rejected, ix.throttled,
    )  # fmt: skip


def _cut(data: bytes, at: int, size: int) -> bytes:
    return data[at : at + size]


def _chunk_data(chunk: Chunk, validate_crc: bool) -> bytes:
    """The uncompressed records of a chunk (zstd, lz4 or none); checks its CRC if ``validate_crc``."""
    stream, n = get_chunk_data_stream(chunk, validate_crc=validate_crc)
    return stream.read(n)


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
