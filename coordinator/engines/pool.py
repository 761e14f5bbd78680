"""Independent runs in parallel processes, with their progress merged into one callback.

Processes are spawned (never forked), so nothing of the parent (open sessions, threads) leaks in,
and they end with their parent: an idle worker of a ``ProcessPoolExecutor`` waits on a pipe whose
write end it holds itself, so a parent killed with SIGKILL would otherwise leave it waiting
forever. A worker's exception is re-raised in the parent as soon as that worker ends.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, TypeVar

R = TypeVar("R")
NamedProgress = Callable[[str, float, float], None]  # (run name, simulated s done, total)


def bind(progress: NamedProgress | None, name: str) -> Callable[[float, float], None] | None:
    """``progress`` with the run name filled in (None stays None)."""
    return None if progress is None else (lambda done, total: progress(name, done, total))


_progress: Any = None  # a worker's queue of (name, done, total) to the parent, set by _start


def _call(fn: Callable[..., R], args: tuple[Any, ...], name: str) -> R:
    q = _progress
    return fn(*args, progress=lambda done, total: q.put((name, done, total)))


def _drain(q: Any, progress: NamedProgress | None) -> None:
    while True:
        try:
            name, done, total = q.get_nowait()
        except queue.Empty:
            return
        if progress is not None:
            progress(name, done, total)


def _start(parent: int, progress: Any, nice: int) -> None:
    """Worker initializer: keep the progress queue, lower the priority by ``nice``, and end this
    process once ``parent`` is gone (a daemon thread watching the parent id)."""
    global _progress
    _progress = progress
    if nice:
        os.nice(nice)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(0)

    threading.Thread(target=watch, name="end-with-parent", daemon=True).start()


def spawn_pool(jobs: int, progress: Any = None, nice: int = 0) -> ProcessPoolExecutor:
    """A pool of ``jobs`` spawned worker processes that end with this one (see the module
    docstring); ``progress``, a queue of the spawn context, is handed to every worker at its start
    (a queue can only reach a process that way, not as a task's argument); ``nice`` lowers their
    priority (for work that must not slow a run down)."""
    ctx = mp.get_context("spawn")
    return ProcessPoolExecutor(
        jobs, mp_context=ctx, initializer=_start, initargs=(os.getpid(), progress, nice)
    )


def run_parallel(
    fn: Callable[..., R],
    tasks: dict[str, tuple[Any, ...]],
    progress: NamedProgress | None = None,
    jobs: int | None = None,
) -> dict[str, R]:
    """``{name: fn(*args, progress=…)}`` for every task, on up to ``jobs`` processes (default: cores).

    ``fn`` must be a module-level function taking a ``progress(done, total)`` keyword.
    """
    jobs = min(jobs or os.cpu_count() or 1, len(tasks))
    if jobs <= 1:
        return {name: fn(*args, progress=bind(progress, name)) for name, args in tasks.items()}
    q = mp.get_context("spawn").Queue()  # no manager process: nothing outlives a killed parent
    with spawn_pool(jobs, q) as pool:
        futs: dict[Future[R], str] = {
            pool.submit(_call, fn, args, name): name for name, args in tasks.items()
        }
        pending = set(futs)
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(q, progress)
            for f in done:
                f.result()
        _drain(q, progress)
        results = {futs[f]: f.result() for f in futs}
    return {name: results[name] for name in tasks}
