"""Figures of a parameter sweep (``shoal sweep``): formation error, delivery, age of information.

``plot_sweep(rows, summary, grid, aoi, out_dir)`` takes the result rows (one dict per run: the swept
values under their keys, the metrics of ``coordinator.sweep.metrics.METRIC_DOC``), the summary rows
(one per grid point: its swept values, ``n`` and ``<metric>_mean``, ``_std``, ``_ci_low``,
``_ci_high``, as ``coordinator.sweep.summary`` writes them to summary.csv), the grid of the point
keys (``(key, values)`` in file order, the replication axis left out) and each run's
age-of-information samples, and writes:

* ``error_vs_<key>.png`` for every point key: RMS s̃ (rad) and RMS inter-vehicle distance error (m)
  against the key, the mean over the replications with its 95 % t interval as a band; one line per
  combination of the other keys (legend: their key = value pairs), and with three keys or more one
  row of panels per value of the first other key (at most ``MAX_LINES`` lines per panel and
  ``MAX_PANELS`` rows: the first ones, the title says how many are shown);
* ``heatmap_<key1>_<key2>.png`` over the first two point keys: both errors, the mean over the
  replications (and over any further keys, of the points' means), the value printed in each cell;
* ``delivery_ratio.png``: delivered / (delivered + dropped) against each point key (one column
  of panels per key, lines, bands and rows as above);
* ``aoi_hist.png``: the followers' age of information, one panel per grid point (pooled over the
  replications), or per value of the first key when there are more than ``MAX_AOI_PANELS`` points;
* when the message rate differs between runs (a swept comm period, an event trigger, a medium):
  ``error_vs_messages.png``, the RMS distance error of every run against the messages per vehicle
  and second it took, and ``inter_event_times.png``, the leader's inter-event times per run
  (median and 5th–95th percentile) against its rate; in both one colour per combination of every
  point key but the last (legend: key = value pairs), with three keys or more one panel per value
  of the first; in the first the points' means are joined along the last key; and, with the true
  coordination error, ``pareto.png`` (``coordinator.plots.pareto``): its mean and interval against
  the messages and the airtime per vehicle and second, one front per exchange scheme.

Non-numeric values (strings, arrays) are placed at equal spacing and labelled. A failed run (no
metrics) is left out of means and bands; a point of one successful run has no band. Figures are
``matplotlib.figure.Figure`` objects, without pyplot (no backend is chosen); ``*_figure`` builds a
figure, ``plot_*`` saves it.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from coordinator.plots import pareto
from coordinator.plots.drawing import legend, save_figure

Row = Mapping[str, Any]
Grid = Sequence[tuple[str, Sequence[Any]]]

#: (metric column, axis label) of the formation-error figures.
ERROR_METRICS: tuple[tuple[str, str], ...] = (
    ("s_tilde_rms", "RMS s̃ (rad)"),
    ("dist_err_rms", "RMS distance error (m)"),
)
#: Most lines (series) of one panel, and most rows of panels, of the figures against a key.
MAX_LINES = 8
MAX_PANELS = 6
#: Most panels of the AoI histogram figure before it groups by the first key only.
MAX_AOI_PANELS = 12
AOI_BINS = 60
#: Resolution of the recorded age of information (the 100 Hz samples), s.
AOI_QUANTUM_S = 0.01


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _fmt(v: Any) -> str:
    return f"{v:g}" if _is_num(v) else str(v)


def short(key: str) -> str:
    """``channel.drop_prob`` → ``drop_prob`` (the last part of a key path)."""
    return key.rsplit(".", 1)[-1]


def _fname(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", key)


def _same(a: Any, b: Any) -> bool:
    return bool(a == b) and isinstance(a, bool) == isinstance(b, bool)


def _index(values: Sequence[Any], v: Any) -> int:
    for i, w in enumerate(values):
        if _same(v, w):
            return i
    raise KeyError(f"value {v!r} is not in the grid")


def _metric(row: Row, name: str) -> float:
    v = row.get(name)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def _positions(values: Sequence[Any]) -> tuple[np.ndarray, list[str] | None]:
    """x positions of the values, and tick labels if they are not numbers."""
    if all(_is_num(v) for v in values):
        return np.array([float(v) for v in values]), None
    return np.arange(len(values), dtype=float), [_fmt(v) for v in values]


def _select(rows: Sequence[Row], fixed: Mapping[str, Any]) -> list[Row]:
    return [r for r in rows if all(_same(r.get(k), v) for k, v in fixed.items())]


def _combos(grid: Grid, keys: Sequence[str]) -> list[dict[str, Any]]:
    """Every combination of the values of ``keys`` (grid order), as {key: value}."""
    g = dict(grid)
    return [dict(zip(keys, c, strict=True)) for c in itertools.product(*(list(g[k]) for k in keys))]


def _label(fixed: Mapping[str, Any], empty: str) -> str:
    return ", ".join(f"{short(k)} = {_fmt(v)}" for k, v in fixed.items()) or empty


class Layout:
    """The panels (one per value of a panel key) and the lines of each (one per combination of
    the line keys) of a figure, cut to ``MAX_PANELS`` and ``MAX_LINES``."""

    def __init__(self, grid: Grid, panel_key: str | None, line_keys: Sequence[str]) -> None:
        panels = _combos(grid, [panel_key]) if panel_key is not None else [{}]
        lines = _combos(grid, line_keys)
        self.panels, self.lines = panels[:MAX_PANELS], lines[:MAX_LINES]
        cut = [f"{len(self.panels)} of {len(panels)} panels"] if len(panels) > MAX_PANELS else []
        cut += [f"{len(self.lines)} of {len(lines)} lines"] if len(lines) > MAX_LINES else []
        self.note = f" — the first {' and '.join(cut)} shown" if cut else ""

    @classmethod
    def against(cls, grid: Grid, xkey: str) -> Layout:
        """Against ``xkey``: one line per combination of the other keys; with two others or more,
        one panel per value of the first of them."""
        others = [k for k, _ in grid if k != xkey]
        return cls(grid, others[0], others[1:]) if len(others) >= 2 else cls(grid, None, others)

    @classmethod
    def scatter(cls, grid: Grid) -> Layout:
        """Runs against their message rate: one series per combination of every key but the last
        (per value of the key if there is one), one panel per value of the first of three or more."""
        keys = [k for k, _ in grid]
        if len(keys) >= 3:
            return cls(grid, keys[0], keys[1:-1])
        return cls(grid, None, keys[:1])


def _band(
    rows: Sequence[Row], fixed: Mapping[str, Any], xkey: str, xvals: Sequence[Any], metric: str
) -> np.ndarray:
    """(mean, ci_low, ci_high) × the values of ``xkey``: the summary rows of ``fixed`` (NaN where none)."""
    out = np.full((3, len(xvals)), math.nan)
    for r in _select(rows, fixed):
        j = _index(xvals, r.get(xkey))
        out[:, j] = [_metric(r, f"{metric}_{s}") for s in ("mean", "ci_low", "ci_high")]
    return out


def _lines(
    ax: Axes, summary: Sequence[Row], grid: Grid, xkey: str, metric: str, layout: Layout, panel: Row
) -> None:
    """The mean over the replications against ``xkey`` with its 95 % t interval as a band, one line
    per line of ``layout`` in the ``panel``."""
    xvals = list(dict(grid)[xkey])
    pos, labels = _positions(xvals)
    for fixed in layout.lines:
        mean, lo, hi = _band(summary, {**panel, **fixed}, xkey, xvals, metric)
        (line,) = ax.plot(pos, mean, marker="o", label=_label(fixed, "mean"))
        ax.fill_between(pos, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel(xkey)
    if panel:
        ax.set_title(_label(panel, ""), fontsize=9)
    if labels is not None:
        ax.set_xticks(pos, labels)
    ax.grid(True, alpha=0.3)


def replications_note(summary: Sequence[Row]) -> str:
    """How many replications the means are over, for a title."""
    ns = sorted({int(r["n"]) for r in summary})
    if not ns or ns[-1] <= 1:
        return "one run per point, no interval"
    n = f"{ns[0]}" if len(ns) == 1 else f"{ns[0]}–{ns[-1]}"
    return f"mean of n = {n} replications, band: 95 % t interval"


def error_vs_key_figure(summary: Sequence[Row], grid: Grid, xkey: str) -> Figure:
    layout = Layout.against(grid, xkey)
    fig = Figure(figsize=(6 * len(ERROR_METRICS), 4.2 * len(layout.panels)))
    axes = fig.subplots(len(layout.panels), len(ERROR_METRICS), squeeze=False)
    for row, panel in zip(axes, layout.panels, strict=True):
        for ax, (metric, ylabel) in zip(row, ERROR_METRICS, strict=True):
            _lines(ax, summary, grid, xkey, metric, layout, panel)
            ax.set_ylabel(ylabel)
            top = ax.get_ylim()[1]
            ax.set_ylim(0, 1.1 * top if np.isfinite(top) and top > 0 else 1.0)
    legend(axes[0][0], fontsize=8)
    fig.suptitle(f"Formation error after settling against {xkey} ({replications_note(summary)}){layout.note}")
    fig.tight_layout()
    return fig


def plot_error_vs_key(summary: Sequence[Row], grid: Grid, xkey: str, out: Path) -> Path:
    return save_figure(error_vs_key_figure(summary, grid, xkey), out / f"error_vs_{_fname(xkey)}.png")


def plot_heatmap(summary: Sequence[Row], grid: Grid, k1: str, k2: str, out: Path) -> Path:
    """Both errors over (k1 rows, k2 columns): the points' means, averaged over every other key."""
    g = dict(grid)
    v1, v2 = list(g[k1]), list(g[k2])
    fig = Figure(figsize=(5.5 * len(ERROR_METRICS), 4.4))
    axes = fig.subplots(1, len(ERROR_METRICS), squeeze=False)
    for ax, (metric, label) in zip(axes[0], ERROR_METRICS, strict=True):
        m = np.full((len(v1), len(v2)), math.nan)
        for i, a in enumerate(v1):
            for j, b in enumerate(v2):
                vals = np.array([_metric(r, f"{metric}_mean") for r in _select(summary, {k1: a, k2: b})])
                vals = vals[np.isfinite(vals)]
                if vals.size:
                    m[i, j] = vals.mean()
        im = ax.imshow(m, origin="lower", aspect="auto", cmap="viridis")
        fig.colorbar(im, ax=ax, label=label)
        finite = m[np.isfinite(m)]
        mid = (finite.min() + finite.max()) / 2 if finite.size else 0.0
        for i, j in itertools.product(range(len(v1)), range(len(v2))):
            text = "—" if not np.isfinite(m[i, j]) else f"{m[i, j]:.3g}"
            colour = "black" if np.isfinite(m[i, j]) and m[i, j] > mid else "white"
            ax.text(j, i, text, ha="center", va="center", color=colour, fontsize=9)
        ax.set_xticks(range(len(v2)), [_fmt(v) for v in v2])
        ax.set_yticks(range(len(v1)), [_fmt(v) for v in v1])
        ax.set_xlabel(k2)
        ax.set_ylabel(k1)
        ax.set_title(label)
    fig.suptitle("Formation error after settling, mean over the replications")
    fig.tight_layout()
    return save_figure(fig, out / f"heatmap_{_fname(k1)}_{_fname(k2)}.png")


