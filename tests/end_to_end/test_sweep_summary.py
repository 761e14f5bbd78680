"""A sweep's statistics over replications, on hand-made results rows (no runs): the t interval
covers the true mean at its nominal rate and matches the tabulated quantiles; summary.csv's means
and standard deviations are numpy's over the successful runs of each grid point; paired.csv's
interval is the interval of the per-replication differences; a compare key that is not swept is
refused in one line; the figures draw the summary's interval as the band and group their lines by
every swept key."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from coordinator.plots import sweep as plots
from coordinator.studies.statistics import MeanCI
from coordinator.sweep.spec import SweepError, parse_sweep, sweep_toml
from coordinator.sweep.summary import (
    PAIRED,
    SUMMARY,
    metric_names,
    paired_rows,
    point_keys,
    replication_keys,
    summary_rows,
    write_summary,
)

#: t_{0.975, ν} from a printed table (NIST/SEMATECH e-Handbook, Table 1.3.6.7.2), ν = 2, 3 and 9.
T975 = {2: 4.303, 3: 3.182, 9: 2.262}


def test_t_interval_is_mean_plus_minus_the_tabulated_quantile() -> None:
    """x̄ ± t_{0.975, n−1} · s/√n, against the printed quantiles (three decimals: 5e-4 of s/√n)."""
    st = MeanCI.of([1.0, 2.0, 3.0, 4.0])
    s = math.sqrt(sum((v - 2.5) ** 2 for v in (1, 2, 3, 4)) / 3)
    assert st.n == 4 and st.mean == 2.5 and st.std == pytest.approx(s, rel=1e-12)
    half = T975[3] * s / 2
    assert st.ci_low == pytest.approx(2.5 - half, abs=5e-4 * s / 2)
    assert st.ci_high == pytest.approx(2.5 + half, abs=5e-4 * s / 2)
    ten = np.arange(10.0) ** 1.5
    st10 = MeanCI.of(ten)
    assert (st10.ci_high - st10.mean) / (ten.std(ddof=1) / math.sqrt(10)) == pytest.approx(T975[9], abs=5e-4)


@pytest.mark.parametrize("n", [2, 3, 10, 100])
def test_the_quantile_is_scipy_stats_t(n: int) -> None:
    from scipy import stats

    x = np.linspace(0.0, 1.0, n) ** 2
    st = MeanCI.of(x)
    lo, hi = stats.t.interval(0.95, n - 1, loc=x.mean(), scale=stats.sem(x))
    assert st.ci_low == pytest.approx(lo, rel=1e-13) and st.ci_high == pytest.approx(hi, rel=1e-13)


def test_one_value_has_no_spread_and_none_no_mean() -> None:
    one, none = MeanCI.of([0.3, math.nan]), MeanCI.of([])
    assert one.n == 1 and one.mean == 0.3
    assert math.isnan(one.std) and math.isnan(one.ci_low) and math.isnan(one.ci_high)
    assert none.n == 0 and all(math.isnan(v) for v in (none.mean, none.std, none.ci_low, none.ci_high))


def test_t_interval_covers_the_true_mean_at_its_nominal_rate() -> None:
    """2000 sets of 10 normal samples: the 95 % interval holds the mean in 95 % ± 3σ of them."""
    rng = np.random.default_rng(20250)
    sets, mu = 2000, 3.0
    hits = 0
    for x in rng.normal(mu, 2.0, size=(sets, 10)):
        st = MeanCI.of(x)
        hits += st.ci_low <= mu <= st.ci_high
    sigma = math.sqrt(0.95 * 0.05 / sets)
    assert abs(hits / sets - 0.95) < 3 * sigma, hits / sets


KEYS = ["trigger.rule", "channel.drop_prob"]
COLUMNS = ["run", *KEYS, "replication", "seed", "dist_err_rms", "delivery", "wall_s", "error"]
RULES, DROPS = ["static", "progress", "dynamic"], [0.0, 0.5]


def _rows(reps: int = 4, seed: int = 7) -> list[dict[str, Any]]:
    """Hand-made results rows: 3 rules × 2 loss probabilities × ``reps`` replications."""
    rng = np.random.default_rng(seed)
    rows = []
    for i, (rule, p, rep) in enumerate((a, b, c) for a in RULES for b in DROPS for c in range(reps)):
        level = RULES.index(rule) + 10 * p
        rows.append({
            "run": f"r{i:03d}", "trigger.rule": rule, "channel.drop_prob": p, "replication": rep,
            "seed": 100 + rep, "dist_err_rms": level + rng.normal(0, 0.3) + 0.1 * rep,
            "delivery": 1 - p + rng.normal(0, 0.01), "wall_s": 1.0, "error": "",
        })  # fmt: skip
    rows[5] = {
        **{k: rows[5][k] for k in ("run", *KEYS, "replication", "seed")},
        "error": "RuntimeError: boom",
    }
    rows[9]["delivery"] = math.nan  # a metric one run does not have
    return rows


def test_replication_axis_and_metrics_are_told_apart() -> None:
    assert replication_keys(COLUMNS) == ["replication"]
    assert replication_keys(["run", "a", "run.seed", "x"]) == ["run.seed"]
    assert point_keys(["a", "run.seed", "b"]) == ["a", "b"]
    assert metric_names(COLUMNS, KEYS) == ["dist_err_rms", "delivery"]


def test_summary_means_and_stds_are_numpys_over_the_successful_runs() -> None:
    rows = _rows()
    summary = summary_rows(rows, KEYS, ["dist_err_rms", "delivery"])
    assert [(r["trigger.rule"], r["channel.drop_prob"]) for r in summary] == [
        (a, b) for a in RULES for b in DROPS
    ]
    for s in summary:
        runs = [
            r
            for r in rows
            if r["trigger.rule"] == s["trigger.rule"] and r["channel.drop_prob"] == s["channel.drop_prob"]
        ]
        ok = [r for r in runs if not r["error"]]
        assert (s["n"], s["n_failed"]) == (len(ok), len(runs) - len(ok))
        for m in ("dist_err_rms", "delivery"):
            x = np.array([r[m] for r in ok])
            x = x[np.isfinite(x)]
            assert s[f"{m}_mean"] == pytest.approx(x.mean(), rel=1e-12)
            assert s[f"{m}_std"] == pytest.approx(x.std(ddof=1), rel=1e-12)
            st = MeanCI.of(x)
            assert (s[f"{m}_ci_low"], s[f"{m}_ci_high"]) == (st.ci_low, st.ci_high)
    assert [s["n"] for s in summary] == [4, 3, 4, 4, 4, 4]


def test_seeds_swept_in_the_grid_are_the_replications() -> None:
    """Today's sweeps replicate by listing seeds in [grid] "run.seed": those rows are one point."""
    rows = [{"run": f"r{i}", "a": a, "run.seed": s, "m": float(10 * a + s), "error": ""} for i, (a, s) in
            enumerate((a, s) for a in (1, 2) for s in (0, 1, 2))]  # fmt: skip
    keys = point_keys(["a", "run.seed"])
    summary = summary_rows(
        rows, keys, metric_names(["run", "a", "run.seed", "m", "error"], ["a", "run.seed"])
    )
    assert [(s["a"], s["n"], s["m_mean"], s["m_std"]) for s in summary] == [
        (1, 3, 11.0, 1.0),
        (2, 3, 21.0, 1.0),
    ]


