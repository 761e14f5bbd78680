"""A run log cut exactly at the end of a record (a crash right after a write completed) loses
nothing: the reader takes every record up to the cut, ``valid_bytes`` is the cut itself, and the
messages are those a plain walk of the records finds (coordinator/recording/runlog.py)."""

from __future__ import annotations

from pathlib import Path

from test_runlog_stream import reference_prefix, write_log

from coordinator.recording import runlog
from coordinator.recording.runlog import read_log


def record_ends(data: bytes) -> list[int]:
    """The file offset just past each whole record after the magic."""
    ends, pos = [], 8
    while pos + 9 <= len(data):
        _op, length = runlog._REC_HEAD.unpack_from(data, pos)
        if pos + 9 + length > len(data):
            break
        pos += 9 + length
        ends.append(pos)
    return ends


def test_a_log_cut_at_a_record_boundary_keeps_every_record(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_log(path, 6, finish=False)
    data = path.read_bytes()
    ends = record_ends(data)
    assert ends[-1] == len(data)  # an unfinished log ends with a whole record
    for cut in [*ends[-4:], ends[len(ends) // 2]]:
        torn = tmp_path / f"cut{cut}.mcap"
        torn.write_bytes(data[:cut])
        log = read_log(torn)
        assert not log.complete and log.valid_bytes == cut
        whole = reference_prefix(data[:cut])
        assert log.counts == {k: len(v) for (k, enc), v in whole.items() if enc == runlog.PAYLOAD_ENCODING}
