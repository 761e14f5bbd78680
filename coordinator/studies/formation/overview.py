"""The README's figure of a formation run: the formation in 3-D beside the followers' true
coordination error e_c = s_l − s_f (``figures.overview_figure``; docs/math.md §2.6, §7.2, §9).

``coordination_errors`` gives e_c as metrics.json's ``coordination`` computes it, and
``readme_figure`` draws the figure from a run directory of ``shoal run`` (its scenario and the
saved trajectories of its first variant): ``docs/figures/readme_case2.py`` (``make readme-figure``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from coordinator.scenario.spec import Scenario, load
from coordinator.scenario.vehicles import path_plan
from coordinator.studies.formation.coordination import coordination_samples
from coordinator.studies.formation.figures import overview_figure
from coordinator.studies.formation.geometry import Traj, Vec3, analysis_pairs


def coordination_errors(trajs: Mapping[str, Traj], sc: Scenario) -> dict[str, np.ndarray]:
    """e_c = s_l − s_f per follower at every sample of ``trajs`` (leader first), as metrics.json's
    ``coordination`` uses them (``coordination.coordination_samples``)."""
    rows = min(len(t["t"]) for t in trajs.values())
    iotas = {v.name: v.iota for v in sc.vehicles if v.name in trajs}
    coord = coordination_samples(trajs, iotas, path_plan(sc), sc.run.rate, np.ones(rows, dtype=bool))
    return {f: e.true for f, e in coord.items()}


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
