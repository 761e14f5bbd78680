"""The link budget's mean PER under fading is a midpoint-rule quadrature over the fading draw
(``channel.budget.mean_per``, docs/channels.md §8.1), so its error is O(n⁻²) in the number of
points for a smooth integrand, not the O(n⁻¹) of a rule that samples an end of each interval.

Rayleigh fading, non-coherent BFSK, b-bit frames, mean Eb/N0 x̄: the exact mean PER is
1 − Σ_j C(b, j)(−½)^j / (1 + j x̄/2) (the mean of (1 − ½e^{−gx̄/2})^b over g ~ exp(1)). At the
moderate SNRs of a link's edge (x̄ of 3–15) the 400-point rule is within 1e-5 of it relatively
(measured: about 3e-6 and less); an end-point rule is about 5e-3 off.
"""

from __future__ import annotations

import math

import pytest

from channel import budget
from channel.phy import PhyParams


def exact_rayleigh_bfsk(x: float, bits: int) -> float:
    return 1.0 - sum(math.comb(bits, j) * (-0.5) ** j / (1.0 + j * x / 2.0) for j in range(bits + 1))


@pytest.mark.parametrize("bits", [1, 8])
@pytest.mark.parametrize("d", [6300.0, 6500.0, 6800.0])
def test_the_mean_per_under_rayleigh_fading_converges_like_the_midpoint_rule(bits: int, d: float) -> None:
    p = PhyParams(modulation="fsk", fading="rayleigh")
    (row,) = budget.link_budget(p, 4800.0, bits, [d])
    x = 10 ** (row.snr_db / 10) * 5000 / 4800  # mean Eb/N0 (B = 5 kHz, R = 4800 bit/s)
    assert 3.0 < x < 15.0
    assert row.per == pytest.approx(exact_rayleigh_bfsk(x, bits), rel=1e-5)
