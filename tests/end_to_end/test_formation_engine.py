"""The formation engine: N = 1 reproduces the single-vehicle run exactly; coordination converges on
the ideal channel; law (B) holds the triangle on a circle where law (A) keeps the steady s̃ that
docs/math.md §7.3 predicts in closed form; same seed, same arrays."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from coordinator.engines.inprocess import run_formation, run_single
from coordinator.scenario.spec import apply_override, from_dict, load, parse_override
from vehicle.fields import FIELDS
from vehicle.paths import Circle, OffsetPath

pytestmark = pytest.mark.slow


def test_engine_with_one_vehicle_reproduces_the_single_vehicle_run(scenarios_dir: Path) -> None:
    sc = load(scenarios_dir / "case1.toml", ["run.duration=8"])
    single = run_single(sc, "fosmo")
    formation = run_formation(sc, "fosmo").vehicles["auv0"]
    for key in FIELDS:
        assert formation.traj[key].tobytes() == single.traj[key].tobytes(), key
    assert formation.tau_abs_max == single.tau_abs_max


@pytest.fixture(scope="module")
def short_case2(scenarios_dir: Path):
    sc = load(scenarios_dir / "case2.toml", ["run.duration=60", "run.observers=['ndo']"])
    return sc, run_formation(sc, "ndo")


def test_coordination_converges_on_the_ideal_channel(short_case2) -> None:
    sc, res = short_case2
    tr = {n: r.traj for n, r in res.vehicles.items()}
    t = tr["leader"]["t"]
    late = t >= 40.0
    for f in ("f1", "f2"):
        assert tr[f]["s_tilde"][0] == 0.0  # both start at s = 0
        assert np.abs(tr[f]["s_tilde"][late]).max() < 0.05  # §13.2: ≤ 0.034 on the S-curve
        assert tr[f]["aoi"][late].max() <= 0.1 + 1e-9  # 10 Hz exchange, one-step delay
    pos = {n: np.column_stack([tr[n][k] for k in ("x", "y", "z")]) for n in tr}
    dist = lambda a, b: np.linalg.norm(pos[a][late] - pos[b][late], axis=1)  # noqa: E731
    assert np.abs(dist("leader", "f1") - 5.0).max() < 0.3
    assert np.abs(dist("leader", "f2") - 5.0).max() < 0.3
    assert np.abs(dist("f1", "f2") - 10.0).max() < 0.4
    # every vehicle hears the two others, 10 messages a second each
    assert all(s["delivered"] == 2 * 600 and s["invalid"] == 0 for s in res.channel.values())


def test_same_scenario_same_arrays(short_case2) -> None:
    sc, res = short_case2
    again = run_formation(sc, "ndo")
    for name, r in res.vehicles.items():
        for key, arr in r.traj.items():
            assert again.vehicles[name].traj[key].tobytes() == arr.tobytes(), (name, key)


def _circle_scenario(scenarios_dir: Path, law: str, k_delta: float, s_f: dict[int, float]):
    """Case 2 vehicles on the 60 m circle for the whole run, followers started at parameters s_f."""
    raw = tomllib.loads((scenarios_dir / "case2.toml").read_text())
    del raw["switch"]
    circle = Circle(radius=60.0, anchor=(0.0, 0.0, 0.0))
    sets = [
        "path={type='circle', radius=60.0, anchor=[0.0, 0.0, 0.0]}",
        "run.duration=40", "run.observers=['ndo']",
        "current=[0.0, 0.0, 0.0]", f"formation.law='{law}'", f"formation.k_delta={k_delta}",
        "vehicles.0.initial_pose=[0.0, 0.0, 0.0, 0.0, 0.0]", "vehicles.0.iota=[[0.0, 0.0, 0.0]]",
    ]  # fmt: skip
    for i, iota in ((1, (-5.0, -5.0, 0.0)), (2, (-5.0, 5.0, 0.0))):
        g = OffsetPath(circle, iota).geometry(s_f[i])
        sets += [
            f"vehicles.{i}.iota=[[{iota[0]}, {iota[1]}, 0.0]]", f"vehicles.{i}.initial_s={s_f[i]}",
            f"vehicles.{i}.initial_pose=[{g.p[0]}, {g.p[1]}, 0.0, 0.0, {g.psi}]",
        ]  # fmt: skip
    for i in range(3):
        sets.append(f"vehicles.{i}.initial_velocity=[2.5, 0.0, 0.0, 0.0, 0.0]")
    for o in sets:
        apply_override(raw, *parse_override(o))
    return from_dict(raw)


@pytest.mark.parametrize("law", ["A", "B"])
def test_law_b_holds_the_triangle_where_law_a_keeps_a_steady_s_tilde(scenarios_dir: Path, law: str) -> None:
    """docs/math.md §7.3: under (A) a follower holds ṡ_f = ṡ_l only with k_Δ tanh(s̃) = U_l,d (ρ_f/ρ_0 − 1).

    With k_Δ = 5 (time constant ρ_0/k_Δ = 12 s instead of 60 s, so the test is short) that is
    s̃ = atanh(0.0432) for the outer follower and atanh(−0.0398) for the inner one. The followers
    start there: (A) stays, (B) converges to s̃ = 0.
    """
    k_delta = 5.0
    steady = {
        1: math.atanh(2.5 * (math.hypot(65, 5) / 60 - 1) / k_delta),
        2: math.atanh(2.5 * (math.hypot(55, 5) / 60 - 1) / k_delta),
    }
    sc = _circle_scenario(scenarios_dir, law, k_delta, {i: -v for i, v in steady.items()})  # s̃ = 0 − s_f
    res = run_formation(sc, "ndo")
    tr = {n: r.traj for n, r in res.vehicles.items()}
    assert tr["f1"]["s_tilde"][0] == pytest.approx(steady[1])
    late = tr["leader"]["t"] >= 30.0
    if law == "A":
        assert tr["f1"]["s_tilde"][late].mean() == pytest.approx(steady[1], abs=0.005)
        assert tr["f2"]["s_tilde"][late].mean() == pytest.approx(steady[2], abs=0.005)
    else:
        assert np.abs(tr["f1"]["s_tilde"][late]).max() < 0.01
        assert np.abs(tr["f2"]["s_tilde"][late]).max() < 0.01


@pytest.mark.timeout(300)
def test_cli_formation_run_with_a_variant(tmp_path: Path) -> None:
    import json
    import subprocess
    import sys

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "coordinator.cli", "run", "case2", "--engine", "inprocess"]
    cmd += ["--set", "run.duration=3", "--compare", "A-tanh", "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert list(metrics["variants"]) == ["B-tanh", "A-tanh"]
    assert metrics["variants"]["B-tanh"]["channel"]["f1"]["delivered"] == 2 * 30
    assert {p.name for p in (out / "trajectories" / "A-tanh").glob("*.npz")} == {
        "leader.npz",
        "f1.npz",
        "f2.npz",
    }
    assert (out / "figures" / "formation_3d.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "figures" / "A-tanh" / "s_tilde.png").is_file()
    assert "B-tanh" in (out / "comparison.md").read_text()


def test_cli_rejects_a_bad_variant_before_running(tmp_path: Path) -> None:
    import subprocess
    import sys

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "coordinator.cli", "run", "case2", "--compare", "C-sigmoid", "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "--compare 'C-sigmoid'" in res.stderr
    assert not out.exists()


def test_a_run_without_a_log_path_keeps_its_log_on_disk_and_leaves_nothing(
    scenarios_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A sweep's in-process run writes its log to a scratch file that the read-back reads on
    demand, so its traced memory grows with the run by well under the log's own growth (an
    in-memory log grows it by about twice that: the buffer and its copy), and the file is gone
    afterwards, whether the run succeeded or failed."""
    import tempfile
    import tracemalloc

    from coordinator.engines.results import RunFailed

    def case2(duration: float, *extra: str) -> Any:
        return load(
            scenarios_dir / "case2.toml", [f"run.duration={duration}", "run.observers=['ndo']", *extra]
        )

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    run_formation(case2(1), "ndo")  # kernels and imports loaded
    logged, peak = {}, {}
    for d in (10, 40):
        run_formation(case2(d), "ndo", log_path=tmp_path / f"run{d}.mcap")
        logged[d] = (tmp_path / f"run{d}.mcap").stat().st_size
        tracemalloc.start()
        try:
            run_formation(case2(d), "ndo")
            peak[d] = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert peak[40] - peak[10] < 0.75 * (logged[40] - logged[10]), (peak, logged)
    with pytest.raises(RunFailed):
        diverge = "vehicles.2.initial_velocity=[1000.0, 0.0, 0.0, 0.0, 0.0]"
        run_formation(
            load(scenarios_dir / "case2.toml", ["run.duration=2", diverge, "run.on_vehicle_loss='abort'"])
        )
    kept = {f"run{d}{ext}" for d in (10, 40) for ext in (".mcap", ".run.json")}
    assert {p.name for p in tmp_path.iterdir()} == kept  # no scratch directory left behind


