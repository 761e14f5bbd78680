"""Disturbance observers of the lumped term G (docs/math.md §4, §5), compiled, behind one interface.

All three estimate G = v̇_r − M⁻¹τ on the five channels (u, v, w, q, r), units m/s² and rad/s².
Each update is forward Euler over [t_k, t_k + dt] with the values at t_k: ``G_meas`` is the
measured acceleration minus M⁻¹τ, ``minv_tau`` = M⁻¹τ_k on the five channels.

* the kernels :func:`fosmo_update`, :func:`smo_update`, :func:`ndo_update` advance the observer
  state (v̂_r, Ĝ, ω̂) as tuples of floats; the FOSMO's fractional memory is an SOE array that
  :func:`fosmo_update` advances in place. The vehicle step calls them through :func:`observer_update`.
* the classes :class:`Fosmo`, :class:`Smo`, :class:`Ndo` hold the gains and give the same update
  as a pure Python API (``init``, ``estimate``, ``update``; the input state is never modified),
  for tests and for scripts.

Observers are chosen by name in a scenario via ``OBSERVERS``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple, Protocol

import numpy as np

from vehicle.compiled import inlined, kernel
from vehicle.fractional import PackedKernel, SOEKernel, SOEState, soe_advance
from vehicle.model import Vec5, sgn

Array = np.ndarray
FOSMO, SMO, NDO = 0, 1, 2
OBSERVERS = ("fosmo", "smo", "ndo")
PackedGains = tuple[float, float, float, float, float, float, float]  # see observer_update

_ZERO5 = (0.0, 0.0, 0.0, 0.0, 0.0)


class ObserverState(NamedTuple):
    """The observer state: v̂_r, Ĝ, the adaptive gains ω̂ (an NDO uses Ĝ only) and the SOE memory."""

    v_hat: Vec5
    G_hat: Vec5
    omega_hat: Vec5
    frac: SOEState  # SOE memory of D^m ṽ_r, n = steps taken (5 × 0 memory for SMO and NDO)


class Observer(Protocol):
    @property
    def name(self) -> str: ...

    @property
    def code(self) -> int: ...

    def packed(self) -> PackedGains: ...

    def soe(self) -> PackedKernel: ...

    def init(self, v_r0: Vec5) -> ObserverState: ...

    def estimate(self, state: ObserverState) -> Vec5: ...

    def update(self, state: ObserverState, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float) -> Any: ...


@kernel
def fosmo_channel(
    v_hat: float, G_hat: float, omega_hat: float, vt: float, dm: float, dm1: float,
    G_meas: float, minv_tau: float, dt: float, gains: PackedGains,
) -> tuple[float, float, float]:  # fmt: skip
    """One channel of the FOSMO step (docs/math.md §4, eqs. 17, 19–21): the next (v̂_r, Ĝ, ω̂).

    Ω = k_s ṽ + D^m ṽ + ṽ̇,  Ĝ̇ = D^{m+1} ṽ + k_s ṽ̇ + ω̂ sgnΩ + μ_1 sig^{e_1}Ω + μ_2 sig^{e_2}Ω + μ_3 Ω,
    ω̂̇ = λ|Ω|, v̂̇_r = Ĝ + M⁻¹τ, with ``vt`` = ṽ = v_r − v̂_r, ṽ̇ = G_meas − Ĝ, and ``dm``, ``dm1``
    = D^m ṽ, D^{m+1} ṽ at t_k. ``gains`` = (k_s, μ_1, μ_2, μ_3, e_1, e_2, λ).
    """
    k_s, mu1, mu2, mu3, e1, e2, lam = gains
    vtd = G_meas - G_hat  # ṽ̇ = G_meas − Ĝ
    om = k_s * vt + dm + vtd  # Ω, eq. 17
    a = abs(om)
    reach = (omega_hat + mu1 * a**e1 + mu2 * a**e2) * sgn(om) + mu3 * om  # eq. 19 terms
    return (
        v_hat + dt * (G_hat + minv_tau),  # observer model v̂̇_r = Ĝ + M⁻¹τ
        G_hat + dt * (dm1 + k_s * vtd + reach),  # eq. 20
        omega_hat + lam * dt * a,  # eq. 21
    )


@kernel
def smo_channel(
    v_hat: float, G_hat: float, omega_hat: float, v_r: float, G_meas: float, minv_tau: float, dt: float,
    gains: PackedGains,
) -> tuple[float, float, float]:  # fmt: skip
    """One channel of Method 1, the FOSMO without its fractional and power terms (docs/math.md §5.1).

    Ω = k_s ṽ + ṽ̇,  Ĝ̇ = k_s ṽ̇ + ω̂ sgnΩ + μ_3 Ω,  ω̂̇ = λ|Ω|.  ``gains`` = (k_s, μ_3, λ, …).
    """
    k_s, mu3, lam = gains[0], gains[1], gains[2]
    vtd = G_meas - G_hat
    om = k_s * (v_r - v_hat) + vtd
    return (
        v_hat + dt * (G_hat + minv_tau),
        G_hat + dt * (k_s * vtd + omega_hat * sgn(om) + mu3 * om),
        omega_hat + lam * dt * abs(om),
    )


Triple = tuple[float, float, float]


@kernel
def _columns(c0: Triple, c1: Triple, c2: Triple, c3: Triple, c4: Triple) -> tuple[Vec5, Vec5, Vec5]:
    """Five channels' (v̂_r, Ĝ, ω̂) as the three 5-tuples."""
    return (
        (c0[0], c1[0], c2[0], c3[0], c4[0]),
        (c0[1], c1[1], c2[1], c3[1], c4[1]),
        (c0[2], c1[2], c2[2], c3[2], c4[2]),
    )


