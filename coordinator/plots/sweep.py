"""Figures of a parameter sweep (``shoal sweep``): formation error, delivery, age of information.

``plot_sweep(rows, grid, aoi, out_dir)`` takes the result rows (one dict per run: the swept values
under their keys, the metrics of ``coordinator.sweep.metrics.METRIC_DOC``), the grid (``(key, values)`` in
file order) and each run's age-of-information samples, and writes:

* ``error_vs_<key>.png`` for every swept key but the seed: RMS s̃ (rad) and RMS inter-vehicle
  distance error (m) against the key, one line per combination of the other swept keys, the mean
  over seeds with a min–max band;
* ``heatmap_<key1>_<key2>.png`` over the first two swept non-seed keys: both errors, mean over
  seeds (and any further keys), the value printed in each cell;
* ``delivery_ratio.png``: delivered / (delivered + dropped) against each swept non-seed key
  (one panel per key, lines and bands as above);
* ``aoi_hist.png``: the followers' age of information, one panel per grid point (pooled over
  seeds), or per value of the first non-seed key when there are more than ``MAX_AOI_PANELS`` points;
* when the message rate differs between runs (a swept comm period, an event trigger, a medium):
  ``error_vs_messages.png``, the RMS distance error of every run against the messages per vehicle
  and second it took, one colour per value of the first swept key, and ``inter_event_times.png``,
  the leader's inter-event times per run (median and 5th–95th percentile) against its rate.

Non-numeric values (strings, arrays) are placed at equal spacing and labelled. A failed run (no
metrics) is left out of means and bands. Figures are ``matplotlib.figure.Figure`` objects, without
pyplot (no backend is chosen).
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

from coordinator.plots.drawing import legend, save_figure

Row = Mapping[str, Any]
Grid = Sequence[tuple[str, Sequence[Any]]]

#: (metric column, axis label) of the formation-error figures.
ERROR_METRICS: tuple[tuple[str, str], ...] = (
    ("s_tilde_rms", "RMS s̃ (rad)"),
    ("dist_err_rms", "RMS distance error (m)"),
)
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


def _lines(ax: Axes, rows: Sequence[Row], grid: Grid, xkey: str, metric: str, seed_key: str) -> None:
    """Mean over seeds against ``xkey`` with a min–max band, one line per other-key combination."""
    g = dict(grid)
    xvals = list(g[xkey])
    others = [(k, list(v)) for k, v in grid if k not in (xkey, seed_key)]
    pos, labels = _positions(xvals)
    for combo in itertools.product(*(vals for _, vals in others)):
        fixed = dict(zip([k for k, _ in others], combo, strict=True))
        sel = _select(rows, fixed)
        mean, lo, hi = (np.full(len(xvals), math.nan) for _ in range(3))
        for j, x in enumerate(xvals):
            vals = np.array([_metric(r, metric) for r in sel if _same(r.get(xkey), x)])
            vals = vals[np.isfinite(vals)]
            if vals.size:
                mean[j], lo[j], hi[j] = vals.mean(), vals.min(), vals.max()
        label = ", ".join(f"{short(k)} = {_fmt(v)}" for k, v in fixed.items()) or "all runs"
        (line,) = ax.plot(pos, mean, marker="o", label=label)
        ax.fill_between(pos, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel(xkey)
    if labels is not None:
        ax.set_xticks(pos, labels)
    ax.grid(True, alpha=0.3)


def _seeds_note(grid: Grid, seed_key: str) -> str:
    n = len(dict(grid).get(seed_key, [0]))
    return f"mean over {n} seed(s), band min–max" if n > 1 else "one seed per point"


def plot_error_vs_key(rows: Sequence[Row], grid: Grid, xkey: str, out: Path, seed_key: str) -> Path:
    fig = Figure(figsize=(6 * len(ERROR_METRICS), 4.2))
    axes = fig.subplots(1, len(ERROR_METRICS), squeeze=False)
    for ax, (metric, ylabel) in zip(axes[0], ERROR_METRICS, strict=True):
        _lines(ax, rows, grid, xkey, metric, seed_key)
        ax.set_ylabel(ylabel)
        top = ax.get_ylim()[1]
        ax.set_ylim(0, 1.1 * top if np.isfinite(top) and top > 0 else 1.0)
    legend(axes[0][0], fontsize=8)
    fig.suptitle(f"Formation error after settling against {xkey} ({_seeds_note(grid, seed_key)})")
    fig.tight_layout()
    return save_figure(fig, out / f"error_vs_{_fname(xkey)}.png")


def plot_heatmap(rows: Sequence[Row], grid: Grid, k1: str, k2: str, out: Path) -> Path:
    """Both errors over (k1 rows, k2 columns), mean over every other key (seeds included)."""
    g = dict(grid)
    v1, v2 = list(g[k1]), list(g[k2])
    fig = Figure(figsize=(5.5 * len(ERROR_METRICS), 4.4))
    axes = fig.subplots(1, len(ERROR_METRICS), squeeze=False)
    for ax, (metric, label) in zip(axes[0], ERROR_METRICS, strict=True):
        m = np.full((len(v1), len(v2)), math.nan)
        for i, a in enumerate(v1):
            for j, b in enumerate(v2):
                vals = np.array([_metric(r, metric) for r in _select(rows, {k1: a, k2: b})])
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
    fig.suptitle("Formation error after settling, mean over seeds")
    fig.tight_layout()
    return save_figure(fig, out / f"heatmap_{_fname(k1)}_{_fname(k2)}.png")


def plot_delivery(rows: Sequence[Row], grid: Grid, keys: Sequence[str], out: Path, seed_key: str) -> Path:
    n = max(1, len(keys))
    fig = Figure(figsize=(5.5 * n, 4.2))
    axes = fig.subplots(1, n, squeeze=False)
    for ax, key in zip(axes[0], keys, strict=False):
        _lines(ax, rows, grid, key, "delivery", seed_key)
        ax.set_ylabel("delivery ratio (delivered / (delivered + dropped))")
        ax.set_ylim(0, 1.05)
        legend(ax, fontsize=8)
    if not keys:  # only seeds swept: one bar per run
        ax = axes[0][0]
        ax.bar([str(r["run"]) for r in rows], [_metric(r, "delivery") for r in rows])
        ax.set_ylabel("delivery ratio")
        ax.set_ylim(0, 1.05)
    fig.suptitle(f"Delivery ratio after settling ({_seeds_note(grid, seed_key)})")
    fig.tight_layout()
    return save_figure(fig, out / "delivery_ratio.png")


def plot_aoi_hist(
    rows: Sequence[Row], grid: Grid, aoi: Mapping[str, np.ndarray], out: Path, seed_key: str
) -> Path:
    """Histograms of the followers' age of information per grid point (pooled over seeds)."""
    keys = [k for k, _ in grid if k != seed_key]
    combos = list(itertools.product(*(list(v) for k, v in grid if k != seed_key)))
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
    fig.suptitle("Followers' age of information after settling (pooled over seeds; mean —, p95 - -)")
    fig.tight_layout()
    return save_figure(fig, out / "aoi_hist.png")