def _run(rows: list[dict[str, Any]], rule: str, p: float, rep: int) -> dict[str, Any]:
    (hit,) = [
        x for x in rows if (x["trigger.rule"], x["channel.drop_prob"], x["replication"]) == (rule, p, rep)
    ]
    return hit


def test_paired_interval_is_the_interval_of_the_differences() -> None:
    rows = _rows()
    paired = paired_rows(rows, KEYS, "trigger.rule", RULES, ["dist_err_rms", "delivery"], ["replication"])
    assert [(r["trigger.rule"], r["channel.drop_prob"], r["baseline"]) for r in paired] == [
        (v, p, "static") for p in DROPS for v in RULES[1:]
    ]
    for r in paired:
        p = r["channel.drop_prob"]
        pairs = [(_run(rows, r["trigger.rule"], p, k), _run(rows, "static", p, k)) for k in range(4)]
        pairs = [(a, b) for a, b in pairs if not a["error"] and not b["error"]]
        assert r["n"] == len(pairs) and r["n_failed"] == 4 - len(pairs)
        for m in ("dist_err_rms", "delivery"):
            d = np.array([a[m] - b[m] for a, b in pairs])
            d = d[np.isfinite(d)]
            half = T975[d.size - 1] * d.std(ddof=1) / math.sqrt(d.size)  # by hand, the table's t
            assert r[f"{m}_diff_mean"] == pytest.approx(d.mean(), rel=1e-12)
            assert r[f"{m}_diff_ci_high"] - d.mean() == pytest.approx(half, rel=2e-4)
            assert d.mean() - r[f"{m}_diff_ci_low"] == pytest.approx(half, rel=2e-4)
    # drop 0.5, replication 1 of "static" failed: both comparisons at 0.5 lose that pair; one
    # delivery of "progress" at 0 is NaN: that difference is left out
    assert [r["n"] for r in paired] == [4, 4, 3, 3]
    assert math.isnan(_run(rows, "progress", 0.0, 1)["delivery"])


