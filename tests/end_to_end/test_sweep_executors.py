"""``shoal sweep`` on its executors, and results that land as each run finishes: a local Dask
cluster of two workers gives the process pool's rows bit for bit; a sweep interrupted by Ctrl-C
keeps every finished row, and ``--resume`` completes it to the uninterrupted table; a failing point
is an error row while the others complete; a Dask worker lost mid-run is an error row; the header
is known before any run; --resume reads a row back as it was written and runs a row cut short
again; bad input (no Dask, an unreachable scheduler, bad --resume) is a one-line error."""

from __future__ import annotations

import csv
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from coordinator.cli import main
from coordinator.engines import cluster
from coordinator.engines.cluster import DaskCluster
from coordinator.engines.inprocess import run_formation
from coordinator.engines.pool import run_parallel
from coordinator.scenario.spec import load
from coordinator.sweep.grid import columns, points
from coordinator.sweep.metrics import failed_point, metric_columns, point_metrics
from coordinator.sweep.results import read_finished, write_table
from coordinator.sweep.spec import load_sweep
from coordinator.sweep.window import AnalysisWindow

pytestmark = pytest.mark.slow

SWEEP = """\
base = "case2"
[set]
"run.duration" = 10.0
"run.observers" = ["ndo"]
"channel.model" = "acoustic"
[grid]
"channel.drop_prob" = [0.0, 0.5]
"run.seed" = [0, 1, 2]
[analysis]
settle_s = 2.0
"""
RUNS = 6
DIVERGES = [1000.0, 0.0, 0.0, 0.0, 0.0]  # f2 at 1000 m/s: its state overflows within a second