def plot_delivery(rows: Sequence[Row], summary: Sequence[Row], grid: Grid, out: Path) -> Path:
    """The delivery ratio against every point key (a column of panels each); only replications
    swept: one bar per run."""
    keys = [k for k, _ in grid]
    layouts = [Layout.against(grid, k) for k in keys]
    nrows = max((len(lay.panels) for lay in layouts), default=1)
    fig = Figure(figsize=(5.5 * max(1, len(keys)), 4.2 * nrows), layout="constrained")
    axes = fig.subplots(nrows, max(1, len(keys)), squeeze=False)
    for col, (key, lay) in enumerate(zip(keys, layouts, strict=True)):
        for i, ax in enumerate(axes[:, col]):
            if i >= len(lay.panels):
                ax.set_visible(False)
                continue
            _lines(ax, summary, grid, key, "delivery", lay, lay.panels[i])
            ax.set_ylabel("delivery ratio (delivered / (delivered + dropped))")
            ax.set_ylim(0, 1.05)
        legend(axes[0][col], fontsize=8)
    if not keys:
        ax = axes[0][0]
        ax.bar([str(r["run"]) for r in rows], [_metric(r, "delivery") for r in rows])
        ax.set_ylabel("delivery ratio")
        ax.set_ylim(0, 1.05)
    note = "".join(dict.fromkeys(lay.note for lay in layouts))
    fig.suptitle(f"Delivery ratio after settling ({replications_note(summary)}){note}")
    return save_figure(fig, out / "delivery_ratio.png")


