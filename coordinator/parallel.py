"""Independent runs in parallel processes, with their progress merged into one callback.

Processes are spawned (never forked), so nothing of the parent (open sessions, threads) leaks in.
A worker's exception is re-raised in the parent as soon as that worker ends.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, TypeVar

R = TypeVar("R")
NamedProgress = Callable[[str, float, float], None]  # (run name, simulated s done, total)


def bind(progress: NamedProgress | None, name: str) -> Callable[[float, float], None] | None:
    """``progress`` with the run name filled in (None stays None)."""
    return None if progress is None else (lambda done, total: progress(name, done, total))


def _call(fn: Callable[..., R], args: tuple[Any, ...], name: str, q: Any) -> R:
    return fn(*args, progress=lambda done, total: q.put((name, done, total)))


def _drain(q: Any, progress: NamedProgress | None) -> None:
    while True:
        try:
            name, done, total = q.get_nowait()
        except queue.Empty:
            return
        if progress is not None:
            progress(name, done, total)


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
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        q = manager.Queue()
        futs: dict[Future[R], str] = {
            pool.submit(_call, fn, args, name, q): name for name, args in tasks.items()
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
