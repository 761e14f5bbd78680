"""The Pareto-front figure of a sweep (``coordinator.plots.pareto``): the front is the hand-computed
non-dominated set (ties kept, NaN left out); the error bars drawn are the summary's 95 % intervals
in both axes; the step line joins the front; a series is one exchange scheme, a static rule without
threshold counted as periodic; the shipped ``sweep_pareto`` has the size its header states."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.container import ErrorbarContainer

from coordinator.plots import pareto
from coordinator.sweep.grid import points
from coordinator.sweep.spec import load_sweep

# (x, y): both minimised. Hand-computed front: (1, 5) and its twin (1, 5), (2, 3), (4, 1). (6, 1)
# is dominated by (4, 1) (x larger, y equal), (2, 4) by (2, 3) (x equal, y larger), (3, 3) by
# (2, 3), (5, 2) by (4, 1), (1, 6) by (1, 5); the NaN point is left out.
X = [3.0, 1.0, 2.0, 4.0, 6.0, 2.0, 1.0, 5.0, 1.0, math.nan]
Y = [3.0, 5.0, 3.0, 1.0, 1.0, 4.0, 5.0, 2.0, 6.0, 0.5]
FRONT = [1, 6, 2, 3]  # sorted by x, then y, then index


def test_the_front_is_the_hand_computed_non_dominated_set() -> None:
    assert pareto.pareto_front(X, Y) == FRONT


def test_the_front_is_the_brute_force_one_on_random_points_with_ties() -> None:
    """Integer points in a 6 x 6 box (many ties): a point is on the front iff no other point is
    at least as good in both and better in one."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        x, y = rng.integers(0, 6, 12).astype(float), rng.integers(0, 6, 12).astype(float)
        want = {
            i for i in range(12)
            if not any((x[j], y[j]) != (x[i], y[i]) and x[j] <= x[i] and y[j] <= y[i] for j in range(12))
        }  # fmt: skip
        got = pareto.pareto_front(x, y)
        assert set(got) == want and [x[i] for i in got] == sorted(x[i] for i in got)


def test_one_point_and_none() -> None:
    assert pareto.pareto_front([2.0], [3.0]) == [0]
    assert pareto.pareto_front([], []) == []


def _row(trigger: dict[str, Any], drop: float, x: float, air: float, y: float, n: int = 3) -> dict[str, Any]:
    """A summary row with distinct intervals: x ± 10 % / 20 %, airtime ± 5 % / 15 %, y ± 30 % / 40 %."""
    return {
        "trigger": trigger, "channel.drop_prob": drop, "n": n, "n_failed": 0,
        "msgs_per_s_mean": x, "msgs_per_s_ci_low": 0.9 * x, "msgs_per_s_ci_high": 1.2 * x,
        "airtime_per_s_mean": air, "airtime_per_s_ci_low": 0.95 * air, "airtime_per_s_ci_high": 1.15 * air,
        "coord_err_rms_mean": y, "coord_err_rms_ci_low": 0.7 * y, "coord_err_rms_ci_high": 1.4 * y,
    }  # fmt: skip


PERIODIC = [{"rule": "periodic"}, {"rule": "static", "c0": 0.0, "min_interval_s": 1.0}]
STATIC = [{"rule": "static", "c0": 0.01}, {"rule": "static", "c0": 0.1}]
SUMMARY = [
    _row(PERIODIC[0], 0.0, 10.0, 0.9, 0.003),
    _row(PERIODIC[1], 0.0, 1.0, 0.09, 0.02),
    _row(STATIC[0], 0.0, 2.0, 0.18, 0.01),
    _row(STATIC[1], 0.0, 0.5, 0.045, 0.05),
    _row(PERIODIC[0], 0.5, 10.0, 0.9, 0.004),
    _row(PERIODIC[1], 0.5, 1.0, 0.09, 0.03),
    _row(STATIC[0], 0.5, 2.0, 0.18, 0.002),
    _row(STATIC[1], 0.5, 3.0, 0.27, 0.05),  # dominated by the point above (more messages, more error)
]
GRID = [("trigger", [*PERIODIC, *STATIC]), ("channel.drop_prob", [0.0, 0.5])]


