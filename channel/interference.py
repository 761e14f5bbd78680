"""Interference on a shared medium from the sonar equation: SINR capture and the interference range
(docs/channels.md §13.1).

With ``[channel.medium] interference = "sinr"`` a receiver does not lose every frame that overlaps
another ("collision"): each frame it hears brings its received power, the same sonar equation its
link's receiver uses (``channel.phy.PhyParams``: SL + DI − TL(d, f), the frame's fading gain
included), and a frame is decoded against the noise plus every overlapping frame's power,

    SINR(t) = S / (N + Σ_j I_j(t))       (powers, N = NL over the band; I_j the powers of the frames
                                          on air at the receiver at t, interference treated as noise)

taken at its worst over the frame's airtime (``worst_inr``). Its PER is the link's BER/PER chain at
``Eb/N0 = 10^(G_c/10) · SINR · B/R``, and the loss is drawn with the link's own loss draw u as a
threshold nested inside the link's (``interfered``): the link lost the frame to noise or its state
loss iff u < p = 1 − (1 − PER(SNR))(1 − h); it loses it to interference iff
p ≤ u < 1 − (1 − PER(SINR))(1 − h). No draw is added, so no stream moves, and a frame without
interferers (SINR = SNR) is decided exactly as the link decided it.

The interference range R_i (``interference_range_m``) solves ``SL + DI − TL(R_i, f) = NL − X`` for
the floor X = ``interference_floor_db``: beyond it a frame's mean level lies more than X dB below the
noise, and it neither interferes nor is sensed (CSMA), under either rule.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, NamedTuple

import numpy as np

from channel import links, phy

Interference = Literal["collision", "sinr"]
INTERFERENCE: tuple[Interference, ...] = ("collision", "sinr")
DEFAULT_FLOOR_DB = 10.0  # X: an interferer 10 dB below the noise raises it by 0.41 dB
_BISECTIONS = 200  # more than the 64 halvings a double needs


class Signal(NamedTuple):
    """One frame as one receiver hears it (what the SINR decision needs); plain numbers."""

    distance_m: float  # send-time distance to the receiver, m
    snr: float  # received power over the noise power, a ratio (fading gain included)
    ebn0: float  # Eb/N0 without interference, a ratio (coding gain included), PhyParams.ebn0_at
    bits: int  # the frame's bits on air (header included)
    loss_prob: float  # the link's loss probability for it (links.Decision.loss_prob)
    u_loss: float  # the link's loss draw for it (links.DRAW_LOSS)


class Heard(NamedTuple):
    """A frame on the medium at one receiver: its on-air interval [start, end) in control steps,
    whose it is, whether its sound reaches the receiver (within the interference range), and its
    ``Signal`` (None without a ``[channel.phy]`` receiver)."""

    start: int
    end: int
    src: int
    seq: int
    reaches: bool = True
    signal: Signal | None = None


def signal_of(
    model: links.LinkModel, draws: Sequence[float] | np.ndarray, distance_m: float, payload_bytes: int,
    decision: links.Decision,
) -> Signal | None:  # fmt: skip
    """The frame's ``Signal`` at the receiver from what the link decided (``links.decide``'s model,
    draws, distance and payload); None unless the link's loss is a ``links.Sonar``."""
    loss = model.loss
    if not isinstance(loss, links.Sonar):
        return None
    p, k = loss.phy, loss.phy.fading_k
    u_r, u_p = float(draws[links.DRAW_FADE_RADIUS]), float(draws[links.DRAW_FADE_PHASE])
    gain = 1.0 if k is None else phy.fading_gain(k, u_r, u_p)
    ebn0 = p.ebn0_at(distance_m, model.bitrate_bps, gain)
    bits = 8 * (model.header_bytes + payload_bytes)
    snr = ebn0 / p.ebn0_per_snr(model.bitrate_bps)
    return Signal(distance_m, snr, ebn0, bits, decision.loss_prob, float(draws[links.DRAW_LOSS]))


def worst_inr(others: Sequence[Heard], start: int, end: int) -> float:
    """The largest interference-to-noise ratio ``Σ_j I_j(t)/N`` over t in [start, end): the sum of the
    ``snr`` of the frames of ``others`` on air at t. A sum of interval indicators peaks at a start, so
    only ``start`` and the starts of the others inside the interval are tried."""
    best = 0.0
    for t in (start, *(h.start for h in others if start < h.start < end)):
        total = 0.0  # summed in the order heard: the same in every engine and after a resume
        for h in others:
            if h.start <= t < h.end and h.signal is not None:
                total += h.signal.snr
        best = total if total > best else best
    return best


def interfered(params: phy.PhyParams, sig: Signal, inr: float) -> bool:
    """Whether the link's loss draw loses the frame to interference at the interference-to-noise
    ratio ``inr`` (module docstring): ``u < 1 − (1 − PER(SINR))(1 − h)`` given ``u ≥ p``, written
    without h as ``(1 − u)(1 − PER(SNR)) > (1 − p)(1 − PER(SINR))`` (the link's PER is 0 or 1 from
    range on a sonar link, so ``1 − p = (1 − PER(SNR))(1 − h)``). ``inr = 0`` loses nothing."""
    if inr <= 0.0:
        return False
    per_snr = params.per_of(sig.ebn0, sig.bits)
    per_sinr = params.per_of(sig.ebn0 / (1.0 + inr), sig.bits)
    return (1.0 - sig.u_loss) * (1.0 - per_snr) > (1.0 - sig.loss_prob) * (1.0 - per_sinr)


def interference_range_m(params: phy.PhyParams, floor_db: float) -> float:
    """R_i in m: the distance at which the mean received level falls ``floor_db`` below the noise,
    ``TL(R_i) = SL + DI − NL + X`` (TL of ``channel.phy.transmission_loss_db``, increasing in d), by
    bisection to the last bit; 0 if even TL(1 m) exceeds it (nothing interferes)."""
    p = params
    target = p.source_level_db + p.directivity_db - p.noise_level_db + floor_db

    def tl(d: float) -> float:
        return phy.transmission_loss_db(d, p.alpha_db_per_km, p.spreading)

    if tl(1.0) > target:
        return 0.0
    lo, hi = 1.0, 2.0
    while tl(hi) <= target:
        lo, hi = hi, 2.0 * hi
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if tl(mid) <= target else (lo, mid)
    return lo
