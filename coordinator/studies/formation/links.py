"""Channel metrics of a formation run from the receivers' channel events (docs/outputs.md §2, §4).

One definition of every count, over a window of sending times ``since_s`` ≤ t_sent < ``until_s``
([0, end) for metrics.json, the sweep's analysis window [``settle_s``, ``until_s``) for its
results.csv; edges snapped by ``T_EPS``, ``until_s`` = inf: to the run's end):

* **delivered**: handed to the receiver's controller (``Outcome.DELIVERED``).
* **superseded**: arrived after a newer message of the same sender (``Outcome.SUPERSEDED``); it
  was delivered late, so it is not dropped.
* **dropped**: lost by the channel model or the medium (``Outcome`` in ``DROPPED``: range, loss,
  outage, topology, collision, half-duplex, interfered) *and* it would have arrived within the run.
* **in flight at the end**: dropped, but it would have arrived after the last step. A drop is
  decided when the message is sent, a delivery only on arrival, so such a message is counted
  neither delivered nor dropped: a long delay does not bias the delivery ratio.

``sent`` is every message the receiver's channel layer decided: delivered + superseded + dropped +
in flight at the end. Pure functions on ``channel.events.EVENT_DTYPE`` arrays; delays in s.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from channel.emulation import on_air_bytes
from channel.events import DROPPED, MEDIUM_LOSSES, Outcome
from channel.links import LinkModel
from channel.medium import airtime_s
from channel.wire import PathParam, encode
from coordinator.studies.statistics import in_window

#: Events per receiver, ``{vehicle name: EVENT_DTYPE array}``, vehicles in scenario order.
Events = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class RunSteps:
    """The run's control rate (steps per s) and number of steps: when a message would arrive."""

    rate: int
    steps: int

    def arrives_in_run(self, ev: np.ndarray) -> np.ndarray:
        """Mask of the events whose message would have arrived by the run's last step."""
        arrive = np.ceil((ev["t_sent"] + ev["delay"]) * self.rate - 1e-9)
        return np.asarray(arrive <= self.steps - 1)


@dataclass(frozen=True)
class Tally:
    """The channel counts of a set of messages (module docstring); ``delays`` of the delivered, s."""

    sent: int
    delivered: int
    superseded: int
    dropped: Mapping[Outcome, int]
    in_flight_at_end: int
    delays: np.ndarray

    @classmethod
    def of(cls, rows: np.ndarray, run: RunSteps) -> Tally:
        """The tally of the event rows ``rows`` (already restricted to the window and the senders)."""
        codes = rows["outcome"]
        lost = np.isin(codes, DROPPED)
        in_run = run.arrives_in_run(rows)
        return cls(
            sent=int(len(rows)),
            delivered=int(np.count_nonzero(codes == Outcome.DELIVERED)),
            superseded=int(np.count_nonzero(codes == Outcome.SUPERSEDED)),
            dropped={o: int(np.count_nonzero((codes == o) & in_run)) for o in DROPPED},
            in_flight_at_end=int(np.count_nonzero(lost & ~in_run)),
            delays=rows[codes == Outcome.DELIVERED]["delay"],
        )

    @property
    def dropped_total(self) -> int:
        """Messages dropped by the channel model or the medium (every reason)."""
        return sum(self.dropped.values())

    @property
    def lost_on_medium(self) -> int:
        """Messages lost to a collision, half-duplex or interference (a shared medium only)."""
        return sum(self.dropped[o] for o in MEDIUM_LOSSES)

    @property
    def delivery(self) -> float:
        """delivered / (delivered + dropped); NaN if neither."""
        return ratio(self.delivered, self.dropped_total)


def ratio(a: int, b: int) -> float:
    """a / (a + b); NaN if both are 0."""
    return a / (a + b) if a + b else math.nan


def window_rows(ev: np.ndarray, since_s: float, until_s: float = math.inf) -> np.ndarray:
    """The events of messages sent at ``since_s`` ≤ t < ``until_s``, s (``in_window``)."""
    return ev[in_window(ev["t_sent"], since_s, until_s)]


def receiver_tallies(
    events: Events, names: Sequence[str], run: RunSteps, since_s: float = 0.0, until_s: float = math.inf
) -> dict[str, Tally]:
    """Per receiver, the tally of every other vehicle's messages sent in [``since_s``, ``until_s``)."""
    out = {}
    for i, n in enumerate(names):
        rows = window_rows(events[n], since_s, until_s)
        out[n] = Tally.of(rows[rows["src"] != i], run)
    return out