def _series(rows: Sequence[Row], grid: Grid, seed_key: str) -> list[tuple[str, list[Row]]]:
    """The runs grouped by the value of the first swept non-seed key (one group if there is none)."""
    keys = [k for k, _ in grid if k != seed_key]
    if not keys:
        return [("all runs", list(rows))]
    return [(f"{short(keys[0])} = {_fmt(v)}", _select(rows, {keys[0]: v})) for v in dict(grid)[keys[0]]]


def plot_error_vs_messages(rows: Sequence[Row], grid: Grid, out: Path, seed_key: str) -> Path:
    """RMS distance error against the messages each vehicle sent per second: one marker per run,
    one colour per value of the first swept key, each grid point's seeds joined by their mean."""
    fig = Figure(figsize=(7.5, 4.8))
    ax = fig.subplots()
    for label, sel in _series(rows, grid, seed_key):
        x = np.array([_metric(r, "msgs_per_s") for r in sel])
        y = np.array([_metric(r, "dist_err_rms") for r in sel])
        ok = np.isfinite(x) & np.isfinite(y) & (x > 0)
        if not ok.any():
            continue
        order = np.argsort(x[ok], kind="stable")
        (line,) = ax.plot(x[ok][order], y[ok][order], marker="o", linestyle="none", alpha=0.7, label=label)
        by_x: dict[float, list[float]] = {}
        for a, b in zip(x[ok], y[ok], strict=True):
            by_x.setdefault(round(float(a), 6), []).append(float(b))
        xs = sorted(by_x)
        ax.plot(xs, [float(np.mean(by_x[v])) for v in xs], color=line.get_color(), linewidth=1, alpha=0.6)
    return _log_log(
        fig, ax, "coordination messages per vehicle and second", "RMS distance error (m)",
        "Formation error against the messages it took (every run)", out / "error_vs_messages.png",
    )  # fmt: skip


