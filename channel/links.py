"""Per-link delay and loss models, pure functions over explicit state (docs/channels.md §1–4, 7, 8, 10, 12).

One directed link src → dst is described by a frozen ``LinkModel`` (timing, range cut-off and a
``LossModel``), the Markov state it carries between messages (``LinkState``), an optional schedule of
``Outage`` windows, and its own random stream (``link_rng``). For every message,
``decide(model, state, draws, t_send_s, distance_m, payload_bytes, outages)`` returns a ``Decision``
and the next ``LinkState``. Nothing else is remembered between messages, and nothing is mutated.

Symbols and units (docs/channels.md §1):

* ``T_fix = latency_s`` (s), ``T_pre = preamble_s`` (s),
  ``T_ser = 8·(header_bytes + payload_bytes) / bitrate_bps`` (s), ``tau = distance_m / sound_speed_mps``
  (s, send-time distance: the caller chooses the distance, docs/channels.md §3). A modem with frames
  (``frame_bytes > 0``: the Micro-Modem presets) packs header + payload into
  ``F = ceil((header_bytes + payload_bytes) / frame_bytes)`` whole frames in ``P = ceil(F /
  frames_per_packet)`` packets, each with ``packet_overhead_s`` of probe and acquisition:
  ``T_pre = preamble_s + P·packet_overhead_s`` and ``T_ser = F·8·frame_bytes / bitrate_bps``
  (``airtime_s = T_pre + T_ser``, docs/channels.md §4). Jitter
  ``J = jitter_s · u_jitter``, i.e. **uniform on [0, jitter_s)** (never negative, so ``min_delay_s``
  stays a lower bound).
* ``delay = T_fix + T_pre + T_ser + tau + J`` and ``t_arrive_s = t_send_s + delay``. No MAC wait: the
  MAC (TDMA slots, minimum intervals), half-duplex and collisions are **not** part of this module; a
  MAC layer adds ``w_mac`` to the send time before calling ``decide`` and a collision layer works on
  the on-air interval ``[t_arrive_s − T_pre − T_ser, t_arrive_s]``. The presets below therefore leave
  out the TDMA slots, half-duplex and collision parts of docs/channels.md §10, and ``desert_hmm_demo_v1``
  (a chain stepped every 5 s, not per packet) is not shipped.
* ``bitrate_bps = inf`` means unlimited (no serialization time), ``sound_speed_mps = inf`` means
  instantaneous propagation (``ideal_v1``), ``range_m = inf`` means no cut-off.

Random draws. Every message consumes exactly ``DRAWS_PER_MESSAGE = 3`` uniforms on [0, 1)
(``SONAR_DRAWS_PER_MESSAGE = 5`` with a ``Sonar`` loss: ``draws_per_message``), whatever happens to
it (delivered, out of range, lost, in an outage), so changing one parameter of a model in a sweep
never shifts the stream of later messages (common random numbers, §12):

* ``draws[0]`` (``DRAW_JITTER``): the jitter, ``J = jitter_s · u``.
* ``draws[1]`` (``DRAW_LOSS``): the loss decision. The message is lost iff ``u < loss_prob``, where
  ``loss_prob = 1 − (1 − PER_range(d))·(1 − PER_phy(d))·(1 − h(state))`` (``PER_phy = 0`` unless the
  loss is a ``Sonar``); if ``u < PER_range(d)`` the reason is ``"range"``, otherwise ``"loss"``.
  One draw with nested thresholds: a larger loss probability never turns a lost message into a
  delivered one under the same draws.
* ``draws[2]`` (``DRAW_TRANSITION``): the Markov transition (Gilbert–Elliott, three-state); unused,
  but still consumed, by the stateless models. From state s the other states come first on [0, 1),
  then "stay": from good ``[0, p_gb)`` → bad, ``[p_gb, p_gb + p_gm)`` → medium, else good (likewise from
  medium: good, bad, stay; from bad: good, medium, stay). With no medium state this is exactly the
  two-state rule of docs/channels.md §7.2 (``ge_packet``), so a ``ThreeState`` with zero medium
  probabilities and a ``GilbertElliott`` with the same p, r give the same decisions draw for draw.
* ``draws[3]``, ``draws[4]`` (``DRAW_FADE_RADIUS``, ``DRAW_FADE_PHASE``; a ``Sonar`` loss only): the
  message's fading, ``channel.phy.fading_gain`` (consumed also without fading).

Order inside ``decide`` (documented choices; docs/channels.md leaves the first two open):

1. The delay and arrival time are computed (also for dropped messages: ``t_arrive_s`` is then the
   time the frame would have arrived, for logs and for a collision layer).
2. **Outage** (``t_start_s ≤ t_send_s < t_end_s``, checked at the *send* time) → reason ``"outage"``,
   before the range and loss checks (docs/channels.md §12).
3. **Hard range cut-off** ``distance_m > range_m`` (or beyond the tier ``comm_range_m`` of a
   ``RangeLoss``) → ``"range"``; the soft edge can also give ``"range"`` (above).
4. **Loss** with the *current* Markov state; **then** the state moves (docs/channels.md §7.2, "Loss uses the
   current state, then the state moves"). ``Decision.state`` is the state used for the loss draw,
   the returned ``LinkState`` the state for the next message. The chain advances once per message
   sent on the link, also for messages dropped by an outage or by range, so an outage leaves the
   rest of the realisation unchanged.

Names users know from other tools (docs/channels.md §11):

* MOOS ``comms_range`` and gz-sim ``<max_range>`` → ``LinkModel.range_m``; MOOS ``drop_percentage``
  (a **percent**) → ``Bernoulli(drop_prob=drop_percentage / 100)``.
* UnetStack ``soundSpeed`` and gz-sim ``<speed_of_sound>`` (whose default is 343 m/s, air) →
  ``sound_speed_mps``; values below 1400 m/s are rejected unless ``allow_air=True``.
* UnetStack ``communicationRange`` / ``detectionRange`` / ``interferenceRange`` →
  ``RangeLoss.comm_range_m`` / ``detection_range_m`` / ``interference_range_m`` (the last two are kept
  for a collision layer; they drop nothing here); ``pDetection·pDecoding`` →
  ``RangeLoss(base=Bernoulli(1 − pDetection·pDecoding))``.
* UWSim-NET ``minPktErrorRate`` (a PER floor) ≈ ``RangeLoss(base=Bernoulli(floor))`` (product, not max).
* DESERT ``p_gb, p_gm, p_mg, p_mb, p_bg, p_bm`` → ``ThreeState`` fields of the same meaning; its
  ``BER_*`` → per-state loss via ``per_from_ber(ber, frame_bytes)``. DESERT steps its chain every
  ``step_period`` seconds; here the chain moves once per packet.
"""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal, NamedTuple, TypeAlias