def link_tallies(
    events: Events, names: Sequence[str], run: RunSteps, since_s: float = 0.0
) -> dict[tuple[str, str], Tally]:
    """Per directed link (sender, receiver) that carried a message, its tally over t ≥ ``since_s``;
    receivers in scenario order, then senders."""
    out: dict[tuple[str, str], Tally] = {}
    for dst, dname in enumerate(names):
        ev = window_rows(events[dname], since_s)
        for src, sname in enumerate(names):
            rows = ev[ev["src"] == src]
            if src != dst and len(rows):
                out[(sname, dname)] = Tally.of(rows, run)
    return out


def _mean_p95(x: np.ndarray) -> tuple[float | None, float | None]:
    """Mean and 95th percentile, None for an empty array."""
    return (float(x.mean()), float(np.percentile(x, 95))) if len(x) else (None, None)


def link_metrics(
    events: Events,
    aoi: Mapping[str, np.ndarray],
    names: Sequence[str],
    run: RunSteps,
    shared: bool = False,
    since_s: float = 0.0,
    pairs: Collection[tuple[str, str]] | None = None,
) -> dict[str, dict[str, Any]]:
    """metrics.json ``links``: per directed link ``"src->dst"`` that carried a message, in both
    directions of each of the analysed ``pairs`` (so that the entry grows with N, not N²; None:
    every link), the counts of the module docstring (``dropped`` by reason; collisions and
    half-duplex and interference only on a ``shared`` medium), the mean and 95th percentile of the delivered
    messages' delay (s) and, on links from the leader, those of the follower's age of information
    ``aoi[dst]`` (s, samples at t ≥ ``since_s``: pass them so)."""
    reasons = [o for o in DROPPED if shared or o not in MEDIUM_LOSSES]
    keep = None if pairs is None else {frozenset(p) for p in pairs}
    out: dict[str, dict[str, Any]] = {}
    for (sname, dname), tally in link_tallies(events, names, run, since_s).items():
        if keep is not None and frozenset((sname, dname)) not in keep:
            continue
        mean, p95 = _mean_p95(tally.delays)
        m: dict[str, Any] = {
            "sent": tally.sent,
            "delivered": tally.delivered,
            "superseded": tally.superseded,
            "dropped": {o.label: tally.dropped[o] for o in reasons},
            "in_flight_at_end": tally.in_flight_at_end,
            "delay_mean_s": mean,
            "delay_p95_s": p95,
        }
        a = aoi[dname]
        if sname == names[0] and len(a):
            m["aoi_mean_s"], m["aoi_p95_s"] = float(a.mean()), float(np.percentile(a, 95))
        out[f"{sname}->{dname}"] = m
    return out


@dataclass(frozen=True)
class SenderStats:
    """A vehicle's own transmissions: the sending times of its messages the others' channel layers
    decided (unique, s; those in flight at the end are not), and how long its due messages waited
    for their transmit opportunity (s)."""

    send_times: np.ndarray
    waits: np.ndarray

    @property
    def gaps(self) -> np.ndarray:
        """Inter-event times, s."""
        return np.diff(self.send_times)


def sender_stats(
    events: Events, names: Sequence[str], since_s: float = 0.0, until_s: float = math.inf
) -> dict[str, SenderStats]:
    """Per vehicle, its ``SenderStats`` over messages sent (or due) in [``since_s``, ``until_s``)."""
    out = {}
    for src, name in enumerate(names):
        seen = [window_rows(ev, since_s, until_s) for dst, ev in events.items() if dst != name and len(ev)]
        t = np.unique(np.concatenate([r[r["src"] == src]["t_sent"] for r in seen])) if seen else np.zeros(0)
        own = window_rows(events[name], since_s, until_s)
        waits = own[(own["src"] == src) & (own["outcome"] == Outcome.WAITED)]["delay"]
        out[name] = SenderStats(t, waits)
    return out


def transmission_metrics(
    events: Events, sent: Mapping[str, int], names: Sequence[str], duration_s: float
) -> dict[str, Any]:
    """metrics.json ``transmissions``: per vehicle the messages it sent (``sent``, else those seen)
    and per second of the run, the inter-event times (mean, min, p95, s) and the waits of its due
    messages for their transmit opportunity (count, mean, max, s; ``vehicle.trigger``,
    ``channel.medium``)."""
    out: dict[str, Any] = {}
    counts = sent_counts(events, sent, names)
    for name, st in sender_stats(events, names).items():
        gaps, waited = st.gaps, st.waits
        n = counts[name]
        out[name] = {
            "sent": int(n), "per_s": float(n / duration_s),
            "inter_event_mean_s": float(gaps.mean()) if len(gaps) else None,
            "inter_event_min_s": float(gaps.min()) if len(gaps) else None,
            "inter_event_p95_s": float(np.percentile(gaps, 95)) if len(gaps) else None,
            "waited": int(len(waited)), "waited_mean_s": float(waited.mean()) if len(waited) else None,
            "waited_max_s": float(waited.max()) if len(waited) else None,
        }  # fmt: skip
    return out


