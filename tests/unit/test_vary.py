"""docs/design.md §9.1: ``[vary]`` and ``run.replication``, and a sweep's ``replications``.

Without ``[vary]`` a scenario is read exactly as written; replication k's draws are the same at
every grid point (common random numbers) and differ between replications; they follow the stated
distributions; the rewritten disturbance is a·τ(t + φ) to the bit; the drawn scenario's resolved
TOML reads back to itself; bad keys are one-line errors.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from coordinator.errors import ScenarioError
from coordinator.scenario.provenance import with_provenance
from coordinator.scenario.spec import from_dict, load, to_toml
from coordinator.scenario.vary import VarySpec, drawn, shifted
from coordinator.sweep.grid import columns, points
from coordinator.sweep.spec import SweepError, parse_sweep, sweep_toml, with_replications
from vehicle.model import Disturbance, DisturbancePhase

ROOT = Path(__file__).resolve().parents[2]
VARY = [
    "vary.pose_sd=[1.0, 1.0, 0.2, 0.05]",
    "vary.s_sd=0.5",
    "vary.disturbance_phase_s=[-5.0, 10.0]",
    "vary.disturbance_amplitude=[0.8, 1.2]",
    "vary.current_sd=[0.05, 0.05, 0.02]",
]


def case2(*overrides: str) -> Any:
    return load(ROOT / "scenarios" / "case2.toml", ["run.duration=2.0", *overrides])


def situation(sc: Any) -> tuple[Any, ...]:
    """What the draws change: poses, s, current, disturbance (and the channel's seed)."""
    return (
        [v.initial_pose for v in sc.vehicles], [v.initial_s for v in sc.vehicles], sc.current,
        sc.disturbance, sc.run.seed,
    )  # fmt: skip


@pytest.mark.parametrize("path", sorted((ROOT / "scenarios").glob("case*.toml")), ids=lambda p: p.stem)
def test_without_vary_a_scenario_is_read_as_written(path: Path) -> None:
    raw = tomllib.loads(path.read_text())
    sc = load(path)
    assert sc.provenance == () and sc.run.seed == raw["run"].get("seed", 0)
    for v, given in zip(sc.vehicles, raw["vehicles"], strict=True):
        assert list(v.initial_pose) == given.get("initial_pose", [0.0] * 5)
        assert v.initial_s == given.get("initial_s", 0.0)
    assert list(sc.current) == raw.get("current", [0.2, 0.2, 0.15])
    for ph, given in zip(sc.disturbance, raw.get("disturbance", []), strict=True):
        assert all(getattr(ph, k) == v for k, v in given.items())
    assert load(path, ["run.replication=0"]) == sc  # replication 0 without [vary]: the same scenario


def test_replication_k_without_vary_only_moves_the_seed() -> None:
    base = case2("run.seed=5")
    sc = case2("run.seed=5", "run.replication=3")
    assert sc.run.seed == 8 and dict(sc.provenance) == {"replication": "3"}
    assert situation(sc)[:4] == situation(base)[:4]


def test_zero_spreads_give_the_scenario_as_written() -> None:
    zero = ["vary.pose_sd=[0, 0, 0, 0]", "vary.s_sd=0", "vary.current_sd=[0, 0, 0]"]
    zero += ["vary.disturbance_phase_s=[0, 0]", "vary.disturbance_amplitude=[1, 1]"]
    sc, base = case2(*zero, "run.replication=4"), case2()
    assert situation(sc)[:3] == situation(base)[:3] and sc.run.seed == 4
    for ph, ph0 in zip(sc.disturbance, base.disturbance, strict=True):
        for t in np.linspace(0.0, 2.0, 41):
            assert Disturbance((ph,))(t) == Disturbance((ph0,))(t)


def grid_points(replications: int) -> list[Any]:
    """A sweep of case2 with VARY in [set], over two latencies."""
    fixed = {key: tomllib.loads(f"v = {value}")["v"] for key, value in (o.split("=") for o in VARY)}
    raw = {
        "base": "case2", "replications": replications,
        "set": {"run.duration": 2.0, "run.seed": 7, **fixed},
        "grid": {"channel.latency_s": [0.0, 0.5]}, "analysis": {"settle_s": 1.0},
    }  # fmt: skip
    return points(parse_sweep(raw, "s.toml", ROOT / "scenarios"))


def test_a_replication_draws_the_same_situation_at_every_grid_point() -> None:
    pts = grid_points(3)
    assert [p.label for p in pts] == [f"r00{i}-0{k}" for i in range(2) for k in range(3)]
    by = {(p.values[0][1], p.replication): p.scenario for p in pts}
    for k in range(3):
        assert situation(by[0.0, k]) == situation(by[0.5, k])  # common random numbers
        assert by[0.0, k].run.seed == 7 + k and by[0.5, k].channel.latency_s == 0.5
    for k1, k2 in ((0, 1), (0, 2), (1, 2)):
        a, b = situation(by[0.0, k1]), situation(by[0.0, k2])
        assert all(x != y for x, y in zip(a, b, strict=True))  # every drawn quantity differs
    assert [p.cells for p in pts[:2]] == [
        {"channel.latency_s": 0.0, "replication": 0, "seed": 7},
        {"channel.latency_s": 0.0, "replication": 1, "seed": 8},
    ]
    cols = columns(["channel.latency_s"], pts)
    assert cols[:4] == ["run", "channel.latency_s", "replication", "seed"]


def test_a_sweep_point_is_the_scenario_that_shoal_run_gives() -> None:
    """Replication k of a sweep is ``shoal run BASE --set … --set run.replication=k``, and the
    resolved scenario.toml of that run repeats it without [vary]."""
    pts = grid_points(2)
    sc = case2("run.seed=7", *VARY, "channel.latency_s=0.5", "run.replication=1")
    assert pts[3].scenario == sc
    text = to_toml(with_provenance(sc))
    again = from_dict(tomllib.loads(text), "scenario.toml")
    assert "[vary]" not in text and 'replication = "1"' in text
    assert again == replace(sc, provenance=())
    assert dict(with_provenance(sc).provenance)["vary"] == VarySpec(
        pose_sd=(1.0, 1.0, 0.2, 0.05), s_sd=0.5, disturbance_phase_s=(-5.0, 10.0),
        disturbance_amplitude=(0.8, 1.2), current_sd=(0.05, 0.05, 0.02),
    ).describe()  # fmt: skip


def test_one_replication_is_the_sweep_of_today() -> None:
    pts = grid_points(1)
    assert [p.label for p in pts] == ["r000", "r001"] and [p.replication for p in pts] == [0, 0]
    assert pts[1].scenario == case2("run.seed=7", *VARY, "channel.latency_s=0.5")


def test_a_vary_key_can_be_swept() -> None:
    raw = {
        "base": "case2", "set": {"run.duration": 2.0}, "grid": {"vary.s_sd": [0.0, 0.5]},
        "analysis": {"settle_s": 1.0},
    }  # fmt: skip
    still, varied = (p.scenario for p in points(parse_sweep(raw, "s.toml", ROOT / "scenarios")))
    assert [v.initial_s for v in still.vehicles] == [v.initial_s for v in case2().vehicles]
    assert all(v.initial_s != 0.0 for v in varied.vehicles)


def test_the_draws_follow_the_stated_distributions() -> None:
    """Over 1000 replications (of the resolved table alone): sample means and standard deviations
    within 5 standard errors, uniform draws inside [lo, hi] and spread over it."""
    vary = VarySpec(
        pose_sd=(1.0, 2.0, 0.2, 0.05), s_sd=0.5, disturbance_phase_s=(-5.0, 10.0),
        disturbance_amplitude=(0.8, 1.2), current_sd=(0.05, 0.05, 0.02),
    )  # fmt: skip
    resolved = tomllib.loads(to_toml(case2()))
    n = 1000
    runs = [drawn(resolved, vary, k) for k in range(n)]
    pose0 = np.array(resolved["vehicles"][1]["initial_pose"])
    poses = np.array([r["vehicles"][1]["initial_pose"] for r in runs]) - pose0
    for axis, sd in zip((0, 1, 2, 4), vary.pose_sd, strict=True):
        assert abs(poses[:, axis].mean()) < 5 * sd / math.sqrt(n)
        assert abs(poses[:, axis].std() / sd - 1) < 5 / math.sqrt(2 * n)
    assert np.all(poses[:, 3] == 0.0)  # the pitch is not varied
    s = np.array([r["vehicles"][2]["initial_s"] for r in runs])
    assert abs(s.std() / 0.5 - 1) < 5 / math.sqrt(2 * n)
    current = np.array([r["current"] for r in runs]) - resolved["current"]
    assert np.all(np.abs(current.std(axis=0) / np.array(vary.current_sd) - 1) < 5 / math.sqrt(2 * n))
    assert [r["run"]["seed"] for r in runs[:3]] == [0, 1, 2]
    for span, k in ((vary.disturbance_phase_s, "t + "), (vary.disturbance_amplitude, None)):
        assert span is not None
        lo, hi = span
        got = np.array([_phase_and_amplitude(r["disturbance"][0]["tau_u"])[0 if k else 1] for r in runs])
        assert lo <= got.min() < lo + 0.01 * (hi - lo) and hi - 0.01 * (hi - lo) < got.max() <= hi
        assert abs(got.mean() - (lo + hi) / 2) < 5 * (hi - lo) / math.sqrt(12 * n)


def _phase_and_amplitude(text: str) -> tuple[float, float]:
    """φ and a of ``a * (... (t ± φ) ...)`` as ``shifted`` writes them."""
    import ast

    tree = ast.parse(text, mode="eval").body
    assert isinstance(tree, ast.BinOp) and isinstance(tree.left, ast.Constant)
    shift = next(n for n in ast.walk(tree) if isinstance(n, ast.BinOp) and isinstance(n.left, ast.Name))
    assert isinstance(shift.right, ast.Constant)
    phase = shift.right.value if isinstance(shift.op, ast.Add) else -shift.right.value
    return float(phase), float(tree.left.value)


EXPRESSIONS = [
    "15*sin(1.5*t)*cos(1.3*t)",  # Case 2
    "12*cos(0.1*t) - 6*sin(0.1*t)",  # Case 1, phase 3
    "-t**2/100 + 2**-t",  # unary minus before a power, a power of a negative exponent
    "(-1)**2 * sqrt(t + 1) + exp(-t/10) * tanh(t) - abs(t - 3)",
    "3.5",  # a constant: multiplied, not shifted
    "t  # a comment",
]


@pytest.mark.parametrize("text", EXPRESSIONS)
@pytest.mark.parametrize(("phase", "amplitude"), [(2.5, 0.9), (-1.25, 1.3), (0.0, 1.0)])
def test_the_rewritten_disturbance_is_a_tau_of_t_plus_phi(text: str, phase: float, amplitude: float) -> None:
    new = shifted(text, phase, amplitude)
    tau = Disturbance((DisturbancePhase(start=0.0, tau_u=text),))  # DisturbancePhase checks both
    rewritten = Disturbance((DisturbancePhase(start=0.0, tau_u=new),))
    for t in (1.25, 1.37, 2.0, 4.2, 7.5, 19.99):  # t + φ inside the phase (from 0 s)
        assert rewritten(t)[0] == amplitude * tau(t + phase)[0]  # the same float
    assert shifted(text, phase, None) != text or "t" not in text or phase == 0.0


def test_the_rewrite_against_the_closed_form() -> None:
    new = shifted("15*sin(1.5*t)*cos(1.3*t)", 3.0, 0.5)
    f = Disturbance((DisturbancePhase(start=0.0, tau_r=new),))
    for t in (0.0, 1.0, 2.5):
        want = 0.5 * 15 * math.sin(1.5 * (t + 3.0)) * math.cos(1.3 * (t + 3.0))
        assert f(t)[4] == pytest.approx(want, rel=1e-14, abs=1e-14)
    assert shifted("0", 3.0, 0.5) == "0" and shifted("t", None, 2.0) == "2.0 * t"


def test_a_rewrite_the_expression_checks_refuse_names_the_replication() -> None:
    """sqrt(t) is finite over [0, T); shifted by φ < 0 it is not: the drawn scenario is refused."""
    with pytest.raises(ScenarioError) as exc:
        case2("disturbance.0.tau_u='sqrt(t)'", "vary.disturbance_phase_s=[-1.0, -0.5]")
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("case2.toml: replication 0 of [vary] gives an invalid scenario")
    assert "disturbance[0].tau_u: must give a finite number" in msg


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("vary=3", "vary: must be a table"),
        ("vary.bogus=1", "vary: unknown keys ['bogus']"),
        ("vary.seed=-1", "vary.seed: must be >= 0"),
        ("vary.seed=1.5", "vary.seed: must be an integer"),
        ("vary.pose_sd=[1.0, 1.0, 0.2]", "vary.pose_sd: must be an array of 4 float, got 3 entries"),
        ("vary.pose_sd=[1.0, -1.0, 0.2, 0.0]", "vary.pose_sd: every standard deviation"),
        ("vary.pose_sd=[1.0, nan, 0.2, 0.0]", "vary.pose_sd[1]: must be finite"),
        ("vary.s_sd=-0.1", "vary.s_sd: must be a standard deviation >= 0"),
        ("vary.s_sd='x'", "vary.s_sd: must be a number"),
        ("vary.disturbance_phase_s=[5.0, 1.0]", "vary.disturbance_phase_s: must be [lo, hi] with lo <= hi"),
        ("vary.disturbance_phase_s=[5.0]", "vary.disturbance_phase_s: must be an array of 2 float"),
        ("vary.disturbance_amplitude=[-0.5, 1.0]", "vary.disturbance_amplitude: must be [lo, hi] with 0 <="),
        ("vary.current_sd=[0.1, 0.1, -0.1]", "vary.current_sd: every standard deviation"),
        ("vary.current_sd=0.1", "vary.current_sd: must be an array of 3 float"),
        ("run.replication=-1", "run.replication: must be an integer >= 0"),
        ("run.replication=1.5", "run.replication: must be an integer >= 0"),
        ("run.replication=true", "run.replication: must be an integer >= 0"),
    ],
)  # fmt: skip
def test_a_bad_vary_key_is_one_line(override: str, message: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        case2(override)
    assert "\n" not in str(exc.value) and str(exc.value).startswith(f"case2.toml: {message}"), exc.value


SEEDS = 'replications run each point on run.seed + k (k = 0..1): drop "run.seed"'
SETS = "the sweep sets each run's replication"


@pytest.mark.parametrize(
    ("more", "message"),
    [
        ({"replications": 0}, "s.toml: replications: must be an integer >= 1 (runs per grid point), got 0"),
        ({"replications": True}, "s.toml: replications: must be an integer >= 1"),
        ({"replications": 2.0}, "s.toml: replications: must be an integer >= 1"),
        ({"replications": 2, "grid": {"run.seed": [0, 1]}}, f"s.toml: replications: 2 {SEEDS}"),
        ({"grid": {"run.replication": [0, 1]}}, f"s.toml: grid.run.replication: {SETS}"),
        ({"set": {"run.replication": 1}}, f"s.toml: set.run.replication: {SETS}"),
    ],
)  # fmt: skip
def test_a_bad_replications_key_is_one_line(more: dict[str, Any], message: str) -> None:
    raw = {"base": "case2", "grid": {"channel.latency_s": [0.0]}, **more}
    with pytest.raises(SweepError) as exc:
        parse_sweep(raw, "s.toml", ROOT / "scenarios")
    assert "\n" not in str(exc.value) and str(exc.value).startswith(message), exc.value


def test_replications_override_and_the_resolved_sweep() -> None:
    spec = parse_sweep({"base": "case2", "grid": {"run.seed": [0, 1]}}, "s.toml", ROOT / "scenarios")
    assert spec.replications == 1 and "\nreplications = 1\n" in sweep_toml(spec)
    with pytest.raises(SweepError, match=r"^replications: 3 replications run each point"):
        with_replications(spec, 3)
    with pytest.raises(SweepError, match=r"^replications: must be an integer >= 1"):
        with_replications(spec, 0)
    spec = parse_sweep({"base": "case2", "grid": {"channel.latency_s": [0.0]}}, "s.toml", ROOT / "scenarios")
    again = with_replications(spec, 4)
    assert again.replications == 4 and "\nreplications = 4\n" in sweep_toml(again)
    resolved = tomllib.loads(sweep_toml(again).replace('"base.toml"', '"case2"'))
    assert parse_sweep(resolved, "s").replications == 4


def test_the_command_line_runs_a_replication(capsys: pytest.CaptureFixture[str]) -> None:
    """``shoal validate case2 --set … --set run.replication=3`` prints the drawn scenario, which
    ``shoal run`` on it repeats (no [vary] left in it)."""
    from coordinator.cli import main

    sets = [a for o in ["run.duration=2.0", *VARY, "run.replication=3"] for a in ("--set", o)]
    assert main(["validate", "case2", *sets]) == 0
    text = capsys.readouterr().out
    assert "[vary]" not in text and "seed = 3\n" in text
    assert from_dict(tomllib.loads(text), "scenario.toml") == replace(
        case2(*VARY, "run.replication=3"), provenance=()
    )
