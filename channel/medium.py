"""A shared acoustic medium: when each vehicle may transmit, and what a receiver loses on it.

docs/channels.md §13. Without a medium (``access = "none"``, the default) every directed link is
modelled on its own (``channel.links``), as before. With one, all vehicles share one acoustic
channel and one modem type (the channel-wide link model):

* **Medium access** decides a vehicle's transmit opportunities (``opportunities``): ``tdma``, one
  slot per vehicle (or per the ``slots`` map) in a cycle of ``slot_s``-long slots, transmitting at
  the start of its slot; ``aloha``, at the points of a Poisson process of rate 1/comm period (pure,
  unslotted ALOHA: "send when ready", with exponential gaps of at least one step drawn from the
  vehicle's own stream); ``slotted_aloha``, at slot boundaries, each slot with probability
  ``p_slot``; ``csma``, at the points of a process like pure ALOHA's at which the vehicle senses
  the medium idle (both ``channel.access``). A vehicle sends its newest s_i at each opportunity (latest
  value), or, with an event trigger (``vehicle.trigger``), at the first opportunity after the
  trigger fired.
* **At a receiver** every transmission that reaches it (within ``range_m``, not in an outage; with
  a ``[channel.phy]`` receiver also within the interference range, ``channel.interference``)
  occupies the medium over its on-air interval ``[t_arrive − T_pre − T_ser, t_arrive)`` in control
  steps (``Medium``). A message whose interval overlaps another's is lost to a **collision** (both
  are lost: no capture), or with ``interference = "sinr"`` it is decoded at its worst SINR over
  its airtime and lost only if its link's loss draw says so (**interfered**, capture;
  ``channel.interference``, docs/channels.md §13.1); one that overlaps the receiver's own
  transmission ``[t_send + T_fix, t_send + T_fix + T_pre + T_ser)`` is lost to **half-duplex**. All are
  decided when the message would arrive, in the window that delivers it: every transmission that
  could overlap it was sent before that window started, because with a medium the lockstep
  lookahead is one step (a window ends right after a transmit opportunity; docs/design.md §5).
* A TDMA slot, and a slotted-ALOHA slot, must hold a frame: ``T_fix + J + T_pre + T_ser + d_max/c
  + guard ≤ slot_s``, with d_max the formation's extent; ``check_tdma`` refuses a schedule that
  cannot, with the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from channel.access import CSMA_STREAM, SLOTTED_STREAM, carrier_busy, slot_probability, slotted_aloha
from channel.events import Outcome
from channel.interference import (
    DEFAULT_FLOOR_DB,
    INTERFERENCE,
    Heard,
    Interference,
    Signal,
    interfered,
    interference_range_m,
    worst_inr,
)
from channel.links import LinkModel
from channel.links import airtime_s as links_airtime_s
from channel.phy import PhyParams

Access = Literal["none", "aloha", "tdma", "slotted_aloha", "csma"]
ACCESS: tuple[Access, ...] = ("none", "aloha", "tdma", "slotted_aloha", "csma")
SLOTTED: tuple[Access, ...] = ("tdma", "slotted_aloha")  # the schemes that transmit at slot starts
ALOHA_STREAM = 2**32  # spawn key (vehicle, ALOHA_STREAM): apart from every link's (src, dst < 2**32)
COLLISION, HALF_DUPLEX, INTERFERED = "collision", "half_duplex", "interfered"
OUTCOMES = {COLLISION: Outcome.COLLISION, HALF_DUPLEX: Outcome.HALF_DUPLEX, INTERFERED: Outcome.INTERFERED}


@dataclass(frozen=True, slots=True)
class MediumSpec:
    """The medium access scheme (module docstring); times in s."""

    access: Access = "none"
    slot_s: float = 0.0  # TDMA or slotted ALOHA slot length; 0: the shortest that holds a frame
    guard_s: float = 0.0  # guard time inside each slot (for the slot check)
    slots: tuple[int, ...] = ()  # TDMA: vehicle i's slot; empty: vehicle i in slot i
    p_slot: float = 0.0  # slotted ALOHA: chance to transmit in a slot; 0: one frame per comm period
    half_duplex: bool = True  # a receiver loses what arrives while it transmits
    collisions: bool = True  # overlapping receptions interfere (both lost, or by SINR: interference)
    interference: Interference = "collision"  # "collision": any overlap loses both; "sinr": capture
    interference_floor_db: float | None = None  # X, dB below the noise (with [channel.phy]); None: 10

    def __post_init__(self) -> None:
        if self.access not in ACCESS:
            raise ValueError(f"MediumSpec.access must be one of {list(ACCESS)}, got {self.access!r}")
        for name in ("slot_s", "guard_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"MediumSpec.{name} must be a finite number of seconds >= 0, got {v!r}")
        if any(s < 0 for s in self.slots) or len(set(self.slots)) != len(self.slots):
            raise ValueError(
                f"MediumSpec.slots: one distinct slot index >= 0 per vehicle, got {list(self.slots)}"
            )
        if self.slots and self.access in ("slotted_aloha", "csma"):
            raise ValueError(
                f"MediumSpec.slots: needs access = 'tdma' (only it assigns slots), got {self.access!r}"
            )
        if not 0.0 <= self.p_slot <= 1.0:
            raise ValueError(
                f"MediumSpec.p_slot: must lie in [0, 1] (0: one frame per comm period), got {self.p_slot!r}"
            )
        if self.interference not in INTERFERENCE:
            raise ValueError(
                f"MediumSpec.interference: must be one of {list(INTERFERENCE)}, got {self.interference!r}"
            )
        x = self.interference_floor_db
        if x is not None and not (math.isfinite(x) and 0.0 <= x <= 100.0):
            raise ValueError(f"MediumSpec.interference_floor_db: must lie in [0, 100] dB, got {x!r}")
        if self.p_slot > 0 and self.access != "slotted_aloha":
            raise ValueError(
                f"MediumSpec.p_slot: needs access = 'slotted_aloha' (it alone draws per slot), "
                f"got {self.access!r}"
            )

    @property
    def shared(self) -> bool:
        return self.access != "none"

    def slot_of(self, index: int, n: int) -> int:
        if not self.slots:
            return index
        if len(self.slots) != n:
            raise ValueError(f"MediumSpec.slots: must give one slot per vehicle ({n}), got {len(self.slots)}")
        return self.slots[index]

    def cycle_slots(self, n: int) -> int:
        return max(self.slots) + 1 if self.slots else n


def steps_of(seconds: float, rate: int, what: str) -> int:
    """``seconds`` as a whole number of control steps; ``ValueError`` naming ``what`` otherwise."""
    k = round(seconds * rate)
    if k < 1 or abs(k - seconds * rate) > 1e-9 * rate:
        raise ValueError(f"{what}: {seconds:g} s is not a whole number of steps at {rate} steps/s")
    return k


def opportunities(
    medium: MediumSpec, index: int, n: int, period_steps: int, rate: int, steps: int, seed: int, busy: int
) -> np.ndarray:
    """The steps 0 ≤ k < steps at which vehicle ``index`` of ``n`` may transmit, increasing (int64);
    under CSMA the steps it wants to, each sensed at the start of its window (``Medium.clear``).
    ``busy``: steps its modem is busy with a frame (ALOHA waits that long, then an exponential time
    of mean ``period_steps − busy``, so that it offers one frame per period and never two at once)."""
    if medium.access == "tdma":
        slot = steps_of(medium.slot_s, rate, "MediumSpec.slot_s")
        cycle = slot * medium.cycle_slots(n)
        return np.arange(slot * medium.slot_of(index, n), steps, cycle, dtype=np.int64)
    if medium.access == "slotted_aloha":
        slot = steps_of(medium.slot_s, rate, "MediumSpec.slot_s")
        p = slot_probability(medium.p_slot, slot, period_steps)
        return slotted_aloha(slot, p, steps, _stream(seed, index, SLOTTED_STREAM))
    if medium.access in ("aloha", "csma"):  # csma: the points it wants to send at (``Medium.clear``)
        key = ALOHA_STREAM if medium.access == "aloha" else CSMA_STREAM
        return _renewal_points(_stream(seed, index, key), period_steps, steps, busy)
    return np.arange(0, steps, period_steps, dtype=np.int64)


def _stream(seed: int, index: int, key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index, key)))


def _renewal_points(rng: np.random.Generator, period_steps: int, steps: int, busy: int) -> np.ndarray:
    """Pure ALOHA's points < ``steps``: gaps of ``busy`` steps plus an exponential idle time of mean
    ``period_steps − busy``, the first point the idle time alone (a random phase)."""
    out: list[np.ndarray] = []
    k, first = 0, True
    while True:
        idle = max(period_steps - busy, 1)
        gaps = np.rint(rng.exponential(idle, size=1024)).astype(np.int64) + max(busy, 1)
        if first:
            gaps[0] -= max(busy, 1)
        points = k + np.cumsum(gaps)
        out.append(points[points < steps])
        if points[-1] >= steps:
            return np.concatenate(out)
        k, first = int(points[-1]), False


def airtime_s(model: LinkModel, payload_bytes: int) -> float:
    """T_pre + T_ser: how long one frame of ``payload_bytes`` occupies the medium (s)."""
    return links_airtime_s(model, payload_bytes)


def airtime_steps(model: LinkModel, payload_bytes: int, rate: int) -> int:
    """The on-air time in whole control steps (rounded up, at least one)."""
    return max(1, math.ceil(airtime_s(model, payload_bytes) * rate - 1e-9))


def slot_needed_s(medium: MediumSpec, model: LinkModel, payload_bytes: int, extent_m: float) -> float:
    """T_fix + J + T_pre + T_ser + d_max/c + guard: the shortest TDMA slot that holds a frame (s)."""
    return (
        model.latency_s + model.jitter_s + airtime_s(model, payload_bytes) + extent_m / model.sound_speed_mps
        + medium.guard_s
    )  # fmt: skip


def tdma_slot_s(
    medium: MediumSpec, model: LinkModel, payload_bytes: int, extent_m: float, rate: int
) -> float:
    """The slot length in use: ``slot_s``, or with 0 the shortest that holds a frame, rounded up to
    whole control steps."""
    if medium.slot_s > 0:
        return medium.slot_s
    return math.ceil(slot_needed_s(medium, model, payload_bytes, extent_m) * rate - 1e-9) / rate


def check_tdma(medium: MediumSpec, model: LinkModel, payload_bytes: int, extent_m: float) -> None:
    """Refuse a TDMA slot that cannot hold a frame, its worst-case propagation over ``extent_m``
    and the guard (module docstring), with the numbers."""
    if medium.access not in SLOTTED or medium.slot_s == 0:  # 0: sized to hold one
        return
    need = slot_needed_s(medium, model, payload_bytes, extent_m)
    if medium.slot_s < need:
        air, flight = airtime_s(model, payload_bytes), extent_m / model.sound_speed_mps
        frame = model.header_bytes + payload_bytes
        raise ValueError(
            f"MediumSpec.slot_s: a {medium.slot_s:g} s slot cannot hold a frame: "
            f"latency {model.latency_s:g} s + jitter {model.jitter_s:g} s + airtime {air:.4g} s "
            f"({frame} B at {model.bitrate_bps:g} bit/s, preamble {model.preamble_s:g} s) + propagation "
            f"{flight:.4g} s over the formation's extent of {extent_m:.4g} m + guard {medium.guard_s:g} s "
            f"= {need:.4g} s; it must be at least that long (or 0, the shortest that holds one)"
        )


def check_receiver(medium: MediumSpec, receiver: PhyParams | None) -> None:
    """Refuse the SINR rule or an interference floor without a ``[channel.phy]`` receiver: both need
    the received powers it computes (docs/channels.md §13.1)."""
    if receiver is not None or not medium.shared:
        return
    if medium.interference == "sinr":
        raise ValueError(
            "ChannelSpec.medium: interference = 'sinr' needs a [channel.phy] receiver (the received powers "
            "come from its sonar equation); add one or use interference = 'collision'"
        )
    if medium.interference_floor_db is not None:
        raise ValueError(
            "ChannelSpec.medium: interference_floor_db sets the interference range from a [channel.phy] "
            "receiver's sonar equation; without one, leave it out"
        )


class Medium:
    """What one receiver's share of the medium holds: the on-air intervals [start, end) in steps of
    every transmission that reached it and of its own (module docstring). ``receiver``: the
    ``[channel.phy]`` receiver, which sets the interference range and the SINR rule's PER."""

    def __init__(
        self, spec: MediumSpec, longest: int, own_latency: int, receiver: PhyParams | None = None
    ) -> None:
        self.spec = spec
        self.longest, self.own_latency = longest, own_latency
        self.receiver = receiver
        self.reach_m = math.inf  # the interference range R_i (channel.interference), m
        if receiver is not None:
            floor = DEFAULT_FLOOR_DB if spec.interference_floor_db is None else spec.interference_floor_db
            self.reach_m = interference_range_m(receiver, floor)
        self.heard: list[Heard] = []
        self.own: list[tuple[int, int]] = []

    def hear(self, start: int, end: int, src: int, seq: int, signal: Signal | None = None) -> None:
        """A frame's sound reached this receiver's position, on air over [start, end); beyond the
        interference range it neither interferes nor is sensed (``Heard.reaches``)."""
        reaches = signal is None or signal.distance_m <= self.reach_m
        self.heard.append(Heard(start, end, src, seq, reaches, signal))

    def transmitted(self, step: int, airtime: int) -> None:
        """This vehicle sent a frame at ``step`` that is on air for ``airtime`` steps after its latency."""
        start = step + self.own_latency
        self.own.append((start, start + airtime))

    def fate(self, start: int, end: int, src: int, seq: int) -> str | None:
        """Why the reception [start, end) of (src, seq) is lost, or None if it is not: half-duplex,
        then an overlapping frame that reaches it (a collision, or by SINR interference)."""
        if self.spec.half_duplex and any(a < end and start < b for a, b in self.own):
            return HALF_DUPLEX
        if not self.spec.collisions:
            return None
        overlapping = (
            h for h in self.heard
            if h.reaches and h.start < end and start < h.end and (h.src, h.seq) != (src, seq)
        )  # fmt: skip
        if self.spec.interference == "collision":  # the first overlap settles it
            return None if next(overlapping, None) is None else COLLISION
        others = list(overlapping)
        if not others:
            return None
        me = next(h.signal for h in self.heard if (h.src, h.seq) == (src, seq))
        assert me is not None and self.receiver is not None  # sinr needs [channel.phy] (check_receiver)
        return INTERFERED if interfered(self.receiver, me, worst_inr(others, start, end)) else None

    def clear(self, steps: np.ndarray) -> np.ndarray:
        """Under CSMA the steps of ``steps`` at which no other vehicle's frame is arriving here
        (``channel.access.carrier_busy``); every other scheme sends at all of them (the same array)."""
        if self.spec.access != "csma":
            return steps
        return np.array([k for k in steps.tolist() if not carrier_busy(self.heard, k)], dtype=np.int64)

    def forget(self, before: int) -> None:
        """Drop the intervals that ended before step ``before`` (nothing still to decide overlaps them)."""
        self.heard = [h for h in self.heard if h.end > before]
        self.own = [o for o in self.own if o[1] > before]

    def snapshot(self) -> dict[str, Any]:
        heard = [[*h[:5], None if h.signal is None else list(h.signal)] for h in self.heard]
        return {"heard": heard, "own": [list(o) for o in self.own]}

    def restore(self, snap: dict[str, Any]) -> None:
        self.heard = [_heard(h) for h in snap["heard"]]
        self.own = [(int(a), int(b)) for a, b in snap["own"]]


def _heard(row: list[Any]) -> Heard:
    """A ``Heard`` from its snapshot row."""
    start, end, src, seq, reaches, sig = row
    signal = None if sig is None else Signal(float(sig[0]), float(sig[1]), float(sig[2]), int(sig[3]),
                                             float(sig[4]), float(sig[5]))  # fmt: skip
    return Heard(int(start), int(end), int(src), int(seq), bool(reaches), signal)