def test_the_unsealed_in_memory_bus_gives_the_sealed_trajectories_bit_for_bit(
    scenarios_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The in-process engine seals nothing (``channel.auth.UNSEALED``); sealed under a run key, as
    the Zenoh path is, the same run gives the same arrays and events, and only its log differs:
    every message then carries a tag, where unsealed only a coordination message has an attachment
    (the sender's position)."""
    from types import SimpleNamespace

    from channel import auth
    from coordinator.engines import inprocess
    from coordinator.recording.runlog import read_log

    sc = load(scenarios_dir / "case2.toml", ["run.duration=5", "channel.model='acoustic'"])
    for k in ("plain", "sealed"):
        (tmp_path / k).mkdir()
    plain = run_formation(sc, "fosmo", log_path=tmp_path / "plain" / "run.mcap")
    monkeypatch.setattr(inprocess, "auth", SimpleNamespace(UNSEALED=auth.new_key()))
    sealed = run_formation(sc, "fosmo", log_path=tmp_path / "sealed" / "run.mcap")
    for name, r in plain.vehicles.items():
        for key, arr in r.traj.items():
            assert arr.tobytes() == sealed.vehicles[name].traj[key].tobytes(), (name, key)
        assert plain.events[name].tobytes() == sealed.events[name].tobytes()
    assert plain.channel == sealed.channel and plain.errors == sealed.errors == ()
    logs = {k: read_log(tmp_path / k / "run.mcap") for k in ("plain", "sealed")}
    assert len(logs["plain"].counts) == len(logs["sealed"].counts)
    for key in logs["plain"].counts:  # shoal/<run>/...: the two runs have their own ids
        rest = key.split("/", 2)[2]
        atts = {k: log.attachments(f"shoal/{log.run_id}/{rest}") for k, log in logs.items()}
        assert len(atts["plain"]) == len(atts["sealed"]) > 0, key
        assert all(a is not None and len(a) >= auth.HEAD_BYTES for a in atts["sealed"]), key
        if key.endswith("/s"):
            assert [a[auth.HEAD_BYTES :] for a in atts["sealed"]] == atts["plain"], key
        else:
            assert atts["plain"] == [None] * len(atts["plain"]), key