def test_pairs_are_matched_by_replication_not_by_order() -> None:
    rows = [{"run": f"r{i}", "k": k, "replication": rep, "m": float(10 * k + rep), "error": ""}
            for i, (k, rep) in enumerate([(0, 0), (0, 1), (0, 2), (1, 2), (1, 0), (1, 1)])]  # fmt: skip
    (r,) = paired_rows(rows, ["k"], "k", [0, 1], ["m"], ["replication"])
    assert (r["n"], r["m_diff_mean"], r["m_diff_ci_low"], r["m_diff_ci_high"]) == (3, 10.0, 10.0, 10.0)


def test_write_summary_writes_both_tables(tmp_path: Path) -> None:
    rows = _rows(reps=2)
    summary, paths = write_summary(tmp_path, rows, COLUMNS, KEYS, ("channel.drop_prob", DROPS))
    assert paths == [tmp_path / SUMMARY, tmp_path / PAIRED]
    with (tmp_path / SUMMARY).open(newline="") as f:
        table = list(csv.DictReader(f))
    assert list(table[0])[:4] == [*KEYS, "n", "n_failed"]
    assert list(table[0])[4:8] == [
        "dist_err_rms_mean",
        "dist_err_rms_std",
        "dist_err_rms_ci_low",
        "dist_err_rms_ci_high",
    ]
    assert [float(t["dist_err_rms_mean"]) for t in table] == [s["dist_err_rms_mean"] for s in summary]
    with (tmp_path / PAIRED).open(newline="") as f:
        paired = list(csv.DictReader(f))
    assert [(p["trigger.rule"], p["channel.drop_prob"], p["baseline"]) for p in paired] == [
        (r, "0.5", "0.0") for r in RULES
    ]
    (tmp_path / "one").mkdir()
    one, _ = write_summary(tmp_path / "one", [rows[0]], COLUMNS, KEYS)
    assert one[0]["n"] == 1 and math.isnan(one[0]["dist_err_rms_std"])
    assert not (tmp_path / "one" / PAIRED).exists()


SWEEP = {"base": "case2", "grid": {"trigger.rule": ["static", "progress"], "run.seed": [0, 1]}}


@pytest.mark.parametrize(
    ("compare", "says"),
    [
        ("channel.drop_prob", "analysis.compare: 'channel.drop_prob' is not swept"),
        ("run.seed", "analysis.compare: 'run.seed' is the replication axis"),
        ("channel.latency_s", "analysis.compare: 'channel.latency_s' has one value"),
    ],
)
def test_a_compare_key_that_is_not_a_swept_one_is_refused(compare: str, says: str) -> None:
    raw = {**SWEEP, "grid": {**SWEEP["grid"], "channel.latency_s": [0.5]}, "analysis": {"compare": compare}}
    with pytest.raises(SweepError) as err:
        parse_sweep(raw)
    assert str(err.value).startswith(f"sweep: {says}; compare a swept key") and "\n" not in str(err.value)
    assert "['trigger.rule', 'channel.latency_s']" in str(err.value)


def test_compare_is_kept_in_the_resolved_sweep() -> None:
    spec = parse_sweep({**SWEEP, "analysis": {"compare": "trigger.rule"}})
    assert spec.compare == "trigger.rule"
    assert 'compare = "trigger.rule"' in sweep_toml(spec)
    assert "compare" not in sweep_toml(parse_sweep(SWEEP))


def _summary_of(grid: list[tuple[str, list[Any]]], reps: int = 3) -> list[dict[str, Any]]:
    rng = np.random.default_rng(3)
    keys = [k for k, _ in grid]
    rows = []
    for i, combo in enumerate(itertools.product(*(v for _, v in grid), range(reps))):
        values = dict(zip([*keys, "replication"], combo, strict=True))
        metrics = {
            "s_tilde_rms": rng.uniform(0.1, 1),
            "dist_err_rms": rng.uniform(1, 2),
            "delivery": rng.uniform(0.5, 1),
        }
        rows.append({"run": f"r{i}", **values, **metrics, "error": ""})
    return summary_rows(rows, keys, ["s_tilde_rms", "dist_err_rms", "delivery"])


