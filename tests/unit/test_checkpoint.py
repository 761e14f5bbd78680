"""Checkpoints: a vehicle restored from one continues bit for bit (docs/outputs.md §6).

The parts, each against an uninterrupted twin: the link streams, the channel layer, the window
rule, the wire message; then whole in-process runs interrupted at a window and resumed, on an
ideal and on a lossy acoustic channel with the FOSMO (whose SOE memory is part of the state), there
also with the path estimate (carried in the state array).
"""

from __future__ import annotations

import bisect
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from channel import keys, links, wire
from channel.emulation import ChannelSpec, Inbox
from channel.wire import PathParam, encode, encode_position
from coordinator.engines.clock import windows
from coordinator.engines.inprocess import run_formation
from coordinator.recording.resume import Resume, last_checkpoint
from coordinator.recording.runlog import read_log
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import load
from vehicle.service import checkpoint_due

LOSSY = ["channel.model='acoustic'", "channel.p_good_to_bad=0.2", "channel.p_bad_to_good=0.4"]


def test_a_link_stream_continues_from_its_state() -> None:
    a = links.link_rng(7, 0, 2)
    a.random(5)
    b = links.link_rng(7, 0, 2)
    links.set_rng_state(b, links.rng_state(a))
    assert np.array_equal(a.random(100), b.random(100))


def _feed(box: Inbox, src: int, seqs: range, rate: int) -> None:
    for seq in seqs:
        m = PathParam(src, seq, seq * 0.1, 0.01 * seq)
        box.on_payload(encode(m), encode_position((10.0 * src, 5.0, 0.0)), src)


def test_a_restored_inbox_decides_like_the_original() -> None:
    """Two senders into vehicle 2 on a lossy, jittered acoustic link; one inbox is snapshotted
    after 30 messages of each (with 5 more of sender 0 arrived early, beyond the frontier) and a
    fresh one restored from it; fed the same rest, both take the same decisions."""
    rate, spec = 1000, ChannelSpec(model="acoustic", p_good_to_bad=0.3, p_bad_to_good=0.4)

    def fresh() -> Inbox:
        return Inbox(2, rate, spec, {0: 0.0, 1: 0.0}, seed=11)

    a = fresh()
    _feed(a, 0, range(0, 35), rate)
    _feed(a, 1, range(0, 30), rate)
    frontier = (30, 30, 0)
    for k0 in range(100, 3001, 100):  # the windows already served: decide and deliver as a vehicle does
        a.decide(k0, (0.0, 0.0, 0.0), frontier if k0 == 3000 else None)
        a.deliver(k0, k0 + 100)
        a.drain_events()
    b = fresh()
    b.restore(a.snapshot(frontier))
    assert b.stats.received_from == {0: 30, 1: 30}
    _feed(a, 0, range(35, 60), rate)  # a holds 30..34 already; b never saw them: they come again
    _feed(b, 0, range(30, 60), rate)
    for box in (a, b):
        _feed(box, 1, range(30, 60), rate)
    out = []
    for box in (a, b):
        got = []
        for k0 in range(3100, 6101, 100):
            box.decide(k0, (1.0, 0.0, 0.0))
            got.append((box.deliver(k0, k0 + 100), box.drain_events()))
        out.append((got, box.stats.delivered, box.stats.dropped))
    assert out[0] == out[1]
    assert out[0][2] > 0  # the stream and the Markov state were exercised: something was lost


def test_a_snapshot_refuses_undrained_events() -> None:
    box = Inbox(1, 1000, ChannelSpec(), {0: 0.0})
    _feed(box, 0, range(3), 1000)
    box.decide(1000, (0.0, 0.0, 0.0))
    box.deliver(1000, 1100)
    with pytest.raises(RuntimeError, match="undrained"):
        box.snapshot((3, 0))


@settings(deadline=None)
@given(
    steps=st.integers(1, 5000),
    periods=st.lists(st.integers(1, 300), min_size=1, max_size=3),
    delay=st.integers(1, 200),
    every=st.integers(1, 2000),
)
def test_every_multiple_starts_exactly_one_checkpoint(
    steps: int, periods: list[int], delay: int, every: int
) -> None:
    ws = list(windows(steps, periods, delay))
    due = [k0 for k0, k1 in ws if checkpoint_due(k0, k1, every)]
    multiples = [m for m in range(every, steps, every)]
    starts = [k0 for k0, _ in ws]
    holders = [starts[bisect.bisect_right(starts, m) - 1] for m in multiples]
    assert due == sorted(set(holders) - {0})
    assert not any(checkpoint_due(k0, k1, 0) for k0, k1 in ws)


