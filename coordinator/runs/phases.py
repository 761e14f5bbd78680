"""The two phases of every ``shoal run``: the runs, then their analysis while figures are drawn."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from coordinator.errors import AnalysisInterrupted
from coordinator.plots.style import FigureStyle
from coordinator.plots.workers import FigureWorkers

R = TypeVar("R")


def run_then_analyse(
    run_dir: Path,
    style: FigureStyle | None,
    run: Callable[[], R],
    analyse: Callable[[R, FigureWorkers], dict[str, Any]],
) -> dict[str, Any]:
    """``analyse(run(), workers)``. The figure workers start first, so that their import of
    matplotlib overlaps the runs; Ctrl-C during the analysis raises ``AnalysisInterrupted``
    (every run log is complete by then: ``shoal analyze RUN_DIR`` finishes it)."""
    with FigureWorkers(style=style) as workers:
        results = run()
        try:
            return analyse(results, workers)
        except KeyboardInterrupt:
            raise AnalysisInterrupted(str(run_dir)) from None
