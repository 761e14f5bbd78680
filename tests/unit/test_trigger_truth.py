"""Event triggers in whole runs against a plain reference of each rule (docs/channels.md §14).

The reference reads a vehicle's recorded s at every check (the comm period h, 0.1 s) and plays
the rule forward: the predictor its receivers hold from its last message, the progress q over the
last check period, η for the dynamic rule. It must fire at exactly the checks at which the run
sent (the send times in the channel events). Each rule is run once more with a changed threshold
or a term left out, and then the fire times differ: the comparison would notice such a change.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from channel.events import Outcome
from coordinator.engines.inprocess import run_formation
from coordinator.engines.results import FormationResult
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import Scenario, ScenarioError, load
from vehicle.trigger import TriggerGains

DURATION = 40.0  # before the switch at 150 s: every predictor runs on the S-curve
U_LEADER = 2.5  # U_l,d of Case 2, m/s
CHECK = 100  # steps per check period (comm period 0.1 s at 1000 steps/s)


def rho_0(s: float) -> float:
    """|dp/ds| of Case 2's S-curve p(s) = (3 s, 30 sin(0.1 s), 0.5 s) (scenarios/case2.toml)."""
    return math.sqrt(9.0 + (3.0 * math.cos(0.1 * s)) ** 2 + 0.25)


@dataclass(frozen=True)
class Rule:
    """A rule of docs/channels.md §14 and its parameters, with switches that leave a term out."""

    rule: str
    c0: float = 0.0
    c1: float = 0.0
    alpha: float = 0.0
    sigma: float = 0.0
    lam: float = 1.0
    delta: float = 1.0
    theta: float = 1.0
    eta0: float = 0.0
    min_interval_s: float = 0.0
    predictor_rate: bool = True  # ŝ = s_m + (U_l,d/ρ_0(s_m))(t − t_m); False: ŝ = s_m
    eta: bool = True  # dynamic: η in the test; False: η ≡ 0 (a static rule on σq − e²)
    root: bool = True  # progress: σ√q; False: σq (the square, a changed formula)

    def sets(self) -> list[str]:
        keys = ("c0", "c1", "alpha", "sigma", "lam", "delta", "theta", "eta0", "min_interval_s")
        return [f"trigger.rule='{self.rule}'", *(f"trigger.{k}={getattr(self, k)!r}" for k in keys)]

    def fires(self, t: float, e: float, q: float, eta: float) -> bool:
        """§14's table: static |e| ≥ c₀ + c₁e^{−αt}; progress |e| ≥ σ√q + c₀; dynamic
        η + θ(σq − e²) ≤ 0."""
        if self.rule == "static":
            return abs(e) >= self.c0 + self.c1 * math.exp(-self.alpha * t)
        if self.rule == "progress":
            return abs(e) >= self.sigma * (math.sqrt(q) if self.root else q) + self.c0
        return (eta if self.eta else 0.0) + self.theta * (self.sigma * q - e * e) <= 0.0


def fire_steps(
    rule: Rule, s: np.ndarray, steps: int, rate: int, slots: tuple[int, int] | None = None
) -> list[tuple[int, int]]:
    """(fire step, send step) of every message ``rule`` makes on the recorded s (a value per step).

    §14: at every check k (a multiple of h), q = (s(t) − s(t − h))², the first check's q against
    s(0). Unless a message is due or it is within min_interval_s of the last transmission,
    e = ŝ − s, with ŝ from the last message sent (s_m, t_m), before any message (s(0), 0), what
    every receiver knows; if the rule fires the message is due, else η moves by one forward-Euler
    step of η̇ = −λη + δ(σq − e²) over h. A due message goes out at the vehicle's next transmit
    opportunity, with s as it is then (§6, §13): at once without a medium (every check is one),
    under TDMA at the next step ``offset + m·cycle`` of ``slots = (offset, cycle)``, the same
    step included."""
    h = CHECK / rate
    min_gap = round(rule.min_interval_s * rate)
    s_m, t_m, s_prev, eta, last = float(s[0]), 0.0, float(s[0]), rule.eta0, -math.inf
    due: int | None = None
    out = []
    for k in range(steps):
        t, sk = k / rate, float(s[k])
        if k % CHECK == 0:
            q, s_prev = (sk - s_prev) ** 2, sk
            if due is None and k - last >= min_gap:
                s_hat = s_m + (U_LEADER / rho_0(s_m) * (t - t_m) if rule.predictor_rate else 0.0)
                e = s_hat - sk
                if rule.fires(t, e, q, eta):
                    due = k
                elif rule.rule == "dynamic":
                    eta += h * (-rule.lam * eta + rule.delta * (rule.sigma * q - e * e))
        opportunity = k % CHECK == 0 if slots is None else k % slots[1] == slots[0]
        if due is not None and opportunity:
            out.append((due, k))
            s_m, t_m, last, due = sk, t, k, None
    return out


