"""Francois & Garrison's absorption against depth (docs/channels.md §8.1): pressure lowers the
magnesium sulphate and pure-water relaxations (P2, P3 < 1 and falling over 0–8000 m) and leaves
the boric acid one alone, so at a fixed sound speed α falls with depth at every frequency, by at
most the larger of the two pressure factors: P(z) α(0) ≤ α(z) ≤ α(0) with P = min(P2, P3)."""

from __future__ import annotations

import numpy as np
import pytest

from channel import phy


def _p2(z: float) -> float:
    return 1.0 - 1.37e-4 * z + 6.2e-9 * z * z


def _p3(z: float) -> float:
    return 1.0 - 3.83e-5 * z + 4.9e-10 * z * z


@pytest.mark.parametrize("f_khz", [0.5, 5.0, 25.0, 100.0, 300.0])
@pytest.mark.parametrize("t_c", [2.0, 25.0])
def test_absorption_falls_with_depth_by_the_pressure_factors(f_khz: float, t_c: float) -> None:
    depths = np.linspace(0.0, 8000.0, 17)
    alpha = [
        phy.francois_garrison_db_per_km(f_khz, t_c, 35.0, float(z), 8.0, sound_speed_mps=1500.0)
        for z in depths
    ]
    assert all(b < a for a, b in zip(alpha, alpha[1:], strict=False))
    for z, a in zip(depths, alpha, strict=True):
        assert min(_p2(z), _p3(z)) * alpha[0] * (1 - 1e-12) <= a <= alpha[0], z


def test_at_a_magnesium_sulphate_frequency_the_pressure_factor_is_p2() -> None:
    """At 100 kHz, 4 °C the MgSO4 term dominates (boric acid relaxes near 1 kHz, pure water adds
    a few dB/km): α(3000 m)/α(0) lies within a few per cent above P2(3000 m) = 0.645."""
    a0 = phy.francois_garrison_db_per_km(100.0, 4.0, 35.0, 0.0, 8.0, sound_speed_mps=1500.0)
    a3 = phy.francois_garrison_db_per_km(100.0, 4.0, 35.0, 3000.0, 8.0, sound_speed_mps=1500.0)
    assert _p2(3000.0) < a3 / a0 < _p2(3000.0) + 0.06
