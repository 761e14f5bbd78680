"""Sweeps under faults: a Dask worker lost while it runs a task makes the scheduler run it again,
a bounded number of times, then the task is an error row naming the loss; ``shoal sweep`` killed
with SIGKILL leaves no worker behind and ``--resume`` completes it to the uninterrupted table; a
real ``dask scheduler`` with two ``dask worker`` processes on 127.0.0.1, one of them killed mid-run,
still gives the uninterrupted table (its run done again on the other worker)."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from coordinator.cli import main
from coordinator.engines.cluster import ALLOWED_FAILURES, LOCAL, DaskCluster
from coordinator.engines.pool import run_parallel
from coordinator.sweep.metrics import failed_point

pytestmark = pytest.mark.slow

SWEEP = """\
base = "case2"
[set]
"run.duration" = 5.0
"run.observers" = ["ndo"]
"channel.model" = "acoustic"
[grid]
"channel.drop_prob" = [0.0, 0.5]
"run.seed" = [0, 1]
[analysis]
settle_s = 1.0
"""
RUNS = 4
DASK_BIN = Path(sys.executable).parent / "dask"


def lines(out: Path) -> list[list[str]]:
    """results.csv as text cells, the wall time left out (the one column that differs)."""
    with (out / "results.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    wall = rows[0].index("wall_s")
    return [r[:wall] + r[wall + 1 :] for r in rows]


def rows_on_disk(out: Path) -> int:
    """How many whole rows results.csv holds (0 while it does not exist)."""
    try:
        text = (out / "results.csv").read_text()
    except FileNotFoundError:
        return 0
    return max(0, text.count("\n") - 1)


def await_condition(cond: Callable[[], bool], proc: subprocess.Popen[str], what: str, timeout: float) -> None:
    """Poll ``cond`` until it holds; fail if ``proc`` ends or ``timeout`` s pass first."""
    deadline = time.monotonic() + timeout
    while not cond():
        assert proc.poll() is None, f"the process ended before {what}"
        assert time.monotonic() < deadline, f"no {what} after {timeout} s"
        time.sleep(0.01)  # polling a condition: what is awaited is on disk or on the scheduler


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("faults") / "s.toml"
    path.write_text(SWEEP)
    return path


@pytest.fixture(scope="module")
def reference(sweep_file: Path) -> Path:
    """The uninterrupted sweep, on the process pool."""
    out = sweep_file.parent / "reference"
    assert main(["sweep", str(sweep_file), "-o", str(out), "-j", "2", "-q"]) == 0
    return out


def _crash_first_time(marker: str, progress: object = None) -> str:
    """A task whose first attempt takes its worker down; each attempt is a line of ``marker``."""
    with open(marker, "a") as f:
        f.write("attempt\n")
    if Path(marker).read_text().count("\n") == 1:
        os._exit(3)
    return "done"


def _always_crash(marker: str, progress: object = None) -> str:
    with open(marker, "a") as f:
        f.write("attempt\n")
    os._exit(3)


@pytest.mark.timeout(120)
def test_a_lost_worker_is_run_again_then_given_up_after_the_bound(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    once, always = tmp_path / "once", tmp_path / "always"
    results = {}
    for name, marker in (("once", once), ("always", always)):  # one at a time: a loss counts
        # against every task the lost worker held, running or queued
        cluster = DaskCluster(LOCAL, 1)
        results |= run_parallel(_dispatch, {name: (str(marker),)}, None, cluster, failed=failed_point)
    assert results["once"] == "done" and once.read_text().count("\n") == 2  # lost once, run again
    assert always.read_text().count("\n") == ALLOWED_FAILURES + 1  # bounded: then given up
    error = results["always"].row["error"]
    assert error.startswith(f"WorkerLost: run always: its worker was lost {ALLOWED_FAILURES + 1} time(s)")
    assert f"allowed-failures = {ALLOWED_FAILURES} time(s)" in error and "\n" not in error


def _dispatch(marker: str, progress: object = None) -> str:
    """``_crash_first_time`` for the marker named once, ``_always_crash`` otherwise."""
    return (_crash_first_time if marker.endswith("once") else _always_crash)(marker)


def _group_alive(pgid: int) -> list[int]:
    """The live (not zombie) processes of process group ``pgid``."""
    found = []
    for d in Path("/proc").iterdir():
        try:
            fields = (d / "stat").read_text().rsplit(") ", 1)[-1].split()
        except (OSError, ValueError):
            continue
        if d.name.isdigit() and fields[0] != "Z" and int(fields[2]) == pgid:
            found.append(int(d.name))
    return found


@pytest.mark.timeout(240)
def test_a_sweep_killed_with_sigkill_resumes_to_the_uninterrupted_table(
    sweep_file: Path, reference: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = sweep_file.parent / "killed"
    cmd = [sys.executable, "-m", "coordinator.cli", "sweep", str(sweep_file), "-o", str(out), "-j", "2", "-q"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, start_new_session=True)
    await_condition(lambda: rows_on_disk(out) >= 1, proc, "row in results.csv", 120)
    os.kill(proc.pid, signal.SIGKILL)  # the sweep itself, not its group: its workers must notice
    assert proc.wait(timeout=10) == -signal.SIGKILL
    proc.stderr.close()  # type: ignore[union-attr]
    deadline = time.monotonic() + 10
    while _group_alive(proc.pid):  # the pool's workers end with their parent (0.2 s watch)
        assert time.monotonic() < deadline, f"orphaned workers: {_group_alive(proc.pid)}"
        time.sleep(0.05)
    kept = rows_on_disk(out)
    with capsys.disabled():
        print(f"killed with {kept} of {RUNS} rows on disk")
    assert 1 <= kept < RUNS
    assert main(["sweep", "--resume", str(out), "-j", "1"]) == 0
    assert f"(resumed: {kept} finished run(s) kept)" in capsys.readouterr().err
    assert lines(out) == lines(reference)  # grid order, every value bit for bit
    assert (out / "summary.csv").read_bytes() == (reference / "summary.csv").read_bytes()
    assert (out / "aoi_samples.npz").read_bytes() == (reference / "aoi_samples.npz").read_bytes()


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[tuple[str, list[subprocess.Popen[bytes]]]]:
    """A ``dask scheduler`` and two ``dask worker`` processes (no nanny: a killed worker stays
    dead) on 127.0.0.1, as subprocesses of the dask CLI; yields the address and the workers."""
    pytest.importorskip("distributed")
    if not DASK_BIN.is_file():
        pytest.skip(f"no dask CLI at {DASK_BIN}")
    root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": root, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}
    info = tmp_path / "scheduler.json"
    log = (tmp_path / "dask.log").open("wb")
    procs = [subprocess.Popen(
        [str(DASK_BIN), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(info)], env=env, stdout=log, stderr=log,
    )]  # fmt: skip
    try:
        await_condition(info.is_file, procs[0], "scheduler file", 60)  # type: ignore[arg-type]
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(DASK_BIN), "worker", "--scheduler-file", str(info), "--host", "127.0.0.1",
                 "--nthreads", "1", "--no-nanny", "--no-dashboard"], env=env, stdout=log, stderr=log,
            ))  # fmt: skip
        import distributed

        with distributed.Client(scheduler_file=str(info), set_as_default=False) as client:
            client.wait_for_workers(2, timeout=60)
            yield client.scheduler.address, procs[1:]
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        log.close()


@pytest.mark.timeout(240)
def test_a_worker_killed_mid_run_on_a_real_scheduler_gives_the_uninterrupted_table(
    sweep_file: Path, reference: Path, dask_cluster: tuple[str, list[subprocess.Popen[bytes]]]
) -> None:
    import distributed

    address, workers = dask_cluster
    out = sweep_file.parent / "real-dask"
    cmd = [sys.executable, "-m", "coordinator.cli", "sweep", str(sweep_file), "-o", str(out)]
    cmd += ["--scheduler", address]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    try:
        with distributed.Client(address, set_as_default=False) as watcher:
            pids = {pid: a for a, pid in watcher.run(os.getpid).items()}
            busy: list[str] = []

            def a_run_executing() -> bool:  # a worker in the middle of a run, per its call stack
                busy[:] = [a for a, tasks in watcher.call_stack().items() if tasks]
                return bool(busy)

            await_condition(a_run_executing, proc, "run executing on a worker", 120)  # type: ignore[arg-type]
        victim = next(w for w in workers if pids.get(w.pid) == busy[0])
        victim.kill()
        _, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert victim.wait(timeout=10) == -signal.SIGKILL
    assert proc.returncode == 0, err
    assert f"{RUNS}/{RUNS} runs" in err
    assert lines(out) == lines(reference)  # the killed worker's run done again elsewhere, bit for bit
