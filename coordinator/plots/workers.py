"""A run's figures drawn in worker processes, side by side on the machine's cores.

The figures of a run are independent PNGs, each a second or more of matplotlib layout and
rendering; drawn one after the other in the coordinator they made the longest wait at the end of
a run. :class:`FigureWorkers` starts its processes when a run starts, so that their import of
matplotlib overlaps the simulation, and draws each figure in whichever worker is free. The
trajectories go to the workers through ``.npy`` files (one per vehicle and field) in a private
temporary directory, written once per figure set: nothing large is pickled, and a worker maps the
files (copy on write) instead of reading them, so the columns it uses are page cache, not its own
memory. Processes are spawned, never forked (the
coordinator may hold Zenoh's threads), and end with their parent (``coordinator.engines.pool``).
"""

from __future__ import annotations

import contextvars
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from coordinator.engines.pool import spawn_pool
from coordinator.plots.style import STYLE, FigureStyle

Figure = tuple[Callable[..., Path], tuple[Any, ...]]  # (plot function -> PNG path, its arguments)


def _warm() -> None:
    """Import matplotlib and draw one text, so the first real figure pays no start-up."""
    import io

    from matplotlib.figure import Figure

    fig = Figure(figsize=(1, 1), layout="constrained")
    fig.text(0.5, 0.5, "Ĝ [m/s²]")
    fig.savefig(io.BytesIO(), format="png")


def _draw(
    fn: Callable[..., Path],
    traj_files: Mapping[str, Mapping[str, Path]],
    args: tuple[Any, ...],
    style: FigureStyle,
) -> Path:
    trajs = {
        name: {k: np.load(p, mmap_mode="c") for k, p in files.items()} for name, files in traj_files.items()
    }
    return _styled_call(style, fn, (trajs, *args))


def _styled_call(style: FigureStyle, fn: Callable[..., Path], args: tuple[Any, ...]) -> Path:
    """``fn(*args)`` with ``STYLE`` set to ``style`` for the call only."""
    return contextvars.copy_context().run(_in_style, style, fn, args)


def _in_style(style: FigureStyle, fn: Callable[..., Path], args: tuple[Any, ...]) -> Path:
    STYLE.set(style)
    return fn(*args)


Trajectories = Mapping[str, Mapping[str, np.ndarray]]


class FigureWorkers:
    """Up to ``jobs`` (default: the number of cores) processes that draw figures; one, which
    imports no matplotlib, for a style that draws none (it writes the views)."""

    def __init__(self, jobs: int | None = None, style: FigureStyle | None = None) -> None:
        self.style = style or FigureStyle()
        self.jobs = max(1, jobs or os.cpu_count() or 1) if self.style.figures else 1
        self._pool = spawn_pool(self.jobs, nice=10)  # they end with this process, and yield to the run
        self._tmp = Path(tempfile.mkdtemp(prefix="shoal-figures-"))
        self._sets = 0
        for _ in range(self.jobs if self.style.figures else 0):
            self._pool.submit(_warm)

    def draw(self, figures: Sequence[Figure], trajs: Trajectories) -> list[Future[Path]]:
        """Draw every figure of ``figures`` (plot functions of ``trajs`` and their arguments);
        the futures give the PNG paths, or raise what the plot function raised."""
        d = self._tmp / str(self._sets)
        self._sets += 1
        d.mkdir()
        files: dict[str, dict[str, Path]] = {}
        for i, (name, traj) in enumerate(trajs.items()):
            files[name] = {k: d / f"{i}-{j}.npy" for j, k in enumerate(traj)}
            for k, col in traj.items():
                np.save(files[name][k], col)
        return [self._pool.submit(_draw, fn, files, args, self.style) for fn, args in figures]

    def draw_figures(self, figures: Sequence[Figure], trajs: Trajectories) -> list[Future[Path]]:
        """``draw`` for a run's figures: none if the style draws no figures (``FigureStyle.figures``)."""
        return self.draw(figures, trajs) if self.style.figures else []

    def submit(self, figures: Sequence[Figure]) -> list[Future[Path]]:
        """Draw every figure of ``figures`` (plot functions and all their arguments, pickled to the
        workers: for figures made from small data); the futures give the PNG paths."""
        return [self._pool.submit(_styled_call, self.style, fn, args) for fn, args in figures]

    def close(self) -> None:
        """Wait for the figures submitted, then stop the workers."""
        try:
            self._pool.shutdown(wait=True, cancel_futures=False)
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> FigureWorkers:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:  # interrupted or failed: do not wait for figures nobody will look at
            self._pool.shutdown(wait=False, cancel_futures=True)
            shutil.rmtree(self._tmp, ignore_errors=True)
