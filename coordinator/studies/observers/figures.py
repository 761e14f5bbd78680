"""Figures of Case 1 runs, the equivalents of the paper's Figs. 4-8 (docs/math.md §8, §10).

Every function takes trajectories ``{observer name: trajectory}`` (``dict[str, np.ndarray]``, keys
and units in ``coordinator.studies.observers.report``), writes PNG files into a directory and returns the
paths written. The paper's figures were not available (docs/math.md §10);
figure numbers follow the order in which its text describes them, and Fig. 8 (α̂, β̂) is the one
docs/math.md names explicitly.

Figures are ``matplotlib.figure.Figure`` objects saved with ``savefig``, without pyplot: no
backend is chosen (none is needed) and no global state changes. Lines are decimated to at most
``MAX_POINTS`` points.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from coordinator.plots.drawing import (
    G_UNITS,
    colour_map,
    decimate,
    legend,
    running_rms,
    save_figure,
    stride_for,
)
from coordinator.studies.observers.metrics import DISTURBANCE_JUMPS, JUMP_EXCL_S, OBSERVER_T_START_S
from coordinator.studies.statistics import OBSERVER_CHANNELS, in_window

Traj = Mapping[str, np.ndarray]

#: Fixed colours of the paper's three methods; other names take the default cycle.
OBSERVER_COLOURS: Mapping[str, str] = MappingProxyType(
    {"fosmo": "tab:blue", "smo": "tab:orange", "ndo": "tab:green"}
)
#: Start of the zoomed panels, s (after the initial transient, docs/math.md §13.1).
ZOOM_T = 20.0


def _colours(names: Sequence[str]) -> dict[str, str]:
    """Observer colours: fixed for fosmo/smo/ndo."""
    return colour_map(names, OBSERVER_COLOURS)


def _zorder(i: int, n: int) -> float:
    """Draw the first-listed observer (the paper's method) on top of the others."""
    return 3.0 + (n - i)


def _jump_lines(ax: Axes, jumps: Sequence[float], t_max: float) -> None:
    """Dotted vertical lines at the disturbance jumps (docs/math.md §8) within the run."""
    for j in jumps:
        if j <= t_max:
            ax.axvline(j, color="0.6", lw=0.8, ls=":", zorder=0)


def plot_path_3d(trajs: Mapping[str, Traj], out_dir: Path) -> Path:
    """``path_3d.png``: 3-D path of each run against the reference helix (cf. paper Fig. 4).

    NED axes: x north, y east, z down, m; the z axis is inverted so that down is down. A plan view
    (x-y) is drawn beside it. The reference is p_f(s) = (xf, yf, zf) of the run whose s covers the
    most path.
    """
    names = list(trajs)
    col, n = _colours(names), len(names)
    ref = max(trajs.values(), key=lambda tr: float(np.ptp(tr["s"])) if "s" in tr else 0.0)
    fig = Figure(figsize=(13, 6), layout="constrained")
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    k = stride_for(len(ref["t"]))
    xr, yr, zr = decimate(ref["xf"], k), decimate(ref["yf"], k), decimate(ref["zf"], k)
    ax3.plot(xr, yr, zr, "k--", lw=1.2, label="reference p_f(s)", zorder=10)
    ax2.plot(xr, yr, "k--", lw=1.2, label="reference p_f(s)", zorder=10)
    for i, (name, tr) in enumerate(trajs.items()):
        k = stride_for(len(tr["t"]))
        x, y, z = decimate(tr["x"], k), decimate(tr["y"], k), decimate(tr["z"], k)
        ax3.plot(x, y, z, color=col[name], lw=1.0, label=name.upper(), zorder=_zorder(i, n))
        ax2.plot(x, y, color=col[name], lw=1.0, label=name.upper(), zorder=_zorder(i, n))
        ax3.scatter([x[0]], [y[0]], [z[0]], color=col[name], marker="o", s=18)
        ax2.plot(x[0], y[0], "o", color=col[name], ms=4)
    ax3.invert_zaxis()
    ax3.set_xlabel("x (north) [m]")
    ax3.set_ylabel("y (east) [m]")
    ax3.set_zlabel("z (down) [m]")
    ax3.set_title("3-D path (cf. paper Fig. 4)")
    legend(ax3, loc="upper left")
    ax2.set_xlabel("x (north) [m]")
    ax2.set_ylabel("y (east) [m]")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_title("Plan view (o = start)")
    ax2.grid(True, lw=0.3)
    legend(ax2, loc="best")
    return save_figure(fig, out_dir / "path_3d.png")


def plot_position_errors(trajs: Mapping[str, Traj], out_dir: Path, zoom_t: float = ZOOM_T) -> Path:
    """``position_errors.png``: x_e, y_e, z_e vs t, m (cf. paper Fig. 5).

    Left column the whole run, right column t ≥ ``zoom_t`` s so that the small errors are visible.
    """
    names = list(trajs)
    col, n = _colours(names), len(names)
    fig = Figure(figsize=(13, 8.5), layout="constrained")
    axs = fig.subplots(3, 2, sharex="col")
    for row, (key, lab) in enumerate((("xe", "x_e"), ("ye", "y_e"), ("ze", "z_e"))):
        for i, (name, tr) in enumerate(trajs.items()):
            t = np.asarray(tr["t"], float)
            x = np.asarray(tr[key], float)
            k = stride_for(len(t))
            z = _zorder(i, n)
            axs[row, 0].plot(
                decimate(t, k), decimate(x, k), color=col[name], lw=1.0, label=name.upper(), zorder=z
            )
            m = t >= zoom_t
            if m.any():
                kz = stride_for(int(m.sum()))
                axs[row, 1].plot(decimate(t[m], kz), decimate(x[m], kz), color=col[name], lw=1.0, zorder=z)
        for c in (0, 1):
            axs[row, c].set_ylabel(f"{lab} [m]")
            axs[row, c].grid(True, lw=0.3)
    axs[0, 0].set_title("Position errors in the path frame (cf. paper Fig. 5)")
    axs[0, 1].set_title(f"Zoom: t ≥ {zoom_t:g} s")
    axs[2, 0].set_xlabel("t [s]")
    axs[2, 1].set_xlabel("t [s]")
    legend(axs[0, 0], loc="upper right")
    return save_figure(fig, out_dir / "position_errors.png")


def plot_speed(trajs: Mapping[str, Traj], out_dir: Path, zoom_t: float = ZOOM_T) -> Path:
    """``speed.png``: surge u and its reference u_d vs t, m/s (cf. paper Fig. 6); zoom t ≥ zoom_t."""
    names = list(trajs)
    col, n = _colours(names), len(names)
    fig = Figure(figsize=(11, 7), layout="constrained")
    axs = fig.subplots(2, 1)
    first = next(iter(trajs.values()))
    for ax, t_min in ((axs[0], -math.inf), (axs[1], zoom_t)):
        t = np.asarray(first["t"], float)
        m = t >= t_min
        if m.any():
            k = stride_for(int(m.sum()))
            ax.plot(decimate(t[m], k), decimate(first["u_d"][m], k), "k--", lw=1.2, label="u_d", zorder=10)
        for i, (name, tr) in enumerate(trajs.items()):
            t = np.asarray(tr["t"], float)
            m = t >= t_min
            if m.any():
                k = stride_for(int(m.sum()))
                ax.plot(
                    decimate(t[m], k),
                    decimate(tr["u"][m], k),
                    color=col[name],
                    lw=1.0,
                    label=name.upper(),
                    zorder=_zorder(i, n),
                )
        ax.set_ylabel("u [m/s]")
        ax.set_xlabel("t [s]")
        ax.grid(True, lw=0.3)
        ax.ticklabel_format(axis="y", useOffset=False)
    axs[0].set_title("Surge speed (cf. paper Fig. 6)")
    axs[1].set_title(f"Zoom: t ≥ {zoom_t:g} s")
    legend(axs[0], loc="lower right")
    return save_figure(fig, out_dir / "speed.png")


def _error_axis(
    ax: Axes,
    trajs: Mapping[str, Traj],
    c: str,
    col: Mapping[str, str],
    t_min: float,
    jumps: Sequence[float],
    jump_excl: float = JUMP_EXCL_S,
) -> None:
    """Draw G − Ĝ of channel c for t ≥ t_min, linear scale.

    The y-range is set by the samples outside the jump seconds [j, j + jump_excl), where the error
    necessarily equals the jump of G (docs/math.md §13.1); taller jump spikes are clipped and their
    peak is written in the corner.
    """
    lim, peak, t_max = 0.0, 0.0, 0.0
    n = len(trajs)
    for i, (name, tr) in enumerate(trajs.items()):
        t = np.asarray(tr["t"], float)
        m = t >= t_min
        if not m.any():
            continue
        tm = t[m]
        e = np.asarray(tr[f"G_{c}"], float)[m] - np.asarray(tr[f"Gh_{c}"], float)[m]
        k = stride_for(int(m.sum()))
        ax.plot(
            decimate(tm, k), decimate(e, k), color=col[name], lw=0.8, label=name.upper(), zorder=_zorder(i, n)
        )
        keep = np.isfinite(e)
        for j in jumps:
            keep &= ~in_window(tm, j, j + jump_excl)
        if keep.any():
            lim = max(lim, float(np.max(np.abs(e[keep]))))
        if np.isfinite(e).any():
            peak = max(peak, float(np.max(np.abs(e[np.isfinite(e)]))))
        t_max = max(t_max, float(tm[-1]))
    if lim > 0:
        ax.set_ylim(-1.15 * lim, 1.15 * lim)
        if peak > 1.15 * lim:
            ax.text(
                0.01,
                0.02,
                f"jump spikes clipped (peak {peak:.3g})",
                transform=ax.transAxes,
                fontsize="small",
                color="0.3",
            )
    _jump_lines(ax, jumps, t_max)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.grid(True, lw=0.3)
    ax.set_ylabel(f"G_{c} − Ĝ_{c} [{G_UNITS.get(c, '')}]")


def _estimate_axis(ax: Axes, trajs: Mapping[str, Traj], c: str, col: Mapping[str, str], t_min: float) -> None:
    """Draw G of the first run (black) and every run's Ĝ of channel c over the whole run, the
    y-range from the samples at t ≥ t_min, s."""
    names = list(trajs)
    n, tr0 = len(names), trajs[names[0]]
    k = stride_for(len(tr0["t"]))
    ax.plot(
        decimate(tr0["t"], k),
        decimate(tr0[f"G_{c}"], k),
        color="k",
        lw=2.4,
        label=f"G ({names[0].upper()} run)",
    )
    lo, hi = math.inf, -math.inf
    for i, (name, tr) in enumerate(trajs.items()):
        t = np.asarray(tr["t"], float)
        gh = np.asarray(tr[f"Gh_{c}"], float)
        k = stride_for(len(t))
        ax.plot(
            decimate(t, k),
            decimate(gh, k),
            color=col[name],
            lw=0.8,
            label=f"Ĝ {name.upper()}",
            zorder=_zorder(i, n),
        )
        late = t >= t_min
        vals = np.concatenate([gh[late], np.asarray(tr[f"G_{c}"], float)[late]])
        vals = vals[np.isfinite(vals)]
        if vals.size:
            lo, hi = min(lo, float(vals.min())), max(hi, float(vals.max()))
    if math.isfinite(lo) and hi > lo:
        pad = 0.08 * (hi - lo)
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_ylabel(f"G_{c} [{G_UNITS.get(c, '')}]")
    ax.grid(True, lw=0.3)
    ax.set_title(f"channel {c}")


def plot_disturbance_estimates(
    trajs: Mapping[str, Traj],
    out_dir: Path,
    channels: Sequence[str] = OBSERVER_CHANNELS,
    t_err_min: float = OBSERVER_T_START_S,
    jumps: Sequence[float] = DISTURBANCE_JUMPS,
) -> Path:
    """``disturbance_estimates.png``: true G vs each observer's Ĝ, and G − Ĝ (cf. paper Fig. 7).

    Top row: G of the first run (black; G depends slightly on each run's state) and every Ĝ over
    the whole run, y-range from t ≥ ``t_err_min`` s (the start-up transient is clipped). Bottom
    row: each run's G − Ĝ for t ≥ ``t_err_min`` s, y-range from the samples outside the jump
    seconds, with the disturbance jumps (docs/math.md §8) dotted.
    """
    col = _colours(list(trajs))
    nc = len(channels)
    fig = Figure(figsize=(5.2 * nc, 7.5), layout="constrained")
    axs = fig.subplots(2, nc, sharex=True, squeeze=False)
    for j, c in enumerate(channels):
        _estimate_axis(axs[0, j], trajs, c, col, t_err_min)
        _error_axis(axs[1, j], trajs, c, col, t_err_min, jumps)
        axs[1, j].set_xlabel("t [s]")
    legend(axs[0, 0], loc="upper right", fontsize="small")
    legend(axs[1, 0], loc="upper right", fontsize="small")
    fig.suptitle(
        "Lumped term G and estimates Ĝ (cf. paper Fig. 7); bottom: error G − Ĝ; "
        f"y-ranges from t ≥ {t_err_min:g} s"
    )
    return save_figure(fig, out_dir / "disturbance_estimates.png")


def plot_observer_errors(
    trajs: Mapping[str, Traj],
    out_dir: Path,
    channels: Sequence[str] = OBSERVER_CHANNELS,
    t_min: float = OBSERVER_T_START_S,
    jumps: Sequence[float] = DISTURBANCE_JUMPS,
    window_s: float = 1.0,
    filename: str = "observer_errors.png",
) -> Path:
    """Running RMS of the estimation error G − Ĝ per channel, log scale, all observers overlaid.

    One stacked axis per channel, t ≥ ``t_min`` s, centred box window of ``window_s`` s, the
    disturbance jumps (docs/math.md §8) dotted; units m/s² (u, v, w), rad/s² (q, r). On a log scale
    the steady levels (≈ 0.005) and the jump transients (≈ 0.3) are both readable, which is the
    comparison the paper's discussion of Fig. 7 is about.
    """
    col, n = _colours(list(trajs)), len(trajs)
    fig = Figure(figsize=(11, 2.6 * len(channels) + 0.8), layout="constrained")
    axs = fig.subplots(len(channels), 1, sharex=True, squeeze=False)
    t_max = 0.0
    for ax, c in zip(axs[:, 0], channels, strict=True):
        for i, (name, tr) in enumerate(trajs.items()):
            t = np.asarray(tr["t"], float)
            m = t >= t_min
            if not m.any():
                continue
            e = np.asarray(tr[f"G_{c}"], float)[m] - np.asarray(tr[f"Gh_{c}"], float)[m]
            rr = running_rms(t[m], e, window_s)
            k = stride_for(int(m.sum()))
            ax.plot(
                decimate(t[m], k),
                decimate(rr, k),
                color=col[name],
                lw=1.0,
                label=name.upper(),
                zorder=_zorder(i, n),
            )
            t_max = max(t_max, float(t[-1]))
        ax.set_yscale("log")
        _jump_lines(ax, jumps, t_max)
        ax.grid(True, which="both", lw=0.3)
        ax.set_ylabel(f"RMS of G_{c} − Ĝ_{c}\n[{G_UNITS.get(c, '')}]")
    legend(axs[0, 0], loc="upper right")
    axs[0, 0].set_title(f"Estimation error G − Ĝ: running RMS over {window_s:g} s, t ≥ {t_min:g} s")
    axs[-1, 0].set_xlabel("t [s]")
    return save_figure(fig, out_dir / filename)


def plot_adaptive_angles(trajs: Mapping[str, Traj], out_dir: Path) -> Path:
    """``adaptive_angles.png``: α̂ and β̂ vs t, rad (cf. paper Fig. 8; docs/math.md §3.3)."""
    col, n = _colours(list(trajs)), len(trajs)
    fig = Figure(figsize=(11, 6.5), layout="constrained")
    axs = fig.subplots(2, 1, sharex=True)
    for i, (name, tr) in enumerate(trajs.items()):
        k = stride_for(len(tr["t"]))
        for ax, key in zip(axs, ("alpha_hat", "beta_hat"), strict=True):
            ax.plot(
                decimate(tr["t"], k),
                decimate(tr[key], k),
                color=col[name],
                lw=1.0,
                label=name.upper(),
                zorder=_zorder(i, n),
            )
    axs[0].set_ylabel("α̂ [rad]")
    axs[1].set_ylabel("β̂ [rad]")
    axs[1].set_xlabel("t [s]")
    for ax in axs:
        ax.grid(True, lw=0.3)
    axs[0].set_title("Adaptive attack angle α̂ and drift angle β̂ (cf. paper Fig. 8)")
    legend(axs[0], loc="upper right")
    return save_figure(fig, out_dir / "adaptive_angles.png")


def observer_figures(out_dir: Path) -> list[tuple[Any, tuple[Any, ...]]]:
    """The Case 1 figures (equivalents of the paper's Figs. 4-8), all observers overlaid, as
    (function, arguments after the trajectories), for drawing one by one or in parallel
    (``coordinator.plots.workers``).

    Each function takes ``{observer name: trajectory}`` in the order to draw (e.g. fosmo, smo, ndo;
    the first is drawn on top) and writes into ``out_dir`` (created here): ``path_3d.png``,
    ``position_errors.png``, ``speed.png``, ``disturbance_estimates.png``, ``adaptive_angles.png``,
    ``observer_errors.png``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [
        (plot_path_3d, (out_dir,)),
        (plot_position_errors, (out_dir,)),
        (plot_speed, (out_dir,)),
        (plot_disturbance_estimates, (out_dir,)),
        (plot_adaptive_angles, (out_dir,)),
        (plot_observer_errors, (out_dir,)),
    ]
