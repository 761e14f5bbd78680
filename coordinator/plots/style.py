"""How figures are written (format and resolution), chosen on the command line for a whole run.

A module without matplotlib: the coordinator and the figure workers' task messages import it
before anything is drawn. ``STYLE`` is a context variable, set by a figure worker around each
figure it draws (``coordinator.plots.workers``), read by ``save_figure``.
"""

from __future__ import annotations

from contextvars import ContextVar
from dataclasses import dataclass

FIGURE_FORMATS = ("png", "pdf", "svg")
DPI = 110


@dataclass(frozen=True)
class FigureStyle:
    """How figures are written: ``format`` png (default), pdf or svg; ``dpi`` of raster output;
    ``figures`` False: none are drawn (``--no-figures``: metrics, trajectories and views only)."""

    format: str = "png"
    dpi: int = DPI
    figures: bool = True

    def __post_init__(self) -> None:
        if self.format not in FIGURE_FORMATS:
            raise ValueError(f"--figure-format: must be one of {list(FIGURE_FORMATS)}, got {self.format!r}")
        if not 20 <= self.dpi <= 1200:
            raise ValueError(f"--dpi: must be an integer from 20 to 1200, got {self.dpi}")


#: The style of the figures drawn in this context (the figure workers set it per figure).
STYLE: ContextVar[FigureStyle] = ContextVar("figure_style", default=FigureStyle())  # noqa: B039 (frozen)
