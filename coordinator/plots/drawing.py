"""Drawing helpers every figure module shares: decimation, legends, colours, running RMS, saving.

Figures are ``matplotlib.figure.Figure`` objects saved with ``savefig``, without pyplot: no
backend is chosen and no global state changes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from coordinator.plots.style import STYLE

#: Most points drawn per line (200 s at 100 Hz is 20 000 samples).
MAX_POINTS = 5000
#: Units of the lumped term G per channel (docs/math.md §1.3).
G_UNITS = {"u": "m/s²", "v": "m/s²", "w": "m/s²", "q": "rad/s²", "r": "rad/s²"}


def stride_for(n: int, max_points: int = MAX_POINTS) -> int:
    """Step of a plain decimation keeping at most ``max_points`` of ``n`` samples."""
    return max(1, math.ceil(n / max_points))


def legend(ax: Axes, **kw: Any) -> None:
    """``ax.legend(**kw)`` if anything on ``ax`` has a label, else a note in its middle that the
    run has no samples there (a run shorter than the window a panel shows)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)
    else:
        ax.text(0.5, 0.5, "no samples in this range", transform=ax.transAxes, ha="center", va="center",
                color="0.4")  # fmt: skip


def decimate(x: np.ndarray, stride: int) -> np.ndarray:
    """Every ``stride``-th sample of x."""
    return np.asarray(x, dtype=float)[::stride]


SPARE_COLOURS = (
    "tab:orange",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
    "tab:gray",
)


def colour_map(names: Sequence[str], fixed: Mapping[str, str]) -> dict[str, str]:
    """One distinct colour per name: ``fixed`` ones (matched case-insensitively), spares for the rest."""
    taken = {fixed[k.lower()] for k in names if k.lower() in fixed}
    spare = [c for c in SPARE_COLOURS if c not in taken] or list(SPARE_COLOURS)
    out: dict[str, str] = {}
    i = 0
    for k in names:
        if k.lower() in fixed:
            out[k] = fixed[k.lower()]
        else:
            out[k] = spare[i % len(spare)]
            i += 1
    return out


def save_figure(fig: Figure, path: Path) -> Path:
    """Write the figure in the current ``STYLE`` (the suffix of ``path`` replaced by its format);
    returns the path written. It belongs to no pyplot figure manager: nothing to close."""
    style = STYLE.get()
    path = path.with_suffix(f".{style.format}")
    fig.savefig(path, dpi=style.dpi)
    return path


def running_rms(t: np.ndarray, e: np.ndarray, window_s: float) -> np.ndarray:
    """Centred running RMS of e over ``window_s`` seconds (box window, shortened at the ends)."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    ker = np.ones(max(1, int(round(window_s / dt))))
    num = np.convolve(np.square(e), ker, mode="same")
    den = np.convolve(np.ones_like(e), ker, mode="same")
    return np.asarray(np.sqrt(num / den))
