"""The FOSMO, the SMO (Method 1) and the NDO (Method 2) converge to a known constant and a known
sinusoidal G, with errors that tell the three apart (their equations are checked against
references written from them in ``test_observer_reference``).

Test plant on all five channels: v̇ = G(t) + M⁻¹τ with τ = −M·k v (keeps v bounded); the plant is
integrated exactly enough by Euler at dt = 1 ms, and the observer gets G_meas = G(t).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle.observers import Fosmo, FosmoGains, Ndo, Smo

DT = 1e-3


def simulate(observer, G, t_end: float):
    v = np.zeros(5)
    st = observer.init(tuple(v.tolist()))
    ts, err = [], []
    for k in range(int(round(t_end / DT))):
        t = k * DT
        g = G(t)
        minv_tau = -2.0 * v  # M⁻¹τ
        gh = np.array(observer.estimate(st))
        ts.append(t)
        err.append(g - gh)
        st = observer.update(st, tuple(v.tolist()), tuple(g.tolist()), tuple(minv_tau.tolist()), DT)
        v = v + DT * (g + minv_tau)
    return np.array(ts), np.array(err)


CONST = np.array([0.3, -0.2, 0.1, 0.25, -0.15])


def const(t: float) -> np.ndarray:
    return CONST


def sinus(t: float) -> np.ndarray:
    return CONST * math.sin(0.5 * t) + 0.05 * math.cos(1.3 * t)


def make(name: str, t_end: float = 30.0):
    return {"fosmo": Fosmo(FosmoGains(), DT, t_end + DT), "smo": Smo(), "ndo": Ndo()}[name]


# Largest |G − Ĝ| over two windows of each run (constant G: 10 s, sinusoid: 30 s), measured at
# dt = 1 ms; unchanged to 6 digits when every input is perturbed by 1e-8 relative. Each bound is a
# band of 1.5× either way around the measured value, so that another observer's numbers fall
# outside it (checked below): the FOSMO's fractional and power terms make it reach faster than the
# SMO (window 1–2 s), but its fractional memory leaves a slower tail on the sinusoid (5–30 s), and
# the NDO, a linear lag, converges to a constant exactly.
WINDOWS = {"const": ((1.0, 2.0), (5.0, 10.0)), "sinus": ((1.0, 2.0), (5.0, 30.0))}
MEASURED = {
    ("const", "fosmo"): (2.75e-3, 1.99e-4),
    ("const", "smo"): (1.69e-2, 2.93e-4),
    ("const", "ndo"): (2.00e-3, None),  # 5–10 s: 4e-12, rounding (exp(−L t) G at 5 s); bound 1e-9
    ("sinus", "fosmo"): (3.51e-3, 3.03e-3),
    ("sinus", "smo"): (1.96e-2, 2.81e-4),
    ("sinus", "ndo"): (2.94e-2, 4.23e-2),
}
BAND = 1.5


def bounds(plant: str, name: str) -> list[tuple[float, float]]:
    return [(0.0, 1e-9) if m is None else (m / BAND, m * BAND) for m in MEASURED[(plant, name)]]


@pytest.fixture(scope="module")
def window_errors() -> dict[tuple[str, str], list[float]]:
    """max |G − Ĝ| per window of ``WINDOWS``, for every plant and observer."""
    out = {}
    for plant, G, t_end in (("const", const, 10.0), ("sinus", sinus, 30.0)):
        for name in ("fosmo", "smo", "ndo"):
            t, e = simulate(make(name, t_end), G, t_end)
            out[(plant, name)] = [float(np.abs(e[(t >= a) & (t < b)]).max()) for a, b in WINDOWS[plant]]
    return out


def within(errors: list[float], band: list[tuple[float, float]]) -> bool:
    return all(lo < e < hi for e, (lo, hi) in zip(errors, band, strict=True))


@pytest.mark.parametrize("plant", ["const", "sinus"])
@pytest.mark.parametrize("name", ["fosmo", "smo", "ndo"])
def test_observer_errors_are_those_measured(window_errors, plant: str, name: str) -> None:
    """Each observer's late and early errors on a constant and on a sinusoidal G are its own."""
    assert within(window_errors[(plant, name)], bounds(plant, name)), window_errors[(plant, name)]


@pytest.mark.parametrize("plant", ["const", "sinus"])
@pytest.mark.parametrize(
    ("name", "other"), [(a, b) for a in ("fosmo", "smo", "ndo") for b in ("fosmo", "smo", "ndo") if a != b]
)
def test_another_observers_errors_fail_the_bounds(window_errors, plant: str, name: str, other: str) -> None:
    """The bounds tell the observers apart: the SMO's numbers fail the FOSMO's and vice versa."""
    assert not within(window_errors[(plant, other)], bounds(plant, name)), window_errors[(plant, other)]


def test_all_observers_start_from_zero() -> None:
    for name in ("fosmo", "smo", "ndo"):
        t, e = simulate(make(name, 1.0), const, 0.01)
        assert np.abs(e[0]).max() == pytest.approx(np.abs(CONST).max())  # Ĝ(0) = 0


def test_ndo_is_a_first_order_lag_with_the_closed_form_amplitude() -> None:
    """Ĝ̇ = L(G − Ĝ): for G = A sin ωt the error amplitude is A ω / sqrt(L² + ω²)."""
    L, w = 5.0, 0.5
    t, e = simulate(Ndo(gain=L), lambda t: CONST * math.sin(w * t), 30.0)
    amp = np.abs(e[t >= 15.0]).max(axis=0)
    np.testing.assert_allclose(amp, np.abs(CONST) * w / math.hypot(L, w), rtol=2e-3)


def test_update_does_not_modify_its_input_state() -> None:
    """A state can be updated twice with different inputs: each branch continues as if alone."""
    obs = Fosmo(FosmoGains(), DT, 2.0)
    st = obs.init((1.0, 0.0, 0.0, 0.0, 0.0))
    for _ in range(5):  # the first update sees v_r = v_r(0): ṽ(0) = 0
        st = obs.update(st, (1.0, 0.0, 0.0, 0.0, 0.0), (0.5,) * 5, (0.0,) * 5, DT)

    def branch(start, g: float) -> list:
        out = []
        for _ in range(20):
            start = obs.update(start, (1.2, 0.1, 0.0, 0.0, 0.0), (g,) * 5, (0.1,) * 5, DT)
            out.append(obs.estimate(start))
        return out

    first = branch(st, 0.3)
    other = branch(st, -0.7)  # from the same state
    assert np.all(np.isfinite(first)) and first != other
    assert branch(st, 0.3) == first  # the first branch, again from the same state: unchanged


def test_gains_are_validated() -> None:
    with pytest.raises(ValueError, match="m must lie"):
        FosmoGains(m=0.5)  # the paper's printed "m = 0.5" is m = −0.5
    with pytest.raises(ValueError, match="e1"):
        FosmoGains(e1=1.2)
    with pytest.raises(ValueError, match="gain"):
        Ndo(gain=0.0)
