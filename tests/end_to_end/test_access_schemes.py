"""Whole Case 2 runs (in process) on a shared medium with each random-access scheme of
docs/channels.md §13: the run completes and its channel events show the scheme's pattern."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from channel.emulation import on_air_bytes
from channel.events import Outcome
from channel.medium import airtime_steps
from channel.wire import PathParam, encode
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


def test_csma_never_sends_while_another_frame_arrives_at_the_sender(scenarios_dir: Path) -> None:
    """Every point of the vehicle's process at which another vehicle's frame is arriving at it
    (its reception interval, from the events of what it received: nothing is lost to the link, so
    every frame has one) sends nothing; it sends at the others, and some are skipped. The last
    second is left out: what was sent then may still be in flight at the end."""
    sc = load(
        scenarios_dir / "case2.toml", [*MEDIUM, "channel.medium.access='csma'", "channel.drop_prob=0.0"]
    )
    res = run_formation(sc, "ndo")
    rate, model = sc.run.rate, sc.channel.link_model()
    skipped = 0
    for i, v in enumerate(sc.vehicles):
        heard = res.events[v.name]
        heard = heard[heard["outcome"] != Outcome.WAITED]
        on_air = [
            (
                int(k)
                - airtime_steps(model, on_air_bytes(model, len(encode(PathParam(j, q, t, 0.0)))), rate),
                int(k),
            )
            for j, q, t, k in heard[["src", "seq", "t_sent", "step"]].tolist()
        ]
        points = {k for k in sc.opportunities(i).tolist() if k < sc.run.steps - rate}  # all received
        busy = {k for k in points if any(a <= k < b for a, b in on_air)}
        steps = {k for k in sent_steps(res.events, i, rate).tolist() if k < sc.run.steps - rate}
        assert len(steps) > 3 and steps == points - busy, v.name
        skipped += len(busy)
    assert skipped > 0
