"""A vehicle's modem: one frame on air at a time, the newest due message waiting (docs/channels.md §6).

A modem cannot outrun its airtime. Given the steps at which a vehicle's messages come due (every
comm period, or its transmit opportunities on a shared medium) and how long each frame keeps the
modem busy, ``schedule`` gives the steps at which frames actually go out:

* A message due at step k while the modem is idle goes out at k; the modem is then busy for the
  frame's airtime A_n (``channel.medium.airtime_steps``: T_pre + T_ser of the n-th frame, in whole
  steps, at least one), so frame n occupies [k, k + A_n) and the next can start at k + A_n.
* A message due while the modem is busy waits, and one due while another waits **replaces** it
  (latest value wins: the waiting message is never sent, and is logged as ``Outcome.REPLACED``).
  The one waiting goes out as soon as the modem is free, with s as it is then (the sender takes s
  when it transmits, as at every transmit opportunity), and logs how long it waited
  (``Outcome.WAITED``).
* A frame that would still be on air at the end of the run is not started: it could not arrive
  within the run. So every frame is on air within [0, steps) and no two overlap: a modem's
  on-air time never exceeds the run's length (utilisation ≤ 1, docs/outputs.md §3).

Where every gap between due steps is at least the airtime of the frame before (every preset at
the default comm period, every TDMA slot, ALOHA's and CSMA's points) the schedule is the due steps
themselves: the modem never matters and runs are unchanged. Pure and deterministic: each engine,
and a resumed run, computes the same schedule from the scenario.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np


class Schedule(NamedTuple):
    """When a vehicle's frames go out (steps, int64 arrays)."""

    sent: np.ndarray  # step at which frame n starts, increasing
    due: np.ndarray  # step at which the message frame n carries came due (≤ sent[n])
    replaced: np.ndarray  # (m, 3): due step of a message replaced while waiting, the step it was
    #                       replaced at (its successor's due step), the frame n that carried the newest


def schedule(due: np.ndarray, busy: Callable[[int], int], steps: int) -> Schedule:
    """The modem's frames for messages due at the increasing steps ``due`` (module docstring);
    ``busy(n)``: the steps frame n keeps the modem busy (≥ 1, nondecreasing in n: a frame grows
    with its sequence number); ``steps``: the run's length."""
    due = np.asarray(due, dtype=np.int64)
    last = busy(len(due) - 1) if len(due) else 0  # the longest frame
    if len(due) and int(np.diff(due).min(initial=last)) >= last and int(due[-1]) + last <= steps:
        return Schedule(due, due, np.zeros((0, 3), dtype=np.int64))  # the modem never matters
    sent: list[int] = []
    carried: list[int] = []
    replaced: list[tuple[int, int, int]] = []
    free = 0  # the first step the modem is idle
    waiting = -1  # the due step of the message waiting for the modem, −1: none

    def start(k: int, since: int) -> None:
        nonlocal free
        a = busy(len(sent))
        if k + a <= steps:  # else it is not sent, and the modem stays idle
            sent.append(k)
            carried.append(since)
            free = k + a

    for k in due.tolist():
        if waiting >= 0 and free <= k:  # the modem freed up before k: the waiting one goes out
            waiting, since = -1, waiting
            start(free, since)
        if waiting < 0 and free <= k:
            start(k, k)
        elif waiting >= 0:
            replaced.append((waiting, k, len(sent)))
            waiting = k
        else:
            waiting = k
    if waiting >= 0 and free < steps:
        start(free, waiting)
    return Schedule(
        np.array(sent, dtype=np.int64),
        np.array(carried, dtype=np.int64),
        np.array(replaced, dtype=np.int64).reshape(-1, 3),
    )