def test_a_series_is_a_scheme_and_a_static_rule_without_threshold_is_periodic() -> None:
    groups = pareto.series(SUMMARY, GRID)
    assert list(groups) == [
        (("rule", "periodic"), ("drop_prob", "0")),
        (("rule", "static"), ("drop_prob", "0")),
        (("rule", "periodic"), ("drop_prob", "0.5")),
        (("rule", "static"), ("drop_prob", "0.5")),
    ]
    assert [len(v) for v in groups.values()] == [2, 2, 2, 2]
    # a decaying part or a floor keeps a static rule static; a swept trigger.rule is its value
    assert pareto.scheme({"trigger": {"rule": "static", "c1": 0.1}}, ["trigger"]) == (("rule", "static"),)
    assert pareto.scheme({"trigger.rule": "static", "trigger.c0": 0.0}, ["trigger.rule"]) == (
        ("rule", "static"),
    )
    # an access scheme is a series, the bit rate its tuning
    sweep_access = ["channel.medium.access", "channel.bitrate_bps"]
    assert pareto.scheme({"channel.medium.access": "tdma", "channel.bitrate_bps": 300.0}, sweep_access) == (
        ("access", "tdma"),
    )


def _bars(ax: Axes) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """(label, marker xy, x bar segments, y bar segments) of every error-bar set of ``ax``."""
    out = []
    for c in ax.containers:
        assert isinstance(c, ErrorbarContainer)
        line, _, (xbars, ybars) = c.lines
        xy = np.column_stack(line.get_data())
        out.append((c.get_label(), xy, np.array(xbars.get_segments()), np.array(ybars.get_segments())))
    return out


@pytest.mark.parametrize("panel, cost", [(0, "msgs_per_s"), (1, "airtime_per_s")])
def test_the_error_bars_are_the_summarys_intervals(panel: int, cost: str) -> None:
    fig = pareto.pareto_figure(SUMMARY, GRID)
    ax = fig.axes[panel]
    drawn = _bars(ax)
    groups = pareto.series(SUMMARY, GRID)
    assert [d[0] for d in drawn] == [", ".join(f"{k} = {v}" for k, v in g) for g in groups]
    for (_, xy, xseg, yseg), rows in zip(drawn, groups.values(), strict=True):
        for i, r in enumerate(rows):
            x, y = r[f"{cost}_mean"], r["coord_err_rms_mean"]
            assert tuple(xy[i]) == (x, y)
            assert xseg[i].tolist() == [[r[f"{cost}_ci_low"], y], [r[f"{cost}_ci_high"], y]]
            assert yseg[i].tolist() == [[x, r["coord_err_rms_ci_low"]], [x, r["coord_err_rms_ci_high"]]]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"


def test_the_step_line_joins_each_series_front() -> None:
    fig = pareto.pareto_figure(SUMMARY, GRID)
    steps = [ln for ln in fig.axes[0].get_lines() if ln.get_drawstyle() == "steps-post"]
    # the last series: (2, 0.002) dominates (3, 0.05); every other series is its own front
    fronts = [[(1.0, 0.02), (10.0, 0.003)], [(0.5, 0.05), (2.0, 0.01)], [(1.0, 0.03), (10.0, 0.004)],
              [(2.0, 0.002)]]  # fmt: skip
    assert [list(zip(*ln.get_data(), strict=True)) for ln in steps] == fronts


def test_points_without_a_positive_cost_are_left_out_and_said() -> None:
    rows = [_row(PERIODIC[0], 0.0, 10.0, 0.0, 0.003), _row(STATIC[0], 0.0, 2.0, 0.0, 0.01)]
    fig = pareto.pareto_figure(rows, [("trigger", [PERIODIC[0], STATIC[0]])])
    assert not fig.axes[1].containers and len(fig.axes[0].containers) == 2
    assert "2 point(s) without a positive airtime_per_s left out" in fig.texts[0].get_text()


def test_the_figure_is_wanted_when_the_rate_varies_and_the_error_is_there() -> None:
    runs = [{"msgs_per_s": 10.0}, {"msgs_per_s": 1.0}]
    assert pareto.wanted(runs, SUMMARY)
    assert not pareto.wanted([{"msgs_per_s": 10.0}] * 2, SUMMARY)
    assert not pareto.wanted(runs, [{"coord_err_rms_mean": math.nan}])


def test_the_shipped_sweep_has_the_size_its_header_states() -> None:
    """15 schemes x 2 losses x 3 replications = 90 runs; 4 rules x 2 losses = 8 series; every
    periodic entry's minimum interval is a whole number of check periods dividing the window."""
    spec = load_sweep("sweep_pareto")
    assert (spec.size, spec.replications, len(points(spec))) == (30, 3, 90)
    triggers = dict(spec.grid)["trigger"]
    rules = [pareto.scheme({"trigger": t}, ["trigger"])[0][1] for t in triggers]
    assert [rules.count(r) for r in ("periodic", "static", "progress", "dynamic")] == [6, 3, 3, 3]
    window = 55.0 - spec.settle_s
    for t in triggers:
        gap = t.get("min_interval_s", 0.0)
        assert round(gap / 0.1, 9) % 1 == 0 and round(window / max(gap, 0.1), 9) % 1 == 0
