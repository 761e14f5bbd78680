"""A link budget: the sonar equation's terms and PER against range, as rows and CSV (docs/channels.md §8.1).

``link_budget(phy_params, bitrate_bps, payload_bits, ranges_m)`` gives one ``BudgetRow`` per range:
TL, NL and the SNR in dB, the BER at that SNR, and the PER of a ``payload_bits``-bit frame. Without
fading the PER is ``channel.phy.PhyParams.per_at``'s; with fading it is its mean over the fading
gain, the expectation of exactly what ``channel.links.decide`` draws per message (the SNR and BER
columns stay those of the mean received power). ``budget_csv`` writes the rows with the parameters
as ``#`` lines above them, and ``channel_budget_csv`` does it for a scenario's channel, the frame
being the largest coordination message on air (the ``shoal link-budget`` command).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import NamedTuple

from channel import phy
from channel.emulation import MAX_PAYLOAD_BYTES, ChannelSpec, on_air_bytes
from channel.links import Sonar
from channel.phy import PhyParams

FADING_RADIUS_POINTS = 400  # midpoints in the fading draw u_radius (mean PER to about 1e-3)
FADING_PHASE_POINTS = 16  # midpoints in u_phase (Rician only; periodic, so few suffice)
COLUMNS = ("range_m", "tl_db", "nl_db", "snr_db", "ber", "per")


class BudgetRow(NamedTuple):
    """The budget at one range: dB terms, the bit error at the mean SNR, the (mean) packet error."""

    range_m: float  # m
    tl_db: float  # transmission loss, dB
    nl_db: float  # noise level in the band, dB re µPa²
    snr_db: float  # SL − TL − NL + DI, dB
    ber: float  # at Eb/N0 of that SNR (coding gain included)
    per: float  # of the frame; with fading, its mean over the fading gain


def mean_per(params: PhyParams, distance_m: float, bitrate_bps: float, bits: int) -> float:
    """The PER of a ``bits``-bit frame at ``distance_m`` m averaged over the per-packet fading:
    ``∫∫ per_at(d, R, bits, fading_gain(K, u, v)) du dv`` over the unit square by the midpoint rule
    (the gain's own transform of the two uniforms a message draws); ``per_at`` itself without fading."""
    k = params.fading_k
    if k is None:
        return params.per_at(distance_m, bitrate_bps, bits)
    n_r, n_p = FADING_RADIUS_POINTS, (1 if k == 0.0 else FADING_PHASE_POINTS)
    total = math.fsum(
        params.per_at(distance_m, bitrate_bps, bits, phy.fading_gain(k, (i + 0.5) / n_r, (j + 0.5) / n_p))
        for i in range(n_r)
        for j in range(n_p)
    )
    return total / (n_r * n_p)


def link_budget(
    phy_params: PhyParams, bitrate_bps: float, payload_bits: int, ranges_m: Sequence[float]
) -> list[BudgetRow]:
    """One ``BudgetRow`` per range (m) for frames of ``payload_bits`` bits at ``bitrate_bps`` bit/s."""
    if not (0.0 < bitrate_bps < math.inf):
        raise ValueError(f"bitrate_bps: must be finite and > 0 bit/s, got {bitrate_bps!r}")
    if payload_bits < 1:
        raise ValueError(f"payload_bits: must be >= 1, got {payload_bits!r}")
    p, rows = phy_params, []
    for d in ranges_m:
        if not 0.0 <= d < math.inf:
            raise ValueError(f"ranges_m: every range must be finite and >= 0 m, got {d!r}")
        tl = phy.transmission_loss_db(d, p.alpha_db_per_km, p.spreading)
        snr = phy.snr_db(p.source_level_db, tl, p.noise_level_db, p.directivity_db)
        ber = p.ber_of(phy.ebn0(snr, 1000.0 * p.bandwidth_khz, bitrate_bps, p.coding_gain_db))
        rows.append(BudgetRow(d, tl, p.noise_level_db, snr, ber, mean_per(p, d, bitrate_bps, payload_bits)))
    return rows


def budget_csv(
    rows: Sequence[BudgetRow], phy_params: PhyParams, bitrate_bps: float, payload_bits: int
) -> str:
    """The rows as CSV (header ``range_m,tl_db,nl_db,snr_db,ber,per``), every parameter above them
    as a ``# name = value`` line."""
    p = phy_params
    head = [f"# {f.name} = {getattr(p, f.name)}" for f in dataclasses.fields(p) if f.init]
    head += [
        f"# bitrate_bps = {bitrate_bps:g}",
        f"# payload_bits = {payload_bits}",
        f"# alpha_db_per_km = {p.alpha_db_per_km:.6g}",
        "# per: the frame's packet error" + ("" if p.fading == "none" else ", its mean over the fading"),
    ]
    body = [",".join(COLUMNS)] + [",".join(f"{x:.6g}" for x in row) for row in rows]
    return "\n".join(head + body) + "\n"


def parse_ranges(text: str) -> list[float]:
    """``"R1,R2,…"`` (m) as floats; a one-line ValueError names what is wrong."""
    out = []
    for part in text.split(","):
        try:
            d = float(part)
        except ValueError:
            raise ValueError(
                f"--range: expected comma-separated distances in m, got {part.strip()!r}"
            ) from None
        if not 0.0 <= d < math.inf:
            raise ValueError(f"--range: every range must be finite and >= 0 m, got {part.strip()!r}")
        out.append(d)
    return out


def channel_budget_csv(spec: ChannelSpec, ranges_m: Sequence[float]) -> str:
    """The budget CSV of a scenario's channel (its ``[channel.phy]`` receiver): the channel-wide
    link's bit rate, and frames of its header plus the largest coordination message on air."""
    model = spec.link_model()
    if not isinstance(model.loss, Sonar):
        raise ValueError("channel.phy: the scenario has no [channel.phy] table, so no link budget")
    bits = 8 * (model.header_bytes + on_air_bytes(model, MAX_PAYLOAD_BYTES))
    rows = link_budget(model.loss.phy, model.bitrate_bps, bits, ranges_m)
    return budget_csv(rows, model.loss.phy, model.bitrate_bps, bits)
