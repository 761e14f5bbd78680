"""Parameterised paths p_f(s) with analytic derivatives, and their path-frame geometry.

PAPER.md §2.1 (angles, their s-derivatives, ρ), §2.2 (R_SF), §2.6 (formation offset paths),
§8 (helix), §9 (S-curve, tangent circle). Positions in m in the NED frame I; s is the path
parameter (not arc length: ρ(s) = ‖∂p_f/∂s‖ metres of path per unit of s, §2.5).

Every path has ``point(s) -> (p, p', p'')`` and ``geometry(s) -> Geometry``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

Vec3 = tuple[float, float, float]

_TWO_PI = 2.0 * math.pi


def wrap(a: float) -> float:
    """Angle reduced to (−π, π] (PAPER.md §0)."""
    b = math.fmod(a + math.pi, _TWO_PI)
    if b <= 0.0:
        b += _TWO_PI
    return b - math.pi


class Geometry(NamedTuple):
    """Path-frame quantities at one s (PAPER.md §2.1–2.2)."""

    p: Vec3  # path point p_f(s), m
    psi: float  # ψ_f, rad
    theta: float  # θ_f, rad (nose-up positive: a diving path has θ_f < 0)
    dpsi_ds: float  # dψ_f/ds, rad per unit s
    dtheta_ds: float  # dθ_f/ds, rad per unit s
    rho: float  # ‖p'(s)‖, m per unit s


class Path(Protocol):
    def point(self, s: float) -> tuple[Vec3, Vec3, Vec3]: ...

    def geometry(self, s: float) -> Geometry: ...


def geometry_from_derivatives(p: Vec3, d1: Vec3, d2: Vec3) -> Geometry:
    """Path angles and their s-derivatives from p', p'' (PAPER.md §2.1)."""
    xd, yd, zd = d1
    xdd, ydd, zdd = d2
    h2 = xd * xd + yd * yd
    h = math.sqrt(h2)
    n2 = h2 + zd * zd
    return Geometry(
        p,
        math.atan2(yd, xd),
        math.atan2(-zd, h),
        (xd * ydd - yd * xdd) / h2,
        (-zdd * h2 + zd * (xd * xdd + yd * ydd)) / (h * n2),
        math.sqrt(n2),
    )


def frame(psi: float, theta: float) -> tuple[Vec3, Vec3, Vec3]:
    """Columns (t, n, b) of R_SF = R_z(ψ_f) R_y(θ_f) (PAPER.md §2.2): tangent, starboard, down."""
    cp, sp, ct, st = math.cos(psi), math.sin(psi), math.cos(theta), math.sin(theta)
    return (cp * ct, sp * ct, -st), (-sp, cp, 0.0), (cp * st, sp * st, ct)


@dataclass(frozen=True, slots=True)
class Helix:
    """x = c_x + R cos(ω s), y = c_y + R sin(ω s), z = c_z + k s (PAPER.md §8: R=45, ω=0.1, k=0.5)."""

    radius: float = 45.0
    omega: float = 0.1
    climb: float = 0.5
    center: Vec3 = (0.0, 0.0, 0.0)

    def point(self, s: float) -> tuple[Vec3, Vec3, Vec3]:
        R, w, k = self.radius, self.omega, self.climb
        c, sn = math.cos(w * s), math.sin(w * s)
        cx, cy, cz = self.center
        return (
            (cx + R * c, cy + R * sn, cz + k * s),
            (-R * w * sn, R * w * c, k),
            (-R * w * w * c, -R * w * w * sn, 0.0),
        )

    def geometry(self, s: float) -> Geometry:
        return geometry_from_derivatives(*self.point(s))


@dataclass(frozen=True, slots=True)
class SCurve:
    """x = a s, y = A sin(ω s), z = k s, plus an origin (PAPER.md §9: a=3, A=30, ω=0.1, k=0.5)."""

    along: float = 3.0
    amplitude: float = 30.0
    omega: float = 0.1
    climb: float = 0.5
    origin: Vec3 = (0.0, 0.0, 0.0)

    def point(self, s: float) -> tuple[Vec3, Vec3, Vec3]:
        a, A, w, k = self.along, self.amplitude, self.omega, self.climb
        c, sn = math.cos(w * s), math.sin(w * s)
        ox, oy, oz = self.origin
        return (ox + a * s, oy + A * sn, oz + k * s), (a, A * w * c, k), (0.0, -A * w * w * sn, 0.0)

    def geometry(self, s: float) -> Geometry:
        return geometry_from_derivatives(*self.point(s))


