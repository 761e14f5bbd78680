"""The typed metrics records read back what they write, and the claims use one set of verdict words."""

from __future__ import annotations

from test_analysis import TAU, make_traj
from test_formation_analysis import IOTAS, SW, make_formation

from coordinator.studies.claims import ClaimOutcome, Verdict
from coordinator.studies.formation.claims import formation_claims
from coordinator.studies.formation.metrics import FormationMetrics, formation_record
from coordinator.studies.observers.claims import paper_claims
from coordinator.studies.observers.metrics import ObserverMetrics, observer_metrics


def test_observer_metrics_round_trip() -> None:
    d = observer_metrics(make_traj(t_end=120.0), TAU).as_dict()
    assert ObserverMetrics.from_dict(d).as_dict() == d


def test_formation_metrics_round_trip_ignores_the_runs_keys() -> None:
    d = formation_record(make_formation(t_end=240.0), IOTAS, SW).as_dict()
    assert FormationMetrics.from_dict({**d, "tau_max": {}, "engine": "inprocess"}).as_dict() == d


def test_both_checkers_use_the_shared_verdict_words() -> None:
    words = {o.value for o in ClaimOutcome}
    runs = {
        "fosmo": observer_metrics(make_traj(t_end=60.0), TAU),
        "ndo": observer_metrics(make_traj(t_end=60.0), TAU),
    }
    assert {c.verdict.outcome.value for c in paper_claims(runs)} <= words
    m = formation_record(make_formation(t_end=160.0), IOTAS, SW).as_dict()
    assert {c["verdict"] for c in formation_claims({"B": m, "A": m})} <= words


def test_verdict_of_parts() -> None:
    assert Verdict.of_parts([True, True], "").outcome is ClaimOutcome.REPRODUCED
    assert Verdict.of_parts([True, False], "").outcome is ClaimOutcome.PARTLY
    assert Verdict.of_parts([False, False], "").outcome is ClaimOutcome.NOT_REPRODUCED
