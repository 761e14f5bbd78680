"""The receive-side channel layer: between a vehicle's subscriber and its controller's inbox.

docs/design.md §6. Every received payload is decoded (an invalid one is counted and dropped), given a
delivery step in simulated time by the channel model, and queued; ``advance(k)`` delivers what has
arrived by step k, the newest sequence number of each sender winning over late arrivals. The
follower's estimate of a neighbour's parameter is the last delivered value extrapolated with a
nominal rate (or held, or integrated along the nominal path), and its age of information is reported.

Time is counted in integer control steps (t_k = k / rate), so delivery decisions never depend on
floating-point rounding and are identical in every engine. The ``ideal`` model delivers every
message one step after sending; the ``acoustic`` one applies the link models of ``channel.links``
(delay, loss, range, outages, topology; docs/channels.md).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Literal, NamedTuple

import numpy as np

from channel import links
from channel.events import ChannelEvent, Outcome
from channel.interference import signal_of
from channel.medium import HALF_DUPLEX, OUTCOMES, Medium, MediumSpec, airtime_steps, check_receiver
from channel.phy import PhyParams
from channel.wire import PathParam, WireError, decode, decode_position, encode

MIN_PAYLOAD_BYTES = len(encode(PathParam(0, 0, 0.0, 0.0)))  # the smallest coordination message
MAX_PAYLOAD_BYTES = len(encode(PathParam(1023, 2**53 - 1, 0.0, 0.0)))  # the largest

Estimate = Literal["extrapolate", "hold", "path"]
Listen = Literal["all", "leader"]


_OVERRIDES = ("latency_s", "sound_speed_mps", "bitrate_bps", "range_m", "payload_bytes")


def on_air_bytes(model: links.LinkModel, encoded: int) -> int:
    """The coordination message's payload on air: the link's packed size, or its encoded size."""
    return model.payload_bytes or encoded


def modem_busy(spec: ChannelSpec, src: int, rate: int) -> Callable[[int], int]:
    """How many control steps the n-th frame of vehicle ``src`` keeps its modem busy
    (``channel.modem``): the airtime of its message on air (``on_air_bytes`` of its encoded size,
    which depends on src and seq only, seq = n) on the channel-wide link model, in whole steps; one
    step on the ideal channel. A vehicle has one modem, so per-link overrides do not change it."""
    if spec.model == "ideal":
        return lambda n: 1
    model = spec.link_model()
    sizes: dict[int, int] = {}

    def busy(n: int) -> int:
        size = on_air_bytes(model, len(encode(PathParam(src, n, 0.0, 0.0))))
        got = sizes.get(size)
        if got is None:
            got = sizes[size] = airtime_steps(model, size, rate)
        return got

    return busy


def _overridden(base: links.LinkModel, o: ChannelSpec | LinkOverride, owner: str) -> links.LinkModel:
    """``base`` with the non-None override fields of ``o`` (timing, range, and the loss shorthands).

    A loss shorthand replaces the state loss alone (docs/channels.md §10): on a preset whose loss
    is a ``RangeLoss`` (tiers or soft edge on top of a state loss) it becomes that range model's
    ``base``, so ``bursty_shallow_v1`` keeps its 2000 m tier under ``drop_prob``."""
    changes: dict[str, object] = {n: v for n in _OVERRIDES if (v := getattr(o, n, None)) is not None}
    ge = (o.p_good_to_bad, o.p_bad_to_good)
    if (ge[0] is None) != (ge[1] is None):
        raise ValueError(f"{owner}.p_good_to_bad and p_bad_to_good: give both or neither")
    given = [o.drop_prob is not None, ge[0] is not None, o.three_state is not None]
    if sum(given) > 1:
        raise ValueError(
            f"{owner}: drop_prob, p_good_to_bad/p_bad_to_good and three_state: choose one loss model"
        )
    state: links.StateLoss | None = None
    if o.three_state is not None:
        state = o.three_state
    elif o.drop_prob is not None:
        state = links.Bernoulli(o.drop_prob)
    elif ge[0] is not None and ge[1] is not None:
        state = links.GilbertElliott(ge[0], ge[1], loss_in_good=0.0, loss_in_bad=1.0)
    if state is not None:  # the state loss only: a range part (tiers, soft edge) stays
        changes["loss"] = replace(base.loss, base=state) if isinstance(base.loss, links.RangeLoss) else state
    return replace(base, **changes)  # type: ignore[arg-type]


def _state_loss(loss: links.LossModel) -> links.StateLoss:
    """The part of a loss model that does not depend on range (a range or sonar model's base)."""
    return loss.base if isinstance(loss, links.RangeLoss | links.Sonar) else loss


@dataclass(frozen=True, slots=True)
class LinkOverride:
    """Values for one directed link src → dst on top of the channel-wide ones (``[[channel.per_link]]``)."""

    src: int
    dst: int
    latency_s: float | None = None
    sound_speed_mps: float | None = None
    bitrate_bps: float | None = None
    range_m: float | None = None
    drop_prob: float | None = None
    p_good_to_bad: float | None = None
    p_bad_to_good: float | None = None
    three_state: links.ThreeState | None = None
    outages: tuple[tuple[float, float], ...] = ()  # [t1, t2) in s, in addition to the channel-wide ones

    def __post_init__(self) -> None:
        if self.src < 0 or self.dst < 0 or self.src == self.dst:
            raise ValueError(f"src: a link joins two different vehicles, got {self.src} -> {self.dst}")
        for t1, t2 in self.outages:
            links.Outage(t1, t2)


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """Channel parameters (docs/design.md §6, docs/channels.md §10).

    ``ideal``: every message delivered one step after sending (the paper's exchange, at 10 Hz).
    ``acoustic``: the link model ``preset`` of ``channel.links.PRESETS`` with the overrides given
    (``None`` keeps the preset's value): delay from latency, serialization and the send-time
    distance over the sound speed, loss, range, outages of every link, and the directed
    ``topology`` (an empty one means every vehicle hears every other).
    """

    model: Literal["ideal", "acoustic"] = "ideal"
    comm_period: float = 0.1  # s, every vehicle's send period
    estimate: Estimate = "extrapolate"  # ŝ_j = s_j + ṡ_j,nom (t − t_sent), hold s_j, or integrate ṡ_j,nom(s)
    preset: str = "short_range_fast_v1"  # acoustic only
    latency_s: float | None = None
    sound_speed_mps: float | None = None
    bitrate_bps: float | None = None
    range_m: float | None = None
    payload_bytes: int | None = None  # the message's size on air, B (0: its encoded size); None: the preset's
    drop_prob: float | None = None  # replaces the preset's loss model by Bernoulli(drop_prob)
    p_good_to_bad: float | None = None  # with p_bad_to_good: a Gilbert–Elliott loss instead (lossless
    p_bad_to_good: float | None = None  # good state, every packet lost in bad: mean burst 1/p_bad_to_good)
    three_state: links.ThreeState | None = None  # a good/medium/bad chain instead (docs/channels.md §7.3)
    outages: tuple[tuple[float, float], ...] = ()  # [t1, t2) in s: every link down for messages sent then
    topology: tuple[tuple[int, int], ...] = ()  # directed (src, dst) links that exist; empty: all
    per_link: tuple[LinkOverride, ...] = ()  # per-link overrides of any of the values above
    medium: MediumSpec = MediumSpec()  # a shared medium and its access scheme (channel.medium); none: off
    listen: Listen = "all"  # whose messages a vehicle receives: every other's, or the leader's only
    phy: PhyParams | None = None  # the sonar-equation receiver instead of the range model (§8.1)

    def __post_init__(self) -> None:
        if self.model not in ("ideal", "acoustic"):
            raise ValueError(f"ChannelSpec.model must be 'ideal' or 'acoustic', got {self.model!r}")
        if not self.comm_period > 0:
            raise ValueError(f"ChannelSpec.comm_period must be > 0 s, got {self.comm_period}")
        if self.estimate not in ("extrapolate", "hold", "path"):
            raise ValueError(
                f"ChannelSpec.estimate must be 'extrapolate', 'hold' or 'path', got {self.estimate!r}"
            )
        if self.listen not in ("all", "leader"):
            raise ValueError(f"ChannelSpec.listen must be 'all' or 'leader', got {self.listen!r}")
        if self.preset not in links.PRESETS:
            raise ValueError(
                f"ChannelSpec.preset must be one of {sorted(links.PRESETS)}, got {self.preset!r}"
            )
        if self.phy is not None and self.model != "acoustic":
            raise ValueError("ChannelSpec.phy: the sonar-equation receiver needs model = 'acoustic'")
        for t1, t2 in self.outages:
            links.Outage(t1, t2)  # validates
        for src, dst in self.topology:
            if src < 0 or dst < 0 or src == dst:
                raise ValueError(
                    f"ChannelSpec.topology: links are (src, dst) of two vehicles, got {(src, dst)}"
                )
        pairs = [(o.src, o.dst) for o in self.per_link]
        if len(set(pairs)) != len(pairs):
            raise ValueError(f"ChannelSpec.per_link: one entry per directed link, got {pairs}")
        unheard = [(a, b) for a, b in pairs if self.listen == "leader" and a != 0]
        if unheard:
            raise ValueError(
                f"ChannelSpec.per_link: with listen = 'leader' only the links from the leader "
                f"(vehicle 0) are modelled, so the entries for {unheard} would change nothing"
            )
        if self.model == "acoustic":
            candidates: list[tuple[int | None, int | None]] = [(None, None), *pairs]
            for a, b in candidates:
                m = self.link_model(a, b)  # validates the overrides
                if m.header_bytes + on_air_bytes(m, MAX_PAYLOAD_BYTES) > m.max_frame_bytes:
                    raise ValueError(
                        f"ChannelSpec.preset {self.preset!r} carries frames of at most "
                        f"{m.max_frame_bytes:g} B ({m.header_bytes} B header); "
                        f"a coordination message needs up to {on_air_bytes(m, MAX_PAYLOAD_BYTES)} B"
                    )
        if self.medium.shared:
            if self.listen == "leader" and (self.medium.access != "tdma" or self.medium.slots):
                raise ValueError(
                    "ChannelSpec.listen: on a shared medium with listen = 'leader' only the leader "
                    "transmits, in the one slot of a TDMA cycle, so channel.medium.access must be "
                    f"'tdma' without slots, got {self.medium.access!r} with slots {list(self.medium.slots)}"
                )
            if self.model != "acoustic":
                raise ValueError("ChannelSpec.medium: a shared medium needs model = 'acoustic'")
            check_receiver(self.medium, self.phy)
            timing = ("latency_s", "bitrate_bps")
            if any(getattr(o, n) is not None for o in self.per_link for n in timing):
                raise ValueError(
                    "ChannelSpec.per_link: with a shared medium every vehicle has the same modem; "
                    "latency_s and bitrate_bps are channel-wide"
                )

    def period_steps(self, rate: int) -> int:
        """The send period in control steps; it must be a whole number of steps."""
        n = round(self.comm_period * rate)
        if n < 1 or abs(n - self.comm_period * rate) > 1e-9 * rate:
            raise ValueError(
                f"comm_period {self.comm_period} s is not a whole number of steps at {rate} steps/s"
            )
        return n

    def link_model(self, src: int | None = None, dst: int | None = None) -> links.LinkModel:
        """The preset with the channel-wide overrides and, for a given link, its own on top; with
        ``phy``, its loss becomes a ``links.Sonar`` on the loss's state part (docs/channels.md §8.1)."""
        m = _overridden(links.PRESETS[self.preset], self, "ChannelSpec")
        for o in self.per_link:
            if (o.src, o.dst) == (src, dst):
                m = _overridden(m, o, f"ChannelSpec.per_link[{o.src}->{o.dst}]")
        if self.phy is None:
            return m
        if m.bitrate_bps == math.inf:
            raise ValueError(
                f"ChannelSpec.phy: the receiver needs a finite bitrate_bps (Eb/N0 = SNR*B/R); "
                f"preset {self.preset!r} has none, so set channel.bitrate_bps"
            )
        return replace(m, loss=links.Sonar(self.phy, _state_loss(m.loss)))

    def outages_for(self, src: int, dst: int) -> tuple[links.Outage, ...]:
        extra = [p for o in self.per_link if (o.src, o.dst) == (src, dst) for p in o.outages]
        return tuple(links.Outage(a, b) for a, b in (*self.outages, *extra))

    def min_delay_steps(self, rate: int) -> int:
        """A lower bound of every message's delay in steps, at least 1."""
        if self.model == "ideal":
            return 1
        models = [self.link_model(), *(self.link_model(o.src, o.dst) for o in self.per_link)]
        d = min(links.min_delay_s(m, on_air_bytes(m, MIN_PAYLOAD_BYTES)) for m in models)
        return max(1, math.floor(d * rate + 1e-9))

    def lookahead_steps(self, rate: int) -> int:
        """The lockstep lookahead (docs/design.md §5): the smallest delay, or one step with a shared
        medium (a reception's fate then depends on transmissions up to its arrival, ``channel.medium``)."""
        return 1 if self.medium.shared else self.min_delay_steps(rate)

    def heard(self, dst: int) -> tuple[int, ...] | None:
        """The senders whose coordination messages vehicle ``dst`` receives at all: None for every
        other vehicle, or with ``listen = "leader"`` only the leader (vehicle 0), the one parameter
        the followers' speed law uses (docs/math.md §7.2), so that the leader receives nothing.
        The links left out are not modelled: no decision, no event, no random draw (each link
        has its own stream, so the links kept are realised exactly as with ``"all"``)."""
        if self.listen == "leader":
            return () if dst == 0 else (0,)
        return None

    def hears(self, src: int, dst: int) -> bool:
        return not self.topology or (src, dst) in self.topology


@dataclass
class ChannelStats:
    received: int = 0
    received_from: dict[int, int] = field(default_factory=dict)  # per sender, valid messages received
    delivered: int = 0
    superseded: int = 0  # arrived after a newer message of the same sender
    dropped: int = 0  # by the channel model (range, loss, outage, topology)
    invalid: int = 0  # did not decode
    wrong_sender: int = 0  # decoded, but names another sender than the key it came on
    last_error: str = ""
    collided: int = 0  # lost on a shared medium to another reception overlapping it (collision, interference)
    half_duplex: int = 0  # lost on a shared medium while this vehicle transmitted


DROP_CODES = {"range": Outcome.RANGE, "loss": Outcome.LOSS, "outage": Outcome.OUTAGE}  # by links' reason


class _Known(NamedTuple):
    seq: int  # −1 for the prior
    t: float  # time of sending, s
    s: float


class _Pending(NamedTuple):
    """A message the channel will deliver, ordered by (step, src, seq) on the heap (``order``, a
    running count, breaks ties so the message itself is never compared)."""

    step: int
    src: int
    seq: int
    order: int
    msg: PathParam
    delay: float
    start: int = 0  # the first step of its reception on a shared medium (its end is ``step``)


_GOOD = links.LinkState()


class _Raw(NamedTuple):
    sent_step: int
    src: int
    seq: int
    msg: PathParam
    size: int  # payload bytes
    position: tuple[float, float, float] | None  # the sender's true position at sending, m (attachment)


class Inbox:
    """One receiver's channel layer and inbox (owned by its vehicle).

    A received message is first held raw; ``decide(k0, position)`` takes the channel decision for
    every held message sent before step k0, in (send step, src, seq) order, with one random stream
    per directed link (``links.link_rng(seed, src, dst)``, a fixed number of draws per message).
    Engines call it at the start of every lockstep window, so a decision never depends on when
    the transport delivered the bytes. The distance is the sender's position at sending against
    this vehicle's position at k0: the window is shorter than the smallest delay, so this is the
    receiver's position within one window of the sending (≤ 0.3 m at 2.5 m/s and 0.1 s windows).
    """

    def __init__(
        self, dst: int, rate: int, spec: ChannelSpec, prior: dict[int, float] | None = None, seed: int = 0
    ) -> None:
        """``prior`` = {src: s_src(0)}: what every vehicle knows before any message (the initial s)."""
        self.dst = dst
        self.rate = rate
        self.spec = spec
        self.seed = seed
        self.latest: dict[int, _Known] = {src: _Known(-1, 0.0, s0) for src, s0 in (prior or {}).items()}
        self.stats = ChannelStats()
        self._raw: list[_Raw] = []
        self._pending: list[_Pending] = []
        self._order = 0
        self._events: list[ChannelEvent] = []
        self._acoustic = spec.model == "acoustic"
        self._models: dict[int, tuple[links.LinkModel, tuple[links.Outage, ...]]] = {}
        self._rngs: dict[int, object] = {}
        self._states: dict[int, links.LinkState] = {}
        self.medium: Medium | None = None
        if spec.medium.shared:
            wide = spec.link_model()
            air = airtime_steps(wide, on_air_bytes(wide, MAX_PAYLOAD_BYTES), rate)
            self.medium = Medium(spec.medium, air, math.ceil(wide.latency_s * rate - 1e-9), spec.phy)
            self._longest = air  # no reception lasts longer: what ended before k0 - it is settled

    def on_payload(self, payload: bytes, attachment: bytes | None = None, src: int | None = None) -> None:
        """A payload arrived from the transport: decode it (an invalid one is counted and dropped)
        and hold it for the next decision. ``attachment``: the sender's position (wire format);
        ``src``: the sender its key names, if known; a message claiming another is dropped."""
        try:
            m = decode(payload)
            pos = decode_position(attachment) if attachment is not None else None
            if pos is None and self._acoustic:
                raise WireError("no sender position attached; the acoustic model needs it")
        except WireError as exc:
            self.stats.invalid += 1
            self.stats.last_error = str(exc)
            return
        if src is not None and m.src != src:
            self.stats.wrong_sender += 1
            self.stats.last_error = f"message from {m.src} on the key of vehicle {src}"
            return
        if m.src == self.dst:
            return
        self.stats.received += 1
        self.stats.received_from[m.src] = self.stats.received_from.get(m.src, 0) + 1
        self._raw.append(_Raw(round(m.t * self.rate), m.src, m.seq, m, len(payload), pos))

    def decide(
        self, k0: int, position: tuple[float, float, float], frontier: tuple[int, ...] | None = None
    ) -> None:
        """Take the channel decision for every held message sent before step k0 (see the class doc).

        ``frontier`` (distributed engine: the grant's) limits it to the first ``frontier[j]``
        messages of each sender j: the same set for a live sender, and for a sender lost mid-window
        the messages it acked, so what it published after its last ack is never decided.
        """

        def due(r: _Raw) -> bool:
            return r.sent_step < k0 and (
                frontier is None or (r.src < len(frontier) and r.seq < frontier[r.src])
            )

        ready = sorted((r for r in self._raw if due(r)), key=lambda r: (r.sent_step, r.src, r.seq))
        if not ready:
            return
        self._raw = [r for r in self._raw if not due(r)]
        step = 1.0 / self.rate
        for r in ready:
            if not self._acoustic:  # ideal: one step, no draws
                heapq.heappush(
                    self._pending, _Pending(r.sent_step + 1, r.src, r.seq, self._order, r.msg, step)
                )
                self._order += 1
                continue
            rng = self._rngs.get(r.src)
            if rng is None:
                rng = self._rngs[r.src] = links.link_rng(self.seed, r.src, self.dst)
            model, outages = self._link(r.src)
            u = links.draws(rng, links.draws_per_message(model))  # type: ignore[arg-type]
            assert r.position is not None  # on_payload refuses acoustic messages without one
            dist = math.dist(r.position, position)
            size = on_air_bytes(model, r.size)
            d, st = links.decide(model, self._states.get(r.src, _GOOD), u, r.msg.t, dist, size, outages)
            self._states[r.src] = st
            arrive = max(r.sent_step + 1, math.ceil(d.t_arrive_s * self.rate - 1e-9))
            start = arrive - airtime_steps(model, size, self.rate)
            if self.medium is not None and d.reason in ("delivered", "loss"):  # its sound reaches us
                self.medium.hear(start, arrive, r.src, r.seq, signal_of(model, u, dist, size, d))
            heard = self.spec.hears(r.src, self.dst)  # checked after the draws: streams stay aligned
            if not heard or not d.delivered:
                self.stats.dropped += 1
                code = DROP_CODES[d.reason] if heard else Outcome.TOPOLOGY
                self._events.append(ChannelEvent(r.src, r.seq, r.msg.t, k0, code, d.delay_s))
            else:
                heapq.heappush(
                    self._pending, _Pending(arrive, r.src, r.seq, self._order, r.msg, d.delay_s, start)
                )
                self._order += 1
        if self.medium is not None:
            self.medium.forget(k0 - self._longest)

    def _link(self, src: int) -> tuple[links.LinkModel, tuple[links.Outage, ...]]:
        got = self._models.get(src)
        if got is None:
            got = self._models[src] = (
                self.spec.link_model(src, self.dst),
                self.spec.outages_for(src, self.dst),
            )
        return got

    def advance(self, k: int) -> None:
        """Deliver every message whose delivery step is ≤ k (in (step, src, seq) order)."""
        pend = self._pending
        while pend and pend[0].step <= k:
            p = heapq.heappop(pend)
            lost = None if self.medium is None else self.medium.fate(p.start, p.step, p.src, p.seq)
            if lost is not None:
                self.stats.dropped += 1
                if lost == HALF_DUPLEX:
                    self.stats.half_duplex += 1
                else:
                    self.stats.collided += 1
                self._events.append(ChannelEvent(p.src, p.seq, p.msg.t, k, OUTCOMES[lost], p.delay))
                continue
            old = self.latest.get(p.src)
            if old is not None and old.seq >= p.seq:
                self.stats.superseded += 1
                self._events.append(ChannelEvent(p.src, p.seq, p.msg.t, k, Outcome.SUPERSEDED, p.delay))
                continue
            self.latest[p.src] = _Known(p.seq, p.msg.t, p.msg.s)
            self.stats.delivered += 1
            self._events.append(ChannelEvent(p.src, p.seq, p.msg.t, k, Outcome.DELIVERED, p.delay))

    def deliver(self, k0: int, k1: int) -> list[tuple[int, int, float, float]]:
        """``advance`` at every step k0 ≤ k < k1 where something arrives; returns, in order, the
        (step, src, t_sent, s) of each sender's message held after that step when it changed.

        A window's arrivals are all known at its start (nothing sent inside it arrives inside it),
        so an engine can deliver them up front and give the vehicle the steps they take effect at.
        """
        out: list[tuple[int, int, float, float]] = []
        pend = self._pending
        while pend and pend[0].step < k1:
            k = max(pend[0].step, k0)
            before = dict(self.latest)
            self.advance(k)
            for src, m in self.latest.items():
                if before.get(src) is not m:
                    out.append((k, src, m.t, m.s))
        return out

    def snapshot(self, frontier: tuple[int, ...]) -> dict[str, Any]:
        """The inbox's whole state as plain data (for a checkpoint), as of the grant whose
        ``frontier`` it is about to serve: the messages held raw are those of the frontier only (what
        arrived early, sent inside the granted window or later, is sent again by a resumed run), and
        the receive counts are the frontier's. Every random stream and link state is included.
        The channel decisions of the last window must have been drained."""
        if self._events:
            raise RuntimeError("snapshot with undrained channel events")
        raw = [r for r in self._raw if r.src < len(frontier) and r.seq < frontier[r.src]]
        got = {j: n for j, n in enumerate(frontier) if j != self.dst and n}
        st = self.stats
        return {
            "latest": [[src, k.seq, k.t, k.s] for src, k in self.latest.items()],
            "stats": [sum(got.values()), [[j, n] for j, n in got.items()], st.delivered, st.superseded,
                      st.dropped, st.invalid, st.wrong_sender, st.last_error, st.collided, st.half_duplex],
            "raw": [[r.sent_step, r.src, r.seq, r.msg.t, r.msg.s, r.size,
                     None if r.position is None else list(r.position)] for r in raw],
            "pending": [[p.step, p.src, p.seq, p.order, p.msg.t, p.msg.s, p.delay, p.start]
                        for p in self._pending],
            "order": self._order,
            "rngs": [[src, *links.rng_state(rng)] for src, rng in self._rngs.items()],  # type: ignore[arg-type]
            "links": [[src, s.markov] for src, s in self._states.items()],
            "medium": None if self.medium is None else self.medium.snapshot(),
        }  # fmt: skip

    def restore(self, snap: dict[str, Any]) -> None:
        """Take the state of ``snapshot`` (of an inbox of the same receiver, channel and seed)."""
        self.latest = {int(src): _Known(int(seq), float(t), float(s)) for src, seq, t, s in snap["latest"]}
        received, got, delivered, superseded, dropped, invalid, wrong, last_error, coll, hd = snap["stats"]
        self.stats = ChannelStats(
            int(received), {int(j): int(n) for j, n in got}, int(delivered), int(superseded),
            int(dropped), int(invalid), int(wrong), str(last_error), int(coll), int(hd),
        )  # fmt: skip
        self._raw = [
            _Raw(int(k), int(src), int(seq), PathParam(int(src), int(seq), float(t), float(s)), int(size),
                 None if pos is None else (float(pos[0]), float(pos[1]), float(pos[2])))
            for k, src, seq, t, s, size, pos in snap["raw"]
        ]  # fmt: skip
        self._pending = [
            _Pending(int(k), int(src), int(seq), int(order),
                     PathParam(int(src), int(seq), float(t), float(s)), float(delay), int(start))
            for k, src, seq, order, t, s, delay, start in snap["pending"]
        ]  # fmt: skip
        heapq.heapify(self._pending)  # already a heap; cheap, and it makes sure
        self._order = int(snap["order"])
        self._rngs = {}
        for src, *state in snap["rngs"]:
            rng = links.link_rng(self.seed, int(src), self.dst)
            links.set_rng_state(rng, state)
            self._rngs[int(src)] = rng
        self._states = {int(src): links.LinkState(m) for src, m in snap["links"]}  # checked by LinkState
        if self.medium is not None:
            self.medium.restore(snap["medium"])
        self._events = []

    def transmitted(self, m: PathParam) -> None:
        """This vehicle sent ``m`` (at its time t): on a shared medium it cannot hear meanwhile."""
        if self.medium is not None:
            model = self.spec.link_model()
            air = airtime_steps(model, on_air_bytes(model, len(encode(m))), self.rate)
            self.medium.transmitted(round(m.t * self.rate), air)

    def clear_to_send(self, steps: np.ndarray) -> np.ndarray:
        """The transmit opportunities of ``steps`` this vehicle takes: under CSMA those at which it
        senses no other frame arriving (``Medium.clear``, from what ``decide`` heard); else all."""
        return steps if self.medium is None else self.medium.clear(steps)

    def drain_events(self) -> list[ChannelEvent]:
        """The channel decisions taken since the last call, in the order they were taken."""
        out, self._events = self._events, []
        return out
