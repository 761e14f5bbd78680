"""Figures of Case 2 formation runs, the equivalents of the paper's Figs. 9-12 (docs/math.md §9, §10).

``plot_formation_runs`` takes one trajectory per vehicle, ``{vehicle name: traj}`` ordered leader first (the
``dict[str, np.ndarray]`` of ``coordinator.engines.inprocess.run_formation``; keys and units in
``coordinator.studies.formation.metrics``), the formation vectors per phase and the switch time, writes
PNG files into a directory and returns the paths written. The paper's figures were not available
(docs/math.md §10); the figure numbers follow the order in which its text describes them.

Figures are ``matplotlib.figure.Figure`` objects saved with ``savefig``, without pyplot: no
backend is chosen (none is needed) and no global state changes. Lines are decimated to at most
``MAX_POINTS`` points; statistics quoted on the figures (clipped peaks) come from every sample.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

from coordinator.plots.drawing import (
    G_UNITS,
    MAX_POINTS,
    colour_map,
    decimate,
    legend,
    running_rms,
    save_figure,
    stride_for,
)
from coordinator.studies.formation.geometry import (
    Traj,
    Vec3,
    analysis_pairs,
    pair_label,
    phase_at,
    target_distances,
)

if TYPE_CHECKING:
    from mpl_toolkits.mplot3d.axes3d import Axes3D

#: Fixed colours of the Case 2 vehicles; other names take the spare cycle.
VEHICLE_COLOURS = {"leader": "tab:blue", "f1": "tab:red", "f2": "tab:green"}
#: Period of the formation snapshots in the path figures, s.
SNAPSHOT_EVERY = 30.0
#: Start of the zoomed panels, s (after the initial transient, docs/math.md §13.2).
ZOOM_T = 20.0
#: Seconds after the switch whose peaks may be clipped in the zoomed panels.
SWITCH_CLIP_S = 2.0
#: Most vehicles (or pairs) drawn as for Case 2: one panel each, legends inside the axes.
MANY = 6
#: Most entries in one column of a legend outside the axes.
LEGEND_ROWS = 16

__all__ = ["MAX_POINTS", "draw_formation_3d", "overview_figure", "plot_formation_runs"]


def _env(t: np.ndarray, x: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Decimate (t, x) to at most ``max_points`` points keeping each chunk's min and max.

    Unlike a plain stride this keeps short peaks (the 10 ms spikes after the switch) visible.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    n = t.size
    if n <= max_points:
        return t, x
    k = math.ceil(2 * n / max_points)
    m = n // k
    if m == 0:
        return t[::k], x[::k]
    xc = x[: m * k].reshape(m, k)
    xs = np.where(np.isfinite(xc), xc, 0.0)
    base = np.arange(m) * k
    idx = np.concatenate([base + np.argmin(xs, axis=1), base + np.argmax(xs, axis=1)])
    tail = np.arange(m * k, n)[:: max(1, k)]
    idx = np.unique(np.concatenate([idx, tail]))
    return t[idx], x[idx]


def _colours(names: Sequence[str]) -> dict[str, str]:
    """Vehicle colours: fixed for leader/f1/f2; beyond the spare cycle, the followers spread over a
    colour map (distinct neighbours in vehicle order)."""
    if len(names) <= MANY:
        return colour_map(names, VEHICLE_COLOURS)
    cmap = colormaps["turbo"]
    out = {names[0]: VEHICLE_COLOURS["leader"]}
    out.update({n: to_hex(cmap(0.05 + 0.9 * k / max(1, len(names) - 2))) for k, n in enumerate(names[1:])})
    return out


def _legend(ax: Axes, entries: int, **kw: Any) -> None:
    """The legend of ``ax``: as asked for a few ``entries``; for more, outside the axes on the right,
    in columns of at most ``LEGEND_ROWS``."""
    if entries <= MANY:
        legend(ax, **kw)
        return
    legend(ax, loc="upper left", bbox_to_anchor=(1.01, 1.0), ncol=math.ceil(entries / LEGEND_ROWS),
           fontsize="x-small", borderaxespad=0.0)  # fmt: skip


def _label(name: str) -> str:
    """Legend name: ``Leader``, ``F1``, ..."""
    return "Leader" if name.lower() == "leader" else name.upper()


def _switch_line(ax: Axes, switch_time: float | None, t_max: float, label: bool = False) -> None:
    """Vertical line at the path/formation switch (docs/math.md §9), if within the run."""
    if switch_time is not None and switch_time <= t_max:
        ax.axvline(switch_time, color="0.35", lw=1.0, ls="--", zorder=1, label="switch" if label else None)


def _snapshot_indices(t: np.ndarray, every: float) -> list[int]:
    """Sample indices at t = 0, every, 2·every, ... within the run, plus the last sample."""
    idx = [int(np.argmin(np.abs(t - tk))) for tk in np.arange(t[0], t[-1] + 1e-9, every)]
    if t[-1] - t[idx[-1]] > 0.2 * every:
        idx.append(len(t) - 1)
    return sorted(set(idx))


def _clip_outside(
    ax: Axes, t: np.ndarray, ys: Sequence[np.ndarray], excl: tuple[float, float] | None, unit: str
) -> None:
    """Set a symmetric-padded y-range from the samples outside ``excl`` = [a, b) s.

    If the excluded samples reach further, say so in the corner of the axis (with the peak).
    """
    if not ys:
        return
    keep = np.ones(t.shape, dtype=bool)
    if excl is not None:
        keep &= ~((t >= excl[0] - 1e-9) & (t < excl[1] - 1e-9))
    vals = np.concatenate([y[keep] for y in ys])
    allv = np.concatenate(ys)
    vals, allv = vals[np.isfinite(vals)], allv[np.isfinite(allv)]
    if vals.size == 0:
        return
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1e-3) * 0.1
    ax.set_ylim(lo - pad, hi + pad)
    if allv.size and (allv.min() < lo - pad or allv.max() > hi + pad):
        peak = float(allv[np.argmax(np.abs(allv))])
        ax.text(
            0.01,
            0.03,
            f"switch peak clipped ({peak:.3g} {unit})",
            transform=ax.transAxes,
            fontsize="small",
            color="0.3",
        )


def _path_heading(tr: Traj) -> np.ndarray:
    """Horizontal heading of the reference path (xf, yf) at each sample, rad (docs/math.md §2.1)."""
    xf, yf = np.asarray(tr["xf"], float), np.asarray(tr["yf"], float)
    if xf.size < 2:
        return np.zeros_like(xf)
    return np.asarray(np.arctan2(np.gradient(yf), np.gradient(xf)))


# ----------------------------------------------------------------------------------------------
# Fig. 9: the formation in space


def draw_formation_3d(
    ax3: Axes3D, trajs: Mapping[str, Traj], pairs: Sequence[tuple[str, str]], snaps: Sequence[int]
) -> None:
    """Into the 3-D axes ``ax3``: the leader's reference path (dashed), every vehicle's path and, at
    the samples ``snaps``, each vehicle marked and the analysed ``pairs`` joined by grey lines (NED,
    m; the z axis inverted so that down is down)."""
    names = list(trajs)
    col = _colours(names)
    lead = trajs[names[0]]
    k = stride_for(len(lead["t"]))
    ax3.plot(decimate(lead["xf"], k), decimate(lead["yf"], k), decimate(lead["zf"], k), "k--", lw=0.8,
             label="leader path")  # fmt: skip
    for name, tr in trajs.items():
        k = stride_for(len(tr["t"]))
        ax3.plot(decimate(tr["x"], k), decimate(tr["y"], k), decimate(tr["z"], k), color=col[name], lw=1.0,
                 label=_label(name))  # fmt: skip
    for i in snaps:
        at = {n: (float(tr["x"][i]), float(tr["y"][i]), float(tr["z"][i])) for n, tr in trajs.items()}
        for a, b in ((at[p], at[q]) for p, q in pairs):
            ax3.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], color="0.3", lw=0.8)
        for name, p in at.items():
            ax3.scatter([p[0]], [p[1]], [p[2]], color=col[name], s=14, depthshade=False)
    ax3.invert_zaxis()
    ax3.set_xlabel("x (north) [m]")
    ax3.set_ylabel("y (east) [m]")
    ax3.set_zlabel("z (down) [m]")


def plot_formation_3d(
    trajs: Mapping[str, Traj],
    pairs: Sequence[tuple[str, str]],
    switch_time: float | None,
    out_dir: Path,
    every: float = SNAPSHOT_EVERY,
) -> Path:
    """``formation_3d.png``: 3-D paths and plan view with formation snapshots (cf. paper Fig. 9).

    NED axes: x north, y east, z down, m (``draw_formation_3d``). Every ``every`` s each vehicle is
    marked and the vehicles are joined by grey lines, so the line-abreast and the triangle
    formations show (the analysed ``pairs`` only, O(N) lines); the times are written next to the
    leader (inside the circle after ``switch_time``). The leader's reference path is dashed.
    """
    names = list(trajs)
    col = _colours(names)
    lead = trajs[names[0]]
    t = np.asarray(lead["t"], float)
    snaps = _snapshot_indices(t, every)
    fig = Figure(figsize=(13, 12), layout="constrained")
    gs = fig.add_gridspec(2, 1, height_ratios=(1.35, 1.0))
    ax3 = fig.add_subplot(gs[0], projection="3d")
    ax2 = fig.add_subplot(gs[1])
    draw_formation_3d(ax3, trajs, pairs, snaps)
    k = stride_for(len(t))
    ax2.plot(decimate(lead["xf"], k), decimate(lead["yf"], k), "k--", lw=0.8, label="leader path")
    for name, tr in trajs.items():
        k = stride_for(len(tr["t"]))
        ax2.plot(decimate(tr["x"], k), decimate(tr["y"], k), color=col[name], lw=1.0, label=_label(name))
    for i in snaps:
        pts = [(float(tr["x"][i]), float(tr["y"][i])) for tr in trajs.values()]
        at = dict(zip(names, pts, strict=True))
        for a, b in ((at[p], at[q]) for p, q in pairs):
            ax2.plot([a[0], b[0]], [a[1], b[1]], color="0.3", lw=0.8)
        for name, p in zip(names, pts, strict=True):
            ax2.plot(p[0], p[1], "o", color=col[name], ms=4)
        late = switch_time is not None and t[i] > switch_time
        ax2.annotate(
            f"{t[i]:.0f} s",
            pts[0],
            textcoords="offset points",
            xytext=(-30, -14) if late else (6, 6),
            fontsize="small",
            color="0.25",
        )
    ax3.set_title(f"3-D paths, formation every {every:g} s (cf. paper Fig. 9)")
    _legend(ax3, len(names) + 1, loc="upper left")
    ax2.set_xlabel("x (north) [m]")
    ax2.set_ylabel("y (east) [m]")
    ax2.set_aspect("equal", adjustable="box")
    ax2.set_title(f"Plan view; grey: vehicles joined every {every:g} s")
    ax2.grid(True, lw=0.3)
    if len(names) <= MANY:
        legend(ax2, loc="upper center", ncol=len(names) + 1)
    return save_figure(fig, out_dir / "formation_3d.png")


# long: one figure; the frame change and the panels share the snapshot loop
def plot_formation_snapshots(
    trajs: Mapping[str, Traj],
    iotas: Mapping[str, Sequence[Vec3]],
    pairs: Sequence[tuple[str, str]],
    switch_time: float | None,
    out_dir: Path,
    every: float = SNAPSHOT_EVERY,
) -> Path:
    """``formation_xy.png``: the formation seen from above in the leader's path frame.

    One panel per snapshot (every ``every`` s). Origin: the leader's reference point p_f(s_l);
    axes: starboard (right) and forward along the path (up), m, horizontal only. Filled dots joined
    by grey lines are the vehicles, hollow squares joined by a dotted line the target shape ι of
    the phase (docs/math.md §9), so a follower's offset from its square is its formation error.
    """
    names = list(trajs)
    col = _colours(names)
    lead = trajs[names[0]]
    t = np.asarray(lead["t"], float)
    snaps = _snapshot_indices(t, every)
    psi = _path_heading(lead)
    ncol = min(6, len(snaps))
    nrow = math.ceil(len(snaps) / ncol)
    fig = Figure(figsize=(2.6 * ncol + 0.6, 2.9 * nrow + 0.8), layout="constrained")
    axs = fig.subplots(nrow, ncol, squeeze=False)
    phase = phase_at(t, switch_time)
    rel: dict[int, dict[str, tuple[float, float]]] = {}
    lim = 6.0
    for i in snaps:
        c, s = math.cos(psi[i]), math.sin(psi[i])
        x0, y0 = float(lead["xf"][i]), float(lead["yf"][i])
        rel[i] = {}
        for name, tr in trajs.items():
            dx, dy = float(tr["x"][i]) - x0, float(tr["y"][i]) - y0
            fwd, stb = c * dx + s * dy, -s * dx + c * dy
            rel[i][name] = (stb, fwd)
            lim = max(lim, abs(stb) + 1.5, abs(fwd) + 1.5)
    lim = min(lim, 60.0)
    for j, ax in enumerate(axs.flat):
        if j >= len(snaps):
            ax.set_axis_off()
            continue
        i = snaps[j]
        ph = int(phase[i])
        tgt = [
            (float(iotas[n][ph][1]), float(iotas[n][ph][0]))
            for n in names
            if n in iotas and ph < len(iotas[n])
        ]
        if MANY >= len(tgt) == len(names):
            loop = [*tgt, tgt[0]] if len(tgt) > 2 else tgt
            ax.plot([p[0] for p in loop], [p[1] for p in loop], ":", color="0.5", lw=1.0)
        for n, p in zip(names, tgt, strict=False):
            ax.plot(p[0], p[1], "s", mfc="none", mec=col[n], ms=7)
        for na, nb in pairs:
            ax.plot([rel[i][na][0], rel[i][nb][0]], [rel[i][na][1], rel[i][nb][1]], color="0.3", lw=0.8)
        for n in names:
            stb, fwd = rel[i][n]
            ax.plot(stb, fwd, "o", color=col[n], ms=6, label=_label(n), zorder=3)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.grid(True, lw=0.3)
        ax.set_title(f"t = {t[i]:.0f} s (phase {ph})", fontsize="medium")
        if j % ncol == 0:
            ax.set_ylabel("forward [m]")
        if j >= (nrow - 1) * ncol or j + ncol >= len(snaps):
            ax.set_xlabel("starboard [m]")
    if len(names) <= MANY:
        legend(axs.flat[0], loc="lower left", fontsize="x-small")
    else:
        _legend(axs.flat[ncol - 1], len(names))
    fig.suptitle(
        "Formation in the leader's path frame (origin: leader's reference point); "
        "dots: vehicles, squares: target ι of the phase"
    )
    return save_figure(fig, out_dir / "formation_xy.png")


# ----------------------------------------------------------------------------------------------
# Figs. 10-12 and the coordination signals


def plot_position_errors(
    trajs: Mapping[str, Traj], switch_time: float | None, out_dir: Path, zoom_t: float = ZOOM_T
) -> Path:
    """``position_errors.png``: x_e, y_e, z_e vs t per vehicle, m (cf. paper Fig. 10).

    Left column the whole run; right column t ≥ ``zoom_t`` s with the y-range set outside the
    first ``SWITCH_CLIP_S`` s after the switch (the formation-vector step puts a spike into the
    followers' x_e there; its peak is written in the corner).
    """
    names = list(trajs)
    col = _colours(names)
    fig = Figure(figsize=(13, 8.5), layout="constrained")
    axs = fig.subplots(3, 2, sharex="col")
    excl = None if switch_time is None else (switch_time, switch_time + SWITCH_CLIP_S)
    t_max = max(float(np.asarray(tr["t"])[-1]) for tr in trajs.values())
    for row, (key, lab) in enumerate((("xe", "x_e"), ("ye", "y_e"), ("ze", "z_e"))):
        zoom_t_arr: np.ndarray | None = None
        zoom_y: list[np.ndarray] = []
        for name, tr in trajs.items():
            t = np.asarray(tr["t"], float)
            x = np.asarray(tr[key], float)
            axs[row, 0].plot(*_env(t, x), color=col[name], lw=1.0, label=_label(name))
            m = t >= zoom_t
            if m.any():
                axs[row, 1].plot(*_env(t[m], x[m]), color=col[name], lw=1.0)
                zoom_t_arr = t[m]
                zoom_y.append(x[m])
        if zoom_t_arr is not None:
            _clip_outside(axs[row, 1], zoom_t_arr, zoom_y, excl, "m")
        for c in (0, 1):
            _switch_line(axs[row, c], switch_time, t_max, label=(row == 0 and c == 0))
            axs[row, c].set_ylabel(f"{lab} [m]")
            axs[row, c].grid(True, lw=0.3)
    axs[0, 0].set_title("Position errors in each vehicle's path frame (cf. paper Fig. 10)")
    axs[0, 1].set_title(f"Zoom: t ≥ {zoom_t:g} s")
    axs[2, 0].set_xlabel("t [s]")
    axs[2, 1].set_xlabel("t [s]")
    _legend(axs[0, 1] if len(names) > MANY else axs[0, 0], len(names), loc="upper right")
    return save_figure(fig, out_dir / "position_errors.png")


def plot_speeds(
    trajs: Mapping[str, Traj], switch_time: float | None, out_dir: Path, zoom_t: float = ZOOM_T
) -> Path:
    """``speeds.png``: surge u (solid) and its reference u_d (dashed) per vehicle, m/s (cf. Fig. 11).

    Top: the whole run; bottom: t ≥ ``zoom_t`` s, where the followers' speeds swing about the
    leader's on the S-bends and settle ordered by radius on the circle (docs/math.md §10, §13.2).
    """
    names = list(trajs)
    col = _colours(names)
    fig = Figure(figsize=(12, 7.5), layout="constrained")
    axs = fig.subplots(2, 1)
    t_max = max(float(np.asarray(tr["t"])[-1]) for tr in trajs.values())
    for ax, t_min in ((axs[0], -math.inf), (axs[1], zoom_t)):
        for name, tr in trajs.items():
            t = np.asarray(tr["t"], float)
            m = t >= t_min
            if not m.any():
                continue
            ax.plot(*_env(t[m], tr["u"][m]), color=col[name], lw=1.0, label=f"u {_label(name)}")
            ax.plot(
                *_env(t[m], tr["u_d"][m]),
                color=col[name],
                lw=0.9,
                ls="--",
                alpha=0.8,
                label=f"u_d {_label(name)}" if len(names) <= MANY else None,
            )
        _switch_line(ax, switch_time, t_max)
        ax.set_ylabel("u [m/s]")
        ax.set_xlabel("t [s]")
        ax.grid(True, lw=0.3)
        ax.ticklabel_format(axis="y", useOffset=False)
    axs[0].set_title("Surge speed u (solid) and reference u_d (dashed) (cf. paper Fig. 11)")
    axs[1].set_title(f"Zoom: t ≥ {zoom_t:g} s")
    if len(names) <= MANY:
        legend(axs[0], loc="lower right", ncol=len(names), fontsize="small")
    else:
        _legend(axs[0], len(names))
    return save_figure(fig, out_dir / "speeds.png")


def _estimate_panel(
    ax: Axes, t: np.ndarray, g: np.ndarray, gh: np.ndarray, late: np.ndarray, colour: str,
    switch_time: float | None, t_max: float,
) -> None:  # fmt: skip
    """G (black) and Ĝ (``colour``) of one vehicle and channel, y-range from the ``late`` samples."""
    ax.plot(*_env(t, g), color="k", lw=1.6, label="G")
    ax.plot(*_env(t, gh), color=colour, lw=0.7, label="Ĝ")
    vals = np.concatenate([g[late], gh[late]])
    vals = vals[np.isfinite(vals)]
    if vals.size and vals.max() > vals.min():
        pad = 0.08 * float(vals.max() - vals.min())
        ax.set_ylim(float(vals.min()) - pad, float(vals.max()) + pad)
    _switch_line(ax, switch_time, t_max)
    ax.grid(True, lw=0.3)


def _worst_estimate(trajs: Mapping[str, Traj], channels: Sequence[str], t_min: float) -> str:
    """The follower with the largest RMS of G − Ĝ over t ≥ ``t_min`` s in some channel."""

    def worst(tr: Traj) -> float:
        late = np.asarray(tr["t"], float) >= t_min
        errs = [
            np.asarray(tr[f"G_{c}"], float)[late] - np.asarray(tr[f"Gh_{c}"], float)[late] for c in channels
        ]
        return max((float(np.sqrt(np.nanmean(np.square(e)))) for e in errs if e.size), default=0.0)

    return max(list(trajs)[1:], key=lambda n: worst(trajs[n]))


# long: one figure; the estimate rows and the RMS row share the loop over channels
def plot_disturbance_estimates(
    trajs: Mapping[str, Traj],
    switch_time: float | None,
    out_dir: Path,
    channels: Sequence[str] = ("u", "q", "r"),
    t_err_min: float = 5.0,
    rms_window_s: float = 1.0,
) -> Path:
    """``disturbance_estimates.png``: G vs Ĝ per vehicle and channel, and G − Ĝ (cf. paper Fig. 12).

    One row per vehicle: its true lumped term G (black) and its FOSMO estimate Ĝ (colour), whole
    run, y-range from t ≥ ``t_err_min`` s. Bottom row: running RMS over ``rms_window_s`` s of
    G − Ĝ of every vehicle for t ≥ ``t_err_min`` s, log scale, so that the steady level (≈ 0.003)
    and the brief loss at the switch (docs/math.md §10) are both readable; the largest single sample
    is quoted. Units m/s² (u), rad/s² (q, r).
    """
    names = list(trajs)
    col = _colours(names)
    shown = names if len(names) <= MANY else [names[0], _worst_estimate(trajs, channels, t_err_min)]
    nc, nr = len(channels), len(shown) + 1
    fig = Figure(figsize=(5.2 * nc, 2.3 * nr + 0.8), layout="constrained")
    axs = fig.subplots(nr, nc, sharex=True, squeeze=False)
    t_max = max(float(np.asarray(tr["t"])[-1]) for tr in trajs.values())
    for j, c in enumerate(channels):
        peak: tuple[float, float, str] = (0.0, 0.0, "")  # (t, G − Ĝ, vehicle) of the largest sample
        for name, tr in trajs.items():
            t = np.asarray(tr["t"], float)
            g, gh = np.asarray(tr[f"G_{c}"], float), np.asarray(tr[f"Gh_{c}"], float)
            late = t >= t_err_min
            if name in shown:
                _estimate_panel(axs[shown.index(name), j], t, g, gh, late, col[name], switch_time, t_max)
                axs[shown.index(name), j].set_ylabel(f"{_label(name)}: G_{c} [{G_UNITS.get(c, '')}]")
                if name == shown[0]:
                    axs[0, j].set_title(f"channel {c}")
                    legend(axs[0, j], loc="upper right", fontsize="small", ncol=2)
            if late.any():
                e = g[late] - gh[late]
                tl = t[late]
                axs[-1, j].plot(
                    *_env(tl, running_rms(tl, e, rms_window_s)), color=col[name], lw=1.0, label=_label(name)
                )
                fin = np.isfinite(e)
                if fin.any():
                    i_pk = int(np.argmax(np.where(fin, np.abs(e), -1.0)))
                    if abs(e[i_pk]) > abs(peak[1]):
                        peak = (float(tl[i_pk]), float(e[i_pk]), name)
        ax = axs[-1, j]
        ax.set_yscale("log")
        if peak[2]:
            ax.text(
                0.01,
                0.03,
                f"largest |G − Ĝ| sample: {abs(peak[1]):.3g} {G_UNITS.get(c, '')} ({_label(peak[2])}, "
                f"t = {peak[0]:.2f} s)",
                transform=ax.transAxes,
                fontsize="small",
                color="0.3",
            )
        _switch_line(ax, switch_time, t_max)
        ax.grid(True, which="both", lw=0.3)
        ax.set_ylabel(f"RMS of G_{c} − Ĝ_{c}\n[{G_UNITS.get(c, '')}]")
        ax.set_xlabel("t [s]")
    if len(names) <= MANY:
        legend(axs[-1, 0], loc="upper right", fontsize="small", ncol=len(names))
    else:
        _legend(axs[-1, -1], len(names))
    who = "per vehicle" if len(names) <= MANY else "of the leader and of the follower estimated worst"
    fig.suptitle(
        f"Lumped term G (black) and FOSMO estimate Ĝ {who} (cf. paper Fig. 12); bottom: running RMS "
        f"of G − Ĝ over {rms_window_s:g} s, t ≥ {t_err_min:g} s, every vehicle"
    )
    return save_figure(fig, out_dir / "disturbance_estimates.png")


def plot_s_tilde(
    trajs: Mapping[str, Traj], switch_time: float | None, out_dir: Path, zoom_t: float = ZOOM_T
) -> Path:
    """``s_tilde.png``: coordination error s̃ = ŝ_l − s_f per follower, rad (docs/math.md §7.2).

    Top: the whole run; bottom: t ≥ ``zoom_t`` s, y-range set outside the first ``SWITCH_CLIP_S``
    s after the switch.
    """
    names = list(trajs)
    col = _colours(names)
    fig = Figure(figsize=(12, 7), layout="constrained")
    axs = fig.subplots(2, 1)
    t_max = max(float(np.asarray(tr["t"])[-1]) for tr in trajs.values())
    excl = None if switch_time is None else (switch_time, switch_time + SWITCH_CLIP_S)
    for ax, t_min in ((axs[0], -math.inf), (axs[1], zoom_t)):
        tz: np.ndarray | None = None
        ys: list[np.ndarray] = []
        for name in names[1:]:
            tr = trajs[name]
            t = np.asarray(tr["t"], float)
            m = t >= t_min
            if not m.any():
                continue
            st = np.asarray(tr["s_tilde"], float)[m]
            ax.plot(*_env(t[m], st), color=col[name], lw=1.0, label=_label(name))
            tz = t[m]
            ys.append(st)
        if t_min > -math.inf and tz is not None:
            _clip_outside(ax, tz, ys, excl, "rad")
        ax.axhline(0.0, color="k", lw=0.5)
        _switch_line(ax, switch_time, t_max)
        ax.set_ylabel("s̃ = ŝ_l − s_f [rad]")
        ax.set_xlabel("t [s]")
        ax.grid(True, lw=0.3)
    axs[0].set_title("Coordination error s̃ of the followers (docs/math.md §7.2)")
    axs[1].set_title(f"Zoom: t ≥ {zoom_t:g} s")
    if len(names) > 1:
        _legend(axs[0], len(names) - 1, loc="upper right")
    return save_figure(fig, out_dir / "s_tilde.png")


def plot_distances(
    trajs: Mapping[str, Traj],
    iotas: Mapping[str, Sequence[Vec3]],
    pairs: Sequence[tuple[str, str]],
    switch_time: float | None,
    out_dir: Path,
) -> Path:
    """``distances.png``: distance of every analysed pair vs t and its target |ι_i − ι_j|, m.

    Up to ``MANY`` pairs one axis each; the target (black, dashed) steps at the switch (docs/math.md
    §9: 5/5/10 m line abreast, 7.07/7.07/10 m triangle). More pairs: the distance error
    (distance − target) in one panel per role, leader–follower and follower–follower.
    """
    if len(pairs) > MANY:
        return _plot_distance_errors(trajs, iotas, pairs, switch_time, out_dir)
    names = list(trajs)
    t = np.asarray(trajs[names[0]]["t"], float)
    n_phases = 1 if switch_time is None else 2
    targets = [target_distances(iotas, p, pairs=pairs) for p in range(n_phases)]
    phase = phase_at(t, switch_time)
    spare = ["tab:purple", "tab:brown", "tab:olive", "tab:cyan", "tab:pink", "tab:gray"]
    fig = Figure(figsize=(12, 2.4 * len(pairs) + 0.8), layout="constrained")
    axs = fig.subplots(len(pairs), 1, sharex=True, squeeze=False)
    for j, ((a, b), ax) in enumerate(zip(pairs, axs[:, 0], strict=True)):
        pa = np.stack([np.asarray(trajs[a][c], float) for c in ("x", "y", "z")])
        pb = np.stack([np.asarray(trajs[b][c], float) for c in ("x", "y", "z")])
        d = np.linalg.norm(pa - pb, axis=0)
        p = pair_label(a, b)
        tgt = np.array([tg[p] for tg in targets])[phase]
        ax.plot(*_env(t, d), color=spare[j % len(spare)], lw=1.1, label="distance")
        ax.plot(*_env(t, tgt), "k--", lw=1.0, label="target |ι_i − ι_j|")
        _switch_line(ax, switch_time, float(t[-1]), label=(j == 0))
        ax.set_ylabel(f"{_label(a)}–{_label(b)} [m]")
        ax.grid(True, lw=0.3)
    legend(axs[0, 0], loc="upper right", ncol=3)
    axs[0, 0].set_title("Inter-vehicle distances and their targets")
    axs[-1, 0].set_xlabel("t [s]")
    return save_figure(fig, out_dir / "distances.png")


def _plot_distance_errors(
    trajs: Mapping[str, Traj],
    iotas: Mapping[str, Sequence[Vec3]],
    pairs: Sequence[tuple[str, str]],
    switch_time: float | None,
    out_dir: Path,
) -> Path:
    """``distances.png`` of many pairs: distance − target per pair, m, one panel per role."""
    leader = next(iter(trajs))
    t = np.asarray(trajs[leader]["t"], float)
    targets = [target_distances(iotas, p, pairs=pairs) for p in range(1 if switch_time is None else 2)]
    phase = phase_at(t, switch_time)
    roles = [("leader–follower", [p for p in pairs if p[0] == leader]),
             ("follower–follower (formation neighbours)", [p for p in pairs if p[0] != leader])]  # fmt: skip
    roles = [(r, ps) for r, ps in roles if ps]
    fig = Figure(figsize=(14, 4.2 * len(roles) + 0.8), layout="constrained")
    axs = fig.subplots(len(roles), 1, sharex=True, squeeze=False)
    for (role, ps), ax in zip(roles, axs[:, 0], strict=True):
        cmap = colormaps["turbo"]
        for k, (a, b) in enumerate(ps):
            d = np.linalg.norm(np.stack([np.asarray(trajs[a][c], float) - np.asarray(trajs[b][c], float)
                                         for c in ("x", "y", "z")]), axis=0)  # fmt: skip
            tgt = np.array([tg[pair_label(a, b)] for tg in targets])[phase]
            colour = to_hex(cmap(0.05 + 0.9 * k / max(1, len(ps) - 1)))
            ax.plot(*_env(t, d - tgt), color=colour, lw=0.9, label=f"{_label(a)}–{_label(b)}")
        ax.axhline(0.0, color="k", lw=0.6)
        _switch_line(ax, switch_time, float(t[-1]))
        ax.set_ylabel("distance − target [m]")
        ax.set_title(f"{role} pairs ({len(ps)})")
        ax.grid(True, lw=0.3)
        _legend(ax, len(ps))
    axs[0, 0].figure.suptitle("Inter-vehicle distance errors against the targets |ι_i − ι_j|")
    axs[-1, 0].set_xlabel("t [s]")
    return save_figure(fig, out_dir / "distances.png")


# long: one figure, the 3-D panel and both error panels
def overview_figure(
    trajs: Mapping[str, Traj],
    errors: Mapping[str, np.ndarray],
    pairs: Sequence[tuple[str, str]],
    switch_time: float | None,
    title: str = "",
) -> Figure:
    """The README's figure (``coordinator.studies.formation.overview``), returned, not saved.

    Left: the paths and the formation every ``SNAPSHOT_EVERY`` s (``draw_formation_3d``; ``trajs``
    leader first, the analysed ``pairs`` joined). Right: ``errors``, the true coordination error
    e_c = s_l − s_f of every follower at the leader's samples (path-parameter units,
    ``coordination.true_coordination_error``): the formation vector ι enters the reference path,
    not s, so the desired difference is 0 (black) and e_c > 0 when a follower is behind. Every
    sample is drawn, so the lines are the computed errors exactly. Top: the whole run; bottom:
    t ≥ ``ZOOM_T`` s, y-range set outside the first ``SWITCH_CLIP_S`` s after ``switch_time``.
    """
    names = list(trajs)
    col = _colours(names)
    t = np.asarray(trajs[names[0]]["t"], float)
    fig = Figure(figsize=(11.0, 4.8), layout="constrained")
    gs = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.15))
    ax3 = fig.add_subplot(gs[:, 0], projection="3d")
    draw_formation_3d(ax3, trajs, pairs, _snapshot_indices(t, SNAPSHOT_EVERY))
    ax3.set_title(f"Paths, formation every {SNAPSHOT_EVERY:g} s", fontsize="medium")
    legend(ax3, loc="upper left", fontsize="small")
    excl = None if switch_time is None else (switch_time, switch_time + SWITCH_CLIP_S)
    axs = [fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, 1])]
    for ax, t_min in zip(axs, (-math.inf, ZOOM_T), strict=True):
        m = t >= t_min
        ax.axhline(0.0, color="k", lw=0.8, label="desired: 0")
        for name, e in errors.items():
            ax.plot(t[m], np.asarray(e, float)[m], color=col[name], lw=1.0, label=_label(name))
        if t_min > -math.inf and m.any():
            _clip_outside(ax, t[m], [np.asarray(e, float)[m] for e in errors.values()], excl, "")
        _switch_line(ax, switch_time, float(t[-1]))
        ax.set_ylabel("s_l − s_f")
        ax.grid(True, lw=0.3)
    axs[0].set_title("True coordination error of the followers", fontsize="medium")
    axs[1].set_title(f"t ≥ {ZOOM_T:g} s", fontsize="small")
    axs[1].set_xlabel("t [s]")
    legend(axs[0], loc="upper right", fontsize="small", ncol=len(errors) + 1)
    if title:
        fig.suptitle(title)
    return fig


def plot_formation_runs(
    trajs: dict[str, dict[str, np.ndarray]],
    iotas: Mapping[str, Sequence[Vec3]],
    switch_time: float | None,
    out_dir: Path,
) -> list[Path]:
    """Write the Case 2 figures (equivalents of the paper's Figs. 9-12, plus s̃ and distances).

    Parameters
    ----------
    trajs : dict
        ``{vehicle name: trajectory}``, leader first (``FormationResult.vehicles[name].traj``).
    iotas : dict
        ``{vehicle name: (ι phase 0, ι phase 1, ...)}``, m, path frame (``VehicleSpec.iota``).
    switch_time : float or None
        Path/formation switch time, s (150 in Case 2), marked on every time plot.
    out_dir : Path
        Directory for the PNGs; created if missing.

    Returns
    -------
    list of Path
        ``formation_3d.png``, ``formation_xy.png``, ``position_errors.png``, ``speeds.png``,
        ``disturbance_estimates.png``, ``s_tilde.png``, ``distances.png``.
    """
    if not trajs:
        raise ValueError("plot_formation_runs: no trajectories")
    pairs = analysis_pairs({n: iotas[n] for n in trajs})
    return [fn(trajs, *args) for fn, args in formation_figures(iotas, pairs, switch_time, out_dir)]


def formation_figures(
    iotas: Mapping[str, Sequence[Vec3]],
    pairs: Sequence[tuple[str, str]],
    switch_time: float | None,
    out_dir: Path,
) -> list[tuple[Any, tuple[Any, ...]]]:
    """The figures of :func:`plot_formation_runs` as (function, arguments after the trajectories), the
    longest to draw first (1.5, 1.2, 0.7, 0.6 s, then about 0.3 s each for Case 2), so that
    workers drawing them in parallel finish together (``coordinator.plots.workers``)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [
        (plot_disturbance_estimates, (switch_time, out_dir)),
        (plot_formation_snapshots, (iotas, pairs, switch_time, out_dir)),
        (plot_formation_3d, (pairs, switch_time, out_dir)),
        (plot_position_errors, (switch_time, out_dir)),
        (plot_s_tilde, (switch_time, out_dir)),
        (plot_speeds, (switch_time, out_dir)),
        (plot_distances, (iotas, pairs, switch_time, out_dir)),
    ]
