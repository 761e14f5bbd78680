"""One figure of a formation run at a glance (the README's): the formation in 3-D beside the
followers' true coordination error (docs/math.md §2.6, §7.2, §9).

Left: the paths and the formation every ``SNAPSHOT_EVERY`` s (``figures.draw_formation_3d``).
Right: e_c = s_l − s_f of every follower against t (``coordination.true_coordination_error``, path
parameter units): the formation vector ι enters the reference path, not s, so the desired
difference is 0 (the black line) and e_c > 0 when a follower is behind its slot's s. Every sample
is drawn, so the lines are the computed errors exactly. Top: the whole run; bottom: t ≥ ``ZOOM_T``
s with the y-range set outside the first ``SWITCH_CLIP_S`` s after the switch.

``readme_figure`` makes it from a run directory of ``shoal run`` (its scenario and the saved
trajectories of its first variant): ``docs/figures/readme_case2.py`` (``make readme-figure``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from coordinator.plots.drawing import legend
from coordinator.scenario.spec import Scenario, load
from coordinator.scenario.vehicles import path_plan
from coordinator.studies.formation.coordination import coordination_samples
from coordinator.studies.formation.figures import (
    SNAPSHOT_EVERY,
    SWITCH_CLIP_S,
    ZOOM_T,
    _clip_outside,
    _colours,
    _label,
    _snapshot_indices,
    _switch_line,
    draw_formation_3d,
)
from coordinator.studies.formation.geometry import Traj, Vec3, analysis_pairs


def coordination_errors(trajs: Mapping[str, Traj], sc: Scenario) -> dict[str, np.ndarray]:
    """e_c = s_l − s_f per follower at every sample of ``trajs`` (leader first), as metrics.json's
    ``coordination`` uses them (``coordination.coordination_samples``)."""
    rows = min(len(t["t"]) for t in trajs.values())
    iotas = {v.name: v.iota for v in sc.vehicles if v.name in trajs}
    coord = coordination_samples(trajs, iotas, path_plan(sc), sc.run.rate, np.ones(rows, dtype=bool))
    return {f: e.true for f, e in coord.items()}


# long: one figure, the 3-D panel and both error panels
def overview_figure(
    trajs: Mapping[str, Traj],
    errors: Mapping[str, np.ndarray],
    pairs: Sequence[tuple[str, str]],
    switch_time: float | None,
    title: str = "",
) -> Figure:
    """The figure of the module docstring: ``trajs`` leader first, ``errors`` e_c per follower at
    the leader's samples (``coordination_errors``), ``pairs`` joined in the snapshots."""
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


def readme_figure(run_dir: Path, out: Path, dpi: int = 80) -> Path:
    """``out`` (PNG) from the run directory ``run_dir`` of a formation run: its ``scenario.toml``
    and ``trajectories/<first variant>/<vehicle>.npz`` (docs/outputs.md)."""
    sc = load(run_dir / "scenario.toml")
    variant = next(iter(json.loads((run_dir / "runs.json").read_text(encoding="utf-8"))["runs"]))
    trajs: dict[str, Traj] = {}
    for v in sc.vehicles:
        with np.load(run_dir / "trajectories" / variant / f"{v.name}.npz") as z:
            trajs[v.name] = {k: z[k] for k in z.files}
    iotas: dict[str, Sequence[Vec3]] = {v.name: v.iota for v in sc.vehicles}
    switch = None if sc.switch is None else sc.switch.time
    title = f"{sc.name}: {len(trajs)} AUVs, {sc.run.duration:g} s, law {variant}"
    fig = overview_figure(
        trajs, coordination_errors(trajs, sc), analysis_pairs(iotas, sc.analysis.pairs), switch, title
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out
