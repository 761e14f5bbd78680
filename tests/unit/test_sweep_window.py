"""A sweep's analysis window [settle_s, until_s) (docs/outputs.md §4): every windowed column of a
row equals a hand computation over it on a synthetic run; a window past a run's end is one line;
a window with fewer than ten of the leader's messages is one warning line, decided from the
scenario alone (a 20 bps TDMA cycle, not 10 Hz periodic exchange)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_formation_analysis import make_formation
from test_formation_links import _events, _result

from coordinator.cli import main
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import Scenario, load
from coordinator.studies.formation.links import message_airtimes_s
from coordinator.sweep.grid import Point
from coordinator.sweep.metrics import point_metrics
from coordinator.sweep.spec import SweepError, parse_sweep
from coordinator.sweep.window import AnalysisWindow, check_window, leader_exchange, sparse_warning

A, B = 2.0, 6.0  # the window, s
IN = range(20, 60)  # the samples t_k = 0.1 k in [2, 6): t = 2.0 in, t = 6.0 out


def _trajs() -> dict[str, dict[str, np.ndarray]]:
    """``make_formation``'s 10 s, with known s̃, AoI and true coordination errors that vary in t."""
    trajs = make_formation(t_end=10.0)
    t = trajs["leader"]["t"]
    for f, (gain, lag) in {"f1": (0.01, 0.002), "f2": (-0.02, 0.005)}.items():
        trajs[f]["s_tilde"] = gain * t
        trajs[f]["aoi"] = 0.05 + lag * t
        trajs[f]["s"] = trajs["leader"]["s"] - lag * t * t  # e_c = lag t²
    return trajs


def _acoustic() -> Scenario:
    return load(resolve_scenario_path("case2"), ["run.duration=10", "run.observers=['ndo']",
                                                 "channel.model='acoustic'"])  # fmt: skip


def test_every_windowed_column_is_the_hand_computation_over_the_window() -> None:
    trajs, sc = _trajs(), _acoustic()
    out = point_metrics(sc, _result(trajs, _events()), AnalysisWindow(A, B))
    row, k = out.row, np.array(IN)
    t = 0.1 * k
    e_c = np.concatenate([lag * t * t for lag in (0.002, 0.005)])
    assert row["coord_err_rms"] == pytest.approx(math.sqrt(np.mean(e_c**2)), rel=1e-12)
    assert row["coord_err_max"] == pytest.approx(0.005 * 5.9**2, rel=1e-12)
    s_t = np.concatenate([0.01 * t, -0.02 * t])
    assert row["s_tilde_rms"] == pytest.approx(math.sqrt(np.mean(s_t**2)), rel=1e-12)
    assert row["s_tilde_max"] == pytest.approx(0.02 * 5.9, rel=1e-12)
    aoi = np.concatenate([0.05 + 0.002 * t, 0.05 + 0.005 * t])
    assert row["aoi_mean_s"] == pytest.approx(aoi.mean(), rel=1e-12)
    assert row["aoi_max_s"] == pytest.approx(0.05 + 0.005 * 5.9, rel=1e-12)
    assert out.aoi.size == 2 * len(IN)
    pe = np.concatenate([np.max(np.abs([trajs[n][c][k] for c in ("xe", "ye", "ze")]), axis=0)
                         for n in trajs])  # fmt: skip
    assert row["path_err_rms"] == pytest.approx(math.sqrt(np.mean(pe**2)), rel=1e-12)
    # the leader's messages sent in [2, 6): 3.0 D, 3.1 D, 3.2 S, 4.0 loss, 5.0 collision (seq 1-5)
    assert (row["delivered"], row["superseded"], row["dropped"], row["lost_on_medium"]) == (2, 1, 2, 1)
    assert row["delivery"] == row["delivery_f1"] == 0.5
    assert row["delivery_whole_run"] == pytest.approx(3 / 6)  # 3 delivered, 3 dropped of the run
    assert row["leader_msgs_per_s"] == 5 / 4 and row["msgs_per_s"] == pytest.approx(5 / 3 / 4)
    air = message_airtimes_s(sc.channel.link_model(), 0, 1)[0]
    assert air > 0 and row["airtime_per_s"] == pytest.approx(5 * air / 3 / 4, rel=1e-12)
    assert row["inter_event_p50_s"] == pytest.approx(0.45)  # gaps 0.1, 0.1, 0.8, 1.0
    assert row["delay_mean_s"] == pytest.approx(0.15)  # the delivered: 0.1 and 0.2 s


