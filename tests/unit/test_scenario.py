"""docs/design.md §9: strict scenarios. Bad input names the key path and what is allowed."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from coordinator.scenario.spec import ScenarioError, from_dict, load, to_toml


@pytest.fixture(scope="module")
def case1(scenarios_dir: Path) -> Path:
    return scenarios_dir / "case1.toml"


def test_case1_follows_the_paper(case1: Path) -> None:
    sc = load(case1)
    assert sc.run.duration == 200.0 and sc.run.dt == 0.001 and sc.run.observers == ("fosmo", "smo", "ndo")
    assert sc.vehicles[0].initial_pose == (5.0, 45.0, 0.0, 0.0, 0.0) and sc.vehicles[0].speed == 2.55
    assert sc.current == (0.2, 0.2, 0.15)
    assert [p.start for p in sc.disturbance] == [0.0, 50.0, 100.0]
    assert sc.fosmo.m == -0.5 and sc.guidance.k_alpha == 0.09 and sc.ismc.k_phi == 0.5
    assert sc.path.build().radius == 45.0


def test_resolved_toml_reads_back_equal(case1: Path) -> None:
    sc = load(case1, ["run.duration=12.5", "vehicles.0.speed=2.0"])
    again = from_dict(tomllib.loads(to_toml(sc)))
    assert again == sc
    assert again.run.duration == 12.5 and again.vehicles[0].speed == 2.0


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("run.sede=7", "run: unknown keys ['sede']"),
        ("bogus=1", "top level: unknown keys ['bogus']"),
        ("run.duration=-1", "run.duration: must be a finite number of seconds > 0"),
        ("run.duration='long'", "run.duration: must be a number, got str"),
        ("run.rate=1.5", "run.rate: must be an integer"),
        ("run.record_rate=7", "run.record_rate: must be > 0 and divide rate=1000"),
        (
            "run.observers=['kalman']",
            "run.observers: unknown observer 'kalman', allowed ['fosmo', 'smo', 'ndo']",
        ),
        ("guidance.k1=0", "guidance.k1: GuidanceGains.k1 must be > 0"),
        ("guidance.u_f_mode='fast'", "guidance.u_f_mode"),
        ("fosmo.m=0.5", "fosmo.m: FosmoGains.m must lie in (-1, 0)"),
        ("ismc.gamma=2", "ismc.gamma: IsmcGains.gamma must lie in (0, 1)"),
        ("vehicles.0.speed=50", "vehicles[0].speed: must lie in (0, 20) m/s"),
        (
            "vehicles.0.initial_pose=[1, 2, 3]",
            "vehicles[0].initial_pose: must be an array of 5 float, got 3 entries",
        ),
        (
            "vehicles.0.initial_pose=[1, 2, 3, 2.0, 0]",
            "vehicles[0].initial_pose: pitch must lie in (-pi/2, pi/2)",
        ),
        ("path.type='spiral'", "path.type: must be one of ['circle', 'helix', 'scurve']"),
        ("path.radius=true", "path.radius: must be a number, got bool"),
        ("path.omega=nan", "path.omega: must be finite"),
        ("disturbance.1.tau_q='exp(t'", "disturbance[1].tau_q: not an expression of t"),
        ("disturbance.0.tau_u='os.system(1)'", "disturbance[0].tau_u: only one-argument calls of"),
        ("disturbance.0.tau_u='t.real'", "disturbance[0].tau_u: Attribute not allowed"),
        ("disturbance.1.start=0.0", "disturbance: disturbance phases must start at 0 and increase strictly"),
        ("vehicle.m=[1, 2]", "vehicle.m: must be an array of 5 float"),
        ("schema=2", "schema: must be 1 (the schema this shoal reads), got 2"),
    ],
)
def test_bad_values_name_the_key(case1: Path, override: str, message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        load(case1, [override])
    assert message in str(info.value)


def test_errors_name_the_file(case1: Path) -> None:
    with pytest.raises(ScenarioError, match=r"^case1\.toml: run\.duration"):
        load(case1, ["run.duration=0"])


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("noequals", "expected section.key=value"),
        ("run..duration=3", "empty key part"),
        ("vehicles.5.speed=2", "no entry 5 (have 1)"),
        ("run.duration.x=3", "run.duration is a value, not a table"),
    ],
)
def test_bad_overrides(case1: Path, override: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load(case1, [override])


def test_missing_file_and_bad_toml(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[run\nduration = 3\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load(bad)


def test_required_sections(tmp_path: Path) -> None:
    f = tmp_path / "min.toml"
    f.write_text('name = "x"\n[run]\nduration = 1.0\n')
    with pytest.raises(ScenarioError, match="missing required key 'vehicles'"):
        load(f)
    f.write_text('name = "x"\n[run]\nduration = 1.0\n[[vehicles]]\nname = "a"\n[[vehicles]]\nname = "a"\n')
    with pytest.raises(ScenarioError, match="names must be unique"):
        load(f)


def test_per_vehicle_comm_periods_shape_the_windows(scenarios_dir: Path) -> None:
    from coordinator.engines.clock import lockstep_windows

    sc = load(scenarios_dir / "case2.toml", ["run.duration=1", "vehicles.1.comm_period=0.25"])
    assert [sc.send_every(i) for i in range(3)] == [100, 250, 100]
    ends = [k1 for _, k1 in lockstep_windows(sc)]
    assert ends == [
        1,
        101,
        201,
        251,
        301,
        401,
        501,
        601,
        701,
        751,
        801,
        901,
        1000,
    ]  # sends at 100 k and 250 k
    with pytest.raises(ScenarioError, match=r"vehicles\[2\].comm_period"):
        load(scenarios_dir / "case2.toml", ["vehicles.2.comm_period=0.0001"])
    with pytest.raises(ScenarioError, match=r"link \(0, 7\) names a vehicle"):
        load(scenarios_dir / "case2.toml", ["channel.topology=[[0, 7]]"])


def test_on_vehicle_loss_defaults_to_continue(scenarios_dir: Path) -> None:
    case2 = scenarios_dir / "case2.toml"
    assert load(case2).run.on_vehicle_loss == "continue"
    sc = load(case2, ["run.on_vehicle_loss='abort'"])
    assert sc.run.on_vehicle_loss == "abort"
    assert from_dict(tomllib.loads(to_toml(sc))) == sc
    with pytest.raises(ScenarioError, match=r"run\.on_vehicle_loss: must be one of \['continue', 'abort'\]"):
        load(case2, ["run.on_vehicle_loss='retry'"])


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_the_paper_scenarios_have_no_actuator_limits(scenarios_dir: Path, name: str) -> None:
    from coordinator.scenario.vehicles import make_agent_config, member_configs

    sc = load(scenarios_dir / f"{name}.toml")
    assert sc.actuators.tau_max is None  # docs/math.md §11 row 33: no saturation
    assert make_agent_config(sc, "fosmo").tau_max is None
    assert all(m.agent.tau_max is None for m in member_configs(sc, "fosmo"))
    assert "actuators" not in to_toml(sc)  # the resolved scenario of a paper run is unchanged


def test_actuator_limits_reach_every_vehicle_and_read_back(scenarios_dir: Path) -> None:
    from coordinator.scenario.vehicles import member_configs

    sc = load(scenarios_dir / "case2_bursty.toml")
    assert sc.actuators.tau_max == (2000.0, 3000.0, 3000.0)
    assert [m.agent.tau_max for m in member_configs(sc, "fosmo")] == [sc.actuators.tau_max] * 3
    assert from_dict(tomllib.loads(to_toml(sc))) == sc
    with pytest.raises(ScenarioError, match=r"actuators\.tau_max: tau_max\[1\] must be a finite limit > 0"):
        load(scenarios_dir / "case2.toml", ["actuators.tau_max=[1.0, 0.0, 1.0]"])


def test_actuator_limits_bound_the_applied_torque(scenarios_dir: Path) -> None:
    """A 2 s formation start-up: unlimited, |τ| exceeds the limits; limited, it never does."""
    from coordinator.engines.inprocess import run_formation

    limits = (800.0, 300.0, 600.0)  # N, N·m, N·m: below the start-up peaks (docs/math.md §12.5)
    base = ["run.duration=2", "run.observers=['ndo']"]
    free = run_formation(load(scenarios_dir / "case2.toml", base))
    held = run_formation(load(scenarios_dir / "case2.toml", [*base, f"actuators.tau_max={list(limits)}"]))
    names = ("tau_X", "tau_M", "tau_N")
    for i, n in enumerate(names):
        assert max(r.tau_abs_max[n] for r in free.vehicles.values()) > limits[i]
        peak = max(r.tau_abs_max[n] for r in held.vehicles.values())
        assert peak == pytest.approx(limits[i])  # reached (saturated) and never exceeded
    for r in held.vehicles.values():
        for i, n in enumerate(names):
            assert r.tau_abs_max[n] <= limits[i]
            assert abs(r.traj[n]).max() <= limits[i]