def fire_times(rule: Rule, s: np.ndarray, steps: int, rate: int) -> list[int]:
    """The checks at which ``rule`` fires without a medium (each message goes out at once)."""
    return [fire for fire, _ in fire_steps(rule, s, steps, rate)]


def scenario(rule: Rule) -> Scenario:
    sets = [f"run.duration={DURATION}", "run.record_rate=1000", *rule.sets()]
    return load(resolve_scenario_path("case2"), sets)


@functools.cache
def run(rule: Rule) -> tuple[Scenario, FormationResult]:
    sc = scenario(rule)
    return sc, run_formation(sc, "fosmo", checkpoint_every=0.0)


def sent_steps(res: FormationResult, src: int, rate: int) -> list[int]:
    """When vehicle ``src`` sent, from the other vehicles' channel events (each decides every
    message of it)."""
    got: set[int] = set()
    for ev in res.events.values():
        mine = ev[(ev["src"] == src) & (ev["outcome"] != Outcome.WAITED)]
        got |= set(np.round(mine["t_sent"] * rate).astype(int).tolist())
    return sorted(got)


def check(rule: Rule, changed: Rule) -> dict[str, int]:
    """Every vehicle's fire times equal the reference's; with ``changed`` the leader's differ.
    Returns the messages sent per vehicle."""
    sc, res = run(rule)
    rate, steps = sc.run.rate, sc.run.steps
    sent = {}
    for i, v in enumerate(sc.vehicles):
        s = res.vehicles[v.name].traj["s"]
        assert len(s) == steps
        got = sent_steps(res, i, rate)
        assert fire_times(rule, s, steps, rate) == got, v.name
        sent[v.name] = len(got)
    lead = res.vehicles["leader"].traj["s"]
    assert fire_times(changed, lead, steps, rate) != sent_steps(res, 0, rate)
    return sent


STATIC = Rule("static", c0=0.004, c1=0.05, alpha=0.2)
PROGRESS = Rule("progress", sigma=0.05, c0=0.001)
DYNAMIC = Rule("dynamic", sigma=0.002, lam=2.0, delta=4.0, theta=0.5, eta0=0.001)


STATIC_CHANGED = {
    "threshold-x1.1": replace(STATIC, c0=1.1 * STATIC.c0, c1=1.1 * STATIC.c1),
    "no-decaying-part": replace(STATIC, c1=0.0),
    "alpha-x1.1": replace(STATIC, alpha=1.1 * STATIC.alpha),
    "hold-predictor": replace(STATIC, predictor_rate=False),
}
PROGRESS_CHANGED = {
    "sigma-x1.1": replace(PROGRESS, sigma=1.1 * PROGRESS.sigma),
    "no-progress-term": replace(PROGRESS, sigma=0.0),
    "no-floor": replace(PROGRESS, c0=0.0),
    "q-not-its-root": replace(PROGRESS, root=False),
    "sigma-on-the-floor-too": replace(PROGRESS, c0=PROGRESS.sigma * PROGRESS.c0),
}
DYNAMIC_CHANGED = {
    "theta-x1.1": replace(DYNAMIC, theta=1.1 * DYNAMIC.theta),
    "lambda-x1.1": replace(DYNAMIC, lam=1.1 * DYNAMIC.lam),
    "no-eta": replace(DYNAMIC, eta=False),
    "no-delta-term": replace(DYNAMIC, delta=0.0),
}


