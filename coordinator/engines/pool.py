"""Independent runs in parallel processes, with their progress merged into one callback.

``run_parallel`` runs a set of named tasks on an ``Executor``: ``LocalPool`` (this machine's
processes, the default) or ``coordinator.engines.cluster.DaskCluster`` (a Dask scheduler's
workers). Each executor only submits a task and forwards the progress its workers report; the one
loop that waits for the tasks, hands each result over as it finishes and turns a failed task into
a result (or an exception) is ``run_parallel``'s.

Processes are spawned (never forked), so nothing of the parent (open sessions, threads) leaks in,
and they end with their parent: an idle worker of a ``ProcessPoolExecutor`` waits on a pipe whose
write end it holds itself, so a parent killed with SIGKILL would otherwise leave it waiting
forever. A worker's exception is re-raised in the parent as soon as that worker ends (or given to
``failed``), and the tasks not started yet are cancelled.

A pooled task reports its progress on a pipe of its own, whose write end is an argument of the
task (``multiprocessing`` hands a connection to another process with the task): no state is kept
in a worker between tasks, and no manager process is needed that could outlive a killed parent.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass, field
from itertools import islice
from multiprocessing import connection
from multiprocessing.connection import Connection
from typing import Any, Protocol, TypeVar

R = TypeVar("R")
NamedProgress = Callable[[str, float, float], None]  # (run name, simulated s done, total)


def bind(progress: NamedProgress | None, name: str) -> Callable[[float, float], None] | None:
    """``progress`` with the run name filled in (None stays None)."""
    return None if progress is None else (lambda done, total: progress(name, done, total))


def _call(fn: Callable[..., R], args: tuple[Any, ...], report: Connection) -> R:
    """In a worker: ``fn(*args, progress=…)``, each report sent on ``report`` as ``(done, total)``."""
    with report:
        return fn(*args, progress=lambda done, total: report.send((done, total)))


def _start(parent: int, nice: int) -> None:
    """Worker initializer: lower the priority by ``nice``, and end this process once ``parent`` is
    gone (a daemon thread watching the parent id)."""
    if nice:
        os.nice(nice)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(0)

    threading.Thread(target=watch, name="end-with-parent", daemon=True).start()


def spawn_pool(jobs: int, nice: int = 0) -> ProcessPoolExecutor:
    """A pool of ``jobs`` spawned worker processes that end with this one (see the module
    docstring); ``nice`` lowers their priority (for work that must not slow a run down)."""
    ctx = mp.get_context("spawn")
    return ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_start, initargs=(os.getpid(), nice))


class Submitter(Protocol):
    """An open executor: ``submit`` starts ``fn(*args, progress=…)`` for the task ``name`` (a worker
    reports its progress through that keyword), ``drain`` forwards the reports that arrived since
    the last call to the progress callback, and at most ``slots`` tasks are handed over at a time."""

    slots: int

    def submit(self, fn: Callable[..., Any], args: tuple[Any, ...], name: str) -> Future[Any]: ...

    def drain(self) -> None: ...


class Executor(Protocol):
    """Where ``run_parallel`` runs tasks: ``open(tasks, progress)`` is a context manager giving a
    ``Submitter`` for ``tasks`` tasks; leaving it cancels what has not started."""

    def open(self, tasks: int, progress: NamedProgress | None) -> AbstractContextManager[Submitter]: ...


@dataclass
class _Inline:
    """Every task in this process, one at a time, as it is submitted."""

    progress: NamedProgress | None
    slots: int = 1

    def submit(self, fn: Callable[..., Any], args: tuple[Any, ...], name: str) -> Future[Any]:
        fut: Future[Any] = Future()
        try:
            fut.set_result(fn(*args, progress=bind(self.progress, name)))
        except Exception as exc:  # given to run_parallel like a worker's
            fut.set_exception(exc)
        return fut

    def drain(self) -> None:
        """Nothing to forward: the progress went straight to the callback."""


@dataclass
class _Pooled:
    """Tasks handed to ``pool``, at most ``slots`` at a time (one pipe each: see the module
    docstring); the workers' progress comes through the pipes' read ends, ``reports``."""

    pool: ProcessPoolExecutor
    progress: NamedProgress | None
    slots: int
    reports: dict[Connection, str] = field(default_factory=dict)  # read end → its task's name

    def submit(self, fn: Callable[..., Any], args: tuple[Any, ...], name: str) -> Future[Any]:
        reader, writer = mp.get_context("spawn").Pipe(duplex=False)
        self.reports[reader] = name
        fut = self.pool.submit(_call, fn, args, writer)
        fut.add_done_callback(lambda _: writer.close())  # the worker has its own by then
        return fut

    def drain(self) -> None:
        """Forward every report that arrived; a pipe whose task is over is closed once read out."""
        for reader in connection.wait(list(self.reports), timeout=0):
            assert isinstance(reader, Connection)
            name = self.reports[reader]
            try:
                while reader.poll():
                    done, total = reader.recv()
                    if self.progress is not None:
                        self.progress(name, done, total)
            except EOFError:
                reader.close()
                del self.reports[reader]

    def close(self) -> None:
        for reader in self.reports:
            reader.close()
        self.reports.clear()


@dataclass(frozen=True)
class LocalPool:
    """Up to ``jobs`` spawned processes of this machine (default: one per core); a single task or
    ``jobs = 1`` runs in this process."""

    jobs: int | None = None

    @contextmanager
    def open(self, tasks: int, progress: NamedProgress | None) -> Iterator[Submitter]:
        """A ``Submitter`` on ``min(jobs, tasks)`` processes; on leaving, the tasks not started are
        cancelled and the ones under way awaited."""
        jobs = min(self.jobs or os.cpu_count() or 1, tasks)
        if jobs <= 1:
            yield _Inline(progress)
            return
        pool = spawn_pool(jobs)
        sub = _Pooled(pool, progress, jobs)
        try:
            yield sub
        except KeyboardInterrupt:
            _stop_workers(pool)  # interrupted: the tasks under way are abandoned, not awaited
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            sub.close()


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """SIGTERM every worker of ``pool``, so that its shutdown has no process to wait for. A Ctrl-C
    reaches the workers too, and one caught between two tasks can leave the executor's call queue
    without the sentinel its shutdown waits for (``ProcessPoolExecutor`` keeps its processes in
    ``_processes``; the standard library offers no public way to end them)."""
    for p in list((getattr(pool, "_processes", None) or {}).values()):
        p.terminate()


def _outcome(fut: Future[R], name: str, failed: Callable[[str, Exception], R] | None) -> R:
    """The result of a finished task; its exception raised, or given to ``failed`` if there is one
    (an exception that is not an ``Exception``, such as a worker's ``KeyboardInterrupt``, always
    propagates)."""
    try:
        return fut.result()
    except Exception as exc:
        if failed is None:
            raise
        return failed(name, exc)


def run_parallel(
    fn: Callable[..., R],
    tasks: dict[str, tuple[Any, ...]],
    progress: NamedProgress | None = None,
    executor: Executor | None = None,
    *,
    on_done: Callable[[str, R], None] | None = None,
    failed: Callable[[str, Exception], R] | None = None,
) -> dict[str, R]:
    """``{name: fn(*args, progress=…)}`` for every task, on ``executor`` (default ``LocalPool()``:
    every core), in the order of ``tasks``.

    ``fn`` must be a module-level function taking a ``progress(done, total)`` keyword. ``on_done``
    is called with each result as its task finishes (in the order they finish); ``failed(name,
    exc)`` makes the result of a task that raised (or whose worker was lost) instead of raising.
    """
    results: dict[str, R] = {}
    todo = iter(tasks.items())
    with (executor or LocalPool()).open(len(tasks), progress) as sub:
        running: dict[Future[R], str] = {}
        while True:
            for name, args in islice(todo, max(0, sub.slots - len(running))):
                running[sub.submit(fn, args, name)] = name
            if not running:
                break
            done, _ = wait(running, timeout=0.2, return_when=FIRST_COMPLETED)
            sub.drain()
            for f in done:
                name = running.pop(f)
                results[name] = _outcome(f, name, failed)
                if on_done is not None:
                    on_done(name, results[name])
        sub.drain()
    return {name: results[name] for name in tasks}