def plot_aoi_hist(rows: Sequence[Row], grid: Grid, aoi: Mapping[str, np.ndarray], out: Path) -> Path:
    """Histograms of the followers' age of information per grid point (pooled over replications)."""
    keys = [k for k, _ in grid]
    combos = list(itertools.product(*(list(v) for _, v in grid)))
    if len(combos) > MAX_AOI_PANELS:
        keys = keys[:1]
        combos = [(v,) for v in dict(grid)[keys[0]]]
    groups: list[tuple[str, np.ndarray]] = []
    for combo in combos:
        fixed = dict(zip(keys, combo, strict=True))
        sel = _select(rows, fixed)
        parts = [np.asarray(aoi.get(str(r["run"]), ()), dtype=float) for r in sel]
        samples = np.concatenate(parts) if parts else np.zeros(0)
        label = ", ".join(f"{short(k)} = {_fmt(v)}" for k, v in fixed.items()) or "all runs"
        groups.append((label, samples[np.isfinite(samples)]))
    top = max((float(s.max()) for _, s in groups if s.size), default=1.0)
    # AoI is t − t_sent at the 10 ms samples: bins of whole multiples of 10 ms, centred on them
    width = AOI_QUANTUM_S * max(1, math.ceil(top / AOI_BINS / AOI_QUANTUM_S))
    bins = (np.arange(math.ceil(top / width) + 2) - 0.5) * width
    n = len(groups)
    second = len(dict(grid)[keys[1]]) if len(keys) == 2 else 0
    cols = second if 2 <= second <= 4 else min(n, 3)  # two keys: one row per value of the first
    nrows = math.ceil(n / cols)
    fig = Figure(figsize=(4.2 * cols, 3.0 * nrows))
    axes = fig.subplots(nrows, cols, squeeze=False, sharex=True)
    for ax, (label, s) in zip(axes.flat, groups, strict=False):
        if s.size:
            ax.hist(s, bins=bins, density=True, color="tab:blue", alpha=0.75)
            mean, p95 = float(s.mean()), float(np.percentile(s, 95))
            ax.axvline(mean, color="black", linewidth=1)
            ax.axvline(p95, color="tab:red", linewidth=1, linestyle="--")
            ax.text(0.97, 0.95, f"mean {mean:.3g} s\np95 {p95:.3g} s\nmax {s.max():.3g} s",
                    transform=ax.transAxes, ha="right", va="top", fontsize=8)  # fmt: skip
        else:
            ax.text(0.5, 0.5, "no samples", transform=ax.transAxes, ha="center")
        ax.set_title(label, fontsize=9)
        ax.set_yscale("log")
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("age of information (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel("density (1/s)")
    fig.suptitle("Followers' age of information after settling (pooled over replications; mean —, p95 - -)")
    fig.tight_layout()
    return save_figure(fig, out / "aoi_hist.png")


def _scatter_axes(grid: Grid) -> tuple[Figure, list[Axes], Layout]:
    """A figure of one panel per panel of ``Layout.scatter`` (up to three a row)."""
    layout = Layout.scatter(grid)
    n = len(layout.panels)
    cols = min(n, 3)
    fig = Figure(figsize=(7.5 if n == 1 else 5.5 * cols, 4.8 if n == 1 else 4.2 * math.ceil(n / cols)))
    axes = list(fig.subplots(math.ceil(n / cols), cols, squeeze=False).flat)
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n], layout