def test_a_window_to_the_end_counts_the_messages_no_receiver_decided() -> None:
    """The run sent 10 messages, the events show seq 0-7: seq 8 and 9 were still under way at the
    end. They are in [2, end) and not in [2, 6)."""
    trajs, sc = _trajs(), _acoustic()
    res = replace(_result(trajs, _events()), sent={"leader": 10, "f1": 0, "f2": 0})
    to_end = point_metrics(sc, res, AnalysisWindow(A)).row
    assert to_end["leader_msgs_per_s"] == 9 / 8  # seq 1-7 seen at t >= 2, seq 8 and 9 unseen
    assert point_metrics(sc, res, AnalysisWindow(A, 10.0)).row == to_end
    assert point_metrics(sc, res, AnalysisWindow(A, B)).row["leader_msgs_per_s"] == 5 / 4


def _point(*sets: str) -> Point:
    sc = load(resolve_scenario_path("case2"), ["run.duration=60", "run.observers=['ndo']", *sets])
    return Point("r000", (), sc)


TDMA_20_BPS = ("channel.model='acoustic'", "channel.bitrate_bps=20.0", "channel.medium.access='tdma'")


def test_a_20_bps_tdma_point_warns_and_10_hz_periodic_does_not() -> None:
    window = AnalysisWindow(40.0, 60.0)
    slow, fast = _point(*TDMA_20_BPS), _point()
    ex = leader_exchange(slow.scenario, window)
    assert ex.known and ex.messages < 10 and ex.longest_s > 10.0  # a cycle of three long slots
    line = sparse_warning(window, [slow])
    assert line is not None and "\n" not in line
    assert "[40, 60) s holds fewer than 10 of the leader's messages at 1 of 1 point(s)" in line
    ex = leader_exchange(fast.scenario, window)
    assert (ex.messages, ex.known) == (200, True) and ex.longest_s == pytest.approx(0.1)
    assert sparse_warning(window, [fast]) is None
    assert sparse_warning(AnalysisWindow(40.0, 40.9), [fast]) is not None  # 9 messages
    assert sparse_warning(AnalysisWindow(40.0, 41.0), [fast]) is None  # 10 messages
    both = sparse_warning(window, [fast, Point("r001", (), slow.scenario)])
    assert both is not None and "at 1 of 2 point(s) (fewest: r001, 0, up to 60 s apart)" in both


def test_an_event_trigger_says_its_count_cannot_be_known_ahead() -> None:
    trig = _point("trigger.rule='static'", "trigger.c0=0.1")
    line = sparse_warning(AnalysisWindow(40.0), [trig])
    assert line is not None and "cannot be known ahead" in line and "fewer than" not in line


def test_a_window_past_the_runs_end_is_refused_in_one_line() -> None:
    pts = [_point()]
    with pytest.raises(SweepError) as err:
        check_window(AnalysisWindow(40.0, 61.0), pts, "s.toml")
    assert str(err.value) == (
        "s.toml: grid point 1 (r000): analysis.until_s: 61 s is past the run's end "
        "(run.duration = 60 s); it must be at most that"
    )
    check_window(AnalysisWindow(40.0, 60.0), pts, "s.toml")
    raw = {"base": "case2", "grid": {"run.seed": [0]}, "analysis": {"settle_s": 40.0, "until_s": 30.0}}
    with pytest.raises(SweepError, match=r'analysis.until_s: must be "end" or a finite number of seconds > '):
        parse_sweep(raw)
    assert parse_sweep({**raw, "analysis": {"until_s": "end"}}).until_s is None


SWEEP = """\
base = "case2"
[set]
"run.duration" = 2.0
"run.observers" = ["ndo"]
[grid]
"channel.comm_period" = [0.1, 0.2]
[analysis]
settle_s = 1.0
"""


@pytest.mark.timeout(300)
def test_the_sweep_states_its_window_and_warns_of_a_sparse_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """0.1 s: ten messages in [1, 2) s, no warning; 0.2 s: five, one warning line on stderr. The
    resolved sweep.toml and the summary state until_s, the runs' end."""
    (tmp_path / "s.toml").write_text(SWEEP)
    assert main(["sweep", str(tmp_path / "s.toml"), "-o", str(tmp_path / "out"), "-q"]) == 0
    got = capsys.readouterr()
    warned = [ln for ln in got.err.splitlines() if ln.startswith("shoal: sweep warning: ")]
    assert len(warned) == 1 and "at 1 of 2 point(s) (fewest: r001, 5, up to 0.2 s apart)" in warned[0]
    assert json.loads(got.out)["window"] == {"settle_s": 1.0, "until_s": 2.0}
    resolved = (tmp_path / "out" / "sweep.toml").read_text()
    assert "settle_s = 1.0\nuntil_s = 2.0\n" in resolved
