"""Disturbance observers of the lumped term G (PAPER.md §4, §5), behind one interface.

All three estimate G = v̇_r − M⁻¹τ (§1.3) on the five channels (u, v, w, q, r), units m/s² and
rad/s². Each observer is a frozen parameter object with three pure methods:

* ``init(v_r0) -> state``: the initial state (§11 row 15: v̂_r(0) = v_r(0), everything else 0);
* ``estimate(state) -> Ĝ_k`` (a 5-tuple of floats), used by the controller at t_k;
* ``update(state, v_r, G_meas, minv_tau, dt) -> state``: forward Euler over [t_k, t_k + dt]
  with the values at t_k (§6.1 steps 4 and 7). ``G_meas`` is the measured acceleration minus
  M⁻¹τ (§4.1), ``minv_tau`` = M⁻¹τ_k on the five channels.

States are frozen dataclasses of tuples (and the SOE memory); ``update`` never modifies its input.
The per-channel arithmetic is plain Python: for five channels numpy's per-call cost dominates.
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
    @property
    def name(self) -> str: ...

    def init(self, v_r0: Vec5) -> Any: ...

    def estimate(self, state: Any) -> Vec5: ...

    def update(self, state: Any, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float) -> Any: ...


_ZERO5 = (0.0, 0.0, 0.0, 0.0, 0.0)


# --- FOSMO ---------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class FosmoState:
    v_hat: Vec5  # v̂_r
    G_hat: Vec5  # Ĝ
    omega_hat: Vec5  # adaptive switching gains ω̂ (eq. 21)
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
        return FosmoState(tuple(map(float, v_r0)), _ZERO5, _ZERO5, soe_init(self.kernel, 5))  # type: ignore[arg-type]

    def estimate(self, state: FosmoState) -> Vec5:
        return state.G_hat

    def update(self, st: FosmoState, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float) -> FosmoState:
        k = self.gains
        k_s, mu1, mu2, mu3, e1, e2, lam_dt = k.k_s, k.mu1, k.mu2, k.mu3, k.e1, k.e2, k.lam * dt
        vt = [a - b for a, b in zip(v_r, st.v_hat, strict=True)]
        dm, dm1, frac = soe_step(self.kernel, st.frac, vt)
        G_hat, omega_hat, v_hat = [], [], []
        for i, (dmi, dm1i) in enumerate(zip(dm.tolist(), dm1.tolist(), strict=True)):
            gh = st.G_hat[i]
            vtd = G_meas[i] - gh  # ṽ̇ = G_meas − Ĝ (§4.1)
            om = k_s * vt[i] + dmi + vtd  # Ω, eq. 17
            a = abs(om)
            sg = (om > 0.0) - (om < 0.0)
            reach = (st.omega_hat[i] + mu1 * a**e1 + mu2 * a**e2) * sg + mu3 * om  # eq. 19 terms
            G_hat.append(gh + dt * (dm1i + k_s * vtd + reach))  # eq. 20
            omega_hat.append(st.omega_hat[i] + lam_dt * a)  # eq. 21
            v_hat.append(st.v_hat[i] + dt * (gh + minv_tau[i]))  # after eq. 16
        return FosmoState(tuple(v_hat), tuple(G_hat), tuple(omega_hat), frac)  # type: ignore[arg-type]


# --- Method 1: linear reaching-law SMO -----------------------------------------------------


@dataclass(frozen=True, slots=True)
class SmoState:
    v_hat: Vec5
    G_hat: Vec5
    omega_hat: Vec5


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
        return SmoState(tuple(map(float, v_r0)), _ZERO5, _ZERO5)  # type: ignore[arg-type]

    def estimate(self, state: SmoState) -> Vec5:
        return state.G_hat

    def update(self, st: SmoState, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float) -> SmoState:
        k_s, mu3, lam_dt = self.k_s, self.mu3, self.lam * dt
        G_hat, omega_hat, v_hat = [], [], []
        for i in range(5):
            gh = st.G_hat[i]
            vtd = G_meas[i] - gh
            om = k_s * (v_r[i] - st.v_hat[i]) + vtd
            sg = (om > 0.0) - (om < 0.0)
            G_hat.append(gh + dt * (k_s * vtd + st.omega_hat[i] * sg + mu3 * om))
            omega_hat.append(st.omega_hat[i] + lam_dt * abs(om))
            v_hat.append(st.v_hat[i] + dt * (gh + minv_tau[i]))
        return SmoState(tuple(v_hat), tuple(G_hat), tuple(omega_hat))  # type: ignore[arg-type]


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
        return NdoState((0.0,) * 5)

    def estimate(self, state: NdoState) -> Vec5:
        return state.G_hat

    def update(self, st: NdoState, v_r: Vec5, G_meas: Vec5, minv_tau: Vec5, dt: float) -> NdoState:
        c = dt * self.gain
        return NdoState(tuple(g + c * (gm - g) for g, gm in zip(st.G_hat, G_meas, strict=True)))  # type: ignore[arg-type]


OBSERVERS = ("fosmo", "smo", "ndo")