def plot_inter_event(rows: Sequence[Row], grid: Grid, out: Path, seed_key: str) -> Path:
    """The leader's inter-event times per run (median, 5th to 95th percentile) against its
    messages per second, one colour per value of the first swept key."""
    fig = Figure(figsize=(7.5, 4.8))
    ax = fig.subplots()
    for label, sel in _series(rows, grid, seed_key):
        x = np.array([_metric(r, "leader_msgs_per_s") for r in sel])
        q = np.array([[_metric(r, f"inter_event_p{p}_s") for p in ("05", "50", "95")] for r in sel]).reshape(
            -1, 3
        )
        ok = np.isfinite(x) & np.isfinite(q).all(axis=1) & (x > 0)
        if not ok.any():
            continue
        yerr = np.vstack([q[ok, 1] - q[ok, 0], q[ok, 2] - q[ok, 1]])
        ax.errorbar(
            x[ok], q[ok, 1], yerr=yerr, marker="o", linestyle="none", capsize=3, alpha=0.8, label=label
        )
    return _log_log(
        fig, ax, "the leader's messages per second", "time between two of its messages (s)",
        "Inter-event times of the leader per run: median, 5th to 95th percentile",
        out / "inter_event_times.png",
    )  # fmt: skip


def _log_log(fig: Figure, ax: Axes, xlabel: str, ylabel: str, title: str, path: Path) -> Path:
    """Log scales on both axes, labels, grid, legend and title; the figure saved to ``path``."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    legend(ax, fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def _varies(rows: Sequence[Row], metric: str) -> bool:
    values = {round(_metric(r, metric), 9) for r in rows}
    return len({v for v in values if math.isfinite(v)}) > 1


def plot_sweep(
    rows: Sequence[Row], grid: Grid, aoi: Mapping[str, np.ndarray], out_dir: Path, seed_key: str = "run.seed"
) -> list[Path]:
    """Every sweep figure (see the module docstring) into ``out_dir``; returns the paths written."""
    return [fn(*args) for fn, args in sweep_figures(rows, grid, aoi, out_dir, seed_key)]


def sweep_figures(
    rows: Sequence[Row], grid: Grid, aoi: Mapping[str, np.ndarray], out_dir: Path, seed_key: str = "run.seed"
) -> list[tuple[Any, tuple[Any, ...]]]:
    """The figures of :func:`plot_sweep` as (function, arguments), for drawing one by one or in
    parallel (``coordinator.plots.workers``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    keys = [k for k, _ in grid if k != seed_key]
    figures: list[tuple[Any, tuple[Any, ...]]] = [
        (plot_error_vs_key, (rows, grid, k, out_dir, seed_key)) for k in keys
    ]
    if len(keys) >= 2:
        figures.append((plot_heatmap, (rows, grid, keys[0], keys[1], out_dir)))
    figures.append((plot_delivery, (rows, grid, keys, out_dir, seed_key)))
    figures.append((plot_aoi_hist, (rows, grid, aoi, out_dir, seed_key)))
    if _varies(rows, "msgs_per_s"):  # the message rate was swept, or set by a trigger or the medium
        figures.append((plot_error_vs_messages, (rows, grid, out_dir, seed_key)))
        figures.append((plot_inter_event, (rows, grid, out_dir, seed_key)))
    return figures