def test_a_checkpoint_crosses_the_wire() -> None:
    state = {"w": 3, "runtime": {"z": b"\x00" * 16, "inbox": {"rngs": [[1, "ff" * 16, "1", 0, 0]]}}}
    m = wire.Checkpoint(2, 3, 301, state)
    assert wire.decode_runtime(wire.encode_runtime(m)) == m
    with pytest.raises(wire.WireError, match="st: must be a map"):
        wire.decode_runtime(wire.encode_runtime(wire.Checkpoint(2, 3, 301, [1])))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "channel", [[], LOSSY, [*LOSSY, "channel.estimate='path'"]], ids=["ideal", "acoustic-lossy", "path"]
)
def test_an_interrupted_run_resumes_bit_for_bit(tmp_path: Path, channel: list[str]) -> None:
    """Case 2 for 30 s, checkpoints every 10 s; a twin interrupted after 17 s resumes from the
    checkpoint at 10 s and ends with the same trajectories, maxima, channel counts and events;
    its vehicles checkpoint the resumed window again, with the very state they were restored from."""
    sc = load(resolve_scenario_path("case2"), ["run.duration=30", *channel])
    full = run_formation(sc, "fosmo", log_path=tmp_path / "full.mcap", checkpoint_every=10.0)

    def stop(done: float, total: float) -> None:
        if done >= 17.0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_formation(sc, "fosmo", stop, tmp_path / "cut.mcap", checkpoint_every=10.0)
    cut = read_log(tmp_path / "cut.mcap")
    point = last_checkpoint(cut, 3)
    assert point is not None and point.k0 <= 10_000 < point.k0 + 100 and point.frontier == (100, 100, 100)
    res = run_formation(
        sc, "fosmo", log_path=tmp_path / "res.mcap", checkpoint_every=10.0,
        resume=Resume(point, cut.header, tmp_path / "cut.mcap"),
    )  # fmt: skip
    for name, r in full.vehicles.items():
        got = res.vehicles[name]
        assert all(np.array_equal(r.traj[k], got.traj[k]) for k in r.traj), name
        assert r.tau_abs_max == got.tau_abs_max
        assert np.array_equal(full.events[name], res.events[name])
    assert res.channel == full.channel and res.errors == ()
    again = last_checkpoint(read_log(tmp_path / "res.mcap"), 3)
    assert again is not None and again.window > point.window  # the run went on checkpointing
    resumed_log = read_log(tmp_path / "res.mcap")
    assert resumed_log.header["resumed"][0]["window"] == point.window
    for i in range(3):
        states = [
            m.state for m in map(wire.decode_runtime, resumed_log.messages(keys.checkpoint(cut.run_id, i)))
            if isinstance(m, wire.Checkpoint) and m.w == point.window
        ]  # fmt: skip
        assert states == [point.states[i]]


@pytest.mark.parametrize(
    "interference",
    [[], ["channel.medium.interference='sinr'", "channel.phy.fading='rayleigh'"]],
    ids=["collision", "sinr-rayleigh"],
)
def test_a_csma_run_resumes_bit_for_bit(tmp_path: Path, interference: list[str]) -> None:
    """CSMA senses at a window's start what the vehicle's medium heard (``Medium.clear``): that is
    the inbox's medium state, in the checkpoint, so a run interrupted after 12 s and resumed from
    its checkpoint at 5 s or 10 s ends with the same events and trajectories; by SINR, the heard
    frames' received powers and loss draws are in it too."""
    sets = ["run.duration=15", "run.observers=['ndo']", "channel.model='acoustic'",
            "channel.preset='bursty_shallow_v1'", "channel.comm_period=1.0",
            "channel.medium.access='csma'", *interference]  # fmt: skip
    sc = load(resolve_scenario_path("case2"), sets)
    full = run_formation(sc, "ndo", log_path=tmp_path / "full.mcap", checkpoint_every=5.0)

    def stop(done: float, total: float) -> None:
        if done >= 12.0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_formation(sc, "ndo", stop, tmp_path / "cut.mcap", checkpoint_every=5.0)
    cut = read_log(tmp_path / "cut.mcap")
    point = last_checkpoint(cut, 3)
    assert point is not None and point.k0 >= 5_000
    res = run_formation(
        sc, "ndo", log_path=tmp_path / "res.mcap", checkpoint_every=5.0,
        resume=Resume(point, cut.header, tmp_path / "cut.mcap"),
    )  # fmt: skip
    for name, r in full.vehicles.items():
        assert all(np.array_equal(r.traj[k], res.vehicles[name].traj[k]) for k in r.traj), name
        assert np.array_equal(full.events[name], res.events[name])


def test_a_run_without_checkpoints_has_no_resume_point(tmp_path: Path) -> None:
    sc = load(resolve_scenario_path("case2"), ["run.duration=3"])
    run_formation(sc, "fosmo", log_path=tmp_path / "run.mcap", checkpoint_every=0.0)
    assert last_checkpoint(read_log(tmp_path / "run.mcap"), 3) is None
