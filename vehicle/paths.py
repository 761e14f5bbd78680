"""Parameterised paths p_f(s) with analytic derivatives, and their path-frame geometry.

docs/math.md §2.1, §2.2, §2.6, §8, §9: the path angles ψ_f, θ_f and their s-derivatives, ρ, the path-frame
rotation R_SF, the formation offset paths η_r(s) = p_f(s) + R_SF(s) ι, the helix of Case 1, the
S-curve and the tangent circle of Case 2. Positions in m in the NED frame I; s is the path parameter
(not arc length: ρ(s) = ‖∂p_f/∂s‖ metres of path per unit of s).

A path is packed for the kernels as a tuple of 11 floats ``(kind, a_0 … a_6, ι_x, ι_y, ι_z)``:
the kind (:data:`HELIX`, :data:`SCURVE`, :data:`CIRCLE`), its parameters in the order of its
dataclass, and the formation offset ι (zero for the path itself). Every derivative is analytic,
those of an offset path included (its second derivative needs the base's third).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

from vehicle.compiled import kernel

Vec3 = tuple[float, float, float]
Packed = tuple[float, float, float, float, float, float, float, float, float, float, float]

HELIX, SCURVE, CIRCLE = 0.0, 1.0, 2.0
_TWO_PI = 2.0 * math.pi


@kernel
def wrap(a: float) -> float:
    """Angle reduced to (−π, π]."""
    b = (a + math.pi) % _TWO_PI
    if b <= 0.0:
        b += _TWO_PI
    return b - math.pi


class Geometry(NamedTuple):
    """Path-frame quantities at one s (docs/math.md §2.1–§2.2)."""

    p: Vec3  # path point p_f(s), m
    psi: float  # ψ_f, rad
    theta: float  # θ_f, rad (nose-up positive: a diving path has θ_f < 0)
    dpsi_ds: float  # dψ_f/ds, rad per unit s
    dtheta_ds: float  # dθ_f/ds, rad per unit s
    rho: float  # ‖p'(s)‖, m per unit s


@kernel
def geometry_from_derivatives(p: Vec3, d1: Vec3, d2: Vec3) -> Geometry:
    """Path angles and their s-derivatives from p', p'' (docs/math.md §2.1–§2.2)."""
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


@kernel
def frame(psi: float, theta: float) -> tuple[Vec3, Vec3, Vec3]:
    """Columns (t, n, b) of R_SF = R_z(ψ_f) R_y(θ_f): tangent, starboard, down."""
    cp, sp, ct, st = math.cos(psi), math.sin(psi), math.cos(theta), math.sin(theta)
    return (cp * ct, sp * ct, -st), (-sp, cp, 0.0), (cp * st, sp * st, ct)


@kernel
def base_point(path: Packed, s: float) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """p_f(s) of the packed path's base and its first three derivatives in s."""
    kind = path[0]
    if kind == HELIX:  # x = c_x + R cos(ω s), y = c_y + R sin(ω s), z = c_z + k s
        R, w, k, cx, cy, cz = path[1], path[2], path[3], path[4], path[5], path[6]
        c, sn = math.cos(w * s), math.sin(w * s)
        return (
            (cx + R * c, cy + R * sn, cz + k * s),
            (-R * w * sn, R * w * c, k),
            (-R * w * w * c, -R * w * w * sn, 0.0),
            (R * w * w * w * sn, -R * w * w * w * c, 0.0),
        )
    if kind == SCURVE:  # x = a s, y = A sin(ω s), z = k s, plus an origin
        a, A, w, k, ox, oy, oz = path[1], path[2], path[3], path[4], path[5], path[6], path[7]
        c, sn = math.cos(w * s), math.sin(w * s)
        return (
            (ox + a * s, oy + A * sn, oz + k * s),
            (a, A * w * c, k),
            (0.0, -A * w * w * sn, 0.0),
            (0.0, -A * w * w * w * c, 0.0),
        )
    # CIRCLE: x = x_a + R sin φ − R sin ψ_0, y = y_a − R cos φ + R cos ψ_0, z = z_a, φ = s − s0 + ψ_0
    R, xa, ya, za, s0, psi0 = path[1], path[2], path[3], path[4], path[5], path[6]
    phi = s - s0 + psi0
    c, sn = math.cos(phi), math.sin(phi)
    return (
        (xa + R * sn - R * math.sin(psi0), ya - R * c + R * math.cos(psi0), za),
        (R * c, R * sn, 0.0),
        (-R * sn, R * c, 0.0),
        (-R * c, -R * sn, 0.0),
    )


