"""Whole Case 2 runs (in process) on a shared medium with each random-access scheme of
docs/channels.md §13: the run completes and its channel events show the scheme's pattern."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from channel.events import Outcome
from coordinator.engines.inprocess import run_formation
from coordinator.scenario.spec import load

pytestmark = pytest.mark.slow
MEDIUM = ["run.duration=10", "run.observers=['ndo']", "channel.model='acoustic'",
          "channel.preset='bursty_shallow_v1'", "channel.comm_period=1.0"]  # fmt: skip


def sent_steps(events: dict[str, np.ndarray], src: int, rate: int) -> np.ndarray:
    """The steps at which vehicle ``src`` sent what the others received or lost (each once)."""
    ev = np.concatenate([e[e["src"] == src] for e in events.values()])
    return np.unique(np.rint(ev["t_sent"] * rate).astype(np.int64))


def test_slotted_aloha_sends_only_at_slot_boundaries(scenarios_dir: Path) -> None:
    """0.25 s slots (a 0.198 s frame plus 10 m of flight fits), p = slot / comm period: every frame
    starts at a slot boundary the vehicle's draws chose, and only frames sent in the same slot
    collide (a slot holds a frame and its flight across the formation)."""
    sc = load(scenarios_dir / "case2.toml", [*MEDIUM, "channel.medium.access='slotted_aloha'",
                                             "channel.medium.slot_s=0.25"])  # fmt: skip
    res = run_formation(sc, "ndo")
    rate, sends = sc.run.rate, []
    for i in range(len(sc.vehicles)):
        steps = sent_steps(res.events, i, rate)
        assert len(steps) > 3 and np.all(steps % 250 == 0)
        assert np.isin(steps, sc.opportunities(i)).all()
        sends.append(set(steps.tolist()))
    for e in res.events.values():
        for src, t in e[["src", "t_sent"]][e["outcome"] == Outcome.COLLISION].tolist():
            k = round(t * rate)
            assert any(k in sends[j] for j in range(len(sends)) if j != src), (src, k)