def lines(out: Path) -> list[list[str]]:
    """results.csv as text cells, the wall time left out (the one column that differs)."""
    with (out / "results.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    wall = rows[0].index("wall_s")
    return [r[:wall] + r[wall + 1 :] for r in rows]


def samples(out: Path) -> dict[str, bytes]:
    with np.load(out / "aoi_samples.npz") as z:
        return {k: z[k].tobytes() for k in z.files}


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("executors") / "s.toml"
    path.write_text(SWEEP)
    return path


@pytest.fixture(scope="module")
def pooled(sweep_file: Path) -> Path:
    """The uninterrupted sweep on the process pool of two workers."""
    out = sweep_file.parent / "pool"
    assert main(["sweep", str(sweep_file), "-o", str(out), "-j", "2", "-q"]) == 0
    return out


@pytest.mark.timeout(120)
def test_a_local_dask_cluster_gives_the_pool_rows(
    sweep_file: Path, pooled: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = sweep_file.parent / "dask"
    assert main(["sweep", str(sweep_file), "-o", str(out), "--scheduler", "local", "-j", "2"]) == 0
    err = capsys.readouterr().err
    assert "a local Dask cluster of 2 worker(s)" in err and f"{RUNS}/{RUNS} runs" in err
    table = lines(out)
    assert len(table) == 1 + RUNS and [r[0] for r in table[1:]] == [f"r{i:03d}" for i in range(RUNS)]
    assert table == lines(pooled)
    assert samples(out) == samples(pooled)
    assert not (out / "aoi_samples").exists()  # the per-run files of a sweep under way are gathered


def _interrupt_after_first_row(sweep_file: Path, out: Path) -> subprocess.CompletedProcess[str]:
    """Start the sweep, wait until results.csv holds a row, then Ctrl-C its process group."""
    cmd = [sys.executable, "-m", "coordinator.cli", "sweep", str(sweep_file), "-o", str(out), "-j", "2"]
    proc = subprocess.Popen(
        cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, start_new_session=True
    )
    deadline = time.monotonic() + 90
    while not ((out / "results.csv").is_file() and len(lines(out)) > 1):
        assert proc.poll() is None and time.monotonic() < deadline, "the sweep ended before a row landed"
        time.sleep(0.01)  # polling the file: the condition awaited is a row on disk
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)


@pytest.mark.timeout(180)
def test_an_interrupted_sweep_keeps_its_rows_and_resumes_to_the_uninterrupted_table(
    sweep_file: Path, pooled: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = sweep_file.parent / "interrupted"
    res = _interrupt_after_first_row(sweep_file, out)
    assert res.returncode == 130, res.stderr
    assert f"`shoal sweep --resume {out}` runs the others" in res.stderr
    partial = lines(out)
    assert partial[0] == lines(pooled)[0], "the header is written before any run, fixed"
    assert 1 <= len(partial) - 1 < RUNS
    reference = {r[0]: r for r in lines(pooled)[1:]}
    assert all(r == reference[r[0]] for r in partial[1:])  # each row as it landed, already final
    assert main(["sweep", "--resume", str(out), "-j", "1"]) == 0
    err = capsys.readouterr().err
    assert f"(resumed: {len(partial) - 1} finished run(s) kept)" in err
    assert f"{RUNS - len(partial) + 1}/{RUNS - len(partial) + 1} runs" in err
    assert lines(out) == lines(pooled)  # grid order, every value bit for bit
    assert samples(out) == samples(pooled)
    assert (out / "summary.csv").read_bytes() == (pooled / "summary.csv").read_bytes()


def test_a_failing_point_is_an_error_row_and_the_others_complete(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = SWEEP.replace('"run.duration" = 10.0', '"run.duration" = 2.0\n"run.on_vehicle_loss" = "abort"')
    text = text.replace('"run.observers" = ["ndo"]', '"run.observers" = ["fosmo"]')  # the NDO rides it out
    text = text.replace(
        '"run.seed" = [0, 1, 2]', f'"vehicles.2.initial_velocity" = [[0.15, 0.0, 0.0, 0.0, 0.0], {DIVERGES}]'
    )
    (tmp_path / "s.toml").write_text(text.replace("settle_s = 2.0", "settle_s = 1.0"))
    assert main(["sweep", str(tmp_path / "s.toml"), "-o", str(tmp_path / "out"), "-j", "1"]) == 1
    assert "shoal: run r001 failed: RunFailed" in capsys.readouterr().err
    with (tmp_path / "out" / "results.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["run"] for r in rows] == ["r000", "r001", "r002", "r003"]
    for r in rows:
        diverges = "1000.0" in r["vehicles.2.initial_velocity"]
        assert ("diverged" in r["error"]) == diverges, r
        assert (r["s_tilde_rms"] == "") == diverges and float(r["wall_s"]) > 0
    with (tmp_path / "out" / "summary.csv").open(newline="") as f:
        summary = list(csv.DictReader(f))
    assert [(s["n"], s["n_failed"]) for s in summary] == [("1", "0"), ("0", "1")] * 2  # failed: left out
    assert [s["s_tilde_rms_mean"] == "nan" for s in summary] == [False, True] * 2
    assert all(s["s_tilde_rms_std"] == s["s_tilde_rms_ci_low"] == "nan" for s in summary)  # n ≤ 1: no spread


def _crash_or_double(x: int, progress: object = None) -> int:
    """A task that takes its worker down for x < 0."""
    if x < 0:
        os._exit(3)
    return 2 * x


@pytest.mark.timeout(120)
def test_a_lost_dask_worker_is_an_error_row_not_a_lost_sweep() -> None:
    import dask
    import distributed

    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),  # no retry on another worker
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as local,
    ):
        landed: list[str] = []
        results = run_parallel(
            _crash_or_double, {"a": (1,), "lost": (-1,), "b": (2,)}, None,
            DaskCluster(local.scheduler_address), on_done=lambda name, _: landed.append(name),
            failed=failed_point,
        )  # fmt: skip
    assert results["a"] == 2 and results["b"] == 4
    error = results["lost"].row["error"]
    assert error.startswith("WorkerLost: run lost: its worker was lost 1 time(s) (last tcp://"), error
    assert error.endswith("allowed-failures = 0 time(s)") and "\n" not in error, error
    assert sorted(landed) == ["a", "b", "lost"]


def test_the_columns_are_known_before_the_run(scenarios_dir: Path) -> None:
    sc = load(scenarios_dir / "case2.toml", ["run.duration=1", "run.observers=['ndo']"])
    row = point_metrics(sc, run_formation(sc, "ndo"), AnalysisWindow(0.5)).row
    assert list(row) == metric_columns(sc)


def test_scheduler_without_dask_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    (tmp_path / "s.toml").write_text(SWEEP)
    assert main(["sweep", str(tmp_path / "s.toml"), "-o", str(tmp_path / "out"), "--scheduler", "local"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'shoal[cluster]'" in err
    assert not (tmp_path / "out").exists()


def test_an_unreachable_scheduler_is_a_one_line_error_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 0.5)
    with socket.socket() as sock:  # a port nobody listens on once it is closed
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    (tmp_path / "s.toml").write_text(SWEEP)
    address = f"tcp://127.0.0.1:{port}"
    argv = ["sweep", str(tmp_path / "s.toml"), "-o", str(tmp_path / "out"), "--scheduler", address]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--scheduler {address}: cannot reach the scheduler" in err
    assert not (tmp_path / "out").exists()


def test_resume_reads_the_rows_back_as_written_and_runs_a_row_cut_short_again(
    tmp_path: Path, pooled: Path
) -> None:
    shutil.copytree(pooled, tmp_path / "out")
    table = (tmp_path / "out" / "results.csv").read_text()
    (tmp_path / "out" / "results.csv").write_text(table[:-20])  # the last row, cut short by a kill
    spec = load_sweep(tmp_path / "out" / "sweep.toml")
    pts = points(spec)
    cols = columns(spec.keys, pts)
    kept = read_finished(tmp_path / "out", cols, {p.label: dict(p.values) for p in pts})
    assert sorted(kept) == [f"r{i:03d}" for i in range(RUNS - 1)]
    write_table([kept[label][0] for label in sorted(kept)], cols, tmp_path / "again.csv")
    assert (tmp_path / "again.csv").read_text() == "".join(table.splitlines(keepends=True)[:-1])


def _bad_columns(d: Path, pooled: Path) -> None:
    shutil.copytree(pooled, d)
    text = (d / "results.csv").read_text()
    (d / "results.csv").write_text(text.replace("delivery_f2,", "", 1))


@pytest.mark.parametrize(
    ("make", "argv", "message"),
    [
        (lambda d, _: None, [], "no such directory"),
        (lambda d, _: d.mkdir(), [], "no sweep.toml here"),
        (_bad_columns, [], "its columns do not match"),
        (lambda d, p: shutil.copytree(p, d), ["-o", "elsewhere"], "-o cannot be given"),
        (lambda d, p: shutil.copytree(p, d), ["--scheduler", "lcoal"], "neither 'local' nor an address"),
        (lambda d, p: shutil.copytree(p, d), ["--scheduler", "tcp://127.0.0.1:1", "-j", "2"], "-j is for"),
    ],
)  # fmt: skip
def test_bad_resume_input_is_a_one_line_error(
    tmp_path: Path,
    pooled: Path,
    capsys: pytest.CaptureFixture[str],
    make: Callable[[Path, Path], object],
    argv: list[str],
    message: str,
) -> None:
    d = tmp_path / "out"
    make(d, pooled)
    before = (d / "results.csv").read_text() if (d / "results.csv").is_file() else None
    assert main(["sweep", "--resume", str(d), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    if before is not None:
        assert (d / "results.csv").read_text() == before  # nothing was touched
