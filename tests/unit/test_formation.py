"""docs/math.md §7.2–§7.3 and §9: the coordination error, the follower speed laws and the path plan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle.formation import FormationGains, PathPlan, coordination_error, follower_speed
from vehicle.paths import Circle, OffsetPath, SCurve

B, A = FormationGains().packed(), FormationGains(law="A").packed()


def test_follower_behind_speeds_up_ahead_slows_down() -> None:
    assert coordination_error(10.0, 9.5) == 0.5  # s̃ = s_l − s_f > 0: behind
    behind = follower_speed(0.5, 2.5, 1.0, 1.0, B)
    ahead = follower_speed(-0.5, 2.5, 1.0, 1.0, B)
    assert ahead < 2.5 < behind
    assert behind == pytest.approx(2.5 + math.tanh(0.5))


def test_law_a_is_eq34_and_law_b_scales_by_the_path_speed_ratio() -> None:
    assert follower_speed(0.3, 2.5, 65.19, 60.0, A) == pytest.approx(2.5 + math.tanh(0.3))
    assert follower_speed(0.3, 2.5, 65.19, 60.0, B) == pytest.approx((2.5 + math.tanh(0.3)) * 65.19 / 60.0)
    # at s̃ = 0, law (B) asks the radius-proportional speeds of docs/math.md §9: 2.716 and 2.301 m/s
    assert follower_speed(0.0, 2.5, math.hypot(65, 5), 60.0, B) == pytest.approx(2.716, abs=5e-4)
    assert follower_speed(0.0, 2.5, math.hypot(55, 5), 60.0, B) == pytest.approx(2.301, abs=5e-4)


def test_tanh_and_arctan_bounds_and_order() -> None:
    at = FormationGains(law="A", shape="arctan").packed()
    for s in (0.1, 1.0, 5.0, 50.0):
        assert follower_speed(s, 2.5, 1.0, 1.0, at) >= follower_speed(
            s, 2.5, 1.0, 1.0, A
        )  # arctan b ≥ tanh b (§7.3)
    assert follower_speed(1e6, 2.5, 1.0, 1.0, A) == pytest.approx(2.5 + 1.0)  # ±k_Δ
    assert follower_speed(1e6, 2.5, 1.0, 1.0, at) == pytest.approx(2.5 + math.pi / 2, rel=1e-5)  # ±k_Δ π/2
    scaled = FormationGains(law="A", delta_s=2.0, k_delta=0.5).packed()
    assert follower_speed(1.0, 2.5, 1.0, 1.0, scaled) == pytest.approx(2.5 + 0.5 * math.tanh(0.5))


def test_path_plan_switches_after_the_switch_time() -> None:
    plan = PathPlan(SCurve(), switch_time=150.0, circle_radius=60.0)
    assert plan.phase_at(150.0) == 0 and plan.phase_at(150.001) == 1
    assert PathPlan(SCurve()).phase_at(1e6) == 0
    circle = plan.nominal(1, 45.0)
    assert isinstance(circle, Circle)
    g0, g1 = SCurve().geometry(45.0), circle.geometry(45.0)
    np.testing.assert_allclose(g1.p, g0.p, atol=1e-12)
    assert plan.vehicle_path(0, 0.0, (0.0, 0.0, 0.0)) == plan.base
    off = plan.vehicle_path(1, 45.0, (-5.0, -5.0, 0.0))
    assert isinstance(off, OffsetPath) and off.geometry(46.0).rho == pytest.approx(
        math.hypot(65, 5), rel=1e-6
    )


def test_gains_validated() -> None:
    with pytest.raises(ValueError, match="law"):
        FormationGains(law="C")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="k_delta"):
        FormationGains(k_delta=0.0)
