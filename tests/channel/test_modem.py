"""A vehicle's modem cannot outrun its airtime (channel.modem, docs/channels.md §6).

The schedule against one worked by hand; its invariants (frames never overlap, never outlast the
run, and leave the due steps alone where every gap holds the frame before); then whole runs: a
20 bps modem asked for a message every 2 s is on air at most the whole run, its waiting messages
replaced newest first; at 4800 bps and 10 Hz the modem changes nothing, bit for bit; and a run
whose modem replaces messages resumes bit for bit from a checkpoint.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from channel.events import SENDER, Outcome
from channel.modem import schedule
from coordinator.engines.inprocess import run_formation
from coordinator.recording.resume import Resume, last_checkpoint
from coordinator.recording.runlog import read_log
from coordinator.scenario import spec as spec_module
from coordinator.scenario.spec import load
from coordinator.studies.formation.report import analyse_variant


def test_the_schedule_of_a_busy_modem_by_hand() -> None:
    """Due every 20 steps, 50 steps on air, a 200-step run. 0 goes out; 20 waits and 40 replaces
    it; at 50 the modem is free and 40 goes out (busy to 100); 60 waits, 80 replaces it; 80 goes
    out at 100 (busy to 150), 100 waits and goes out at 150, ending exactly at the run's end."""
    s = schedule(np.arange(0, 101, 20), lambda n: 50, 200)
    assert s.sent.tolist() == [0, 50, 100, 150]
    assert s.due.tolist() == [0, 40, 80, 100]
    assert s.replaced.tolist() == [[20, 40, 1], [60, 80, 2]]  # (due, replaced at, frame carrying the newest)


def test_a_frame_that_would_outlast_the_run_is_not_sent() -> None:
    s = schedule(np.array([0, 60]), lambda n: 50, 100)  # the second would end at 110
    assert s.sent.tolist() == [0] and s.replaced.size == 0


@given(
    gaps=st.lists(st.integers(1, 60), min_size=1, max_size=40),
    air=st.lists(st.integers(1, 50), min_size=1, max_size=5),
)
def test_frames_never_overlap_nor_outlast_the_run(gaps: list[int], air: list[int]) -> None:
    due = np.cumsum([0, *gaps])
    steps = int(due[-1]) + 30
    air = sorted(air)
    busy = lambda n: air[min(n, len(air) - 1)]  # noqa: E731  # frames growing with their seq
    s = schedule(due, busy, steps)
    ends = s.sent + np.array([busy(n) for n in range(len(s.sent))], dtype=np.int64)
    assert np.all(ends[:-1] <= s.sent[1:]) and (len(ends) == 0 or ends[-1] <= steps)
    assert np.all(s.due <= s.sent) and set(s.due.tolist()) <= set(due.tolist())
    carried, replaced = set(s.due.tolist()), set(s.replaced[:, 0].tolist())
    assert not carried & replaced  # a message is either carried or replaced, never both
    if all(g >= max(air) for g in gaps) and due[-1] + max(air) <= steps:
        assert s.sent.tolist() == due.tolist() and s.replaced.size == 0  # the modem never matters


SLOW = ["run.observers=['ndo']", "channel.model='acoustic'", "channel.preset='short_range_fast_v1'"]


@pytest.mark.slow
def test_a_20_bps_modem_sent_every_2_s_is_on_air_at_most_the_whole_run(scenarios_dir: Path) -> None:
    """48 B at 20 bps take 0.005 + 384/20 = 19.205 s on air. Due every 2 s over 60 s: frames at 0,
    19.205 (carrying the message due at 18 s) and 38.41 (due at 38 s), each ending before the next;
    the messages due in between wait and are replaced by the next due. Those due from 40 s wait
    for a modem that frees at 57.615 s, too late for a frame to end within the run: none is sent."""
    sets = [*SLOW, "run.duration=60", "channel.bitrate_bps=20", "channel.comm_period=2.0"]
    sc = load(scenarios_dir / "case2.toml", sets)
    assert sc.modem(0).sent.tolist() == [0, 19205, 38410] and sc.modem(0).due.tolist() == [0, 18000, 38000]
    res = run_formation(sc, "ndo")
    m = analyse_variant(sc, res, "inprocess").metrics
    for name, u in m["modem"]["utilisation"].items():
        assert u == pytest.approx(3 * 19.205 / 60) and u <= 1.0, name
    assert m["modem"]["offered_load"] == pytest.approx(3 * 3 * 19.205 / 60)
    own = res.events["leader"][res.events["leader"]["src"] == 0]
    assert sorted(set(own["outcome"].tolist())) == sorted({Outcome.WAITED, Outcome.REPLACED})
    replaced = own[own["outcome"] == Outcome.REPLACED]
    assert replaced["t_sent"].tolist() == [*range(2, 18, 2), *range(20, 38, 2), *range(40, 56, 2)]
    assert m["modem"]["replaced"]["leader"] == 25
    waited = own[own["outcome"] == Outcome.WAITED]
    assert waited["step"].tolist() == [19205, 38410] and waited["delay"] == pytest.approx([1.205, 0.41])
    heard = res.events["f1"][res.events["f1"]["src"] == 0]
    assert sorted(set(heard["t_sent"].tolist())) == [0.0, 19.205, 38.41]  # what went on air


