"""Event-triggered broadcast of s_i (vehicle.trigger, docs/channels.md §14), in whole in-process runs.

Each rule against what it promises: zero thresholds give periodic exchange bit for bit; a static
threshold fires exactly when the predictor error first reaches it (checked against the recorded
s, independently of the kernel); no two events come closer than the check period or the minimum
interval; the dynamic variable stays non-negative; under TDMA a due message waits for its slot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from channel.events import Outcome
from coordinator.engines.inprocess import run_formation
from coordinator.engines.results import FormationResult
from coordinator.errors import ScenarioError
from coordinator.recording.runlog import read_log
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import Scenario, load
from vehicle.member import LAYOUT, MemberConfig, frac_init, member_init, run_window
from vehicle.runtime import SampleBuffer
from vehicle.trigger import TriggerGains

DURATION = 20.0


def case2(*sets: str) -> Scenario:
    return load(resolve_scenario_path("case2"), [f"run.duration={DURATION}", *sets])


def run(tmp_path: Path, name: str, *sets: str) -> tuple[FormationResult, dict[int, dict[str, np.ndarray]]]:
    sc = case2(*sets)
    res = run_formation(sc, "fosmo", log_path=tmp_path / f"{name}.mcap", checkpoint_every=0.0)
    log = read_log(tmp_path / f"{name}.mcap")
    return res, {i: log.path_params(i) for i in range(len(sc.vehicles))}


@pytest.mark.parametrize(
    "rule", [
        ["trigger.rule='static'"],
        ["trigger.rule='progress'"],
        ["trigger.rule='dynamic'", "trigger.lam=2.0", "trigger.delta=1.0", "trigger.theta=1.0"],
    ],
    ids=["static", "progress", "dynamic"],
)  # fmt: skip
def test_a_zero_threshold_is_periodic_exchange(tmp_path: Path, rule: list[str]) -> None:
    ref, ref_msgs = run(tmp_path, "periodic")
    got, msgs = run(tmp_path, "triggered", *rule)
    for name, r in ref.vehicles.items():
        assert all(np.array_equal(r.traj[k], got.vehicles[name].traj[k]) for k in r.traj), name
    for i, m in ref_msgs.items():
        assert all(np.array_equal(m[k], msgs[i][k]) for k in ("seq", "t", "s")), i
    assert len(ref_msgs[0]["t"]) == 200  # every 0.1 s


def test_a_static_threshold_fires_when_the_error_first_reaches_it(tmp_path: Path) -> None:
    """With ``hold`` the receivers' predictor is the last value sent, so e = s_m − s: the leader
    must send at the first check (every 0.1 s) where |s − s_m| ≥ c0 + c1 e^{−αt}, and only then."""
    c0, c1, alpha = 0.3, 0.5, 0.5  # s moves by about 0.09 per 0.1 s once settled
    res, msgs = run(
        tmp_path, "static", "channel.estimate='hold'", "trigger.rule='static'",
        f"trigger.c0={c0}", f"trigger.c1={c1}", f"trigger.alpha={alpha}",
    )  # fmt: skip
    traj = res.vehicles["leader"].traj
    s_at = dict(zip(np.round(traj["t"] * 1000).astype(int).tolist(), traj["s"].tolist(), strict=True))
    sent_t = msgs[0]["t"]
    sent = set(np.round(sent_t * 1000).astype(int).tolist())
    s_m, fired = float(traj["s"][0]), 0
    for k in range(100, round(DURATION * 1000), 100):  # the checks after the first message
        due = abs(s_at[k] - s_m) >= c0 + c1 * np.exp(-alpha * k / 1000)
        assert due == (k in sent), k
        if due:
            s_m, fired = s_at[k], fired + 1
    assert 10 < fired < 100  # it saved messages, and it still sent
    assert msgs[0]["s"].tolist() == [s_at[k] for k in sorted(sent)]


@pytest.mark.parametrize("min_interval", [0.0, 0.55])
def test_events_are_never_closer_than_the_check_period_or_the_minimum_interval(
    tmp_path: Path, min_interval: float
) -> None:
    _, msgs = run(
        tmp_path, "progress", "trigger.rule='progress'", "trigger.sigma=0.05", "trigger.c0=0.001",
        f"trigger.min_interval_s={min_interval}",
    )  # fmt: skip
    for i, m in msgs.items():
        gaps = np.diff(m["t"])
        assert len(gaps) > 5 and gaps.min() >= max(0.1, min_interval) - 1e-9, (i, gaps.min())
        if min_interval:  # at whole check periods: the first check at or after the interval
            assert gaps.min() == pytest.approx(0.6)


def test_the_dynamic_variable_stays_non_negative() -> None:
    """The kernel alone, one check period per window, reading η after each: it moves, comes
    within a tenth of η₀ of zero, and never drops below it (h (λ + δ/θ) = 0.1 (4 + 2/0.5) = 0.8 ≤ 1)."""
    sc = case2("trigger.rule='dynamic'", "trigger.lam=4.0", "trigger.delta=2.0", "trigger.theta=0.5",
               "trigger.sigma=0.2", "trigger.eta0=0.001")  # fmt: skip
    from coordinator.scenario.vehicles import member_configs, vehicle_setups

    cfg: MemberConfig = member_configs(sc, "fosmo")[0]
    setup = vehicle_setups(sc, "fosmo")[0]
    z, frac = member_init(cfg, setup.x0, setup.s0, setup.s0), frac_init(cfg)
    rec = SampleBuffer(sc.run.steps, 10)
    sends = np.empty((2, 7))
    etas, sent = [], 0
    for k0 in range(0, sc.run.steps, 100):
        opp = np.array([k0], dtype=np.int64)
        _, _, n = run_window(
            z, frac, k0 + 100, cfg.packed(), np.zeros((0, 3)), opp, rec.rows, 0, 10, rec.tmax, sends
        )
        sent += n
        etas.append(float(z[LAYOUT["eta"]][0]))
    assert min(etas) >= 0.0
    assert min(etas) < 0.1 * 0.001 and len(set(etas)) > 10  # it moves, and comes close to the bound
    assert 0 < sent < len(etas)  # some checks fired, not all


def test_a_dynamic_rule_that_could_turn_negative_is_refused() -> None:
    with pytest.raises(ScenarioError, match=r"trigger\.lam: .* h \(lam \+ delta / theta\) <= 1.*got 2"):
        case2("trigger.rule='dynamic'", "trigger.lam=10.0", "trigger.delta=1.0", "trigger.theta=0.1")


def test_a_due_message_waits_for_its_tdma_slot(tmp_path: Path) -> None:
    """TDMA slots of 0.25 s, the leader in slot 0 (every 0.75 s at 0, 0.75, …); the trigger is
    checked every 0.1 s: each message goes at a slot, and the leader's own events say how long it
    waited after its trigger fired (less than a cycle)."""
    res, msgs = run(
        tmp_path, "tdma", "channel.model='acoustic'", "channel.drop_prob=0.0",
        "channel.medium.access='tdma'", "channel.medium.slot_s=0.25", "trigger.rule='static'",
        "trigger.c0=0.005",
    )  # fmt: skip
    k = np.round(msgs[0]["t"] * 1000).astype(int)
    assert len(k) > 5 and (k % 750 == 0).all()
    ev = res.events["leader"]
    waited = ev[(ev["outcome"] == Outcome.WAITED) & (ev["src"] == 0)]
    assert len(waited) > 0 and (waited["delay"] > 0).all() and (waited["delay"] < 0.75).all()
    fired = np.round((waited["t_sent"] - waited["delay"]) * 1000).astype(int)  # sent minus waited: a check
    assert (fired % 100 == 0).all()


def test_trigger_gains_refuse_bad_values() -> None:
    with pytest.raises(ValueError, match="rule must be one of"):
        TriggerGains(rule="sometimes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="c0 must be a finite number >= 0"):
        TriggerGains(rule="static", c0=-1.0)
