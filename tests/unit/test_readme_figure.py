"""The README's figure (coordinator.studies.formation.overview, figures.overview_figure) draws
what the analysis computes: on a short Case 2 run across the switch, its error panels' lines are
the true coordination error s_l − s_f of every follower, sample for sample; and the figure
committed for the README is there."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np

from coordinator.engines.inprocess import run_formation
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import Scenario, load
from coordinator.studies.formation.figures import ZOOM_T, overview_figure
from coordinator.studies.formation.geometry import Traj, analysis_pairs
from coordinator.studies.formation.overview import coordination_errors, readme_figure

ROOT = Path(__file__).resolve().parents[2]
SETS = ("run.duration=30.0", "switch.time=25.0")  # past ZOOM_T (20 s) and across the switch


@functools.cache
def _run() -> tuple[Scenario, dict[str, Traj]]:
    sc = load(resolve_scenario_path("case2"), list(SETS))
    res = run_formation(sc, "fosmo", checkpoint_every=0.0)
    return sc, {n: r.traj for n, r in res.vehicles.items()}


def test_the_error_is_the_leaders_s_minus_each_followers() -> None:
    sc, trajs = _run()
    errors = coordination_errors(trajs, sc)
    assert list(errors) == ["f1", "f2"]
    for f, e in errors.items():
        np.testing.assert_array_equal(e, np.asarray(trajs["leader"]["s"]) - np.asarray(trajs[f]["s"]))
        assert np.abs(e).max() > 1e-3  # the run has a transient: the comparison is not of zeros


def test_the_error_panels_draw_every_sample_of_the_computed_error() -> None:
    sc, trajs = _run()
    errors = coordination_errors(trajs, sc)
    iotas = {v.name: v.iota for v in sc.vehicles}
    assert sc.switch is not None
    fig = overview_figure(trajs, errors, analysis_pairs(iotas), sc.switch.time)
    t = np.asarray(trajs["leader"]["t"], float)
    late = t >= ZOOM_T
    assert late.any() and not late.all()
    whole, zoom = fig.axes[1], fig.axes[2]
    for ax, m in ((whole, np.ones_like(late)), (zoom, late)):
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        for f, e in errors.items():
            np.testing.assert_array_equal(lines[f.upper()].get_xdata(), t[m])
            np.testing.assert_array_equal(lines[f.upper()].get_ydata(), e[m])
        desired = next(ln for label, ln in lines.items() if str(label).startswith("desired"))
        assert set(np.asarray(desired.get_ydata(), float)) == {0.0}
    paths = {ln.get_label() for ln in fig.axes[0].get_lines()}
    assert {"leader path", "Leader", "F1", "F2"} <= paths


def test_the_readme_figure_is_made_from_a_run_directory(tmp_path: Path) -> None:
    sc, trajs = _run()
    text = (ROOT / "scenarios" / "case2.toml").read_text(encoding="utf-8")
    text = text.replace("duration = 300.0", "duration = 30.0").replace("time = 150.0", "time = 25.0")
    (tmp_path / "scenario.toml").write_text(text, encoding="utf-8")
    (tmp_path / "runs.json").write_text(json.dumps({"kind": "formation", "runs": {"B-tanh": "run"}}))
    (tmp_path / "trajectories" / "B-tanh").mkdir(parents=True)
    for name, traj in trajs.items():
        np.savez(tmp_path / "trajectories" / "B-tanh" / f"{name}.npz", **traj)  # type: ignore[arg-type]
    out = readme_figure(tmp_path, tmp_path / "fig" / "readme.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size < 300_000


def test_the_readme_shows_the_committed_figure_on_its_first_screen() -> None:
    figure = "docs/figures/readme_case2.png"
    first_screen = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()[:30]
    assert any(f"]({figure})" in line for line in first_screen)
    png = ROOT / figure
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size < 300_000
