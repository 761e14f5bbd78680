"""The sonar equation as pure functions, and the receiver parameters built on it (docs/channels.md §8, §8.1).

Level 4 of docs/channels.md §8: a message's packet error rate follows from the source level, the
transmission loss over the send-time distance, the ambient noise in the receiver's band and the
modulation. Every function takes and returns plain floats; the units are in each docstring.

Units and conventions: frequencies f in kHz in the absorption and noise formulas (as they are
published), bandwidth B and bit rate R in Hz and bit/s in Eb/N0; levels in dB (SL in dB re µPa at
1 m, noise spectral levels in dB re µPa²/Hz, NL in dB re µPa²). NL is the noise spectral level at
the carrier times the bandwidth, ``NL = N(f) + 10·log10(B)``, not the integral of N over the band
(the two differ by less than 0.2 dB for B/f ≤ 0.2, the worked example's 5 kHz at 25 kHz).

``PhyParams`` holds one receiver's fixed parameters and precomputes what does not change with the
distance (α(f) and ``SL + DI − NL``), so that ``per_at`` costs a handful of ``math`` calls per message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

Modulation = Literal["bpsk", "fsk"]
Fading = Literal["none", "rayleigh", "rician"]
Absorption = Literal["thorp", "francois_garrison"]

# --------------------------------------------------------------------------------------------------
# absorption (docs/channels.md §8, §8.1)


def thorp_db_per_km(f_khz: float) -> float:
    """Thorp's absorption α(f) in dB/km, f in kHz (docs/channels.md §8):
    ``α = 0.11 f²/(1 + f²) + 44 f²/(4100 + f²) + 2.75e-4 f² + 0.003``."""
    f2 = f_khz * f_khz
    return 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003


def francois_garrison_sound_speed_mps(temperature_c: float, salinity_ppt: float, depth_m: float) -> float:
    """The sound speed of Francois & Garrison's absorption formula, m/s (docs/channels.md §8.1):
    ``c = 1412 + 3.21 T + 1.19 S + 0.0167 z`` (T in °C, S in ppt, z in m)."""
    return 1412.0 + 3.21 * temperature_c + 1.19 * salinity_ppt + 0.0167 * depth_m


def francois_garrison_db_per_km(
    f_khz: float,
    temperature_c: float,
    salinity_ppt: float,
    depth_m: float,
    ph: float,
    sound_speed_mps: float | None = None,
) -> float:
    """Francois & Garrison's (1982) absorption α in dB/km: boric acid, magnesium sulphate and pure
    water relaxations (docs/channels.md §8.1). f in kHz, T in °C, S in ppt, z in m, pH; the sound
    speed c in m/s (None: ``francois_garrison_sound_speed_mps``). With θ = T + 273 K:

    * boric acid: ``A1 = 8.86/c · 10^(0.78 pH − 5)``, ``f1 = 2.8 √(S/35) · 10^(4 − 1245/θ)``
    * MgSO4: ``A2 = 21.44 S/c · (1 + 0.025 T)``, ``P2 = 1 − 1.37e-4 z + 6.2e-9 z²``,
      ``f2 = 8.17 · 10^(8 − 1990/θ) / (1 + 0.0018 (S − 35))``
    * pure water: ``P3 = 1 − 3.83e-5 z + 4.9e-10 z²``, ``A3 = 4.937e-4 − 2.59e-5 T + 9.11e-7 T² −
      1.50e-8 T³`` for T ≤ 20 °C, else ``3.964e-4 − 1.146e-5 T + 1.45e-7 T² − 6.5e-10 T³``
    * ``α = A1 f1 f²/(f1² + f²) + A2 P2 f2 f²/(f2² + f²) + A3 P3 f²``
    """
    t, s, z, f2 = temperature_c, salinity_ppt, depth_m, f_khz * f_khz
    c = francois_garrison_sound_speed_mps(t, s, z) if sound_speed_mps is None else sound_speed_mps
    theta = t + 273.0
    a1 = 8.86 / c * 10.0 ** (0.78 * ph - 5.0)
    f1 = 2.8 * math.sqrt(s / 35.0) * 10.0 ** (4.0 - 1245.0 / theta)
    a2 = 21.44 * s / c * (1.0 + 0.025 * t)
    p2 = 1.0 - 1.37e-4 * z + 6.2e-9 * z * z
    f2r = 8.17 * 10.0 ** (8.0 - 1990.0 / theta) / (1.0 + 0.0018 * (s - 35.0))
    p3 = 1.0 - 3.83e-5 * z + 4.9e-10 * z * z
    if t <= 20.0:
        a3 = 4.937e-4 - 2.59e-5 * t + 9.11e-7 * t**2 - 1.50e-8 * t**3
    else:
        a3 = 3.964e-4 - 1.146e-5 * t + 1.45e-7 * t**2 - 6.5e-10 * t**3
    return a1 * f1 * f2 / (f1 * f1 + f2) + a2 * p2 * f2r * f2 / (f2r * f2r + f2) + a3 * p3 * f2


# --------------------------------------------------------------------------------------------------
# transmission loss and noise (docs/channels.md §8)


def transmission_loss_db(distance_m: float, alpha_db_per_km: float, spreading: float) -> float:
    """``TL = k·10·log10(d / 1 m) + α·d/1000`` in dB (docs/channels.md §8); d in m, α in dB/km,
    k = ``spreading`` (1 cylindrical, 1.5 practical, 2 spherical). SL is referred to 1 m, so a
    distance below 1 m counts as 1 m (TL ≥ 0)."""
    d = max(distance_m, 1.0)
    return spreading * 10.0 * math.log10(d) + alpha_db_per_km * d / 1000.0


def noise_turbulence_db(f_khz: float) -> float:
    """Turbulence noise ``17 − 30 log10 f``, dB re µPa²/Hz, f in kHz (docs/channels.md §8)."""
    return 17.0 - 30.0 * math.log10(f_khz)


def noise_shipping_db(f_khz: float, shipping: float) -> float:
    """Shipping noise ``40 + 20(s − 0.5) + 26 log10 f − 60 log10(f + 0.03)``, dB re µPa²/Hz, f in kHz,
    shipping activity s in [0, 1] (docs/channels.md §8)."""
    return 40.0 + 20.0 * (shipping - 0.5) + 26.0 * math.log10(f_khz) - 60.0 * math.log10(f_khz + 0.03)


def noise_wind_db(f_khz: float, wind_mps: float) -> float:
    """Wind (surface) noise ``50 + 7.5 √w + 20 log10 f − 40 log10(f + 0.4)``, dB re µPa²/Hz, f in kHz,
    wind speed w in m/s (docs/channels.md §8)."""
    return 50.0 + 7.5 * math.sqrt(wind_mps) + 20.0 * math.log10(f_khz) - 40.0 * math.log10(f_khz + 0.4)


def noise_thermal_db(f_khz: float) -> float:
    """Thermal noise ``−15 + 20 log10 f``, dB re µPa²/Hz, f in kHz (docs/channels.md §8)."""
    return -15.0 + 20.0 * math.log10(f_khz)


def power_sum_db(*levels_db: float) -> float:
    """``10·log10(Σ 10^(L_i/10))`` in dB: levels of independent sources added as powers."""
    return 10.0 * math.log10(math.fsum(10.0 ** (x / 10.0) for x in levels_db))


def noise_psd_db(f_khz: float, shipping: float, wind_mps: float) -> float:
    """The ambient noise spectral level N(f), dB re µPa²/Hz: the power sum of turbulence, shipping,
    wind and thermal noise at f kHz (docs/channels.md §8)."""
    return power_sum_db(
        noise_turbulence_db(f_khz),
        noise_shipping_db(f_khz, shipping),
        noise_wind_db(f_khz, wind_mps),
        noise_thermal_db(f_khz),
    )


def noise_level_db(f_khz: float, bandwidth_hz: float, shipping: float, wind_mps: float) -> float:
    """``NL = N(f) + 10·log10(B)`` in dB re µPa², B in Hz (docs/channels.md §8)."""
    return noise_psd_db(f_khz, shipping, wind_mps) + 10.0 * math.log10(bandwidth_hz)


# --------------------------------------------------------------------------------------------------
# SNR, bit and packet errors (docs/channels.md §8)


def snr_db(source_level_db: float, tl_db: float, nl_db: float, directivity_db: float = 0.0) -> float:
    """``SNR = SL − TL − NL + DI`` in dB (docs/channels.md §8)."""
    return source_level_db - tl_db - nl_db + directivity_db


def ebn0(snr: float, bandwidth_hz: float, bitrate_bps: float, coding_gain_db: float = 0.0) -> float:
    """Eb/N0 as a power ratio (not dB): ``10^((SNR + G_c)/10) · B / R``, SNR and the coding gain G_c in
    dB, B in Hz, R in bit/s (docs/channels.md §8)."""
    return 10.0 ** ((snr + coding_gain_db) / 10.0) * bandwidth_hz / bitrate_bps


def ber_bpsk(ebn0_ratio: float) -> float:
    """Coherent BPSK: ``BER = ½ erfc(√(Eb/N0))``, Eb/N0 a power ratio (docs/channels.md §8)."""
    return 0.5 * math.erfc(math.sqrt(ebn0_ratio))


def ber_fsk(ebn0_ratio: float) -> float:
    """Non-coherent binary FSK: ``BER = ½ exp(−Eb/(2 N0))``, Eb/N0 a power ratio (docs/channels.md §8)."""
    return 0.5 * math.exp(-0.5 * ebn0_ratio)


def packet_error(ber: float, bits: int) -> float:
    """``PER = 1 − (1 − BER)^bits`` (docs/channels.md §8), independent bit errors; BER in [0, 1]."""
    if ber >= 1.0:
        return 1.0 if bits else 0.0
    return -math.expm1(bits * math.log1p(-ber))


# --------------------------------------------------------------------------------------------------
# fading (docs/channels.md §8.1)


def fading_gain(rician_k: float, u_radius: float, u_phase: float) -> float:
    """A power gain g of mean 1 from two uniforms on [0, 1), the received power being scaled by g.

    Rician with factor K (K = 0: Rayleigh): ``g = |√(K/(K+1)) + √(1/(2(K+1)))·(x + iy)|²`` with x, y
    independent standard normals by Box–Muller (``r = √(−2 ln(1 − u_radius))``, angle
    ``2π u_phase``), i.e. g·2(K+1) is noncentral chi-square with 2 degrees of freedom and
    noncentrality 2K. For K = 0 this is ``g = −ln(1 − u_radius)``, an exponential(1) draw, and
    ``u_phase`` is not used.
    """
    e = -math.log1p(-u_radius)  # r²/2, exponential(1)
    if rician_k == 0.0:
        return e
    scatter = 1.0 / (rician_k + 1.0)
    los = rician_k * scatter
    # |μ + σ r e^{iφ}|² = μ² + 2 μ σ r cos φ + σ² r², with σ² = scatter/2, r = √(2e)
    return los + 2.0 * math.sqrt(los * scatter * e) * math.cos(2.0 * math.pi * u_phase) + scatter * e


# --------------------------------------------------------------------------------------------------
# one receiver's parameters

_BOUNDS: dict[str, tuple[float, float]] = {
    "frequency_khz": (0.1, 1000.0),
    "source_level_db": (100.0, 250.0),
    "spreading": (1.0, 2.0),
    "shipping": (0.0, 1.0),
    "wind_mps": (0.0, 50.0),
    "coding_gain_db": (0.0, 20.0),
    "directivity_db": (0.0, 40.0),
    "rician_k": (0.0, 1000.0),
    "temperature_c": (-2.0, 35.0),
    "salinity_ppt": (0.0, 45.0),
    "depth_m": (0.0, 8000.0),
    "ph": (6.5, 9.0),
}
_CHOICES: dict[str, tuple[str, ...]] = {
    "modulation": ("bpsk", "fsk"),
    "fading": ("none", "rayleigh", "rician"),
    "absorption": ("thorp", "francois_garrison"),
}


def _number(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


@dataclass(frozen=True, slots=True)
class PhyParams:
    """A receiver after the sonar equation (docs/channels.md §8.1, the ``[channel.phy]`` keys).

    The defaults are the worked example of docs/channels.md §8 (the DESERT sample's carrier, band
    and source level; practical spreading, moderate shipping, 5 m/s wind, uncoded BPSK, no fading).
    The bit rate is the link's ``bitrate_bps`` and the frame size the message's, so neither is here.
    """

    frequency_khz: float = 25.0  # carrier f, kHz
    bandwidth_khz: float = 5.0  # B, kHz, in (0, 2 f]
    source_level_db: float = 180.0  # SL, dB re µPa at 1 m
    spreading: float = 1.5  # k: 1 cylindrical, 1.5 practical, 2 spherical
    shipping: float = 0.5  # shipping activity s, 0 (none) to 1 (heavy)
    wind_mps: float = 5.0  # wind speed w, m/s
    modulation: Modulation = "bpsk"  # "bpsk" coherent, "fsk" non-coherent binary FSK
    coding_gain_db: float = 0.0  # dB added to Eb/N0
    directivity_db: float = 0.0  # DI, dB added to the SNR
    fading: Fading = "none"  # per packet: "rayleigh" or "rician" (factor rician_k)
    rician_k: float = 10.0  # K, the LOS-to-scattered power ratio (fading = "rician" only)
    absorption: Absorption = "thorp"  # or "francois_garrison" with the water below
    temperature_c: float = 4.0  # °C (francois_garrison)
    salinity_ppt: float = 35.0  # ppt (francois_garrison)
    depth_m: float = 1000.0  # m (francois_garrison)
    ph: float = 8.0  # (francois_garrison)
    absorption_sound_speed_mps: float | None = None  # m/s (francois_garrison); None: its own formula
    alpha_db_per_km: float = field(init=False, repr=False, compare=False)  # α(f), dB/km
    noise_level_db: float = field(init=False, repr=False, compare=False)  # NL, dB re µPa²
    fading_k: float | None = field(init=False, repr=False, compare=False)  # K (0: Rayleigh); None: none
    _ebn0_hz: float = field(init=False, repr=False, compare=False)  # 10^((SL + DI − NL + G_c)/10)·B, Hz
    _nepers_per_m: float = field(init=False, repr=False, compare=False)  # α·ln(10)/10⁴, 1/m
    _coded_hz: float = field(init=False, repr=False, compare=False)  # 10^(G_c/10)·B, Hz

    def __post_init__(self) -> None:
        for name, (lo, hi) in _BOUNDS.items():
            x = getattr(self, name)
            if not (_number(x) and lo <= x <= hi):
                raise ValueError(f"PhyParams.{name}: must lie in [{lo:g}, {hi:g}], got {x!r}")
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"PhyParams.{name}: must be one of {list(allowed)}, got {getattr(self, name)!r}"
                )
        b = self.bandwidth_khz
        if not (_number(b) and 0.0 < b <= 2.0 * self.frequency_khz):
            raise ValueError(
                "PhyParams.bandwidth_khz: must lie in (0, 2*frequency_khz] = "
                f"(0, {2.0 * self.frequency_khz:g}] kHz, got {b!r}"
            )
        c = self.absorption_sound_speed_mps
        if c is not None and not (_number(c) and 1400.0 <= c <= 1700.0):
            raise ValueError(
                "PhyParams.absorption_sound_speed_mps: must lie in [1400, 1700] m/s (or be left out), "
                f"got {c!r}"
            )
        if self.absorption == "thorp":
            alpha = thorp_db_per_km(self.frequency_khz)
        else:
            alpha = francois_garrison_db_per_km(
                self.frequency_khz, self.temperature_c, self.salinity_ppt, self.depth_m, self.ph, c
            )
        nl = noise_level_db(self.frequency_khz, 1000.0 * b, self.shipping, self.wind_mps)
        margin = self.source_level_db + self.directivity_db - nl + self.coding_gain_db
        object.__setattr__(self, "alpha_db_per_km", alpha)
        object.__setattr__(self, "noise_level_db", nl)
        object.__setattr__(self, "_ebn0_hz", 10.0 ** (margin / 10.0) * 1000.0 * b)
        object.__setattr__(self, "_nepers_per_m", alpha * math.log(10.0) / 1e4)
        object.__setattr__(self, "_coded_hz", 10.0 ** (self.coding_gain_db / 10.0) * 1000.0 * b)
        k = None if self.fading == "none" else (0.0 if self.fading == "rayleigh" else float(self.rician_k))
        object.__setattr__(self, "fading_k", k)

    def ber_of(self, ebn0_ratio: float) -> float:
        """The bit error of this modulation at Eb/N0 (a power ratio)."""
        return ber_bpsk(ebn0_ratio) if self.modulation == "bpsk" else ber_fsk(ebn0_ratio)

    def per_at(self, distance_m: float, bitrate_bps: float, bits: int, gain: float = 1.0) -> float:
        """PER of a ``bits``-bit frame at ``distance_m`` m and ``bitrate_bps`` bit/s, the received power
        scaled by the fading ``gain`` (docs/channels.md §8): ``per_of(ebn0_at(d, R, g), bits)``.

        The chain ``transmission_loss_db`` → ``snr_db`` → ``ebn0`` → ``ber_bpsk``/``ber_fsk`` →
        ``packet_error``, with what does not depend on the distance taken out once, the same number
        as the chain to rounding (tests/channel/test_phy.py) at about half its cost.
        """
        return self.per_of(self.ebn0_at(distance_m, bitrate_bps, gain), bits)

    def ebn0_at(self, distance_m: float, bitrate_bps: float, gain: float = 1.0) -> float:
        """Eb/N0 (a ratio) at ``distance_m`` m and ``bitrate_bps`` bit/s, the received power scaled by
        ``gain``: ``g · 10^((SL + DI − NL + G_c)/10) · B/R · exp(−k ln d − α ln(10) d/10⁴)`` (d ≥ 1 m)."""
        d = distance_m if distance_m > 1.0 else 1.0
        loss = math.exp(-self.spreading * math.log(d) - self._nepers_per_m * d)  # d^−k · 10^(−α d/10⁴)
        return gain * self._ebn0_hz / bitrate_bps * loss

    def ebn0_per_snr(self, bitrate_bps: float) -> float:
        """Eb/N0 over SNR (ratios): ``10^(G_c/10) · B/R`` (docs/channels.md §8)."""
        return self._coded_hz / bitrate_bps

    def per_of(self, ebn0_ratio: float, bits: int) -> float:
        """PER of a ``bits``-bit frame at Eb/N0 (a ratio): ``1 − (1 − BER)^bits`` of this modulation."""
        x = ebn0_ratio
        ber = 0.5 * math.erfc(math.sqrt(x)) if self.modulation == "bpsk" else 0.5 * math.exp(-0.5 * x)
        return -math.expm1(bits * math.log1p(-ber))
