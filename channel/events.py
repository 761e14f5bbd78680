"""Channel events: what the channel layer decided about each message, and their one layout.

docs/design.md §6, docs/outputs.md §3. Every receiver's channel layer logs one event per message
it decided (delivered, superseded or dropped, and why), and every sender one per due message that
waited for its transmit opportunity or its modem, and one per message its modem never sent
because a newer one replaced it while it waited (``channel.modem``). The outcome codes are
:class:`Outcome`, the only place they are defined; an array of events is a structured array of
:data:`EVENT_DTYPE`, whose field names every consumer uses (``ev["outcome"] ==
Outcome.DELIVERED``), never column numbers.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["DROPPED", "EVENT_DTYPE", "MEDIUM_LOSSES", "SENDER", "ChannelEvent", "Outcome", "events_array"]


class Outcome(enum.IntEnum):
    """What happened to one message at one receiver (or, ``WAITED`` and ``REPLACED``, at its sender)."""

    DELIVERED = 0  # handed to the controller
    SUPERSEDED = 1  # arrived after a newer message of the same sender
    RANGE = 2  # dropped: the receiver was out of the link's range
    LOSS = 3  # dropped by the link's loss model
    OUTAGE = 4  # dropped: sent during an outage of the link
    TOPOLOGY = 5  # dropped: the topology has no such link
    COLLISION = 6  # lost on a shared medium to another reception overlapping it
    HALF_DUPLEX = 7  # lost on a shared medium while the receiver transmitted
    WAITED = 8  # the sender's own event: a due message waited this long for its transmit opportunity
    INTERFERED = 9  # lost on a shared medium to the interference of overlapping receptions (by SINR)
    REPLACED = 10  # the sender's own event: a message waiting for its busy modem, replaced by a newer one

    @property
    def label(self) -> str:
        """The name used in metrics and logs: ``delivered``, ``half_duplex``, …"""
        return self.name.lower()


DROPPED = (Outcome.RANGE, Outcome.LOSS, Outcome.OUTAGE, Outcome.TOPOLOGY, Outcome.COLLISION,
           Outcome.HALF_DUPLEX, Outcome.INTERFERED)  # fmt: skip
MEDIUM_LOSSES = (Outcome.COLLISION, Outcome.HALF_DUPLEX, Outcome.INTERFERED)  # on a shared medium only
SENDER = (Outcome.WAITED, Outcome.REPLACED)  # a sender's events about its own messages (channel.modem)


class ChannelEvent(NamedTuple):
    """One decision of the channel layer about one message (logged for the recorder)."""

    src: int  # the sender's vehicle index
    seq: int  # the message's sequence number (replaced: that of the frame that carried its successor)
    t_sent: float  # s, when it was sent
    step: int  # control step at which it was decided (delivered, superseded, dropped), sent (waited)
    #            or replaced (replaced)
    outcome: int  # an Outcome
    delay: float  # s: the channel delay the model gave it (also if dropped); waited, replaced: how
    #               long it waited


EVENT_DTYPE = np.dtype(
    [("src", np.int64), ("seq", np.int64), ("t_sent", np.float64), ("step", np.int64),
     ("outcome", np.int64), ("delay", np.float64)]
)  # fmt: skip
"""A row of :class:`ChannelEvent`, field by field."""


def events_array(rows: Iterable[Sequence[float]]) -> np.ndarray:
    """Channel events (tuples in :class:`ChannelEvent` order) as a structured array of :data:`EVENT_DTYPE`."""
    return np.array([tuple(r) for r in rows], dtype=EVENT_DTYPE)