import numpy as np

from channel.phy import PhyParams, fading_gain

Reason = Literal["delivered", "range", "loss", "outage"]
StateName = Literal["good", "medium", "bad"]
DecisionState = Literal["none", "good", "medium", "bad"]  # "none": a stateless loss model

DRAWS_PER_MESSAGE = 3
DRAW_JITTER, DRAW_LOSS, DRAW_TRANSITION = 0, 1, 2
SONAR_DRAWS_PER_MESSAGE = 5  # a Sonar loss: two more, for the per-packet fading (used or not)
DRAW_FADE_RADIUS, DRAW_FADE_PHASE = 3, 4

MIN_WATER_SOUND_SPEED_MPS = 1400.0  # docs/channels.md §11: below this, assume a forgotten air default
MAX_SOUND_SPEED_MPS = 1700.0  # above any sea water (Mackenzie gives ≈ 1590 m/s at 2 °C, 8000 m)


# --------------------------------------------------------------------------------------------------
# validation helpers (every message names the field and the allowed range)


def _real(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _prob(owner: str, name: str, x: float) -> None:
    if not (_real(x) and 0.0 <= x <= 1.0):
        raise ValueError(f"{owner}.{name} must be a probability in [0, 1], got {x!r}")


def _nonneg_finite(owner: str, name: str, x: float) -> None:
    if not (_real(x) and 0.0 <= x < math.inf):
        raise ValueError(f"{owner}.{name} must be finite and >= 0, got {x!r}")


def _positive_or_inf(owner: str, name: str, x: float, unit: str) -> None:
    if not (_real(x) and x > 0.0):  # NaN fails too
        raise ValueError(f"{owner}.{name} must be > 0 {unit} (inf for unlimited), got {x!r}")


def _count(owner: str, name: str, x: int) -> int:
    what = f"{owner}.{name}" if owner else name
    try:
        n = operator.index(x)
    except TypeError:
        raise ValueError(f"{what} must be an integer >= 0, got {x!r}") from None
    if n < 0 or isinstance(x, bool):
        raise ValueError(f"{what} must be an integer >= 0, got {x!r}")
    return n


# --------------------------------------------------------------------------------------------------
# loss models (docs/channels.md §7, §8)


@dataclass(frozen=True, slots=True)
class NoLoss:
    """Every message within range is delivered."""


@dataclass(frozen=True, slots=True)
class Bernoulli:
    """Each packet lost independently with ``drop_prob`` (docs/channels.md §7.1; MOOS drop_percentage/100)."""

    drop_prob: float  # probability, [0, 1]

    def __post_init__(self) -> None:
        _prob("Bernoulli", "drop_prob", self.drop_prob)


@dataclass(frozen=True, slots=True)
class GilbertElliott:
    """Two-state chain G/B moved once per packet (docs/channels.md §7.2: p, r, h_G, h_B).

    Gilbert's special case is ``loss_in_good = 0``, ``loss_in_bad = 1``.
    """

    p_good_to_bad: float  # p, per packet
    p_bad_to_good: float  # r, per packet
    loss_in_good: float = 0.0  # h_G
    loss_in_bad: float = 1.0  # h_B

    def __post_init__(self) -> None:
        for name in ("p_good_to_bad", "p_bad_to_good", "loss_in_good", "loss_in_bad"):
            _prob("GilbertElliott", name, getattr(self, name))
        if self.p_good_to_bad + self.p_bad_to_good <= 0.0:
            raise ValueError(
                "GilbertElliott.p_good_to_bad + p_bad_to_good must be > 0 (both 0: the chain never moves "
                "and has no stationary distribution)"
            )


@dataclass(frozen=True, slots=True)
class ThreeState:
    """Good/medium/bad chain moved once per packet (docs/channels.md §7.3, DESERT ``MCLinkExtended`` names).

    The probability of staying is what is left of each row: ``P_gg = 1 − p_gm − p_gb`` and so on.
    """

    p_good_to_medium: float  # p_gm
    p_good_to_bad: float  # p_gb
    p_medium_to_good: float  # p_mg
    p_medium_to_bad: float  # p_mb
    p_bad_to_good: float  # p_bg
    p_bad_to_medium: float  # p_bm
    loss_in_good: float = 0.0
    loss_in_medium: float = 0.0
    loss_in_bad: float = 1.0

    def __post_init__(self) -> None:
        for f in (
            "p_good_to_medium", "p_good_to_bad", "p_medium_to_good", "p_medium_to_bad",
            "p_bad_to_good", "p_bad_to_medium", "loss_in_good", "loss_in_medium", "loss_in_bad",
        ):  # fmt: skip
            _prob("ThreeState", f, getattr(self, f))
        for a, b in (
            ("p_good_to_medium", "p_good_to_bad"),
            ("p_medium_to_good", "p_medium_to_bad"),
            ("p_bad_to_good", "p_bad_to_medium"),
        ):
            if getattr(self, a) + getattr(self, b) > 1.0:
                raise ValueError(f"ThreeState.{a} + {b} must be <= 1 (one row of the transition matrix)")
        if sum(_tree_weights(self)) <= 0.0:
            raise ValueError(
                "ThreeState transition probabilities: the chain has no unique stationary distribution "
                "(it must be able to reach one state from both others)"
            )

    def transition_matrix(self) -> np.ndarray:
        """Row-stochastic P, rows and columns in the order (good, medium, bad)."""
        return np.array(
            [
                [1.0 - self.p_good_to_medium - self.p_good_to_bad, self.p_good_to_medium, self.p_good_to_bad],
                [
                    self.p_medium_to_good,
                    1.0 - self.p_medium_to_good - self.p_medium_to_bad,
                    self.p_medium_to_bad,
                ],
                [self.p_bad_to_good, self.p_bad_to_medium, 1.0 - self.p_bad_to_good - self.p_bad_to_medium],
            ]
        )


StateLoss: TypeAlias = NoLoss | Bernoulli | GilbertElliott | ThreeState


@dataclass(frozen=True, slots=True)
class RangeLoss:
    """Range-dependent packet error (docs/channels.md §8 levels 1–3), on top of a ``base`` state loss.

    * Soft edge: ``PER_range(d) = 1 / (1 + exp(−(d − d50_m) / width_m))``; ``d50_m = inf`` turns it off.
    * Tiers (UnetStack): beyond ``comm_range_m`` (Rc) nothing is decoded → reason ``"range"``.
      ``detection_range_m`` (Rd) and ``interference_range_m`` (Ri) only matter for collisions and
      half-duplex, which this module does not model; they are validated (Rc ≤ Rd ≤ Ri) and carried.
    * Hard cut-off: ``comm_range_m``, or ``LinkModel.range_m`` for any loss model.
    * ``base``: a state loss applied independently of range (product of success probabilities), e.g.
      ``Bernoulli(0.1)`` for ``micromodem_fsk_v1`` or a ``GilbertElliott`` for bursts.
    """

    d50_m: float = math.inf  # m, range where PER_range = 0.5
    width_m: float = 0.0  # m, logistic scale w (> 0 when d50_m is finite; about 5–10 % of d50)
    comm_range_m: float = math.inf  # Rc, m
    detection_range_m: float = math.inf  # Rd, m (collision layer only)
    interference_range_m: float = math.inf  # Ri, m (collision layer only)
    base: StateLoss = field(default_factory=NoLoss)

    def __post_init__(self) -> None:
        if not (_real(self.d50_m) and self.d50_m > 0.0):
            raise ValueError(f"RangeLoss.d50_m must be > 0 m (inf: no soft edge), got {self.d50_m!r}")
        if self.d50_m < math.inf and not (_real(self.width_m) and 0.0 < self.width_m < math.inf):
            raise ValueError(
                f"RangeLoss.width_m must be finite and > 0 m with a finite d50_m, got {self.width_m!r}"
            )
        for name in ("comm_range_m", "detection_range_m", "interference_range_m"):
            _positive_or_inf("RangeLoss", name, getattr(self, name), "m")
        if not self.comm_range_m <= self.detection_range_m <= self.interference_range_m:
            raise ValueError(
                "RangeLoss.comm_range_m <= detection_range_m <= interference_range_m is required "
                "(Rc <= Rd <= Ri), "
                f"got {self.comm_range_m}, {self.detection_range_m}, {self.interference_range_m}"
            )
        if not isinstance(self.base, NoLoss | Bernoulli | GilbertElliott | ThreeState):
            raise ValueError(
                f"RangeLoss.base must be NoLoss, Bernoulli, GilbertElliott or ThreeState, got {self.base!r}"
            )

    def per_range(self, distance_m: float) -> float:
        """Packet error from range alone: 1 beyond Rc, else the soft edge (0 without one)."""
        if distance_m > self.comm_range_m:
            return 1.0
        if self.d50_m == math.inf:
            return 0.0
        z = (distance_m - self.d50_m) / self.width_m
        return 1.0 / (1.0 + math.exp(-z)) if z > -700.0 else 0.0  # exp overflow guard


@dataclass(frozen=True, slots=True)
class Sonar:
    """Packet error from the sonar equation (docs/channels.md §8 level 4, §8.1), on top of a ``base``
    state loss.

    Per message, from the send-time distance d, the link's ``bitrate_bps`` R and the frame's bits
    (header included): ``PER_phy = phy.per_at(d, R, bits, g)``, with g = 1 without fading, else the
    power gain ``channel.phy.fading_gain`` of the message's two fading draws. ``PER_phy`` and the
    state loss h of ``base`` combine as independent events, ``1 − (1 − PER_phy)(1 − h)``, and a
    message lost to either is logged as ``"loss"``; the hard cut-off ``LinkModel.range_m`` still
    gives ``"range"``.
    """

    phy: PhyParams = field(default_factory=PhyParams)
    base: StateLoss = field(default_factory=NoLoss)

    def __post_init__(self) -> None:
        if not isinstance(self.phy, PhyParams):
            raise ValueError(f"Sonar.phy must be a channel.phy.PhyParams, got {self.phy!r}")
        if not isinstance(self.base, NoLoss | Bernoulli | GilbertElliott | ThreeState):
            raise ValueError(
                f"Sonar.base must be NoLoss, Bernoulli, GilbertElliott or ThreeState, got {self.base!r}"
            )


LossModel: TypeAlias = NoLoss | Bernoulli | GilbertElliott | ThreeState | RangeLoss | Sonar


def per_from_ber(ber: float, frame_bytes: int) -> float:
    """Packet error of a frame from bit errors: ``1 − (1 − BER)^(8·L)`` (docs/channels.md §7.3)."""
    _prob("per_from_ber", "ber", ber)
    n = _count("per_from_ber", "frame_bytes", frame_bytes)
    return -math.expm1(8 * n * math.log1p(-ber)) if ber < 1.0 else (1.0 if n else 0.0)


# --------------------------------------------------------------------------------------------------
# link timing


@dataclass(frozen=True, slots=True)
class LinkModel:
    """One directed link's timing, range cut-off and loss. Defaults: water at 1500 m/s, nothing else."""

    latency_s: float = 0.0  # T_fix, s (modem/stack processing)
    preamble_s: float = 0.0  # T_pre, s (preamble / acquisition per frame)
    header_bytes: int = 0  # bytes on air besides the payload
    bitrate_bps: float = math.inf  # R, bit/s; inf = unlimited (no serialization time)
    sound_speed_mps: float = 1500.0  # c, m/s; inf = instantaneous (ideal)
    jitter_s: float = 0.0  # J ~ uniform on [0, jitter_s), s
    range_m: float = math.inf  # hard cut-off: delivered only if distance_m <= range_m
    max_frame_bytes: float = math.inf  # header + payload must fit (a ValueError otherwise; no fragmentation)
    frame_bytes: int = 0  # a modem frame, B: header + payload are packed into whole frames (0: no frames)
    frames_per_packet: int = 1  # frames one packet carries (a longer message takes several packets)
    packet_overhead_s: float = 0.0  # s per packet: its probe, acquisition and synchronisation
    payload_bytes: int = (
        0  # the coordination message's size on air, B (a modem packs it); 0: its encoded size
    )
    loss: LossModel = field(default_factory=NoLoss)
    allow_air: bool = False  # accept sound_speed_mps < 1400 (air, tanks, deliberate tests)

    def __post_init__(self) -> None:
        for name in ("latency_s", "preamble_s", "jitter_s", "packet_overhead_s"):
            _nonneg_finite("LinkModel", name, getattr(self, name))
        _count("LinkModel", "header_bytes", self.header_bytes)
        _count("LinkModel", "frame_bytes", self.frame_bytes)
        if _count("LinkModel", "frames_per_packet", self.frames_per_packet) < 1:
            raise ValueError(
                f"LinkModel.frames_per_packet must be an integer >= 1, got {self.frames_per_packet!r}"
            )
        if self.frame_bytes and self.bitrate_bps == math.inf:
            raise ValueError(
                "LinkModel.frame_bytes: frames need a finite bitrate_bps (frame time 8·frame_bytes/R)"
            )
        _count("LinkModel", "payload_bytes", self.payload_bytes)
        _positive_or_inf("LinkModel", "bitrate_bps", self.bitrate_bps, "bit/s")
        _positive_or_inf("LinkModel", "range_m", self.range_m, "m")
        if not isinstance(self.allow_air, bool):
            raise ValueError(f"LinkModel.allow_air must be a bool, got {self.allow_air!r}")
        c = self.sound_speed_mps
        lo = 0.0 if self.allow_air else MIN_WATER_SOUND_SPEED_MPS
        ok = _real(c) and (c == math.inf or (c >= lo and c > 0.0 and c <= MAX_SOUND_SPEED_MPS))
        if not ok:
            hint = (
                "" if self.allow_air else " (343 m/s is air, the gz-sim default: set allow_air=True if meant)"
            )
            lo_txt = "> 0" if self.allow_air else f">= {MIN_WATER_SOUND_SPEED_MPS:g}"
            raise ValueError(
                f"LinkModel.sound_speed_mps must be {lo_txt} and <= {MAX_SOUND_SPEED_MPS:g} m/s, or inf "
                f"(instantaneous), got {c!r}{hint}"
            )
        m = self.max_frame_bytes
        if not (_real(m) and (m == math.inf or (m == int(m) and m > self.header_bytes))):
            raise ValueError(
                f"LinkModel.max_frame_bytes must be an integer > header_bytes ({self.header_bytes}) "
                f"or inf, got {m!r}"
            )
        if not isinstance(self.loss, NoLoss | Bernoulli | GilbertElliott | ThreeState | RangeLoss | Sonar):
            raise ValueError(f"LinkModel.loss must be one of the LossModel classes, got {self.loss!r}")
        if isinstance(self.loss, Sonar) and self.bitrate_bps == math.inf:
            raise ValueError(
                "LinkModel.bitrate_bps must be finite with a Sonar loss (Eb/N0 = SNR*B/R), got inf"
            )


def _frame_bits(model: LinkModel, payload_bytes: int) -> int:
    """Bits on air: 8·(header + payload), or with frames 8·frame_bytes per frame, the last padded."""
    n = _count("", "payload_bytes", payload_bytes)
    frame = model.header_bytes + n
    if frame > model.max_frame_bytes:
        raise ValueError(
            f"payload_bytes: header {model.header_bytes} + payload {n} = {frame} B exceeds "
            f"max_frame_bytes {model.max_frame_bytes:g} of the link"
        )
    if model.frame_bytes:
        return 8 * model.frame_bytes * -(-frame // model.frame_bytes)
    return 8 * frame


def frames(model: LinkModel, payload_bytes: int) -> int:
    """Modem frames a message takes: ``ceil((header_bytes + payload_bytes) / frame_bytes)``, 0 without
    frames (docs/channels.md §4)."""
    return _frame_bits(model, payload_bytes) // (8 * model.frame_bytes) if model.frame_bytes else 0


def packets(model: LinkModel, payload_bytes: int) -> int:
    """Packets a message takes: ``ceil(frames / frames_per_packet)``, 0 without frames."""
    return -(-frames(model, payload_bytes) // model.frames_per_packet)


def packet_s(model: LinkModel) -> float:
    """A full packet's duration, s: ``packet_overhead_s + frames_per_packet·8·frame_bytes/R``."""
    return model.packet_overhead_s + model.frames_per_packet * 8 * model.frame_bytes / model.bitrate_bps


def serialization_s(model: LinkModel, payload_bytes: int) -> float:
    """``T_ser``: the bits on air over the bit rate, ``8·(header_bytes + payload_bytes) / bitrate_bps``,
    with frames ``frames·8·frame_bytes / bitrate_bps`` (0 for an unlimited bitrate)."""
    return _frame_bits(model, payload_bytes) / model.bitrate_bps


def _packet_overhead_s(model: LinkModel, payload_bytes: int) -> float:
    return packets(model, payload_bytes) * model.packet_overhead_s


def airtime_s(model: LinkModel, payload_bytes: int) -> float:
    """How long one message occupies the medium and its sender's modem, s: ``T_pre + T_ser``, with
    frames ``preamble_s + packets·packet_overhead_s + frames·8·frame_bytes/R`` (docs/channels.md §4)."""
    return model.preamble_s + _packet_overhead_s(model, payload_bytes) + serialization_s(model, payload_bytes)


def delay_s(model: LinkModel, distance_m: float, payload_bytes: int, jitter_draw: float) -> float:
    """``T_fix + airtime + d/c + jitter_s·u`` in s, with ``jitter_draw = u`` uniform on [0, 1)."""
    bits, over = _frame_bits(model, payload_bytes), _packet_overhead_s(model, payload_bytes)
    return _delay_s(model, distance_m, over, bits, jitter_draw)


def _delay_s(
    model: LinkModel, distance_m: float, overhead: float, frame_bits: int, jitter_draw: float
) -> float:
    if not 0.0 <= distance_m < math.inf:
        raise ValueError(f"distance_m must be finite and >= 0, got {distance_m!r}")
    if not 0.0 <= jitter_draw < 1.0:
        raise ValueError(f"jitter_draw must be in [0, 1), got {jitter_draw!r}")
    return (
        model.latency_s
        + model.preamble_s
        + overhead
        + frame_bits / model.bitrate_bps
        + distance_m / model.sound_speed_mps
        + model.jitter_s * jitter_draw
    )


def min_delay_s(model: LinkModel, payload_bytes_min: int) -> float:
    """Lower bound of ``delay_s`` for frames of at least ``payload_bytes_min`` (distance 0, jitter 0).

    This is the link's contribution to the lockstep lookahead (docs/design.md §5, docs/channels.md §12).
    """
    bits, over = _frame_bits(model, payload_bytes_min), _packet_overhead_s(model, payload_bytes_min)
    return model.latency_s + model.preamble_s + over + bits / model.bitrate_bps


# --------------------------------------------------------------------------------------------------
# outages, state, decisions


@dataclass(frozen=True, slots=True)
class Outage:
    """The link is down for messages sent in ``[t_start_s, t_end_s)`` (sim time, s; t_end_s may be inf)."""

    t_start_s: float
    t_end_s: float

    def __post_init__(self) -> None:
        if not (_real(self.t_start_s) and math.isfinite(self.t_start_s)):
            raise ValueError(f"Outage.t_start_s must be finite, got {self.t_start_s!r}")
        if not (_real(self.t_end_s) and self.t_end_s > self.t_start_s):
            raise ValueError(
                f"Outage.t_end_s must be > t_start_s ({self.t_start_s}) (inf allowed), got {self.t_end_s!r}"
            )

    def covers(self, t_s: float) -> bool:
        return self.t_start_s <= t_s < self.t_end_s


@dataclass(frozen=True, slots=True)
class LinkState:
    """What a link remembers between messages: the Markov state of a GE / three-state loss model.

    Every link starts in ``"good"``; stateless models carry it unchanged.
    """

    markov: StateName = "good"

    def __post_init__(self) -> None:
        if self.markov not in ("good", "medium", "bad"):
            raise ValueError(f"LinkState.markov must be 'good', 'medium' or 'bad', got {self.markov!r}")


_STATES: dict[StateName, LinkState] = {
    "good": LinkState("good"),
    "medium": LinkState("medium"),
    "bad": LinkState("bad"),
}


class Decision(NamedTuple):
    """The outcome for one message. ``t_arrive_s`` and ``delay_s`` are filled in even when dropped."""

    delivered: bool
    t_arrive_s: float  # s, sim time: t_send_s + delay_s
    delay_s: float  # s
    reason: Reason  # "delivered", "range", "loss" or "outage"
    state: DecisionState  # Markov state used for the loss draw; "none" for a stateless model
    loss_prob: float  # probability that range + loss drop this message (1 beyond a cut-off; outages excluded)


def _base_step(base: StateLoss, markov: StateName, u_next: float) -> tuple[float, DecisionState, StateName]:
    """(loss probability in the current state, state used, next state) of a state loss model."""
    if isinstance(base, Bernoulli):
        return base.drop_prob, "none", markov
    if isinstance(base, GilbertElliott):
        if markov == "good":
            return base.loss_in_good, "good", ("bad" if u_next < base.p_good_to_bad else "good")
        if markov == "bad":
            return base.loss_in_bad, "bad", ("good" if u_next < base.p_bad_to_good else "bad")
        raise ValueError(f"state: a GilbertElliott link has no {markov!r} state")
    if isinstance(base, ThreeState):
        if markov == "good":
            a, b = base.p_good_to_bad, base.p_good_to_medium
            nxt: StateName = "bad" if u_next < a else ("medium" if u_next < a + b else "good")
            return base.loss_in_good, "good", nxt
        if markov == "medium":
            a, b = base.p_medium_to_good, base.p_medium_to_bad
            nxt = "good" if u_next < a else ("bad" if u_next < a + b else "medium")
            return base.loss_in_medium, "medium", nxt
        a, b = base.p_bad_to_good, base.p_bad_to_medium
        nxt = "good" if u_next < a else ("medium" if u_next < a + b else "bad")
        return base.loss_in_bad, "bad", nxt
    return 0.0, "none", markov  # NoLoss


def _fading(rician_k: float, draws: Sequence[float] | np.ndarray) -> float:
    """The message's received-power gain, ``fading_gain`` of its two fading draws."""
    u_r, u_p = float(draws[DRAW_FADE_RADIUS]), float(draws[DRAW_FADE_PHASE])
    if not (0.0 <= u_r < 1.0 and 0.0 <= u_p < 1.0):
        raise ValueError(f"draws must lie in [0, 1), got {list(draws)!r}")
    return fading_gain(rician_k, u_r, u_p)


def decide(
    model: LinkModel,
    state: LinkState,
    draws: Sequence[float] | np.ndarray,
    t_send_s: float,
    distance_m: float,
    payload_bytes: int,
    outages: Sequence[Outage] = (),
) -> tuple[Decision, LinkState]:
    """Decide one message's fate on one directed link; pure (see the module docstring for the order).

    ``draws``: exactly ``draws_per_message(model)`` uniforms on [0, 1) (``draws(rng, n)``), all consumed.
    ``distance_m``: the src–dst distance the caller chose (send-time distance, docs/channels.md §3).
    """
    n = draws_per_message(model)
    if len(draws) != n:
        raise ValueError(f"draws must hold exactly {n} uniforms, got {len(draws)}")
    u_jit, u_loss, u_next = float(draws[0]), float(draws[1]), float(draws[2])
    if not (0.0 <= u_loss < 1.0 and 0.0 <= u_next < 1.0):
        raise ValueError(f"draws must lie in [0, 1), got {list(draws)!r}")
    if not math.isfinite(t_send_s):
        raise ValueError(f"t_send_s must be finite, got {t_send_s!r}")
    bits = _frame_bits(model, payload_bytes)
    d = _delay_s(model, distance_m, _packet_overhead_s(model, payload_bytes), bits, u_jit)
    t_arrive = t_send_s + d

    loss = model.loss
    per_phy = 0.0
    if isinstance(loss, RangeLoss):
        per_r, base = loss.per_range(distance_m), loss.base
    elif isinstance(loss, Sonar):
        per_r, base, k = 0.0, loss.base, loss.phy.fading_k
        gain = 1.0 if k is None else _fading(k, draws)
        per_phy = loss.phy.per_at(distance_m, model.bitrate_bps, bits, gain)
    else:
        per_r, base = 0.0, loss
    if distance_m > model.range_m:
        per_r = 1.0
    h, used, nxt = _base_step(base, state.markov, u_next)
    p_lost = 1.0 - (1.0 - per_r) * (1.0 - per_phy) * (1.0 - h)
    next_state = state if nxt == state.markov else _STATES[nxt]

    reason: Reason
    if any(o.t_start_s <= t_send_s < o.t_end_s for o in outages):
        reason = "outage"
    elif u_loss < per_r:
        reason = "range"
    elif u_loss < p_lost:
        reason = "loss"
    else:
        reason = "delivered"
    return Decision(reason == "delivered", t_arrive, d, reason, used, p_lost), next_state


# --------------------------------------------------------------------------------------------------
# randomness (docs/channels.md §12)


def link_rng(seed: int, src: int, dst: int) -> np.random.Generator:
    """The directed link src → dst's own stream, from ``SeedSequence(seed, spawn_key=(src, dst))``.

    It depends on (seed, src, dst) only, never on how many links exist; it equals
    ``SeedSequence(seed).spawn(src + 1)[src].spawn(dst + 1)[dst]`` (docs/design.md §6: spawned by (src, dst)).
    """
    for name, v in (("seed", seed), ("src", src), ("dst", dst)):
        n = _count("link_rng", name, v)
        if name != "seed" and n >= 2**32:
            raise ValueError(f"link_rng.{name} must be in [0, 2**32), got {v!r}")
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(src, dst)))


def draws_per_message(model: LinkModel) -> int:
    """How many uniforms every message on the link takes: ``DRAWS_PER_MESSAGE`` (jitter, loss,
    transition), or ``SONAR_DRAWS_PER_MESSAGE`` with a ``Sonar`` loss (and two for its fading, taken
    whether it fades or not, so that a sweep over the fading keeps common random numbers)."""
    return SONAR_DRAWS_PER_MESSAGE if isinstance(model.loss, Sonar) else DRAWS_PER_MESSAGE


def draws(rng: np.random.Generator, n: int = DRAWS_PER_MESSAGE) -> np.ndarray:
    """``n`` uniforms on [0, 1) for one message (``draws_per_message`` of its link)."""
    return rng.random(n)


def rng_state(rng: np.random.Generator) -> list[object]:
    """The position of a link's stream as plain data: the PCG64 state and increment (128-bit
    integers, as hex text) and the cached 32-bit half (for checkpoints)."""
    st = rng.bit_generator.state
    if st["bit_generator"] != "PCG64":
        raise ValueError(f"link streams are PCG64, got {st['bit_generator']}")
    return [
        f"{st['state']['state']:x}",
        f"{st['state']['inc']:x}",
        int(st["has_uint32"]),
        int(st["uinteger"]),
    ]


def set_rng_state(rng: np.random.Generator, state: list[object]) -> None:
    """Put ``rng`` where ``rng_state`` found a stream."""
    s, inc, has, u = state
    rng.bit_generator.state = {
        "bit_generator": "PCG64", "state": {"state": int(str(s), 16), "inc": int(str(inc), 16)},
        "has_uint32": int(has), "uinteger": int(u),  # type: ignore[call-overload]
    }  # fmt: skip


# --------------------------------------------------------------------------------------------------
# closed forms (docs/channels.md §7)


def _tree_weights(m: ThreeState) -> tuple[float, float, float]:
    """Unnormalised stationary weights by the Markov chain tree theorem (spanning trees into each state)."""
    gm, gb = m.p_good_to_medium, m.p_good_to_bad
    mg, mb = m.p_medium_to_good, m.p_medium_to_bad
    bg, bm = m.p_bad_to_good, m.p_bad_to_medium
    return (mg * bg + mg * bm + mb * bg, gm * bm + gm * bg + gb * bm, gb * mb + gb * mg + gm * mb)


def _chain(base: StateLoss) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P, π, h): transition matrix, stationary distribution and per-state loss of a state loss model."""
    if isinstance(base, GilbertElliott):
        p, r = base.p_good_to_bad, base.p_bad_to_good
        P = np.array([[1.0 - p, p], [r, 1.0 - r]])
        return P, np.array([r / (p + r), p / (p + r)]), np.array([base.loss_in_good, base.loss_in_bad])
    if isinstance(base, ThreeState):
        w = _tree_weights(base)
        pi = np.array(w) / sum(w)
        return (
            base.transition_matrix(),
            pi,
            np.array([base.loss_in_good, base.loss_in_medium, base.loss_in_bad]),
        )
    q = base.drop_prob if isinstance(base, Bernoulli) else 0.0
    return np.ones((1, 1)), np.ones(1), np.array([q])


def _effective(
    model: LinkModel | LossModel, distance_m: float, chain_only: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not 0.0 <= distance_m < math.inf:
        raise ValueError(f"distance_m must be finite and >= 0, got {distance_m!r}")
    loss = model.loss if isinstance(model, LinkModel) else model
    if isinstance(loss, Sonar):
        if not chain_only:
            raise ValueError(
                "a Sonar loss depends on the frame size and the bit rate: channel.budget.link_budget "
                "gives its PER against range"
            )
        loss = loss.base
    per_r = 0.0
    if isinstance(loss, RangeLoss):
        per_r, loss = loss.per_range(distance_m), loss.base
    if isinstance(model, LinkModel) and distance_m > model.range_m:
        per_r = 1.0
    P, pi, h = _chain(loss)
    return P, pi, 1.0 - (1.0 - per_r) * (1.0 - h)


def stationary_distribution(model: LinkModel | LossModel) -> np.ndarray:
    """π of the loss chain: (π_G, π_B) = (r, p)/(p + r) for GE, tree theorem for three states, (1,) else."""
    return _effective(model, 0.0, chain_only=True)[1]


def stationary_loss(model: LinkModel | LossModel, distance_m: float = 0.0) -> float:
    """Long-run fraction of messages lost at a fixed distance: ``Σ π_k·h_k`` (GE: π_G·h_G + π_B·h_B)."""
    _, pi, h = _effective(model, distance_m)
    return float(pi @ h)


def mean_burst_length(model: LinkModel | LossModel, distance_m: float = 0.0) -> float:
    """Mean number of consecutive lost messages per loss burst, at a fixed distance.

    ``b = P(lost) / P(received, then lost) = π·h / (π·diag(1 − h)·P·h)``: 1/(1 − p) for Bernoulli,
    1/r in Gilbert's case, ≈ 2.84 for ``bursty_shallow_v1``. 0 when nothing is lost, inf when
    everything is.
    """
    P, pi, h = _effective(model, distance_m)
    lost = float(pi @ h)
    if lost == 0.0:
        return 0.0
    starts = float((pi * (1.0 - h)) @ P @ h)
    return lost / starts if starts > 0.0 else math.inf


# --------------------------------------------------------------------------------------------------
# presets (docs/channels.md §10; timing and loss only: the MAC, half-duplex and collision columns are not
# part of this module)

PSK_PACKET_S = 3.0  # s, a full packet of micromodem_psk_v1, its probe included (PRESET_BASIS)

PRESETS: Mapping[str, LinkModel] = MappingProxyType(
    {
        "ideal_v1": LinkModel(sound_speed_mps=math.inf),
        "short_range_fast_v1": LinkModel(
            preamble_s=0.005, header_bytes=8, bitrate_bps=4800.0, sound_speed_mps=1500.0, range_m=1000.0,
            loss=Bernoulli(0.01),
        ),
        # WHOI Micro-Modem rate 0, FH-FSK: 80 bps, one 32 B frame per packet (3.2 s on air)
        "micromodem_fsk_v1": LinkModel(
            header_bytes=8, bitrate_bps=80.0, sound_speed_mps=1500.0, payload_bytes=16,
            frame_bytes=32, frames_per_packet=1,
            loss=RangeLoss(d50_m=5000.0, width_m=250.0, base=Bernoulli(0.10)),
        ),
        # its highest PSK rate: 5000 bps, 8 frames of 64 B in a packet of 3 s with its probe
        "micromodem_psk_v1": LinkModel(
            header_bytes=8, bitrate_bps=5000.0, sound_speed_mps=1500.0, payload_bytes=16,
            frame_bytes=64, frames_per_packet=8, packet_overhead_s=PSK_PACKET_S - 8 * 64 * 8 / 5000.0,
            loss=RangeLoss(d50_m=3000.0, width_m=250.0, base=Bernoulli(0.05)),
        ),
        "bursty_shallow_v1": LinkModel(
            preamble_s=0.005, header_bytes=8, bitrate_bps=2400.0, sound_speed_mps=1500.0,
            loss=RangeLoss(
                comm_range_m=2000.0, detection_range_m=2500.0, interference_range_m=3000.0,
                base=GilbertElliott(
                    p_good_to_bad=1 / 12, p_bad_to_good=1 / 3, loss_in_good=0.01, loss_in_bad=1.0
                ),
            ),
        ),
    }
)  # fmt: skip

PRESET_BASIS: Mapping[str, str] = MappingProxyType(
    {
        "ideal_v1": "[E] zero delay, no range limit, unlimited bitrate, no loss (the paper's ideal exchange)",
        "short_range_fast_v1": (
            "c 1500 m/s [S] UnetStack; cut-off 1000 m [S] gz-sim default, Stonefish example; 4800 bps [S] "
            "DESERT sample; preamble 5 ms [S] UnetStack; Bernoulli 1 % [S] UWSim-NET floor; 8 B header [E]"
        ),
        "micromodem_fsk_v1": (
            "WHOI Micro-Modem rate 0, FH-FSK [L] (Freitag et al., OCEANS 2005; the Micro-Modem's rate "
            "table): 80 bps, frames of 32 B, one frame per packet; no packet overhead figure given, 0 "
            "taken [E], so a packet is its frame, 3.2 s on air. s_i packed into 16 B (sender 1 B, seq 3 B, "
            "t float32 4 B, s float64 8 B) + 8 B header [E]: 24 B, one frame (padded to 32 B), one packet, "
            "3.2 s; an unpacked message (payload_bytes = 0: 48-58 B with the header) takes 2 frames in "
            "2 packets, 6.4 s. Soft edge d50 5000 m, w 250 m and Bernoulli 10 % [E]"
        ),
        "micromodem_psk_v1": (
            "WHOI Micro-Modem, its highest PSK rate [L] (same sources): about 5 kbps, 5000 bps taken; "
            "several frames per packet, frames of 64 B, 8 per packet [L]; a full packet about 3 s with "
            "its probe [L], 3.0 s taken, so the per-packet overhead (probe, acquisition) is "
            "3.0 - 8 x 64 x 8 / 5000 = 2.1808 s [E]. s_i in 16 B + 8 B header [E]: one frame, one packet, "
            "2.1808 + 0.1024 = 2.2832 s on air. Soft edge d50 3000 m, w 250 m, Bernoulli 5 % [E]"
        ),
        "bursty_shallow_v1": (
            "tiers 2000/2500/3000 m and 2400 bps [S] UnetStack; preamble 5 ms [S] UnetStack (as in the "
            "docs/channels.md §4 and §6 examples at 2400 bps); GE p = 1/12, r = 1/3, h_G = 0.01, h_B = 1 [E] "
            "(loss ≈ 0.208, mean burst ≈ 2.84); 8 B header [E]"
        ),
    }
)