@dataclass(frozen=True, slots=True)
class Circle:
    """Constant-depth circle through ``anchor`` with heading ``heading0`` at s = s0 (PAPER.md §9).

    x = x_a + R sin(φ) − R sin ψ_0, y = y_a − R cos(φ) + R cos ψ_0, z = z_a with φ = s − s0 + ψ_0.
    R > 0 turns to starboard (ψ_f = φ increases with s), ρ = R.
    """

    radius: float
    anchor: Vec3
    s0: float = 0.0
    heading0: float = 0.0

    def point(self, s: float) -> tuple[Vec3, Vec3, Vec3]:
        R, (xa, ya, za), psi0 = self.radius, self.anchor, self.heading0
        phi = s - self.s0 + psi0
        c, sn = math.cos(phi), math.sin(phi)
        return (
            (xa + R * sn - R * math.sin(psi0), ya - R * c + R * math.cos(psi0), za),
            (R * c, R * sn, 0.0),
            (-R * sn, R * c, 0.0),
        )

    def geometry(self, s: float) -> Geometry:
        return geometry_from_derivatives(*self.point(s))


def tangent_circle(path: Path, s_mid: float, radius: float) -> Circle:
    """The circle that leaves ``path`` at s_mid in its heading (C¹ in x–y, PAPER.md §9, §11 row 26)."""
    g = path.geometry(s_mid)
    return Circle(radius=radius, anchor=g.p, s0=s_mid, heading0=g.psi)


@dataclass(frozen=True, slots=True)
class OffsetPath:
    """Formation reference path η_r(s) = p_f(s) + R_SF(s) ι (PAPER.md eq. 5, §2.6).

    ι = (along tangent, to starboard, down) in m, in the path frame of ``base``. The first
    derivative is analytic, ∂η_r/∂s = p_f' + R_SF (ω_s × ι); the angle derivatives are central
    differences of the angles in s with step ``ds`` (§2.6, §11 row 25), the ψ difference wrapped.
    """

    base: Path
    iota: Vec3
    ds: float = 1e-4

    def _point_d1(self, s: float) -> tuple[Vec3, Vec3]:
        p, d1, d2 = self.base.point(s)
        g = geometry_from_derivatives(p, d1, d2)
        t, n, b = frame(g.psi, g.theta)
        ix, iy, iz = self.iota
        st, ct = math.sin(g.theta), math.cos(g.theta)
        wx, wy, wz = -st * g.dpsi_ds, g.dtheta_ds, ct * g.dpsi_ds
        cx, cy, cz = wy * iz - wz * iy, wz * ix - wx * iz, wx * iy - wy * ix  # ω_s × ι
        pos = tuple(p[i] + t[i] * ix + n[i] * iy + b[i] * iz for i in range(3))
        der = tuple(d1[i] + t[i] * cx + n[i] * cy + b[i] * cz for i in range(3))
        return pos, der  # type: ignore[return-value]

    def point(self, s: float) -> tuple[Vec3, Vec3, Vec3]:
        pos, d1 = self._point_d1(s)
        _, dp = self._point_d1(s + self.ds)
        _, dm = self._point_d1(s - self.ds)
        d2 = tuple((a - b) / (2.0 * self.ds) for a, b in zip(dp, dm, strict=True))
        return pos, d1, d2  # type: ignore[return-value]

    def geometry(self, s: float) -> Geometry:
        pos, d1 = self._point_d1(s)
        _, dp = self._point_d1(s + self.ds)
        _, dm = self._point_d1(s - self.ds)
        psi, theta = _angles(d1)
        psi_p, theta_p = _angles(dp)
        psi_m, theta_m = _angles(dm)
        h2 = 2.0 * self.ds
        return Geometry(
            pos,
            psi,
            theta,
            wrap(psi_p - psi_m) / h2,
            (theta_p - theta_m) / h2,
            math.sqrt(d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]),
        )


def _angles(d1: Vec3) -> tuple[float, float]:
    return math.atan2(d1[1], d1[0]), math.atan2(-d1[2], math.hypot(d1[0], d1[1]))