@kernel
def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def path_point(path: Packed, s: float) -> tuple[Vec3, Vec3, Vec3]:
    """η(s), η'(s), η''(s) of the packed path: the base itself, or its offset by ι.

    η = p + R ι, η' = p' + R (ω × ι), η'' = p'' + R (ω × (ω × ι) + ω' × ι), with R = R_SF and
    ω = (−sin θ ψ', θ', cos θ ψ') the path frame's rate per unit s in its own axes (R' = R [ω]×);
    ψ'', θ'' for ω' come from the base's third derivative (docs/math.md §2.6).
    """
    p, d1, d2, d3 = base_point(path, s)
    ix, iy, iz = path[8], path[9], path[10]
    if ix == 0.0 and iy == 0.0 and iz == 0.0:
        return p, d1, d2
    x1, y1, z1 = d1
    x2, y2, z2 = d2
    x3, y3, z3 = d3
    h2 = x1 * x1 + y1 * y1
    h = math.sqrt(h2)
    n2 = h2 + z1 * z1
    A = x1 * x2 + y1 * y2  # h h'
    hp = A / h
    hpp = (x2 * x2 + y2 * y2 + x1 * x3 + y1 * y3) / h - A * A / (h2 * h)
    C = x1 * y2 - y1 * x2
    psi, theta = math.atan2(y1, x1), math.atan2(-z1, h)
    dpsi = C / h2
    ddpsi = (x1 * y3 - y1 * x3) / h2 - 2.0 * C * A / (h2 * h2)
    N = z1 * hp - z2 * h
    dtheta = N / n2
    ddtheta = (z1 * hpp - z3 * h) / n2 - N * 2.0 * (A + z1 * z2) / (n2 * n2)
    st, ct = math.sin(theta), math.cos(theta)
    w = (-st * dpsi, dtheta, ct * dpsi)
    wd = (-ct * dtheta * dpsi - st * ddpsi, ddtheta, -st * dtheta * dpsi + ct * ddpsi)
    iota = (ix, iy, iz)
    c1 = _cross(w, iota)
    wc = _cross(w, c1)
    wi = _cross(wd, iota)
    c2 = (wc[0] + wi[0], wc[1] + wi[1], wc[2] + wi[2])
    t, n, b = frame(psi, theta)
    return (
        (p[0] + t[0] * ix + n[0] * iy + b[0] * iz,
         p[1] + t[1] * ix + n[1] * iy + b[1] * iz,
         p[2] + t[2] * ix + n[2] * iy + b[2] * iz),
        (x1 + t[0] * c1[0] + n[0] * c1[1] + b[0] * c1[2],
         y1 + t[1] * c1[0] + n[1] * c1[1] + b[1] * c1[2],
         z1 + t[2] * c1[0] + n[2] * c1[1] + b[2] * c1[2]),
        (x2 + t[0] * c2[0] + n[0] * c2[1] + b[0] * c2[2],
         y2 + t[1] * c2[0] + n[1] * c2[1] + b[1] * c2[2],
         z2 + t[2] * c2[0] + n[2] * c2[1] + b[2] * c2[2]),
    )  # fmt: skip


@kernel
def path_geometry(path: Packed, s: float) -> Geometry:
    """The geometry of the packed path at s."""
    p, d1, d2 = path_point(path, s)
    return geometry_from_derivatives(p, d1, d2)


@kernel
def path_rho(path: Packed, s: float) -> float:
    """ρ(s) = ‖η'(s)‖ of the packed path, m per unit s: ``path_geometry(path, s).rho`` bit for bit,
    without the angles."""
    xd, yd, zd = path_point(path, s)[1]
    return math.sqrt(xd * xd + yd * yd + zd * zd)


@kernel
def tangent_circle(path: Packed, s_mid: float, radius: float) -> Packed:
    """The circle that leaves ``path`` at s_mid in its heading (C¹ in x–y; docs/math.md §9)."""
    g = path_geometry(path, s_mid)
    return (CIRCLE, radius, g.p[0], g.p[1], g.p[2], s_mid, g.psi, 0.0, 0.0, 0.0, 0.0)