@pytest.mark.parametrize("changed", STATIC_CHANGED.values(), ids=STATIC_CHANGED.keys())
def test_the_static_rule_fires_where_the_reference_does(changed: Rule) -> None:
    sent = check(STATIC, changed)
    assert all(20 < n < 0.9 * DURATION * 10 for n in sent.values()), sent


@pytest.mark.parametrize("changed", PROGRESS_CHANGED.values(), ids=PROGRESS_CHANGED.keys())
def test_the_progress_rule_fires_where_the_reference_does(changed: Rule) -> None:
    sent = check(PROGRESS, changed)
    assert all(20 < n < 0.9 * DURATION * 10 for n in sent.values()), sent


def test_the_progress_rules_former_name_is_refused_with_its_new_one() -> None:
    with pytest.raises(ScenarioError) as err:
        scenario(replace(PROGRESS, rule="relative"))
    msg = str(err.value)
    assert "trigger.rule: 'relative' is now called 'progress'" in msg and "\n" not in msg
    with pytest.raises(ValueError, match="is now called 'progress'"):
        TriggerGains(rule="relative")  # type: ignore[arg-type]


@pytest.mark.parametrize("changed", DYNAMIC_CHANGED.values(), ids=DYNAMIC_CHANGED.keys())
def test_the_dynamic_rule_fires_where_the_reference_does(changed: Rule) -> None:
    sent = check(DYNAMIC, changed)
    assert all(20 < n < 0.9 * DURATION * 10 for n in sent.values()), sent


def test_a_minimum_interval_holds_the_rule_back_as_the_reference_does() -> None:
    rule = replace(STATIC, min_interval_s=0.25)
    sent = check(rule, replace(rule, min_interval_s=0.0))
    assert all(n > 20 for n in sent.values()), sent


def test_under_tdma_a_fired_message_waits_for_the_slot_as_the_reference_says() -> None:
    """Slots of 0.25 s, vehicle i in slot i of a 0.75 s cycle, the static rule checked every
    0.1 s: the reference gives each message's fire and send steps; the run sent at those steps,
    and each sender's ``waited`` events give the fire step as the send step less the wait (none:
    it fired at its slot). The predictor then runs from what went out at the slot."""
    rule = replace(STATIC, c0=0.002, c1=0.02)
    tdma = ["channel.model='acoustic'", "channel.drop_prob=0.0", "channel.medium.access='tdma'",
            "channel.medium.slot_s=0.25"]  # fmt: skip
    sc = load(resolve_scenario_path("case2"), [f"run.duration={DURATION}", "run.record_rate=1000",
                                               *rule.sets(), *tdma])  # fmt: skip
    res = run_formation(sc, "fosmo", checkpoint_every=0.0)
    rate, steps = sc.run.rate, sc.run.steps
    waits = 0
    for i, v in enumerate(sc.vehicles):
        ref = fire_steps(rule, res.vehicles[v.name].traj["s"], steps, rate, slots=(250 * i, 750))
        sent = sent_steps(res, i, rate)
        assert [k for _, k in ref] == sent, v.name
        ev = res.events[v.name]
        own = ev[(ev["outcome"] == Outcome.WAITED) & (ev["src"] == i)]
        waited = dict(zip(np.round(own["t_sent"] * rate).astype(int).tolist(),
                          np.round(own["delay"] * rate).astype(int).tolist(), strict=True))  # fmt: skip
        assert [k - waited.get(k, 0) for _, k in ref] == [fire for fire, _ in ref], v.name
        waits += len(waited)
        assert 20 < len(ref) < steps // 750, (v.name, len(ref))
    assert waits > 30
