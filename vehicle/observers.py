"""Disturbance observers of the lumped term G (PAPER.md §4, §5), behind one interface.

All three estimate G = v̇_r − M⁻¹τ (§1.3) on the five channels (u, v, w, q, r), units m/s² and
rad/s². Each observer is a frozen parameter object with three pure methods:

* ``init(v_r0) -> state``: the initial state (§11 row 15: v̂_r(0) = v_r(0), everything else 0);
* ``estimate(state) -> Ĝ_k`` (a 5-tuple of floats), used by the controller at t_k;
* ``update(state, v_r, G_meas, minv_tau, dt) -> state``: forward Euler over [t_k, t_k + dt]
  with the values at t_k (§6.1 steps 4 and 7). ``G_meas`` is the measured acceleration minus
  M⁻¹τ (§4.1), ``minv_tau`` = M⁻¹τ_k on the five channels.

States are frozen dataclasses of numpy arrays; ``update`` never modifies its input.
Observers are chosen by name in a scenario via ``OBSERVERS``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from vehicle.fractional import SOEKernel, SOEState, soe_init, soe_step
from vehicle.model import Vec5

Array = np.ndarray


class Observer(Protocol):
    name: str

    def init(self, v_r0: Vec5) -> Any: ...

    def estimate(self, state: Any) -> Vec5: ...

    def update(self, state: Any, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float) -> Any: ...


def _as_tuple(a: Array) -> Vec5:
    return (float(a[0]), float(a[1]), float(a[2]), float(a[3]), float(a[4]))


# --- FOSMO ---------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class FosmoState:
    v_hat: Array  # (5,) v̂_r
    G_hat: Array  # (5,) Ĝ
    omega_hat: Array  # (5,) adaptive switching gains ω̂ (eq. 21)
    G_hat_t: Vec5  # Ĝ as floats, for the controller
    frac: SOEState  # SOE memory of D^m ṽ_r: the fractional history is state


@dataclass(frozen=True, slots=True)
class FosmoGains:
    """FOSMO gains (PAPER.md §8 table; m = −0.5 by §11 row 1; ε of the SOE by §11 row 22)."""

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


class Fosmo:
    """Fractional-order sliding-mode observer (PAPER.md §4, eqs. 17, 19–21).

    Ω = k_s ṽ + D^m ṽ + ṽ̇, Ĝ̇ = D^{m+1} ṽ + k_s ṽ̇ + ω̂ sgnΩ + μ_1 sig^{e_1}Ω + μ_2 sig^{e_2}Ω + μ_3 Ω,
    ω̂̇ = λ|Ω|, with ṽ = v_r − v̂_r and ṽ̇ = G_meas − Ĝ (§4.1). D^m, D^{m+1} are the RL operators of
    FRACTIONAL.md by SOE (horizon ≥ run length, s; dt in s, §4.2).
    """

    name = "fosmo"

    def __init__(self, gains: FosmoGains, dt: float, horizon: float) -> None:
        self.gains = gains
        self.kernel = SOEKernel.build(gains.m, dt, horizon, gains.eps)

    def init(self, v_r0: Vec5) -> FosmoState:
        z = np.zeros(5)
        return FosmoState(np.array(v_r0, dtype=float), z, z, (0.0,) * 5, soe_init(self.kernel, 5))  # type: ignore[arg-type]

    def estimate(self, state: FosmoState) -> Vec5:
        return state.G_hat_t

    def update(self, st: FosmoState, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float) -> FosmoState:
        vt = np.array(v_r) - st.v_hat
        vtd = np.array(G_meas) - st.G_hat
        k = self.gains
        dm, dm1, frac = soe_step(self.kernel, st.frac, vt)
        omega = k.k_s * vt + dm + vtd
        a = np.abs(omega)
        sg = np.sign(omega)
        reach = (st.omega_hat + k.mu1 * a**k.e1 + k.mu2 * a**k.e2) * sg + k.mu3 * omega
        G_dot = dm1 + k.k_s * vtd + reach
        G_hat = st.G_hat + dt * G_dot
        return FosmoState(
            st.v_hat + dt * (st.G_hat + np.array(minv_tau)),
            G_hat,
            st.omega_hat + (dt * k.lam) * a,
            _as_tuple(G_hat),
            frac,
        )


# --- Method 1: linear reaching-law SMO -----------------------------------------------------


@dataclass(frozen=True, slots=True)
class SmoState:
    v_hat: Array
    G_hat: Array
    omega_hat: Array
    G_hat_t: Vec5


@dataclass(frozen=True, slots=True)
class Smo:
    """Method 1, the FOSMO without the fractional and power terms (PAPER.md §5.1).

    Ω = k_s ṽ + ṽ̇, Ĝ̇ = k_s ṽ̇ + ω̂ sgnΩ + μ_3 Ω, ω̂̇ = λ|Ω|.
    """

    k_s: float = 5.0
    mu3: float = 0.5
    lam: float = 5.0
    name: ClassVar[str] = "smo"

    def __post_init__(self) -> None:
        for n in ("k_s", "mu3", "lam"):
            if not getattr(self, n) > 0:
                raise ValueError(f"Smo.{n} must be > 0, got {getattr(self, n)}")

    def init(self, v_r0: Vec5) -> SmoState:
        z = np.zeros(5)
        return SmoState(np.array(v_r0, dtype=float), z, z, (0.0,) * 5)

    def estimate(self, state: SmoState) -> Vec5:
        return state.G_hat_t

    def update(self, st: SmoState, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float) -> SmoState:
        vt = np.array(v_r) - st.v_hat
        vtd = np.array(G_meas) - st.G_hat
        omega = self.k_s * vt + vtd
        G_hat = st.G_hat + dt * (self.k_s * vtd + st.omega_hat * np.sign(omega) + self.mu3 * omega)
        return SmoState(
            st.v_hat + dt * (st.G_hat + np.array(minv_tau)),
            G_hat,
            st.omega_hat + (dt * self.lam) * np.abs(omega),
            _as_tuple(G_hat),
        )


# --- Method 2: nonlinear disturbance observer ----------------------------------------------


@dataclass(frozen=True, slots=True)
class NdoState:
    G_hat: Vec5


@dataclass(frozen=True, slots=True)
class Ndo:
    """Method 2, the NDO of Chen et al. (2000) on G, direct form Ĝ̇ = L (G_meas − Ĝ) (PAPER.md §5.2).

    L = diag(gain) in 1/s; Ĝ(0) = 0 (z(0) = −L v_r(0)).
    """

    gain: float = 5.0
    name: ClassVar[str] = "ndo"

    def __post_init__(self) -> None:
        if not self.gain > 0:
            raise ValueError(f"Ndo.gain must be > 0, got {self.gain}")

    def init(self, v_r0: Vec5) -> NdoState:
        return NdoState((0.0,) * 5)  # type: ignore[arg-type]

    def estimate(self, state: NdoState) -> Vec5:
        return state.G_hat

    def update(self, st: NdoState, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float) -> NdoState:
        c = dt * self.gain
        return NdoState(tuple(g + c * (gm - g) for g, gm in zip(st.G_hat, G_meas, strict=True)))  # type: ignore[arg-type]


OBSERVERS = ("fosmo", "smo", "ndo")
