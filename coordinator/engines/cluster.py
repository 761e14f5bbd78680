"""Runs on a Dask cluster: the ``Executor`` of ``coordinator.engines.pool`` for ``--scheduler``.

``DaskCluster("tcp://HOST:PORT")`` submits the tasks to the workers of an existing Dask scheduler;
``DaskCluster("local", workers=N)`` starts a cluster of N worker processes (one thread each) on this
machine for the duration of the tasks. A worker unpickles the task's function and arguments by
module name, so every worker host needs the same shoal installed. Dask is the optional extra
``shoal[cluster]``; it is imported only when a cluster is opened.

Progress is coarser than on the local pool: a worker's reports stay on the worker, and the last
one (for a sweep run: the run's end) is forwarded when its task finishes.

A worker lost while it runs a task (killed, crashed, its connection gone) makes the scheduler run
the task again on another worker, up to ``allowed-failures`` times; one more loss and the task
fails. The bound is the scheduler's setting ``distributed.scheduler.allowed-failures``: a local
cluster is started with ``ALLOWED_FAILURES`` (one re-run), a running scheduler keeps its own (Dask's
default is 3). A loss counts against every task the lost worker held, running or queued. A run
repeated on another worker gives the same row, since a run depends on its scenario and seed alone. A
task that fails so is ``WorkerLost``, whose one line names the run, the last worker's address and
the bound; a cancelled task fails with ``CancelledError``; ``run_parallel``'s ``failed`` turns
either into a result (a sweep's error row).
"""

from __future__ import annotations

import logging
import queue
import signal
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from contextlib import contextmanager
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

from coordinator.engines.pool import NamedProgress, Submitter
from coordinator.errors import ScenarioError

#: The ``--scheduler`` value that starts a cluster on this machine.
LOCAL = "local"
#: How many times a local cluster runs a task again after the worker running it was lost.
ALLOWED_FAILURES = 1
#: How long connecting to a scheduler may take before the address counts as unreachable, s.
CONNECT_TIMEOUT_S = 10.0


def dask_distributed() -> ModuleType:
    """``distributed``, or a one-line error naming the extra that installs it."""
    try:
        import distributed
    except ImportError:
        raise ScenarioError(
            "--scheduler: Dask distributed is not installed; pip install 'shoal[cluster]'"
        ) from None
    return distributed


class WorkerLost(Exception):
    """A task given up after every worker that ran it was lost (Dask's ``KilledWorker``)."""


def _lost(name: str, exc: BaseException) -> BaseException:
    """``exc`` as ``WorkerLost`` with one line naming ``name`` if it is Dask's ``KilledWorker``
    (which holds the last worker's state and the scheduler's allowed failures), else ``exc``."""
    if not isinstance(exc, dask_distributed().KilledWorker):
        return exc
    return WorkerLost(
        f"run {name}: its worker was lost {exc.allowed_failures + 1} time(s) (last "
        f"{exc.last_worker.address}); the scheduler runs a task again at most allowed-failures = "
        f"{exc.allowed_failures} time(s)"
    )


def _call_reporting(fn: Callable[..., Any], args: tuple[Any, ...]) -> tuple[Any, tuple[float, float] | None]:
    """On a worker: ``fn(*args, progress=…)`` and its last progress report ``(done, total)``."""
    last: list[tuple[float, float]] = []

    def keep(done: float, total: float) -> None:
        last[:] = [(done, total)]

    result = fn(*args, progress=keep)
    return result, last[0] if last else None


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored in this process meanwhile (from the main thread only), so that the processes
    it starts inherit that and the terminal's Ctrl-C reaches this one alone."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


@dataclass
class _DaskSubmitter:
    """Every task handed to the scheduler at once; a finished task's last report is queued for
    ``drain`` before its future is done."""

    executor: Any  # distributed's ClientExecutor
    progress: NamedProgress | None
    slots: int
    reports: queue.SimpleQueue[tuple[str, float, float]] = field(default_factory=queue.SimpleQueue)

    def submit(self, fn: Callable[..., Any], args: tuple[Any, ...], name: str) -> Future[Any]:
        inner = self.executor.submit(_call_reporting, fn, args)
        outer: Future[Any] = Future()

        def finished(f: Future[Any]) -> None:
            try:
                result, last = f.result()
            except BaseException as exc:  # the worker lost, the task cancelled or raising
                outer.set_exception(_lost(name, exc))
                return
            if last is not None:
                self.reports.put((name, last[0], last[1]))
            outer.set_result(result)

        inner.add_done_callback(finished)
        return outer

    def drain(self) -> None:
        while not self.reports.empty():
            name, done, total = self.reports.get()
            if self.progress is not None:
                self.progress(name, done, total)


@dataclass(frozen=True)
class DaskCluster:
    """A Dask scheduler's workers: ``scheduler`` is an address such as ``tcp://HOST:PORT``, or
    ``LOCAL`` for a cluster of ``workers`` processes of one thread each on this machine."""

    scheduler: str
    workers: int = 1

    def __post_init__(self) -> None:
        if self.scheduler != LOCAL and "://" not in self.scheduler:
            raise ScenarioError(
                f"--scheduler: {self.scheduler!r} is neither {LOCAL!r} nor an address like tcp://HOST:PORT"
            )
        if self.workers < 1:
            raise ScenarioError(f"--jobs: a local Dask cluster needs >= 1 worker, got {self.workers}")

    @contextmanager
    def open(self, tasks: int, progress: NamedProgress | None) -> Iterator[Submitter]:
        """A ``Submitter`` on the cluster (a local one of ``min(workers, tasks)`` processes is
        started now and closed on leaving); on leaving, every task not finished is cancelled."""
        distributed = dask_distributed()
        with self._client(distributed, tasks) as client:
            executor = client.get_executor(pure=False)  # pure=False: every task runs, none is shared
            try:
                yield _DaskSubmitter(executor, progress, max(1, tasks))
            finally:
                executor.shutdown(wait=False)

    @contextmanager
    def _client(self, distributed: ModuleType, tasks: int) -> Iterator[Any]:
        """A client of the scheduler (``LOCAL``: of a cluster started now, closed on leaving)."""
        if self.scheduler == LOCAL:
            with _sigint_ignored():  # inherited by the workers: Ctrl-C stops this process, which closes them
                cluster = distributed.LocalCluster(
                    n_workers=max(1, min(self.workers, tasks)), threads_per_worker=1, processes=True,
                    dashboard_address=None, silence_logs=logging.ERROR,
                    scheduler_kwargs={"allowed_failures": ALLOWED_FAILURES},
                )  # fmt: skip
            with cluster, distributed.Client(cluster, set_as_default=False) as client:
                yield client
            return
        with self._connect(distributed) as client:
            yield client

    def probe(self) -> None:
        """Connect to the scheduler once, so that an unreachable one is a one-line error before
        anything is written (``LOCAL``: nothing to reach)."""
        if self.scheduler != LOCAL:
            self._connect(dask_distributed()).close()

    def _connect(self, distributed: ModuleType) -> Any:
        """A client of the scheduler at ``scheduler``; an unreachable one is a one-line error."""
        try:
            return distributed.Client(self.scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, ValueError) as exc:
            raise ScenarioError(f"--scheduler {self.scheduler}: cannot reach the scheduler: {exc}") from None