@kernel
def with_offset(path: Packed, iota: Vec3) -> Packed:
    """The offset path η_r(s) = p_f(s) + R_SF(s) ι over the base of ``path``."""
    return (path[0], path[1], path[2], path[3], path[4], path[5], path[6], path[7], iota[0], iota[1], iota[2])


class Path(Protocol):
    def packed(self) -> Packed: ...

    def point(self, s: float) -> tuple[Vec3, Vec3, Vec3]: ...

    def geometry(self, s: float) -> Geometry: ...


class _PathMethods:
    """``point`` and ``geometry`` of a path dataclass, through its packed form."""

    __slots__ = ()

    def packed(self) -> Packed:
        raise NotImplementedError  # pragma: no cover

    def point(self, s: float) -> tuple[Vec3, Vec3, Vec3]:
        """(p, p', p'') at s."""
        return path_point(self.packed(), float(s))

    def geometry(self, s: float) -> Geometry:
        """The path-frame geometry at s."""
        return path_geometry(self.packed(), float(s))


@dataclass(frozen=True, slots=True)
class Helix(_PathMethods):
    """x = c_x + R cos(ω s), y = c_y + R sin(ω s), z = c_z + k s (Case 1: R=45, ω=0.1, k=0.5)."""

    radius: float = 45.0
    omega: float = 0.1
    climb: float = 0.5
    center: Vec3 = (0.0, 0.0, 0.0)

    def packed(self) -> Packed:
        cx, cy, cz = self.center
        return _pack(HELIX, self.radius, self.omega, self.climb, cx, cy, cz, 0.0)


@dataclass(frozen=True, slots=True)
class SCurve(_PathMethods):
    """x = a s, y = A sin(ω s), z = k s, plus an origin (Case 2: a=3, A=30, ω=0.1, k=0.5)."""

    along: float = 3.0
    amplitude: float = 30.0
    omega: float = 0.1
    climb: float = 0.5
    origin: Vec3 = (0.0, 0.0, 0.0)

    def packed(self) -> Packed:
        ox, oy, oz = self.origin
        return _pack(SCURVE, self.along, self.amplitude, self.omega, self.climb, ox, oy, oz)


@dataclass(frozen=True, slots=True)
class Circle(_PathMethods):
    """Constant-depth circle through ``anchor`` with heading ``heading0`` at s = s0.

    x = x_a + R sin(φ) − R sin ψ_0, y = y_a − R cos(φ) + R cos ψ_0, z = z_a with φ = s − s0 + ψ_0.
    R > 0 turns to starboard (ψ_f = φ increases with s), ρ = R.
    """

    radius: float
    anchor: Vec3
    s0: float = 0.0
    heading0: float = 0.0

    def packed(self) -> Packed:
        xa, ya, za = self.anchor
        return _pack(CIRCLE, self.radius, xa, ya, za, self.s0, self.heading0, 0.0)


@dataclass(frozen=True, slots=True)
class OffsetPath(_PathMethods):
    """Formation reference path η_r(s) = p_f(s) + R_SF(s) ι (docs/math.md §2.6).

    ι = (along tangent, to starboard, down) in m, in the path frame of ``base``.
    """

    base: Helix | SCurve | Circle
    iota: Vec3

    def packed(self) -> Packed:
        return with_offset(self.base.packed(), tuple(map(float, self.iota)))  # type: ignore[arg-type]


def unpack(path: Packed) -> Helix | SCurve | Circle | OffsetPath:
    """The dataclass of a packed path (for reading a path the kernels made, e.g. a tangent circle)."""
    kind, a = path[0], path[1:8]
    base: Helix | SCurve | Circle
    if kind == HELIX:
        base = Helix(a[0], a[1], a[2], (a[3], a[4], a[5]))
    elif kind == SCURVE:
        base = SCurve(a[0], a[1], a[2], a[3], (a[4], a[5], a[6]))
    else:
        base = Circle(a[0], (a[1], a[2], a[3]), a[4], a[5])
    iota = (path[8], path[9], path[10])
    return base if iota == (0.0, 0.0, 0.0) else OffsetPath(base, iota)


def _pack(kind: float, *params: float) -> Packed:
    return (kind, *map(float, params), 0.0, 0.0, 0.0)  # type: ignore[return-value]
