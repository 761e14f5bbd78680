"""The acoustic channel on the in-process engine: the ideal_v1 preset reproduces the ideal channel,
the channel's realisation is the same for every controller variant, per-link metrics add up,
listening to the leader alone changes no trajectory, bad specs are refused."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from channel.events import DROPPED, SENDER
from coordinator.engines.inprocess import run_formation
from coordinator.engines.results import FormationResult
from coordinator.scenario.spec import Scenario, ScenarioError, load
from coordinator.studies.formation.links import RunSteps, link_metrics

pytestmark = pytest.mark.slow
SHORT = ["run.duration=3", "run.observers=['ndo']"]


def links(sc: Scenario, res: FormationResult) -> dict[str, dict[str, object]]:
    """metrics.json ``links`` of a run of ``sc``."""
    aoi = {n: r.traj["aoi"] for n, r in res.vehicles.items()}
    return link_metrics(res.events, aoi, [v.name for v in sc.vehicles], RunSteps(sc.run.rate, sc.run.steps))


def test_zero_loss_zero_delay_preset_reproduces_the_ideal_channel(scenarios_dir: Path) -> None:
    ideal = run_formation(load(scenarios_dir / "case2.toml", SHORT), "ndo")
    preset = run_formation(load(scenarios_dir / "case2_ideal_v1.toml", SHORT), "ndo")
    for name, r in ideal.vehicles.items():
        for key, arr in r.traj.items():
            assert preset.vehicles[name].traj[key].tobytes() == arr.tobytes(), (name, key)


def test_the_channel_realisation_is_the_same_for_every_controller_variant(scenarios_dir: Path) -> None:
    sc = load(scenarios_dir / "case2_short_range.toml", [*SHORT, "channel.drop_prob=0.3"])
    runs = [run_formation(replace(sc, formation=replace(sc.formation, law=law)), "ndo") for law in ("A", "B")]
    lost = [
        {(dst, int(e[0]), int(e[1])) for dst, ev in r.events.items() for e in ev if e[4] >= 2} for r in runs
    ]
    assert len(lost[0]) > 20 and lost[0] == lost[1]  # the same messages lost under law A and law B
    a, b = (r.vehicles["f1"].traj["u_d"] for r in runs)
    assert not np.array_equal(a, b)  # while the controllers really differ


def test_per_link_metrics_add_up(scenarios_dir: Path) -> None:
    sc = load(scenarios_dir / "case2_short_range.toml", [*SHORT, "channel.drop_prob=0.3"])
    res = run_formation(sc, "ndo")
    per_link = links(sc, res)
    assert set(per_link) == {
        f"{a}->{b}" for a in ("leader", "f1", "f2") for b in ("leader", "f1", "f2") if a != b
    }
    for name, m in per_link.items():
        decided = m["delivered"] + m["superseded"] + sum(m["dropped"].values()) + m["in_flight_at_end"]
        assert decided == m["sent"] > 0, name
        assert 0.085 < m["delay_mean_s"] < 0.1  # 5 ms preamble + serialization at 4800 bps + a few metres
    assert "aoi_mean_s" in per_link["leader->f1"] and "aoi_mean_s" not in per_link["f1->f2"]


def test_outage_and_sparse_topology_examples(scenarios_dir: Path) -> None:
    out = run_formation(
        load(scenarios_dir / "case2_outage.toml", ["run.duration=75", "run.observers=['ndo']"]), "ndo"
    )
    aoi = out.vehicles["f1"].traj["aoi"]
    assert aoi.max() > 9.9  # nothing from the leader between 60 s and 70 s
    sparse = run_formation(load(scenarios_dir / "case2_sparse.toml", SHORT), "ndo")
    assert sparse.vehicles["f2"].traj["aoi"][-1] == pytest.approx(2.99)  # F2 never hears the leader


def test_listening_to_the_leader_alone_changes_nothing_the_controllers_use(scenarios_dir: Path) -> None:
    """``channel.listen = "leader"``: a follower receives only the leader's messages and the leader
    none, so the follower-to-follower and follower-to-leader links vanish from the events and the
    link metrics, while every trajectory, and every decision on a link from the leader (each link
    has its own random stream), stays bit for bit what it is when everyone hears everyone."""
    sets = [*SHORT, "run.duration=12", "channel.drop_prob=0.3"]
    sc = load(scenarios_dir / "case2_bursty.toml", sets)
    every = run_formation(sc, "ndo")
    leader = run_formation(
        load(scenarios_dir / "case2_bursty.toml", [*sets, "channel.listen='leader'"]), "ndo"
    )
    heard = {n: ev[~np.isin(ev["outcome"], SENDER)] for n, ev in every.events.items()}  # received
    only = {n: ev[~np.isin(ev["outcome"], SENDER)] for n, ev in leader.events.items()}
    assert {n: set(ev["src"].tolist()) for n, ev in heard.items()} == {
        "leader": {1, 2}, "f1": {0, 2}, "f2": {0, 1}
    }  # fmt: skip
    assert len(only["leader"]) == 0
    for name in ("f1", "f2"):
        ev = heard[name]
        assert only[name].tobytes() == ev[ev["src"] == 0].tobytes(), name
    lost = sum(int(np.isin(ev["outcome"], DROPPED).sum()) for ev in leader.events.values())
    assert lost > 20  # the links from the leader really lose messages
    for name, r in every.vehicles.items():
        for key, arr in r.traj.items():
            assert leader.vehicles[name].traj[key].tobytes() == arr.tobytes(), (name, key)
    assert set(links(sc, leader)) == {"leader->f1", "leader->f2"}
    assert links(sc, leader)["leader->f1"] == links(sc, every)["leader->f1"]


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("channel.latency_s=-1.0", "channel.latency_s"),
        ("channel.drop_prob=1.5", "drop_prob"),
        ("channel.preset='deep_v9'", "channel.preset"),
        ("channel.topology=[[0, 5]]", "link (0, 5) names a vehicle the scenario lacks"),
        (
            "channel.per_link=[{src=0, dst=9, latency_s=1.0}]",
            "link (0, 9) names a vehicle the scenario lacks",
        ),
        ("channel.outages=[[5.0, 1.0]]", "t_end_s must be > t_start_s"),
        ("channel.sound_speed_mps=343.0", "sound_speed_mps"),
        ("channel.listen='neighbours'", "channel.listen: must be one of ['all', 'leader']"),
        (
            "channel.medium.access='aloha'",  # with listen = 'leader' below
            "channel.listen: on a shared medium with listen = 'leader' only the leader transmits",
        ),
        (
            "channel.per_link=[{src=1, dst=2, latency_s=1.0}]",  # with listen = 'leader' below
            "channel.per_link: with listen = 'leader' only the links from the leader",
        ),
    ],
)
def test_bad_channel_specifications_are_refused(scenarios_dir: Path, override: str, message: str) -> None:
    leader_only = "listen = 'leader'" in message or "shared medium" in message  # refused with it only
    extra = ["channel.listen='leader'"] if leader_only else []
    with pytest.raises(ScenarioError) as info:
        load(scenarios_dir / "case2_short_range.toml", [override, *extra])
    assert message in str(info.value) and "channel" in str(info.value)
