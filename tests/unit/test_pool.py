"""The local pool (coordinator/engines/pool.py): every task's result in the order of the tasks, and
its progress forwarded under its name from the spawned worker that ran it, through a pipe of the
task's own (no worker keeps anything between tasks)."""

from __future__ import annotations

import pytest

from coordinator.engines.pool import LocalPool, run_parallel


def _steps(n: int, progress: object = None) -> int:
    """Reports 1..n of n, returns n² (module level: a spawned worker imports it by name)."""
    assert callable(progress)
    for k in range(1, n + 1):
        progress(float(k), float(n))
    return n * n


@pytest.mark.timeout(120)
def test_the_pool_forwards_every_tasks_progress_under_its_name() -> None:
    reports: list[tuple[str, float, float]] = []
    tasks = {f"t{n}": (n,) for n in (3, 1, 4, 2, 5)}
    got = run_parallel(_steps, tasks, lambda name, done, total: reports.append((name, done, total)),
                       LocalPool(jobs=2))  # fmt: skip
    assert got == {f"t{n}": n * n for n in (3, 1, 4, 2, 5)}
    for name, (n,) in tasks.items():  # each task's reports, in its order, all of them
        assert [(d, t) for who, d, t in reports if who == name] == [
            (float(k), float(n)) for k in range(1, n + 1)
        ]