def error_vs_messages_figure(rows: Sequence[Row], summary: Sequence[Row], grid: Grid) -> Figure:
    """RMS distance error against the messages each vehicle sent per second: one marker per run,
    one colour per series of ``Layout.scatter``, the points' means joined in grid order."""
    fig, axes, layout = _scatter_axes(grid)
    for ax, panel in zip(axes, layout.panels, strict=True):
        for fixed in layout.lines:
            sel = _select(rows, {**panel, **fixed})
            x = np.array([_metric(r, "msgs_per_s") for r in sel])
            y = np.array([_metric(r, "dist_err_rms") for r in sel])
            ok = np.isfinite(x) & np.isfinite(y) & (x > 0)
            if not ok.any():
                continue
            (dots,) = ax.plot(
                x[ok], y[ok], marker="o", linestyle="none", alpha=0.7, label=_label(fixed, "every run")
            )
            points = _select(summary, {**panel, **fixed})
            mx = np.array([_metric(r, "msgs_per_s_mean") for r in points])
            my = np.array([_metric(r, "dist_err_rms_mean") for r in points])
            keep = np.isfinite(mx) & np.isfinite(my) & (mx > 0)
            ax.plot(mx[keep], my[keep], color=dots.get_color(), linewidth=1, alpha=0.6)
        _log_log(ax, "coordination messages per vehicle and second", "RMS distance error (m)", panel)
    return _titled(fig, axes, f"Formation error against the messages it took (every run){layout.note}")