@inlined
def fosmo_update(
    v_hat: Vec5, G_hat: Vec5, omega_hat: Vec5, frac: Array, n: int,
    v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float, gains: PackedGains, soe: PackedKernel,
    scratch: Array,
) -> tuple[Vec5, Vec5, Vec5]:  # fmt: skip
    """One FOSMO step on the five channels (:func:`fosmo_channel`); advances ``frac`` in place.

    D^m and D^{m+1} are the RL operators of ``vehicle.fractional`` on ṽ (``frac`` holds n samples
    of it); ``scratch`` is a 3 × 5 array for ṽ and the two operators.
    """
    vt, dm, dm1 = scratch[0], scratch[1], scratch[2]
    for i in range(5):
        vt[i] = v_r[i] - v_hat[i]
    soe_advance(frac, n, vt, soe, dm, dm1)

    def channel(i: int) -> Triple:
        return fosmo_channel(
            v_hat[i], G_hat[i], omega_hat[i], float(vt[i]), float(dm[i]), float(dm1[i]),
            G_meas[i], minv_tau[i], dt, gains,
        )  # fmt: skip

    return _columns(channel(0), channel(1), channel(2), channel(3), channel(4))


@kernel
def smo_update(
    v_hat: Vec5, G_hat: Vec5, omega_hat: Vec5, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float,
    gains: PackedGains,
) -> tuple[Vec5, Vec5, Vec5]:  # fmt: skip
    """One SMO step on the five channels (:func:`smo_channel`)."""

    def channel(i: int) -> Triple:
        return smo_channel(v_hat[i], G_hat[i], omega_hat[i], v_r[i], G_meas[i], minv_tau[i], dt, gains)

    return _columns(channel(0), channel(1), channel(2), channel(3), channel(4))


@kernel
def ndo_update(G_hat: Vec5, G_meas: Vec5, dt: float, gain: float) -> Vec5:
    """Method 2, the NDO of Chen et al. (2000) on G in direct form, Ĝ̇ = L (G_meas − Ĝ)."""
    c = dt * gain
    return (
        G_hat[0] + c * (G_meas[0] - G_hat[0]),
        G_hat[1] + c * (G_meas[1] - G_hat[1]),
        G_hat[2] + c * (G_meas[2] - G_hat[2]),
        G_hat[3] + c * (G_meas[3] - G_hat[3]),
        G_hat[4] + c * (G_meas[4] - G_hat[4]),
    )


@inlined
def observer_update(
    code: int, v_hat: Vec5, G_hat: Vec5, omega_hat: Vec5, frac: Array, n: int,
    v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float, gains: PackedGains, soe: PackedKernel,
    scratch: Array,
) -> tuple[Vec5, Vec5, Vec5]:  # fmt: skip
    """The update of observer ``code`` (FOSMO, SMO or NDO) on the common state."""
    if code == FOSMO:
        return fosmo_update(v_hat, G_hat, omega_hat, frac, n, v_r, G_meas, minv_tau, dt, gains, soe, scratch)
    if code == SMO:
        return smo_update(v_hat, G_hat, omega_hat, v_r, G_meas, minv_tau, dt, gains)
    return v_hat, ndo_update(G_hat, G_meas, dt, gains[0]), omega_hat


def _readonly_empty() -> Array:
    a = np.zeros(0)
    a.setflags(write=False)  # typed like the FOSMO's read-only SOE coefficients: one compiled loop
    return a


_NO_SOE: PackedKernel = (*(_readonly_empty() for _ in range(4)), 0.0, 0.0, 1.0, 0.5, 0.0, 0.0)  # type: ignore[assignment]


