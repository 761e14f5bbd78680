"""One definition of the channel counts and of the pairs analysed: synthetic channel events with known
outcomes give known counts, the same in metrics.json's ``links`` and in a sweep's results.csv row;
a sweep point's metrics are the formation study's over the same window; the default pairs are every
pair of three vehicles and O(N) for a large formation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from test_formation_analysis import IOTAS, make_formation

from channel.events import Outcome, events_array
from coordinator.engines.results import FormationResult, RunResult
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import load
from coordinator.scenario.vehicles import path_plan
from coordinator.studies.formation.geometry import analysis_pairs
from coordinator.studies.formation.links import RunSteps, link_metrics, receiver_tallies, traffic
from coordinator.studies.formation.settled import settled_metrics
from coordinator.sweep.metrics import point_metrics
from coordinator.sweep.window import AnalysisWindow

RATE, STEPS = 1000, 10_000  # a 10 s run
D, S, L, C = Outcome.DELIVERED, Outcome.SUPERSEDED, Outcome.LOSS, Outcome.COLLISION


def _events() -> dict[str, np.ndarray]:
    """Leader → f1 only: (t_sent s, outcome, delay s). The loss at 9.5 s with 1 s of delay would
    have arrived after the end (in flight); the one at 1.0 s is before a 2 s settle time."""
    rows = [(1.0, L, 0.1), (3.0, D, 0.1), (3.1, D, 0.2), (3.2, S, 0.3), (4.0, L, 0.1), (5.0, C, 0.1),
            (6.0, D, 0.3), (9.5, L, 1.0)]  # fmt: skip
    f1 = events_array((0, k, t, int(t * RATE), int(o), d) for k, (t, o, d) in enumerate(rows))
    return {"leader": events_array([]), "f1": f1}


def test_dropped_is_the_channel_or_medium_loss_and_not_superseded() -> None:
    ev = _events()
    aoi = {"leader": np.zeros(0), "f1": np.full(5, 0.25)}
    m = link_metrics(ev, aoi, ["leader", "f1"], RunSteps(RATE, STEPS), shared=True)["leader->f1"]
    assert (m["sent"], m["delivered"], m["superseded"], m["in_flight_at_end"]) == (8, 3, 1, 1)
    assert m["dropped"] == {
        "range": 0,
        "loss": 2,
        "outage": 0,
        "topology": 0,
        "collision": 1,
        "half_duplex": 0,
        "interfered": 0,
    }
    assert m["delay_mean_s"] == pytest.approx(0.2) and m["aoi_mean_s"] == 0.25
    after = receiver_tallies(ev, ["leader", "f1"], RunSteps(RATE, STEPS), since_s=2.0)["f1"]
    assert (after.delivered, after.dropped_total, after.superseded, after.lost_on_medium) == (3, 2, 1, 1)


def _result(trajs: dict[str, dict[str, np.ndarray]], ev: dict[str, np.ndarray]) -> FormationResult:
    """A run's result of the trajectories ``trajs`` and the receivers' events ``ev`` (others none)."""
    vehicles = {n: RunResult(n, "ndo", t, {}, 0.0) for n, t in trajs.items()}
    return FormationResult("ndo", vehicles, {}, 0.0, {**{n: events_array([]) for n in trajs}, **ev})


def test_a_sweep_row_is_the_studys_metrics_over_the_settle_window() -> None:
    sc = load(resolve_scenario_path("case2"), ["run.duration=10", "run.observers=['ndo']"])
    trajs = make_formation(t_end=10.0)
    ev = _events()
    res = _result(trajs, ev)
    row = point_metrics(sc, res, AnalysisWindow(2.0)).row
    steps = RunSteps(sc.run.rate, sc.run.steps)
    late = link_metrics(res.events, {n: np.zeros(0) for n in trajs}, list(trajs), steps, True, 2.0)
    assert row["dropped"] == sum(sum(m["dropped"].values()) for m in late.values()) == 2
    assert row["delivered"] == 3 and row["superseded"] == 1 and row["lost_on_medium"] == 1
    assert row["delivery_f1"] == pytest.approx(3 / 5)
    st = settled_metrics(trajs, IOTAS, analysis_pairs(IOTAS), path_plan(sc), sc.run.rate, 2.0)
    assert row["s_tilde_rms_f1"] == st.s_tilde["f1"].rms and row["s_tilde_max"] == st.s_tilde_all.max
    assert row["dist_err_rms_leader-f2"] == st.distance_error["leader-f2"].rms
    assert row["path_err_rms"] == st.path_error_all.rms and row["aoi_max_s"] == float(st.aoi.max())
    c = st.coordination_all
    assert (row["coord_err_rms"], row["coord_err_p95"], row["coord_err_max"]) == (
        c.true_rms,
        c.true_p95,
        c.true_max,
    )
    assert row["coord_err_rms_f2"] == st.coordination["f2"].true_rms
    assert row["coord_err_m_rms"] == c.true_m_rms
    assert (row["along_track_rms"], row["cross_track_max"]) == (c.along_track_rms, c.cross_track_max)
    assert row["aoi_median_s"] == float(np.median(st.aoi))
    sent = {"leader": np.arange(1, 8), "f1": np.arange(0), "f2": np.arange(0)}  # seq 1-7: t >= 2 s
    air = traffic(sent, sc.channel.link_model(), 10.0 - 2.0)
    assert row["airtime_per_s"] == np.mean([x.airtime_per_s for x in air.values()]) > 0


def test_the_default_pairs_are_every_pair_of_three_and_linear_in_n() -> None:
    assert analysis_pairs(IOTAS) == list(itertools.combinations(IOTAS, 2))
    for n in (10, 30, 60):
        line = {"leader": ((0.0, 0.0, 0.0),)}
        line.update(
            {f"f{i}": ((0.0, 5.0 * ((i + 1) // 2) * (1 if i % 2 else -1), 0.0),) for i in range(1, n)}
        )
        pairs = analysis_pairs(line)
        assert len(pairs) <= 2 * (n - 1) and {("leader", f) for f in list(line)[1:]} <= set(pairs)
        assert len(analysis_pairs(line, "all")) == n * (n - 1) // 2
    with pytest.raises(ValueError, match="neighbours"):
        analysis_pairs(IOTAS, "some")


def test_the_scenario_chooses_the_pairs() -> None:
    sc = load(resolve_scenario_path("case2"), ["analysis.pairs='all'"])
    assert sc.analysis.pairs == "all"


def test_metrics_json_lists_the_links_of_the_analysed_pairs_only() -> None:
    """``links`` grows with the analysed pairs (both ways), not with every directed link."""
    names = ["leader", "f1", "f2"]
    rows = {
        n: [(s, 0, 1.0, 1100, int(Outcome.DELIVERED), 0.1) for s in range(3) if names[s] != n] for n in names
    }
    ev = {n: events_array(r) for n, r in rows.items()}
    aoi = {n: np.zeros(0) for n in names}
    every = link_metrics(ev, aoi, names, RunSteps(RATE, STEPS))
    assert len(every) == 6
    some = link_metrics(ev, aoi, names, RunSteps(RATE, STEPS), pairs=[("leader", "f1"), ("leader", "f2")])
    assert sorted(some) == ["f1->leader", "f2->leader", "leader->f1", "leader->f2"]
    assert all(some[k] == every[k] for k in some)
