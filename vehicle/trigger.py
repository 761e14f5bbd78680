"""Event-triggered broadcast of the path parameter: when a vehicle sends s_i (docs/channels.md §14).

Pure and compiled. A vehicle checks its trigger every check period h (the comm period, s) and only
then, never in between (periodic event-triggered sampling, so two events are at least h apart and
no Zeno behaviour is possible); on top of that no event comes within ``min_interval_s`` of the
last transmission. When the rule fires the message is due: it goes out at the vehicle's next
transmit opportunity (at once without a medium access scheme, at its next slot under TDMA), with
s_i as it is then.

What the rules look at is the error of its receivers' predictor (docs/math.md §9):
e_i = ŝ_i − s_i, with ŝ_i = s_m + (U_l,d / ρ_0(s_m))(t − t_m) from the last message sent
(s_m, t_m), or ŝ_i = s_m with ``hold``, or ds/dt = U_l,d / ρ_0(s) integrated from it with ``path``
(``vehicle.formation.predict``, as its receivers do); and q_i = (s_i(t) − s_i(t − h))², the square of how far
s_i moved over the last check period (the vehicle's own pace: a bounded scale, unlike the progress
since the last message, against which a growing error would stay small for ever). With t in s, s
dimensionless:

* ``periodic``: every opportunity (the paper's exchange; the default);
* ``static``: |e_i| ≥ c₀ + c₁ e^{−αt};
* ``progress``: |e_i| ≥ σ √q_i + c₀ (σ check periods' worth of the vehicle's own progress);
* ``dynamic`` (an internal variable η ≥ 0, η(0) = η₀): η̇ = −λη + δ(σ q_i − e_i²), integrated by
  forward Euler over h while nothing is due and the minimum interval has passed; fire when
  η + θ(σ q_i − e_i²) ≤ 0. Between events σq − e² > −η/θ, so η stays ≥ 0 when h(λ + δ/θ) ≤ 1
  (checked: ``TriggerGains.check``).

With every threshold zero each rule fires at every check, which is periodic exchange at the
comm period.

``progress`` was called ``relative``; it is not a relative trigger in the sense of Tabuada (2007)
or Dimarogonas et al. (2012), whose threshold is proportional to a quantity that vanishes at
coordination: √q_i is the vehicle's own pace (about h·ṡ_i once moving), so its threshold is
nearly constant. A threshold that vanishes at coordination is no option for the one sender whose
messages any control law uses, the leader (docs/math.md §7.2: a follower's speed law uses s_l, the
leader's uses nothing received): the leader has no coordination error of its own, and the
followers' errors do not reach it (with ``channel.listen = "leader"`` it hears nothing). The old
name is refused with a line naming the new one (``RENAMED_RULES``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

from vehicle.compiled import inlined

Rule = Literal["periodic", "static", "progress", "dynamic"]
RULES: tuple[Rule, ...] = ("periodic", "static", "progress", "dynamic")
PERIODIC, STATIC, PROGRESS, DYNAMIC = range(4)
#: Former rule names and what they are called now.
RENAMED_RULES: Mapping[str, Rule] = MappingProxyType({"relative": "progress"})
PackedTrigger = tuple[int, float, float, float, float, float, float, float]  # code, c0, c1, α, σ, λ, δ, θ


@dataclass(frozen=True, slots=True)
class TriggerGains:
    """A trigger rule and its parameters (module docstring); units: c₀, c₁ of s; α, λ, δ in 1/s;
    σ, θ, η₀ dimensionless (η in units of s²); ``min_interval_s`` in s."""

    rule: Rule = "periodic"
    c0: float = 0.0
    c1: float = 0.0
    alpha: float = 0.0
    sigma: float = 0.0
    lam: float = 1.0
    delta: float = 1.0
    theta: float = 1.0
    eta0: float = 0.0
    min_interval_s: float = 0.0

    def __post_init__(self) -> None:
        if self.rule in RENAMED_RULES:
            raise ValueError(f"TriggerGains.rule: {renamed_rule(self.rule)}")
        if self.rule not in RULES:
            raise ValueError(f"TriggerGains.rule must be one of {list(RULES)}, got {self.rule!r}")
        for name in ("c0", "c1", "alpha", "sigma", "lam", "delta", "eta0", "min_interval_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"TriggerGains.{name} must be a finite number >= 0, got {v!r}")
        if not (math.isfinite(self.theta) and self.theta > 0):
            raise ValueError(f"TriggerGains.theta must be a finite number > 0, got {self.theta!r}")

    @property
    def code(self) -> int:
        return RULES.index(self.rule)

    def check(self, h: float) -> None:
        """Refuse a dynamic rule whose η could turn negative at check period ``h`` (s)."""
        rate = h * (self.lam + self.delta / self.theta)
        if self.rule == "dynamic" and rate > 1.0:
            raise ValueError(
                f"TriggerGains.lam: with a check period of {h:g} s the dynamic rule needs "
                f"h (lam + delta / theta) <= 1 to keep eta >= 0, got {rate:.3g}"
            )

    def packed(self) -> PackedTrigger:
        """(rule code, c₀, c₁, α, σ, λ, δ, θ) for :func:`fires` and :func:`eta_step`."""
        return (
            self.code, float(self.c0), float(self.c1), float(self.alpha), float(self.sigma),
            float(self.lam), float(self.delta), float(self.theta),
        )  # fmt: skip


def renamed_rule(old: str) -> str:
    """What to say of the former rule name ``old`` (a key of ``RENAMED_RULES``)."""
    new = RENAMED_RULES[old]
    return (
        f"{old!r} is now called {new!r} (the same rule, |e| >= sigma sqrt(q) + c0: its threshold "
        f"follows the vehicle's own progress per check, not its coordination error); the rule must be "
        f"one of {list(RULES)}"
    )


@inlined
def fires(g: PackedTrigger, t: float, e: float, q: float, eta: float) -> bool:
    """Whether the rule ``g`` fires at time t (s) with predictor error e, progress q and η."""
    code, c0, c1, alpha, sigma, _lam, _delta, theta = g
    if code == STATIC:
        return abs(e) >= c0 + c1 * math.exp(-alpha * t)
    if code == PROGRESS:
        return abs(e) >= sigma * math.sqrt(q) + c0
    if code == DYNAMIC:
        return eta + theta * (sigma * q - e * e) <= 0.0
    return True


@inlined
def eta_step(g: PackedTrigger, eta: float, e: float, q: float, h: float) -> float:
    """η after one check period h (s) of η̇ = −λη + δ(σq − e²), forward Euler (the dynamic rule's;
    the others keep η as it is)."""
    code, _c0, _c1, _alpha, sigma, lam, delta, _theta = g
    if code != DYNAMIC:
        return eta
    return eta + h * (-lam * eta + delta * (sigma * q - e * e))