class _Methods:
    """``init``, ``estimate`` and the pure ``update`` of every observer, through the kernels."""

    __slots__ = ()
    code: ClassVar[int]

    def packed(self) -> PackedGains:
        raise NotImplementedError  # pragma: no cover

    def soe(self) -> PackedKernel:
        """The SOE coefficients for the kernels (unused placeholders for SMO and NDO)."""
        return _NO_SOE

    def _frac(self) -> Array:
        return np.zeros((5, 0))

    def init(self, v_r0: Vec5) -> ObserverState:
        """v̂_r(0) = v_r(0), Ĝ(0) = 0, ω̂(0) = 0 (docs/math.md §11)."""
        frac = self._frac()
        frac.setflags(write=False)
        return ObserverState(tuple(map(float, v_r0)), _ZERO5, _ZERO5, SOEState(0, frac))  # type: ignore[arg-type]

    def estimate(self, state: ObserverState) -> Vec5:
        return state.G_hat

    def update(
        self, state: ObserverState, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float
    ) -> ObserverState:
        """The state after one step; ``state`` is left as it was."""
        frac = state.frac.Z.copy()
        v, g, mt = (_floats5(a) for a in (v_r, G_meas, minv_tau))
        v_hat, G_hat, omega_hat = observer_update(
            self.code, state.v_hat, state.G_hat, state.omega_hat, frac, state.frac.n,
            v, g, mt, float(dt), self.packed(), self.soe(), np.empty((3, 5)),
        )  # fmt: skip
        frac.setflags(write=False)
        return ObserverState(v_hat, G_hat, omega_hat, SOEState(state.frac.n + 1, frac))


def _floats5(a: Vec5) -> Vec5:
    return (float(a[0]), float(a[1]), float(a[2]), float(a[3]), float(a[4]))


@dataclass(frozen=True, slots=True)
class FosmoGains:
    """FOSMO gains (the paper's gain table; m = −0.5 and the SOE tolerance ε: docs/math.md §11)."""

    k_s: float = 5.0
    m: float = -0.5
    mu1: float = 1.5
    mu2: float = 1.3
    mu3: float = 0.5
    e1: float = 5.0 / 7.0
    e2: float = 7.0 / 5.0
    lam: float = 5.0
    eps: float = 1e-9

    def __post_init__(self) -> None:
        if not -1.0 < self.m < 0.0:
            raise ValueError(f"FosmoGains.m must lie in (-1, 0), got {self.m}")
        if not 0.0 < self.e1 < 1.0 < self.e2:
            raise ValueError(f"FosmoGains needs 0 < e1 < 1 < e2, got e1={self.e1}, e2={self.e2}")
        if not 0.0 < self.eps < 1.0:
            raise ValueError(f"FosmoGains.eps must lie in (0, 1), got {self.eps}")
        for n in ("k_s", "mu1", "mu2", "mu3", "lam"):
            if not getattr(self, n) > 0:
                raise ValueError(f"FosmoGains.{n} must be > 0, got {getattr(self, n)}")


class Fosmo(_Methods):
    """Fractional-order sliding-mode observer (docs/math.md §4, eqs. 17, 19–21).

    D^m, D^{m+1} are the RL operators of ``vehicle.fractional`` by SOE on [dt, horizon] (s),
    horizon ≥ run length.
    """

    __slots__ = ("gains", "kernel")
    name = "fosmo"
    code = FOSMO

    def __init__(self, gains: FosmoGains, dt: float, horizon: float) -> None:
        self.gains = gains
        self.kernel = SOEKernel.build(gains.m, dt, horizon, gains.eps)

    def packed(self) -> PackedGains:
        g = self.gains
        return (
            float(g.k_s),
            float(g.mu1),
            float(g.mu2),
            float(g.mu3),
            float(g.e1),
            float(g.e2),
            float(g.lam),
        )

    def soe(self) -> PackedKernel:
        return self.kernel.packed

    def _frac(self) -> Array:
        return np.zeros((5, self.kernel.P + 6))


@dataclass(frozen=True, slots=True)
class Smo(_Methods):
    """Method 1, the FOSMO without the fractional and power terms (docs/math.md §5.1).

    Ω = k_s ṽ + ṽ̇, Ĝ̇ = k_s ṽ̇ + ω̂ sgnΩ + μ_3 Ω, ω̂̇ = λ|Ω|.
    """

    k_s: float = 5.0
    mu3: float = 0.5
    lam: float = 5.0
    name: ClassVar[str] = "smo"
    code: ClassVar[int] = SMO

    def __post_init__(self) -> None:
        for n in ("k_s", "mu3", "lam"):
            if not getattr(self, n) > 0:
                raise ValueError(f"Smo.{n} must be > 0, got {getattr(self, n)}")

    def packed(self) -> PackedGains:
        return (float(self.k_s), float(self.mu3), float(self.lam), 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Ndo(_Methods):
    """Method 2, the NDO of Chen et al. (2000) on G, direct form Ĝ̇ = L (G_meas − Ĝ) (docs/math.md §5.2).

    L = diag(gain) in 1/s; Ĝ(0) = 0 (z(0) = −L v_r(0)).
    """

    gain: float = 5.0
    name: ClassVar[str] = "ndo"
    code: ClassVar[int] = NDO

    def __post_init__(self) -> None:
        if not self.gain > 0:
            raise ValueError(f"Ndo.gain must be > 0, got {self.gain}")

    def packed(self) -> PackedGains:
        return (float(self.gain), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