def plot_error_vs_messages(rows: Sequence[Row], summary: Sequence[Row], grid: Grid, out: Path) -> Path:
    return save_figure(error_vs_messages_figure(rows, summary, grid), out / "error_vs_messages.png")


def plot_inter_event(rows: Sequence[Row], grid: Grid, out: Path) -> Path:
    """The leader's inter-event times per run (median, 5th to 95th percentile) against its
    messages per second, one colour per series of ``Layout.scatter``."""
    fig, axes, layout = _scatter_axes(grid)
    for ax, panel in zip(axes, layout.panels, strict=True):
        for fixed in layout.lines:
            sel = _select(rows, {**panel, **fixed})
            x = np.array([_metric(r, "leader_msgs_per_s") for r in sel])
            q = np.array([[_metric(r, f"inter_event_p{p}_s") for p in ("05", "50", "95")] for r in sel])
            q = q.reshape(-1, 3)
            ok = np.isfinite(x) & np.isfinite(q).all(axis=1) & (x > 0)
            if not ok.any():
                continue
            yerr = np.vstack([q[ok, 1] - q[ok, 0], q[ok, 2] - q[ok, 1]])
            ax.errorbar(x[ok], q[ok, 1], yerr=yerr, marker="o", linestyle="none", capsize=3, alpha=0.8,
                        label=_label(fixed, "every run"))  # fmt: skip
        _log_log(ax, "the leader's messages per second", "time between two of its messages (s)", panel)
    title = f"Inter-event times of the leader per run: median, 5th to 95th percentile{layout.note}"
    return save_figure(_titled(fig, axes, title), out / "inter_event_times.png")


def _log_log(ax: Axes, xlabel: str, ylabel: str, panel: Row) -> None:
    """Log scales on both axes, labels, grid and the panel's title."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.xaxis.set_minor_formatter(NullFormatter())  # the decades only: minor labels collide in panels
    if panel:
        ax.set_title(_label(panel, ""), fontsize=9)


def _titled(fig: Figure, axes: Sequence[Axes], title: str) -> Figure:
    legend(axes[0], fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _varies(rows: Sequence[Row], metric: str) -> bool:
    values = {round(_metric(r, metric), 9) for r in rows}
    return len({v for v in values if math.isfinite(v)}) > 1


def plot_sweep(
    rows: Sequence[Row], summary: Sequence[Row], grid: Grid, aoi: Mapping[str, np.ndarray], out_dir: Path
) -> list[Path]:
    """Every sweep figure (see the module docstring) into ``out_dir``; returns the paths written."""
    return [fn(*args) for fn, args in sweep_figures(rows, summary, grid, aoi, out_dir)]


def sweep_figures(
    rows: Sequence[Row], summary: Sequence[Row], grid: Grid, aoi: Mapping[str, np.ndarray], out_dir: Path
) -> list[tuple[Any, tuple[Any, ...]]]:
    """The figures of :func:`plot_sweep` as (function, arguments), for drawing one by one or in
    parallel (``coordinator.plots.workers``). ``grid``: the point keys and their values."""
    out_dir.mkdir(parents=True, exist_ok=True)
    keys = [k for k, _ in grid]
    figures: list[tuple[Any, tuple[Any, ...]]] = [
        (plot_error_vs_key, (summary, grid, k, out_dir)) for k in keys
    ]
    if len(keys) >= 2:
        figures.append((plot_heatmap, (summary, grid, keys[0], keys[1], out_dir)))
    figures.append((plot_delivery, (rows, summary, grid, out_dir)))
    figures.append((plot_aoi_hist, (rows, grid, aoi, out_dir)))
    if _varies(rows, "msgs_per_s"):  # the message rate was swept, or set by a trigger or the medium
        figures.append((plot_error_vs_messages, (rows, summary, grid, out_dir)))
        figures.append((plot_inter_event, (rows, grid, out_dir)))
    if pareto.wanted(rows, summary):
        figures.append((pareto.plot_pareto, (summary, grid, out_dir)))
    return figures
