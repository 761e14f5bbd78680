"""A write that fails (a full disk, any ``OSError``) loses nothing already written: the run log
stops at its first failing write and reads back up to its last whole record, ``run.json`` is
replaced atomically or not at all, and a run ends failed with one line naming the file
(docs/outputs.md §5, RELIABILITY.md).

The failures come through the stream a ``LogWriter`` writes to (a file that fails from its N-th
write on) and through ``os.fsync`` (where ``RunRecord.write`` makes its temporary file durable).
"""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path
from typing import IO, Any

import pytest

from channel import keys
from coordinator.engines.results import RunFailed, WriteFailed
from coordinator.engines.session import RunSession
from coordinator.errors import WriteError, os_error_line
from coordinator.recording.run_record import RunRecord
from coordinator.recording.runlog import LogWriter, closing_log, read_log
from coordinator.sweep.window import AnalysisWindow

RUN = "0123456789ab"
HEADER = {"run_id": RUN, "vehicles": ["L", "F1"], "rate": 1000}


class FailingFile:
    """A binary file that raises ENOSPC from its ``fail_at``-th write on, like a full disk."""

    def __init__(self, path: Path, fail_at: int) -> None:
        self.f: IO[bytes] = path.open("xb")
        self.name = str(path)
        self.fail_at, self.writes = fail_at, 0

    def write(self, data: bytes) -> int:
        self.writes += 1
        if self.writes >= self.fail_at:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return self.f.write(data)

    def flush(self) -> None:
        self.f.flush()

    def tell(self) -> int:
        return self.f.tell()

    def fileno(self) -> int:
        return self.f.fileno()

    def close(self) -> None:
        self.f.close()


def _telemetry_key(i: int) -> str:
    return keys.telemetry(RUN, i)


def test_the_log_stops_at_its_first_failing_write_and_reads_back_up_to_it(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    f = FailingFile(path, fail_at=30)
    w = LogWriter(f, HEADER)  # type: ignore[arg-type]  # a stream: write, flush, tell, fileno
    written = 0
    with pytest.raises(WriteError) as caught:
        for n in range(100):
            w.message(_telemetry_key(0), b"x" * 100, 1_000 + n)
            w.flush()
            written = n + 1
    assert caught.value.errno == errno.ENOSPC and caught.value.filename == str(path)
    assert os_error_line(caught.value) == f"cannot write {path}: [Errno 28] No space left on device"
    assert w.failed is caught.value
    attempts = f.writes
    w.message(_telemetry_key(0), b"after", 5_000)  # nothing reaches the file any more
    w.flush(sync=True)
    w.finish("stop")
    assert f.writes == attempts
    f.close()
    log = read_log(path)
    assert not log.complete
    assert len(log.messages(_telemetry_key(0))) == written


def test_a_close_that_fails_names_the_file_unless_the_run_failed_already(tmp_path: Path) -> None:
    class FullAtClose(FailingFile):
        def close(self) -> None:
            super().close()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    path = tmp_path / "run.mcap"
    with pytest.raises(WriteError, match=str(path)), closing_log(FullAtClose(path, 99)):  # type: ignore[arg-type]
        pass
    with pytest.raises(RunFailed, match="first"), closing_log(FullAtClose(tmp_path / "b.mcap", 99)):  # type: ignore[arg-type]
        raise RunFailed("first")


def _fail_fsync(monkeypatch: pytest.MonkeyPatch) -> None:
    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)


def test_run_json_is_written_atomically(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rec = RunRecord(tmp_path / "run.json", {"status": "running"})
    rec.write()
    before = (tmp_path / "run.json").read_bytes()
    rec.data.update(status="failed", why="x" * 10_000)
    _fail_fsync(monkeypatch)
    with pytest.raises(WriteError) as caught:
        rec.write()
    assert caught.value.filename == str(tmp_path / "run.json")
    assert (tmp_path / "run.json").read_bytes() == before  # the previous record, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]  # no temporary file left


def _failing_run(session: RunSession, exc: BaseException) -> WriteFailed:
    with pytest.raises(WriteFailed) as caught, session.running():
        raise exc
    return caught.value


def test_a_write_error_ends_the_run_failed_in_one_line(tmp_path: Path) -> None:
    session = RunSession(RunRecord(tmp_path / "run.json", {"status": "running"}), tmp_path / "run.mcap")
    full = WriteError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "run.mcap"))
    line = str(_failing_run(session, full))
    assert "\n" not in line
    assert line.startswith(f"cannot write {tmp_path}/run.mcap: [Errno 28] No space left on device")
    record: dict[str, Any] = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "failed" and record["why"].startswith("cannot write")


def test_a_record_that_cannot_be_written_is_said_and_claims_no_running(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rec = RunRecord(tmp_path / "run.json", {"status": "running"})
    rec.write()
    _fail_fsync(monkeypatch)
    session = RunSession(rec, None)
    line = str(_failing_run(session, WriteError(errno.ENOSPC, "No space left on device", "run.mcap")))
    assert "\n" not in line
    assert f"cannot write {tmp_path}/run.json: [Errno 28] No space left on device" in line
    assert "removed rather than left saying running" in line
    assert not (tmp_path / "run.json").exists()


def test_a_sweep_point_on_a_full_disk_is_an_error_row_of_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    from coordinator.engines.options import EngineOptions
    from coordinator.scenario.builtin import resolve_scenario_path
    from coordinator.scenario.spec import load
    from coordinator.sweep import metrics

    line = "cannot write /tmp/shoal-run-x/run.mcap: [Errno 28] No space left on device, at t = 2.3 s"

    def full(*args: Any, **kwargs: Any) -> None:
        raise WriteFailed(line)

    monkeypatch.setattr(metrics, "run_engine", full)
    sc = load(resolve_scenario_path("case2"), ["run.duration=1"])
    row = metrics.run_point(sc, AnalysisWindow(0.0), EngineOptions(engine="inprocess")).row
    assert row["error"] == f"WriteFailed: {line}" and row["wall_s"] is not None