@pytest.mark.slow
def test_at_4800_bps_and_10_hz_the_modem_changes_nothing(scenarios_dir: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """0.085 s on air in a 0.1 s period: the same run, bit for bit, as with a modem busy one step."""
    sc = load(scenarios_dir / "case2.toml", [*SLOW, "run.duration=5", "channel.drop_prob=0.3"])
    ref = run_formation(sc, "ndo")
    monkeypatch.setattr(spec_module, "modem_busy", lambda spec, src, rate: lambda n: 1)
    assert sc.modem(0).sent.tolist() == list(range(0, 5000, 100))
    same = run_formation(sc, "ndo")
    for name, r in ref.vehicles.items():
        assert ref.events[name].tobytes() == same.events[name].tobytes(), name
        assert not np.isin(ref.events[name]["outcome"], SENDER).any()
        for key, arr in r.traj.items():
            assert same.vehicles[name].traj[key].tobytes() == arr.tobytes(), (name, key)


@pytest.mark.slow
def test_a_run_whose_modem_replaces_messages_resumes_bit_for_bit(scenarios_dir: Path, tmp_path: Path) -> None:
    """200 bps: 1.925 s on air per frame at 10 Hz, so 19 of every 20 messages are replaced."""
    sc = load(scenarios_dir / "case2.toml", [*SLOW, "run.duration=30", "channel.bitrate_bps=200"])
    full = run_formation(sc, "ndo", log_path=tmp_path / "full.mcap", checkpoint_every=10.0)

    def stop(done: float, total: float) -> None:
        if done >= 17.0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_formation(sc, "ndo", stop, tmp_path / "cut.mcap", checkpoint_every=10.0)
    cut = read_log(tmp_path / "cut.mcap")
    point = last_checkpoint(cut, 3)
    assert point is not None and 9_000 < point.k0 <= 10_000
    res = run_formation(
        sc, "ndo", log_path=tmp_path / "res.mcap", checkpoint_every=10.0,
        resume=Resume(point, cut.header, tmp_path / "cut.mcap"),
    )  # fmt: skip
    for name, r in full.vehicles.items():
        assert all(np.array_equal(r.traj[k], res.vehicles[name].traj[k]) for k in r.traj), name
        assert np.array_equal(full.events[name], res.events[name]), name
        assert (full.events[name]["outcome"] == Outcome.REPLACED).sum() > 200
    assert res.channel == full.channel and res.errors == ()


@pytest.mark.slow
def test_case_2_runs_on_micromodem_fsk_v1(scenarios_dir: Path) -> None:
    """The packed s_i and its header fill one 32 B frame, 3.2 s on air at 80 bps: Case 2 accepts the
    preset, and its modem sends a frame every 3.2 s (the messages due in between are replaced)."""
    sets = ["run.duration=10", "run.observers=['ndo']", "channel.model='acoustic'",
            "channel.preset='micromodem_fsk_v1'"]  # fmt: skip
    sc = load(scenarios_dir / "case2.toml", sets)
    assert sc.modem(0).sent.tolist() == [0, 3200, 6400]  # the next would end after 10 s
    res = run_formation(sc, "ndo")
    got = res.events["f1"][res.events["f1"]["src"] == 0]
    done = got[got["outcome"] == Outcome.DELIVERED]
    assert len(done) >= 1 and np.all(done["delay"] >= 3.2)
    assert sorted(set(got["t_sent"].tolist())) == [0.0, 3.2, 6.4]


@pytest.mark.slow
def test_an_event_trigger_waits_out_its_modem_on_independent_links(scenarios_dir: Path) -> None:
    """200 bps: the longest frame the run can send (seq < 100: 40 B + 8 B header) is 1.925 s on
    air. A trigger that fires at every 0.1 s check (c₀ = 0) is not checked again until its modem
    is free, so frames go out at the first check after it, 2 s apart, never closer."""
    sets = [*SLOW, "run.duration=10", "channel.bitrate_bps=200", "trigger.rule='static'"]
    sc = load(scenarios_dir / "case2.toml", sets)
    busy = sc.trigger_busy_steps(0)
    assert busy == 1925 and sc.vehicle_trigger(0).min_interval_s == 1.925
    res = run_formation(sc, "ndo")
    sent = np.unique(res.events["f1"][res.events["f1"]["src"] == 0]["t_sent"])
    assert sent.tolist() == pytest.approx([0.0, 2.0, 4.0, 6.0, 8.0])  # the last ends at 9.925 s
    assert res.sent["leader"] == 5