def test_the_band_is_the_summarys_interval() -> None:
    grid = [("channel.drop_prob", [0.0, 0.2, 0.4]), ("channel.latency_s", [0.0, 1.0])]
    summary = _summary_of(grid)
    fig = plots.error_vs_key_figure(summary, grid, "channel.drop_prob")
    ax = fig.axes[1]  # the distance error
    assert ax.get_ylabel() == "RMS distance error (m)"
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == len(ax.lines) == 2
    for lat, band, line in zip([0.0, 1.0], bands, ax.lines, strict=True):
        assert line.get_label() == f"latency_s = {lat:g}"
        mine = [s for s in summary if s["channel.latency_s"] == lat]
        assert np.array_equal(line.get_ydata(), [s["dist_err_rms_mean"] for s in mine])
        xy = band.get_paths()[0].vertices
        for x, s in zip([0.0, 0.2, 0.4], mine, strict=True):
            ys = xy[np.isclose(xy[:, 0], x), 1]
            assert ys.min() == pytest.approx(s["dist_err_rms_ci_low"], rel=1e-12)
            assert ys.max() == pytest.approx(s["dist_err_rms_ci_high"], rel=1e-12)
            assert s["dist_err_rms_ci_low"] < s["dist_err_rms_mean"] < s["dist_err_rms_ci_high"]
    assert "mean of n = 3 replications, band: 95 % t interval" in fig.get_suptitle()


def test_lines_are_grouped_by_every_other_key() -> None:
    """Three keys: against the first, one row of panels per value of the second, one line per
    value of the third; four: lines named by two keys, cut to MAX_LINES."""
    grid = [
        ("trigger.c0", [0.0, 0.1]),
        ("trigger.rule", ["static", "progress"]),
        ("channel.comm_period", [0.1, 0.3, 1.0]),
    ]
    summary = _summary_of(grid, reps=2)
    fig = plots.error_vs_key_figure(summary, grid, "trigger.c0")
    assert len(fig.axes) == 2 * 2
    for ax, rule in zip(fig.axes[::2], ["static", "progress"], strict=True):
        assert ax.get_title() == f"rule = {rule}"
        assert [ln.get_label() for ln in ax.lines] == [f"comm_period = {p:g}" for p in (0.1, 0.3, 1.0)]
        for ln, p in zip(ax.lines, (0.1, 0.3, 1.0), strict=True):
            mine = [s for s in summary if s["trigger.rule"] == rule and s["channel.comm_period"] == p]
            assert np.array_equal(ln.get_ydata(), [s["s_tilde_rms_mean"] for s in mine])
    grid4 = [*grid, ("channel.latency_s", [0.0, 0.5, 1.0, 2.0])]
    fig4 = plots.error_vs_key_figure(_summary_of(grid4, reps=1), grid4, "trigger.c0")
    labels = [ln.get_label() for ln in fig4.axes[0].lines]
    assert len(labels) == plots.MAX_LINES and labels[:2] == [
        "comm_period = 0.1, latency_s = 0",
        "comm_period = 0.1, latency_s = 0.5",
    ]
    assert "the first 8 of 12 lines shown" in fig4.get_suptitle()
    assert "one run per point, no interval" in fig4.get_suptitle()


def test_the_runs_against_their_rate_are_grouped_by_every_key_but_the_last(tmp_path: Path) -> None:
    grid = [
        ("trigger.rule", ["static", "progress"]),
        ("trigger.c0", [0.0, 0.1]),
        ("channel.comm_period", [0.1, 1.0]),
    ]
    rows = [{"run": f"r{i}", "trigger.rule": a, "trigger.c0": b, "channel.comm_period": c, "replication": k,
             "msgs_per_s": 1 / c + b + k, "dist_err_rms": 1 + c + k / 10, "error": ""}
            for i, (a, b, c, k) in enumerate(itertools.product(*(v for _, v in grid), range(2)))]  # fmt: skip
    summary = summary_rows(rows, [k for k, _ in grid], ["msgs_per_s", "dist_err_rms"])
    fig = plots.error_vs_messages_figure(rows, summary, grid)
    assert [ax.get_title() for ax in fig.axes] == ["rule = static", "rule = progress"]
    dots = [ln for ln in fig.axes[0].lines if ln.get_linestyle() == "None"]
    assert [ln.get_label() for ln in dots] == ["c0 = 0", "c0 = 0.1"]
    assert all(len(ln.get_xdata()) == 4 for ln in dots)  # two comm periods × two replications
    joined = [ln for ln in fig.axes[0].lines if ln.get_linestyle() != "None"]
    assert np.allclose(joined[1].get_xdata(), [10.6, 1.6]) and np.allclose(
        joined[1].get_ydata(), [1.15, 2.05]
    )
    paths = plots.plot_sweep(rows, summary, grid, {}, tmp_path)
    assert {p.name for p in paths} == {
        "error_vs_trigger.rule.png", "error_vs_trigger.c0.png", "error_vs_channel.comm_period.png",
        "heatmap_trigger.rule_trigger.c0.png", "delivery_ratio.png", "aoi_hist.png",
        "error_vs_messages.png", "inter_event_times.png",
    }  # fmt: skip
