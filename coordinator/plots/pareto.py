"""The Pareto front of a sweep: what an exchange scheme costs against how well it coordinates
(docs/outputs.md §4; the study: docs/results.md, `sweep_pareto`).

``figures/pareto.png`` has two panels: the true coordination error e_c = s_l − s_f, RMS over every
follower's samples of the analysis window (``coord_err_rms``, rad), against the coordination
messages sent per vehicle and second (``msgs_per_s``), and against their on-air time per vehicle
and second (``airtime_per_s``, s/s), both axes logarithmic. Every grid point is one marker at its
means over the replications, with the 95 % t intervals of ``summary.csv`` (``<metric>_ci_low``,
``<metric>_ci_high``) as error bars in both axes (none for a point of one run; an interval that
reaches 0 or below runs to the axis' edge, and the title says so). Each series, one
exchange scheme, has its non-dominated front (``pareto_front``: fewer messages or less error than
every other point of the series) drawn as a step line: at a cost between two front points the best
error the series reaches is the cheaper one's. One colour per trigger rule (per value of the first
scheme key swept), one marker and line style per loss (per combination of the other scheme keys).

A series is one combination of the values of the swept keys that name a scheme (``SCHEME_KEYS``:
the trigger rule, the access scheme, the loss, the channel), every other swept key being its tuning
(comm period, thresholds, bit rate, …), whose points the series spans. A swept ``trigger`` table
(``"trigger" = [{rule = "static", c0 = 0.01}, …]``) names its rule; in one, a ``static`` rule with
c₀ = c₁ = 0 fires at every check (docs/channels.md §14) and is counted as ``periodic``: with
``min_interval_s`` = T it is periodic exchange at period T. The figure is drawn when the message
rate differs between runs and the sweep has the coordination-error columns (``wanted``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from coordinator.plots.drawing import legend, save_figure

Row = Mapping[str, Any]
Grid = Sequence[tuple[str, Sequence[Any]]]

#: The swept keys whose values make a series (their short names in the legend); a whole swept
#: ``trigger`` table gives its rule.
SCHEME_KEYS: tuple[tuple[str, str], ...] = (
    ("trigger.rule", "rule"),
    ("trigger", "rule"),
    ("channel.medium.access", "access"),
    ("channel.drop_prob", "drop_prob"),
    ("channel.preset", "preset"),
    ("channel.model", "channel"),
)
#: The y metric and the two x metrics (column, axis label).
ERROR = ("coord_err_rms", "RMS true coordination error e_c = s_l − s_f, followers (rad)")
COSTS: tuple[tuple[str, str], ...] = (
    ("msgs_per_s", "coordination messages per vehicle and second"),
    ("airtime_per_s", "on-air time per vehicle and second (s/s)"),
)
#: Most series drawn (the first ones in grid order; the title says so).
MAX_SERIES = 12
#: Colours of the first scheme key's values; (marker, front line style) of the others' combinations.
COLOURS = ("tab:blue", "tab:green", "tab:purple", "tab:red", "tab:orange", "tab:brown", "tab:gray")
STYLES = (("o", "-"), ("s", "--"), ("^", ":"), ("D", "-."))
STATS = ("mean", "ci_low", "ci_high")


def pareto_front(x: Sequence[float], y: Sequence[float]) -> list[int]:
    """The indices of the non-dominated points (x_i, y_i), both to be minimised, sorted by x then y:
    point i is dominated when some j has x_j ≤ x_i and y_j ≤ y_i with one of them strict. Equal
    points dominate neither other, so all of them stay; points with a NaN coordinate are left out."""
    xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = [i for i in range(len(xs)) if math.isfinite(xs[i]) and math.isfinite(ys[i])]
    front = [
        i
        for i in ok
        if not any(xs[j] <= xs[i] and ys[j] <= ys[i] and (xs[j] < xs[i] or ys[j] < ys[i]) for j in ok)
    ]
    return sorted(front, key=lambda i: (xs[i], ys[i], i))


def _number(row: Row, name: str) -> float:
    v = row.get(name)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, int | float) and not isinstance(v, bool) else str(v)


def _table_rule(table: Mapping[str, Any]) -> str:
    """The rule of a whole trigger table (defaults: ``vehicle.trigger.TriggerGains``); a static
    rule without threshold is periodic exchange."""
    rule = str(table.get("rule", "periodic"))
    if rule == "static" and table.get("c0", 0.0) == 0 and table.get("c1", 0.0) == 0:
        return "periodic"
    return rule


def scheme(row: Row, keys: Sequence[str]) -> tuple[tuple[str, str], ...]:
    """The series of a summary row: (short name, value) of each swept scheme key, ``SCHEME_KEYS``
    order."""
    out = []
    for key, name in SCHEME_KEYS:
        if key not in keys:
            continue
        v = row.get(key)
        out.append((name, _table_rule(v) if isinstance(v, Mapping) else _fmt(v)))
    return tuple(out)


def series(summary: Sequence[Row], grid: Grid) -> dict[tuple[tuple[str, str], ...], list[Row]]:
    """The summary rows by series, in the order each series first appears."""
    keys = [k for k, _ in grid]
    out: dict[tuple[tuple[str, str], ...], list[Row]] = {}
    for r in summary:
        out.setdefault(scheme(r, keys), []).append(r)
    return out


def wanted(rows: Sequence[Row], summary: Sequence[Row]) -> bool:
    """Whether the figure says anything: the runs' message rates differ and the summary has the
    true coordination error."""
    rates = {round(_number(r, "msgs_per_s"), 9) for r in rows}
    varies = len({v for v in rates if math.isfinite(v)}) > 1
    return varies and any(math.isfinite(_number(r, f"{ERROR[0]}_mean")) for r in summary)


def intervals(points: Sequence[Row], metric: str) -> np.ndarray:
    """(mean, ci_low, ci_high) × points of ``metric`` (NaN where a point has none)."""
    return np.array([[_number(r, f"{metric}_{s}") for r in points] for s in STATS]).reshape(3, -1)


Name = tuple[tuple[str, str], ...]


def looks(names: Sequence[Name]) -> dict[Name, tuple[str, str, str]]:
    """(colour, marker, line style) of each series: one colour per value of its first scheme key
    (the rule, when swept), one marker and line style per combination of the others (the loss)."""
    firsts = list(dict.fromkeys(n[:1] for n in names))
    rests = list(dict.fromkeys(n[1:] for n in names))
    return {
        n: (COLOURS[firsts.index(n[:1]) % len(COLOURS)], *STYLES[rests.index(n[1:]) % len(STYLES)])
        for n in names
    }


def _panel(ax: Axes, groups: Mapping[Name, list[Row]], cost: str) -> tuple[int, bool]:
    """One panel: every series' points with both intervals and its front; returns how many points
    could not be drawn (a cost or error that is not positive and finite) and whether an interval
    reaches 0 or below (its bar then runs to the axis' edge)."""
    left_out, to_edge = 0, False
    style = looks(list(groups))
    for name, points in groups.items():
        x, y = intervals(points, cost), intervals(points, ERROR[0])
        ok = np.isfinite(x[0]) & np.isfinite(y[0]) & (x[0] > 0) & (y[0] > 0)
        left_out += int((~ok).sum())
        if not ok.any():
            continue
        x, y = x[:, ok], y[:, ok]
        to_edge |= bool((x[1] <= 0).any() or (y[1] <= 0).any())
        colour, marker, line = style[name]
        ax.errorbar(
            x[0], y[0], xerr=[x[0] - x[1], x[2] - x[0]], yerr=[y[0] - y[1], y[2] - y[0]],
            color=colour, marker=marker, markersize=4, linestyle="none", capsize=2, elinewidth=0.7,
            alpha=0.85, label=", ".join(f"{k} = {v}" for k, v in name) or "every point",
        )  # fmt: skip
        front = pareto_front(x[0], y[0])
        ax.step(x[0][front], y[0][front], where="post", color=colour, linestyle=line, linewidth=1.4)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.grid(True, which="both", alpha=0.3)
    ax.set_ylabel(ERROR[1])
    return left_out, to_edge


def pareto_figure(summary: Sequence[Row], grid: Grid) -> Figure:
    """Both panels of the module docstring."""
    groups = series(summary, grid)
    shown = dict(list(groups.items())[:MAX_SERIES])
    fig = Figure(figsize=(13, 5.4))
    axes = fig.subplots(1, len(COSTS), squeeze=False)[0]
    notes = []
    to_edge = False
    for ax, (cost, label) in zip(axes, COSTS, strict=True):
        left_out, edge = _panel(ax, shown, cost)
        to_edge |= edge
        ax.set_xlabel(label)
        if left_out:
            notes.append(f"{left_out} point(s) without a positive {cost} left out")
    if to_edge:
        notes.append("a bar to the axis' edge: its interval reaches 0 or below")
    legend(axes[0], fontsize=8)
    ns = sorted({int(n) for r in summary if math.isfinite(n := _number(r, "n"))})
    reps = "n = " + (f"{ns[0]}" if len(set(ns)) == 1 else f"{ns[0]}–{ns[-1]}") if ns else "no runs"
    if len(groups) > MAX_SERIES:
        notes.append(f"the first {MAX_SERIES} of {len(groups)} series shown")
    fig.suptitle(
        f"Cost against true coordination error: means over {reps} replications, bars: 95 % t "
        f"interval, lines: each series' non-dominated front" + "".join(f";\n{n}" for n in notes),
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot_pareto(summary: Sequence[Row], grid: Grid, out: Path) -> Path:
    return save_figure(pareto_figure(summary, grid), out / "pareto.png")
