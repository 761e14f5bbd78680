"""docs/math.md §2.1, §2.2, §2.6, §8, §9: path geometry against closed forms and finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle.paths import (
    Circle,
    Helix,
    OffsetPath,
    SCurve,
    frame,
    geometry_from_derivatives,
    tangent_circle,
    unpack,
    wrap,
)

PATHS = [Helix(), SCurve(), Circle(radius=60.0, anchor=(10.0, -5.0, 75.0), s0=150.0, heading0=0.4)]
OFFSETS = [  # the analytic η'' of docs/math.md §2.6 against finite differences of η' (and its angles)
    OffsetPath(SCurve(), (-5.0, -5.0, 1.0)),
    OffsetPath(Helix(), (2.0, 3.0, -4.0)),
    OffsetPath(Circle(radius=60.0, anchor=(0.0, 0.0, 10.0)), (-5.0, 5.0, 0.0)),
]


def test_helix_derived_values() -> None:
    g = Helix().geometry(3.0)
    assert g.theta == pytest.approx(-math.atan(0.5 / 4.5), abs=1e-15)  # −0.11066 rad: diving
    assert g.rho == pytest.approx(math.sqrt(20.5))
    assert g.dpsi_ds == pytest.approx(0.1)
    assert g.dtheta_ds == pytest.approx(0.0, abs=1e-15)
    assert g.psi == pytest.approx(wrap(0.3 + math.pi / 2))
    assert g.p == pytest.approx((45 * math.cos(0.3), 45 * math.sin(0.3), 1.5))


def test_scurve_ranges() -> None:
    s = np.linspace(0.0, 100.0, 2001)
    rho = [SCurve().geometry(v).rho for v in s]
    theta = [SCurve().geometry(v).theta for v in s]
    assert min(rho) == pytest.approx(math.sqrt(9.25), rel=1e-6) and max(rho) == pytest.approx(
        math.sqrt(18.25)
    )
    assert -0.166 < min(theta) < -0.164 and -0.118 < max(theta) < -0.116  # docs/math.md §9


@pytest.mark.parametrize(
    "path",
    PATHS + OFFSETS,
    ids=["helix", "scurve", "circle", "offset-scurve", "offset-helix", "offset-circle"],
)
def test_derivatives_match_finite_differences(path) -> None:
    h = 1e-5
    for s in (0.3, 7.0, 160.0):
        p, d1, d2 = path.point(s)
        pp, pm = path.point(s + h)[0], path.point(s - h)[0]
        np.testing.assert_allclose(d1, (np.subtract(pp, pm)) / (2 * h), atol=1e-6)
        dp, dm = path.point(s + h)[1], path.point(s - h)[1]
        np.testing.assert_allclose(d2, (np.subtract(dp, dm)) / (2 * h), atol=1e-6)
        g, gp, gm = path.geometry(s), path.geometry(s + h), path.geometry(s - h)
        assert g.dpsi_ds == pytest.approx(wrap(gp.psi - gm.psi) / (2 * h), abs=1e-6)
        assert g.dtheta_ds == pytest.approx((gp.theta - gm.theta) / (2 * h), abs=1e-6)
        assert g.rho == pytest.approx(float(np.linalg.norm(d1)))


def test_frame_is_orthonormal_right_handed_and_down_for_level_paths() -> None:
    t, n, b = (np.array(v) for v in frame(0.7, -0.2))
    R = np.column_stack([t, n, b])
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(np.cross(t, n), b, atol=1e-15)
    _, n0, b0 = frame(0.0, 0.0)
    assert n0 == (-0.0, 1.0, 0.0) and b0 == (0.0, 0.0, 1.0)  # starboard = east, b = down


def test_diving_path_has_negative_pitch_angle() -> None:
    g = geometry_from_derivatives((0.0, 0.0, 0.0), (1.0, 0.0, 0.5), (0.0, 0.0, 0.0))  # z grows: diving
    assert g.theta < 0


def test_circle_turns_to_starboard_with_rho_equal_radius() -> None:
    c = Circle(radius=60.0, anchor=(0.0, 0.0, 10.0), s0=0.0, heading0=0.0)
    g = c.geometry(0.0)
    assert g.p == pytest.approx((0.0, 0.0, 10.0)) and g.psi == 0.0 and g.dpsi_ds == 1.0 and g.rho == 60.0
    assert c.point(0.1)[0][1] > 0  # heading north, a starboard turn moves east


def test_tangent_circle_is_c1_with_the_path() -> None:
    base = SCurve()
    c = unpack(tangent_circle(base.packed(), 37.0, 60.0))
    g0, g1 = base.geometry(37.0), c.geometry(37.0)
    np.testing.assert_allclose(g1.p, g0.p, atol=1e-12)
    assert g1.psi == pytest.approx(g0.psi, abs=1e-12)


def test_offset_path_with_zero_vector_is_the_base() -> None:
    base, off = SCurve(), OffsetPath(SCurve(), (0.0, 0.0, 0.0))
    for s in (0.0, 12.0):
        a, b = base.geometry(s), off.geometry(s)
        np.testing.assert_allclose(b.p, a.p, atol=1e-14)
        assert (b.psi, b.theta, b.rho) == pytest.approx((a.psi, a.theta, a.rho), abs=1e-12)
        assert (b.dpsi_ds, b.dtheta_ds) == pytest.approx((a.dpsi_ds, a.dtheta_ds), abs=1e-6)


def test_offset_path_point_and_analytic_derivative() -> None:
    base = SCurve()
    iota = (-5.0, -5.0, 1.0)
    off = OffsetPath(base, iota)
    s, h = 11.0, 1e-5
    g = base.geometry(s)
    t, n, b = frame(g.psi, g.theta)
    expected = np.add(g.p, np.column_stack([t, n, b]) @ np.array(iota))
    p, d1, _ = off.point(s)
    np.testing.assert_allclose(p, expected, atol=1e-12)
    np.testing.assert_allclose(
        d1, (np.subtract(off.point(s + h)[0], off.point(s - h)[0])) / (2 * h), atol=1e-6
    )


def test_offset_on_circle_gives_paper_radii() -> None:
    circle = Circle(radius=60.0, anchor=(0.0, 0.0, 0.0))
    outer = OffsetPath(circle, (-5.0, -5.0, 0.0))  # F1: port of a starboard turn = outside
    inner = OffsetPath(circle, (-5.0, 5.0, 0.0))
    assert outer.geometry(1.0).rho == pytest.approx(math.hypot(65.0, 5.0), rel=1e-9)  # 65.19, docs/math.md §9
    assert inner.geometry(1.0).rho == pytest.approx(math.hypot(55.0, 5.0), rel=1e-9)  # 55.23
    assert outer.geometry(1.0).dpsi_ds == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize(
    ("a", "w"),
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi / 2, -math.pi / 2),
        (7.0, 7.0 - 2 * math.pi),
    ],
)
def test_wrap(a: float, w: float) -> None:
    assert wrap(a) == pytest.approx(w)
