"""The sonar equation of channel.phy and the link budget of channel.budget (docs/channels.md §8, §8.1)
against closed forms and published values.

Every expected number is written out here from the formula or taken from a published table, never
from the code's own output.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from channel import budget, phy
from channel.emulation import MAX_PAYLOAD_BYTES, ChannelSpec
from channel.phy import PhyParams

# --------------------------------------------------------------------------------------------------
# absorption


@pytest.mark.parametrize(
    ("f_khz", "expected"),
    [
        (1.0, 0.11 * 1 / 2 + 44 * 1 / 4101 + 2.75e-4 * 1 + 0.003),
        (10.0, 0.11 * 100 / 101 + 44 * 100 / 4200 + 2.75e-4 * 100 + 0.003),
        (25.0, 0.11 * 625 / 626 + 44 * 625 / 4725 + 2.75e-4 * 625 + 0.003),
        (50.0, 0.11 * 2500 / 2501 + 44 * 2500 / 6600 + 2.75e-4 * 2500 + 0.003),
    ],
)
def test_thorp_at_tabulated_frequencies(f_khz: float, expected: float) -> None:
    assert phy.thorp_db_per_km(f_khz) == pytest.approx(expected, rel=1e-12)


def test_thorp_against_published_values() -> None:
    """Thorp's curve as tabulated in the literature: about 1.2 dB/km at 10 kHz, 6.1 at 25 kHz,
    0.07 at 1 kHz."""
    assert phy.thorp_db_per_km(10.0) == pytest.approx(1.19, abs=0.02)
    assert phy.thorp_db_per_km(25.0) == pytest.approx(6.1, abs=0.05)
    assert phy.thorp_db_per_km(1.0) == pytest.approx(0.069, abs=0.001)


@pytest.mark.parametrize(
    ("t", "s", "f", "expected"),
    [  # Francois & Garrison (1982b), check values at pH 8, depth 0 (dB/km)
        (0.0, 30.0, 1.0, 0.0610),
        (0.0, 35.0, 1.0, 0.0640),
        (10.0, 35.0, 1.0, 0.0600),
        (0.0, 30.0, 10.0, 1.12),
        (0.0, 35.0, 10.0, 1.29),
        (10.0, 35.0, 10.0, 0.963),
        (0.0, 30.0, 100.0, 21.0),
        (0.0, 35.0, 100.0, 23.4),
        (10.0, 35.0, 100.0, 33.6),
    ],
)
def test_francois_garrison_check_values(t: float, s: float, f: float, expected: float) -> None:
    assert phy.francois_garrison_db_per_km(f, t, s, 0.0, 8.0) == pytest.approx(expected, rel=0.01)


def test_francois_garrison_sound_speed_and_given_speed() -> None:
    assert phy.francois_garrison_sound_speed_mps(10.0, 35.0, 100.0) == pytest.approx(
        1412 + 32.1 + 41.65 + 1.67
    )
    own = phy.francois_garrison_db_per_km(10.0, 10.0, 35.0, 0.0, 8.0)
    given = phy.francois_garrison_db_per_km(10.0, 10.0, 35.0, 0.0, 8.0, sound_speed_mps=1412 + 32.1 + 41.65)
    assert given == pytest.approx(own, rel=1e-12)
    # the salt terms scale as 1/c, the pure-water term does not: a faster c absorbs less
    assert phy.francois_garrison_db_per_km(10.0, 10.0, 35.0, 0.0, 8.0, sound_speed_mps=1600.0) < own


# --------------------------------------------------------------------------------------------------
# transmission loss and noise


def test_transmission_loss_at_one_km() -> None:
    alpha = 0.11 * 625 / 626 + 44 * 625 / 4725 + 2.75e-4 * 625 + 0.003  # Thorp at 25 kHz
    assert phy.transmission_loss_db(1000.0, alpha, 1.5) == pytest.approx(1.5 * 10 * 3 + alpha)
    assert phy.transmission_loss_db(1000.0, 0.0, 1.0) == pytest.approx(30.0)
    assert phy.transmission_loss_db(1000.0, 0.0, 2.0) == pytest.approx(60.0)
    assert phy.transmission_loss_db(1.0, alpha, 1.5) == pytest.approx(alpha / 1000)
    assert phy.transmission_loss_db(0.0, alpha, 1.5) == phy.transmission_loss_db(1.0, alpha, 1.5)


L25 = math.log10(25.0)
TURB = 17 - 30 * L25
SHIP = 40 + 20 * (0.5 - 0.5) + 26 * L25 - 60 * math.log10(25.03)
WIND = 50 + 7.5 * math.sqrt(5.0) + 20 * L25 - 40 * math.log10(25.4)
THERM = -15 + 20 * L25


def test_noise_components_at_25_khz() -> None:
    np.testing.assert_allclose([TURB, SHIP, WIND, THERM], [-24.94, -7.56, 38.54, 12.96], atol=0.01)
    assert phy.noise_turbulence_db(25.0) == pytest.approx(TURB)
    assert phy.noise_shipping_db(25.0, 0.5) == pytest.approx(SHIP)
    assert phy.noise_wind_db(25.0, 5.0) == pytest.approx(WIND)
    assert phy.noise_thermal_db(25.0) == pytest.approx(THERM)
    assert phy.noise_shipping_db(25.0, 1.0) == pytest.approx(SHIP + 10.0)
    assert phy.noise_wind_db(25.0, 0.0) == pytest.approx(WIND - 7.5 * math.sqrt(5.0))


def test_noise_power_sum_and_level() -> None:
    n = 10 * math.log10(10 ** (TURB / 10) + 10 ** (SHIP / 10) + 10 ** (WIND / 10) + 10 ** (THERM / 10))
    assert phy.noise_psd_db(25.0, 0.5, 5.0) == pytest.approx(n, abs=1e-12)
    assert phy.noise_level_db(25.0, 5000.0, 0.5, 5.0) == pytest.approx(n + 10 * math.log10(5000.0))
    assert phy.power_sum_db(60.0, 60.0) == pytest.approx(60.0 + 10 * math.log10(2.0))


# --------------------------------------------------------------------------------------------------
# SNR, bit and packet errors


def test_snr_and_ebn0() -> None:
    assert phy.snr_db(180.0, 100.0, 70.0) == 10.0
    assert phy.snr_db(180.0, 100.0, 70.0, directivity_db=3.0) == 13.0
    assert phy.ebn0(10.0, 5000.0, 4800.0) == pytest.approx(10.0 * 5000 / 4800)
    assert phy.ebn0(7.0, 5000.0, 5000.0, coding_gain_db=3.0) == pytest.approx(10.0)


@pytest.mark.parametrize(
    ("x", "bpsk", "fsk"),
    [
        (0.0, 0.5, 0.5),
        (1.0, 0.5 * 0.15729920705028513, 0.5 * math.exp(-0.5)),  # erfc(1), from tables
        (4.0, 0.5 * 0.004677734981047266, 0.5 * math.exp(-2.0)),  # erfc(2)
        (9.0, 0.5 * 2.209049699858544e-05, 0.5 * math.exp(-4.5)),  # erfc(3)
    ],
)
def test_ber_closed_forms(x: float, bpsk: float, fsk: float) -> None:
    assert phy.ber_bpsk(x) == pytest.approx(bpsk, rel=1e-12)
    assert phy.ber_fsk(x) == pytest.approx(fsk, rel=1e-12)


def test_ber_against_textbook_thresholds() -> None:
    """BER 1e-5 needs about 9.6 dB for coherent BPSK and about 13.4 dB for non-coherent BFSK."""
    assert phy.ber_bpsk(10**0.96) == pytest.approx(1e-5, rel=0.25)
    assert phy.ber_fsk(10**1.34) == pytest.approx(1e-5, rel=0.25)


def test_packet_error() -> None:
    assert phy.packet_error(1e-3, 256) == pytest.approx(1 - 0.999**256, rel=1e-12)
    assert phy.packet_error(0.5, 1) == pytest.approx(0.5)
    assert phy.packet_error(0.0, 384) == 0.0
    assert phy.packet_error(1e-3, 0) == 0.0
    assert phy.packet_error(1.0, 8) == 1.0


# --------------------------------------------------------------------------------------------------
# the worked example of docs/channels.md §8


def _range_at(p: PhyParams, per: float) -> float:
    """The distance (m) at which the PER of 32-byte frames at 4800 bit/s crosses ``per``."""
    lo, hi = 1.0, 50_000.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if p.per_at(mid, 4800.0, 256) < per else (lo, mid)
    return lo


def test_worked_example() -> None:
    """f = 25 kHz, B = 5 kHz, R = 4800 bps, k = 1.5, s = 0.5, w = 5 m/s, 32-byte BPSK frames."""
    p = PhyParams(frequency_khz=25.0, bandwidth_khz=5.0, source_level_db=180.0, spreading=1.5)
    assert p.alpha_db_per_km == pytest.approx(6.1, abs=0.05)
    assert p.noise_level_db == pytest.approx(75.5, abs=0.05)
    assert phy.transmission_loss_db(1000.0, p.alpha_db_per_km, 1.5) == pytest.approx(51.0, abs=0.2)
    km = [_range_at(p, x) / 1000 for x in (0.1, 0.5, 0.9)]
    assert km == pytest.approx([6.54, 6.77, 6.97], abs=0.006)
    quiet = PhyParams(source_level_db=165.0)
    km = [_range_at(quiet, x) / 1000 for x in (0.1, 0.5, 0.9)]
    assert km == pytest.approx([4.49, 4.70, 4.89], abs=0.006)


# --------------------------------------------------------------------------------------------------
# PhyParams: the per-message chain


@pytest.mark.parametrize(
    "params",
    [
        PhyParams(),
        PhyParams(modulation="fsk", coding_gain_db=3.0, directivity_db=2.0, spreading=2.0),
        PhyParams(frequency_khz=10.0, bandwidth_khz=4.0, absorption="francois_garrison", temperature_c=12.0),
    ],
)
def test_per_at_is_the_chain_of_the_pure_functions(params: PhyParams) -> None:
    ber = phy.ber_bpsk if params.modulation == "bpsk" else phy.ber_fsk
    for d in (0.5, 10.0, 500.0, 3000.0, 5200.0, 6600.0, 7000.0, 9000.0):
        for gain in (1.0, 0.3, 2.5):
            tl = phy.transmission_loss_db(d, params.alpha_db_per_km, params.spreading)
            nl = phy.noise_level_db(params.frequency_khz, 1000 * params.bandwidth_khz, 0.5, 5.0)
            snr = phy.snr_db(params.source_level_db, tl, nl, params.directivity_db)
            x = gain * phy.ebn0(snr, 1000 * params.bandwidth_khz, 2400.0, params.coding_gain_db)
            want = phy.packet_error(ber(x), 400)
            assert params.per_at(d, 2400.0, 400, gain) == pytest.approx(want, rel=1e-9, abs=1e-300)


def test_per_is_monotone_in_range() -> None:
    for p in (PhyParams(), PhyParams(modulation="fsk"), PhyParams(spreading=1.0, source_level_db=150.0)):
        per = [p.per_at(d, 4800.0, 384) for d in np.linspace(0.0, 20_000.0, 4001)]
        assert all(b >= a for a, b in zip(per, per[1:], strict=False))
        assert per[0] < 1e-12 and per[-1] == 1.0


def test_absorption_choice() -> None:
    fg = PhyParams(absorption="francois_garrison", temperature_c=10.0, salinity_ppt=35.0, depth_m=0.0)
    assert fg.alpha_db_per_km == pytest.approx(phy.francois_garrison_db_per_km(25.0, 10.0, 35.0, 0.0, 8.0))
    assert PhyParams().alpha_db_per_km == pytest.approx(phy.thorp_db_per_km(25.0))


# --------------------------------------------------------------------------------------------------
# fading


def test_rayleigh_outage_probability() -> None:
    """P(SNR < x) = 1 − exp(−x/mean) for Rayleigh fading, within six standard errors."""
    n, mean = 200_000, 8.0
    u = np.random.default_rng(7).random((n, 2))
    snr = mean * np.array([phy.fading_gain(0.0, a, b) for a, b in u])
    for x in (0.5, 2.0, 8.0, 20.0):
        p = 1 - math.exp(-x / mean)
        assert abs(np.mean(snr < x) - p) < 6 * math.sqrt(p * (1 - p) / n)


@pytest.mark.parametrize("k", [0.0, 1.0, 10.0])
def test_rician_moments(k: float) -> None:
    """Mean 1 and variance (1 + 2K)/(1 + K)² of the normalised Rician power (noncentral chi-square)."""
    n = 200_000
    u = np.random.default_rng(11).random((n, 2))
    g = np.array([phy.fading_gain(k, a, b) for a, b in u])
    var = (1 + 2 * k) / (1 + k) ** 2
    assert abs(g.mean() - 1.0) < 6 * math.sqrt(var / n)
    assert g.var() == pytest.approx(var, rel=0.03)
    assert (g >= 0).all()


def test_rician_without_los_is_rayleigh() -> None:
    assert phy.fading_gain(0.0, 0.3, 0.9) == pytest.approx(-math.log(0.7))
    assert PhyParams(fading="rayleigh").fading_k == 0.0
    assert PhyParams(fading="rician", rician_k=4.0).fading_k == 4.0
    assert PhyParams().fading_k is None


# --------------------------------------------------------------------------------------------------
# validation: one line naming the key and its range


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("frequency_khz", 0.0),
        ("frequency_khz", 2000.0),
        ("bandwidth_khz", 0.0),
        ("bandwidth_khz", 60.0),
        ("source_level_db", 300.0),
        ("spreading", 2.5),
        ("shipping", 1.5),
        ("wind_mps", -1.0),
        ("modulation", "qpsk"),
        ("coding_gain_db", -1.0),
        ("directivity_db", 50.0),
        ("fading", "nakagami"),
        ("rician_k", -1.0),
        ("absorption", "schulkin_marsh"),
        ("temperature_c", 50.0),
        ("salinity_ppt", 50.0),
        ("depth_m", -1.0),
        ("ph", 10.0),
        ("absorption_sound_speed_mps", 343.0),
        ("spreading", float("nan")),
        ("shipping", True),
    ],
)
def test_out_of_range_is_refused_in_one_line(key: str, value: object) -> None:
    with pytest.raises(ValueError, match=rf"^PhyParams\.{key}: must (lie in|be one of)") as err:
        PhyParams(**{key: value})  # type: ignore[arg-type]
    assert "\n" not in str(err.value)


# --------------------------------------------------------------------------------------------------
# the link budget (channel.budget)


def test_budget_rows_follow_the_equation() -> None:
    p = PhyParams()
    (row,) = budget.link_budget(p, 4800.0, 256, [1000.0])
    alpha = 0.11 * 625 / 626 + 44 * 625 / 4725 + 2.75e-4 * 625 + 0.003
    nl = 10 * math.log10(10 ** (TURB / 10) + 10 ** (SHIP / 10) + 10 ** (WIND / 10) + 10 ** (THERM / 10))
    nl += 10 * math.log10(5000.0)
    assert row.range_m == 1000.0
    assert row.tl_db == pytest.approx(45.0 + alpha)
    assert row.nl_db == pytest.approx(nl)
    assert row.snr_db == pytest.approx(180.0 - 45.0 - alpha - nl)
    x = 10 ** (row.snr_db / 10) * 5000 / 4800
    assert row.ber == pytest.approx(0.5 * math.erfc(math.sqrt(x)), abs=1e-300)
    rows = budget.link_budget(p, 4800.0, 256, [6540.0, 6770.0, 6970.0])
    assert [r.per for r in rows] == pytest.approx([0.1, 0.5, 0.9], abs=0.01)


def test_budget_mean_per_under_rayleigh_fading_is_the_closed_form() -> None:
    """BFSK, 8-bit frames: mean PER = 1 − Σ_j C(8, j)(−½)^j / (1 + j x/2) at mean Eb/N0 x."""
    p = PhyParams(modulation="fsk", fading="rayleigh")
    for d in (4000.0, 5500.0, 6500.0):
        (row,) = budget.link_budget(p, 4800.0, 8, [d])
        x = 10 ** (row.snr_db / 10) * 5000 / 4800
        per = 1 - sum(math.comb(8, j) * (-0.5) ** j / (1 + j * x / 2) for j in range(9))
        assert row.per == pytest.approx(per, abs=2e-3)
    rice = PhyParams(fading="rician", rician_k=1000.0)  # nearly no scattered power: nearly AWGN
    assert budget.mean_per(rice, 6770.0, 4800.0, 256) == pytest.approx(0.5, abs=0.02)


def test_budget_csv_and_ranges() -> None:
    p = PhyParams(source_level_db=170.0)
    text = budget.budget_csv(budget.link_budget(p, 2400.0, 464, [10.0, 5000.0]), p, 2400.0, 464)
    lines = text.splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    assert "# source_level_db = 170.0" in comments and "# bitrate_bps = 2400" in comments
    assert "# payload_bits = 464" in comments
    table = lines[len(comments) :]
    assert table[0] == "range_m,tl_db,nl_db,snr_db,ber,per" and len(table) == 3
    assert [float(v) for v in table[1].split(",")][0] == 10.0
    assert budget.parse_ranges("100, 2e3,5000") == [100.0, 2000.0, 5000.0]
    for bad in ("100,x", "-5", "inf"):
        with pytest.raises(ValueError, match="^--range: "):
            budget.parse_ranges(bad)


def test_budget_of_a_scenario_channel() -> None:
    spec = ChannelSpec(model="acoustic", preset="bursty_shallow_v1", phy=PhyParams())
    text = budget.channel_budget_csv(spec, [1000.0])
    assert "# bitrate_bps = 2400" in text and f"# payload_bits = {8 * (8 + MAX_PAYLOAD_BYTES)}" in text
    with pytest.raises(ValueError, match=r"no \[channel.phy\] table"):
        budget.channel_budget_csv(ChannelSpec(model="acoustic"), [1000.0])