def sent_seqs(
    events: Events,
    sent: Mapping[str, int],
    names: Sequence[str],
    since_s: float = 0.0,
    until_s: float = math.inf,
) -> dict[str, np.ndarray]:
    """Per vehicle, the sequence numbers of its messages sent in [``since_s``, ``until_s``),
    increasing: those another vehicle's channel layer decided, and, for a window to the run's end
    (``until_s`` = inf), the rest of the run's count ``sent`` (seq 0 … sent − 1): messages that no
    channel layer decided, still under way at the end or heard by nobody."""
    out = {}
    for src, name in enumerate(names):
        rows = [ev[ev["src"] == src] for dst, ev in events.items() if dst != name and len(ev)]
        every = np.concatenate(rows) if rows else np.zeros(0, events[name].dtype)
        seqs = np.unique(window_rows(every, since_s, until_s)["seq"])
        if until_s == math.inf and name in sent:
            seqs = np.union1d(seqs, np.setdiff1d(np.arange(sent[name]), every["seq"]))
        out[name] = seqs.astype(np.int64)
    return out  # fmt: skip


def sent_counts(events: Events, sent: Mapping[str, int], names: Sequence[str]) -> dict[str, int]:
    """Per vehicle, the messages it sent over the run (``sent_seqs``)."""
    return {n: len(x) for n, x in sent_seqs(events, sent, names).items()}


def message_airtimes_s(model: LinkModel, src: int, seqs: int | Sequence[int] | np.ndarray) -> np.ndarray:
    """On-air time of each message ``seqs`` of sender ``src`` (a count n: seq 0 … n − 1), s: T_pre +
    T_ser of its frame (``channel.medium.airtime_s`` of ``on_air_bytes`` of its encoded size, which
    depends on src and seq only); 0 on a link of unlimited bitrate and no preamble (ideal)."""
    ks = range(seqs) if isinstance(seqs, int) else [int(k) for k in seqs]
    return np.array(
        [airtime_s(model, on_air_bytes(model, len(encode(PathParam(src, k, 0.0, 0.0))))) for k in ks]
    )


@dataclass(frozen=True)
class Traffic:
    """A vehicle's transmissions over a window of ``duration_s`` (the run, or a sweep's analysis
    window): messages ``sent`` and their total on-air time ``airtime_s``, s."""

    sent: int
    airtime_s: float
    duration_s: float

    @property
    def msgs_per_s(self) -> float:
        """Messages per second of the window, 1/s."""
        return self.sent / self.duration_s

    @property
    def airtime_per_s(self) -> float:
        """On-air time per second of the window (the fraction of time it transmits), s/s."""
        return self.airtime_s / self.duration_s

    def as_dict(self) -> dict[str, float]:
        """metrics.json ``traffic.<vehicle>``: ``{"sent", "msgs_per_s", "airtime_s", "airtime_per_s"}``."""
        return {
            "sent": self.sent,
            "msgs_per_s": self.msgs_per_s,
            "airtime_s": self.airtime_s,
            "airtime_per_s": self.airtime_per_s,
        }


def traffic(seqs: Mapping[str, np.ndarray], model: LinkModel, duration_s: float) -> dict[str, Traffic]:
    """Per vehicle (``seqs`` in scenario order: its sender index), the ``Traffic`` of its messages
    ``seqs`` (``sent_seqs``) on the channel-wide link ``model`` (the one a shared medium times frames
    by) over a window of ``duration_s``, s."""
    return {
        n: Traffic(len(x), float(message_airtimes_s(model, i, x).sum()), duration_s)
        for i, (n, x) in enumerate(seqs.items())
    }


def modem_metrics(
    events: Events, names: Sequence[str], traffics: Mapping[str, Traffic], duration_s: float
) -> dict[str, Any]:
    """metrics.json ``modem``: per vehicle its modem's ``utilisation`` (its on-air time over the run's
    length, ``Traffic.airtime_per_s``; at most 1, since its frames never overlap and none outlasts
    the run, ``channel.modem``) and the messages it never sent because a newer one replaced them
    while they waited for it (``replaced``, ``Outcome.REPLACED``); and the ``offered_load`` G of the
    medium: every vehicle's attempted on-air time over the run's length (s/s, the frames a shared
    medium would have to carry; with N vehicles on ALOHA, N·airtime/period)."""
    replaced = {
        n: int(np.count_nonzero((events[n]["src"] == i) & (events[n]["outcome"] == Outcome.REPLACED)))
        for i, n in enumerate(names)
    }
    return {
        "utilisation": {n: t.airtime_per_s for n, t in traffics.items()},
        "replaced": replaced,
        "offered_load": sum(t.airtime_s for t in traffics.values()) / duration_s,
    }
