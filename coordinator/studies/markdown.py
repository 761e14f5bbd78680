"""Number and name formatting for the Markdown reports (comparison.md)."""

from __future__ import annotations

import math
from collections.abc import Iterable


def fmt(x: float | None) -> str:
    """Number for a Markdown cell: 3 significant digits, no exponent above 100; ``—`` for None."""
    if x is None:
        return "—"
    if not math.isfinite(x):
        return str(x)
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.3g}"


def fmt_fine(x: float | None) -> str:
    """As ``fmt``, but numbers in [1, 10) keep a digit more (speeds of 2.5 m/s, distances of 7.07 m)."""
    if x is not None and math.isfinite(x) and 1 <= abs(x) < 10:
        return f"{x:.3f}" if abs(x) < 3 else f"{x:.2f}"
    return fmt(x)


def slash(values: Iterable[float | None]) -> str:
    """``a / b / c`` of the values formatted by ``fmt_fine``; missing values (None) as ``—``."""
    return " / ".join(fmt_fine(v) for v in values)


def vehicle_label(name: str) -> str:
    """Display name of a vehicle: ``L`` for the leader, else the name in capitals."""
    return "L" if name.lower() == "leader" else name.upper()


def capitalised(text: str) -> str:
    """The text with its first letter in capitals."""
    return text[:1].upper() + text[1:]
