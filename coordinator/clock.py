"""Lockstep windows of simulated time (DESIGN.md §5).

The window length is the lookahead of conservative parallel simulation: no message sent inside a
window can be delivered inside it. With every vehicle sending at steps that are multiples of
``send_every`` and the smallest possible delay ``min_delay`` steps, a window starting at k0 may
end at ``next_send(k0) + min_delay``, never less than one step after k0.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence


def windows(steps: int, send_every: int | Sequence[int], min_delay: int = 1) -> Iterator[tuple[int, int]]:
    """Half-open step ranges [k0, k1) covering 0 ≤ k < steps (ideal channel: [0, 1), [1, 101), …).

    ``send_every``: one send period in steps for every vehicle, or one per vehicle; the window
    ends at the earliest next send of any vehicle plus ``min_delay``.
    """
    periods = [send_every] if isinstance(send_every, int) else list(send_every)
    if not periods or min(periods) < 1 or min_delay < 1:
        raise ValueError(f"send periods and min_delay must be >= 1 step, got {periods}, {min_delay}")
    k0 = 0
    while k0 < steps:
        next_send = min(-(-k0 // p) * p for p in periods)
        k1 = min(max(next_send + min_delay, k0 + 1), steps)
        yield k0, k1
        k0 = k1
