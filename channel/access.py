"""The random-access schemes beyond pure ALOHA: slotted ALOHA's transmit slots and CSMA's carrier
sense, as pure functions (docs/channels.md §13).

* **Slotted ALOHA** (p-persistent): time is cut into slots of one frame plus the propagation across
  the formation (the TDMA slot, ``channel.medium.tdma_slot_s``); a vehicle may start a frame only
  at a slot boundary, and does so in each slot independently with probability p, drawn from its own
  stream ``SeedSequence(seed, spawn_key=(vehicle, SLOTTED_STREAM))``. A due message waits for the
  next slot whose draw says "transmit": a geometric backoff of mean 1/p slots.
* **CSMA** (non-persistent): a vehicle wants to send at the points of the same renewal process as
  pure ALOHA (busy for a frame, then an exponential idle time), drawn from its own stream
  ``(vehicle, CSMA_STREAM)``; at such a point it senses the medium and sends only if no other
  vehicle's frame is arriving at its own position (``carrier_busy``). A busy sense sends nothing:
  the message waits for the vehicle's next point, a random backoff of at least one frame.

Both stream keys lie apart from every link's ``(src, dst < 2**32)`` and from pure ALOHA's
``(vehicle, 2**32)``, so adding the schemes moves no draw of an existing run.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from channel.interference import Heard

SLOTTED_STREAM = 2**32 + 1  # spawn key (vehicle, SLOTTED_STREAM): slotted ALOHA's per-slot draws
CSMA_STREAM = 2**32 + 2  # spawn key (vehicle, CSMA_STREAM): CSMA's points of wanting to send


def slot_probability(p: float, slot: int, period: int) -> float:
    """The chance of transmitting in a slot: ``p``, or with 0 the one that offers one frame per
    comm period on average, ``slot / period`` steps (at most 1)."""
    return p if p > 0 else min(1.0, slot / period)


def slotted_aloha(slot: int, p: float, steps: int, rng: np.random.Generator) -> np.ndarray:
    """The slot starts 0, slot, 2·slot, … < ``steps`` (control steps) in which a vehicle transmits:
    each independently with probability ``p``, one uniform draw per slot in order (int64)."""
    starts = np.arange(0, steps, slot, dtype=np.int64)
    return starts[rng.random(starts.size) < p]


def carrier_busy(heard: Iterable[Heard], step: int) -> bool:
    """Whether a vehicle senses the medium busy at ``step``: one of the on-air intervals
    [start, end) (steps, at its position) of the other vehicles' frames it heard that reach it
    (within the interference range, ``channel.interference``) covers the step."""
    return any(h.start <= step < h.end and h.reaches for h in heard)
