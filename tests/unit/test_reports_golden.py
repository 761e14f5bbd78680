"""Golden outputs of the report entry points: the content of metrics.json and comparison.md.

The synthetic runs are built by the trajectory generators of ``test_analysis`` and
``test_formation_analysis``; the expected values below are the reports' output for them, so that
any change of a key, of the order of keys, of a number or of a word of comparison.md is seen. Keys,
their order and the Markdown text are compared exactly, floats to a relative 1e-12 (the last bits of
a sum may differ between numpy builds).
"""

from __future__ import annotations

import json
from typing import Any

import pytest
from test_analysis import TAU, make_traj
from test_formation_analysis import IOTAS, SW, make_formation

from coordinator.studies.formation.markdown import formation_comparison_markdown
from coordinator.studies.formation.metrics import formation_record
from coordinator.studies.observers.markdown import comparison_markdown
from coordinator.studies.observers.metrics import ObserverMetrics, observer_metrics


def _flat(x: Any, prefix: str = "") -> list[tuple[str, object]]:
    """Leaves of a JSON value as ("key/key/...", value) in document order; an empty dict is a leaf."""
    if isinstance(x, dict):
        out: list[tuple[str, object]] = []
        for k, v in x.items():
            out += _flat(v, f"{prefix}/{k}" if prefix else k)
        return out or [(prefix, {})]
    return [(prefix, x)]


def _assert_json_equal(metrics: dict[str, Any], expected: list[tuple[str, object]]) -> None:
    got = _flat(json.loads(json.dumps(metrics, allow_nan=False)))
    assert [k for k, _ in got] == [k for k, _ in expected]
    for (key, value), (_, want) in zip(got, expected, strict=True):
        if isinstance(want, float):
            assert value == pytest.approx(want, rel=1e-12, abs=1e-300), key
        else:
            assert value == want, key


def observer_runs() -> dict[str, ObserverMetrics]:
    """FOSMO < SMO < NDO in estimation and position error; the NDO degrades after 100 s."""
    return {
        "fosmo": observer_metrics(make_traj(err=(0.001,) * 3), TAU),
        "smo": observer_metrics(make_traj(err=(0.002,) * 3, ye_after20=0.45), TAU),
        "ndo": observer_metrics(make_traj(err=(0.003, 0.003, 0.05), ye_after20=0.6), TAU),
    }


def formation_runs() -> dict[str, dict[str, Any]]:
    """Law B holds the triangle with a small s̃; law A lets F1 lag 8 m with a steady s̃ of 0.2 rad."""
    b = make_formation(s_tilde={"f1": {(230.0, 300.0): 0.02}, "f2": {(230.0, 300.0): -0.02}})
    a = make_formation(f1_lag=8.0, s_tilde={"f1": {(230.0, 300.0): 0.2}, "f2": {(230.0, 300.0): -0.2}})
    return {
        "B-tanh": formation_record(b, IOTAS, SW).as_dict(),
        "A-tanh": formation_record(a, IOTAS, SW).as_dict(),
    }


def test_observer_metrics_json() -> None:
    _assert_json_equal(observer_runs()["ndo"].as_dict(), OBSERVER_METRICS_NDO)


def test_observer_markdown() -> None:
    assert comparison_markdown(observer_runs()) == "\n".join(OBSERVER_MARKDOWN)


def test_formation_metrics_json() -> None:
    _assert_json_equal(formation_runs()["A-tanh"], FORMATION_METRICS_A)


def test_formation_markdown() -> None:
    assert formation_comparison_markdown(formation_runs()) == "\n".join(FORMATION_MARKDOWN)


def test_formation_markdown_of_a_run_that_ends_after_the_switch() -> None:
    short = formation_record(make_formation(t_end=160.0), IOTAS, SW).as_dict()
    assert formation_comparison_markdown({"B-tanh": short}) == "\n".join(FORMATION_MARKDOWN_SHORT)


# ------------------------------------------------------------------------------ expected values

OBSERVER_METRICS_NDO: list[tuple[str, object]] = [
    ("path_error/0-20/x_e/max", 44.7),
    ("path_error/0-20/x_e/rms", 44.7),
    ("path_error/0-20/y_e/max", 40.0),
    ("path_error/0-20/y_e/rms", 40.0),
    ("path_error/0-20/z_e/max", 7.1),
    ("path_error/0-20/z_e/rms", 7.099999999999999),
    ("path_error/20-50/x_e/max", 0.003),
    ("path_error/20-50/x_e/rms", 0.003),
    ("path_error/20-50/y_e/max", 0.6),
    ("path_error/20-50/y_e/rms", 0.5999999999999999),
    ("path_error/20-50/z_e/max", 0.1),
    ("path_error/20-50/z_e/rms", 0.10000000000000003),
    ("path_error/50-100/x_e/max", 0.003),
    ("path_error/50-100/x_e/rms", 0.003),
    ("path_error/50-100/y_e/max", 0.6),
    ("path_error/50-100/y_e/rms", 0.6),
    ("path_error/50-100/z_e/max", 0.1),
    ("path_error/50-100/z_e/rms", 0.10000000000000002),
    ("path_error/100-150/x_e/max", 0.003),
    ("path_error/100-150/x_e/rms", 0.003),
    ("path_error/100-150/y_e/max", 0.6),
    ("path_error/100-150/y_e/rms", 0.6),
    ("path_error/100-150/z_e/max", 0.1),
    ("path_error/100-150/z_e/rms", 0.10000000000000002),
    ("path_error/150-200/x_e/max", 0.003),
    ("path_error/150-200/x_e/rms", 0.003),
    ("path_error/150-200/y_e/max", 0.6),
    ("path_error/150-200/y_e/rms", 0.6),
    ("path_error/150-200/z_e/max", 0.1),
    ("path_error/150-200/z_e/rms", 0.10000000000000002),
    ("surge_error/0-20/max", 1.275),
    ("surge_error/0-20/rms", 0.28581170973955716),
    ("surge_error/20-50/max", 5.7884910447114635e-05),
    ("surge_error/20-50/rms", 1.0594722104120416e-05),
    ("surge_error/50-100/max", 1.7707169064351547e-11),
    ("surge_error/50-100/rms", 2.5104289937110577e-12),
    ("surge_error/100-150/max", 0.0),
    ("surge_error/100-150/rms", 0.0),
    ("surge_error/150-200/max", 0.0),
    ("surge_error/150-200/rms", 0.0),
    ("observer_error_rms/u/all", 0.10738049327946093),
    ("observer_error_rms/u/excluding_jumps", 0.03587245528737161),
    ("observer_error_rms/q/all", 0.10738049327946093),
    ("observer_error_rms/q/excluding_jumps", 0.03587245528737161),
    ("observer_error_rms/r/all", 0.10738049327946093),
    ("observer_error_rms/r/excluding_jumps", 0.03587245528737161),
    ("observer_error_max_excluding_jumps/u", 0.050000000000000044),
    ("observer_error_max_excluding_jumps/q", 0.050000000000000044),
    ("observer_error_max_excluding_jumps/r", 0.050000000000000044),
    ("observer_error_rms_segments/u/5-50", 0.003000000000000001),
    ("observer_error_rms_segments/u/51-100", 0.0030000000000000014),
    ("observer_error_rms_segments/u/101-200", 0.050000000000000024),
    ("observer_error_rms_segments/q/5-50", 0.003000000000000001),
    ("observer_error_rms_segments/q/51-100", 0.0030000000000000014),
    ("observer_error_rms_segments/q/101-200", 0.050000000000000024),
    ("observer_error_rms_segments/r/5-50", 0.003000000000000001),
    ("observer_error_rms_segments/r/51-100", 0.0030000000000000014),
    ("observer_error_rms_segments/r/101-200", 0.050000000000000024),
    ("final/t", 199.99),
    ("final/alpha_hat", -0.049),
    ("final/beta_hat", -0.174),
    ("final/u", 2.55),
    ("tau_max/tau_X", 2500.0),
    ("tau_max/tau_M", 2600.0),
    ("tau_max/tau_N", 2300.0),
    ("surge_settling_s", 6.44),
    ("run/t_first", 0.0),
    ("run/t_last", 199.99),
    ("run/n_samples", 20000),
    ("run/dt", 0.00999999999999801),
    ("run/jumps", [50.0, 100.0]),
    ("run/jump_excl_s", 1.0),
    ("run/observer_t_start", 5.0),
]

FORMATION_METRICS_A: list[tuple[str, object]] = [
    ("s_tilde/f1/20-75/max", 0.0),
    ("s_tilde/f1/20-75/rms", 0.0),
    ("s_tilde/f1/75-150/max", 0.0),
    ("s_tilde/f1/75-150/rms", 0.0),
    ("s_tilde/f1/230-300/max", 0.2),
    ("s_tilde/f1/230-300/rms", 0.20000000000000004),
    ("s_tilde/f2/20-75/max", 0.0),
    ("s_tilde/f2/20-75/rms", 0.0),
    ("s_tilde/f2/75-150/max", 0.0),
    ("s_tilde/f2/75-150/rms", 0.0),
    ("s_tilde/f2/230-300/max", 0.2),
    ("s_tilde/f2/230-300/rms", 0.20000000000000004),
    ("path_error/leader/0-20/max", 4.1),
    ("path_error/leader/0-20/rms", 1.1334087308493632),
    ("path_error/leader/130-150/max", 0.09999780147841181),
    ("path_error/leader/130-150/rms", 0.07099599112956492),
    ("path_error/leader/150-170/max", 0.4148195399927309),
    ("path_error/leader/150-170/rms", 0.201535392908304),
    ("path_error/leader/230-300/max", 0.09999951684647371),
    ("path_error/leader/230-300/rms", 0.07049739012107721),
    ("path_error/f1/0-20/max", 8.1),
    ("path_error/f1/0-20/rms", 2.246081092690991),
    ("path_error/f1/130-150/max", 0.09999780147841181),
    ("path_error/f1/130-150/rms", 0.07099599112956492),
    ("path_error/f1/150-170/max", 3.592056356115546),
    ("path_error/f1/150-170/rms", 0.40824045710470996),
    ("path_error/f1/230-300/max", 0.09999951684647371),
    ("path_error/f1/230-300/rms", 0.07049739012107721),
    ("path_error/f2/0-20/max", 7.1),
    ("path_error/f2/0-20/rms", 1.9677985422953521),
    ("path_error/f2/130-150/max", 0.09999780147841181),
    ("path_error/f2/130-150/rms", 0.07099599112956492),
    ("path_error/f2/150-170/max", 2.875525045541743),
    ("path_error/f2/150-170/rms", 0.34555075718571526),
    ("path_error/f2/230-300/max", 0.09999951684647371),
    ("path_error/f2/230-300/rms", 0.07049739012107721),
    ("path_error_components/leader/0-20/x_e", 0.01),
    ("path_error_components/leader/0-20/y_e", 4.1),
    ("path_error_components/leader/0-20/z_e", 0.02),
    ("path_error_components/leader/130-150/x_e", 0.009999780147841182),
    ("path_error_components/leader/130-150/y_e", 0.09999780147841181),
    ("path_error_components/leader/130-150/z_e", 0.019999560295682364),
    ("path_error_components/leader/150-170/x_e", 0.009999984223549769),
    ("path_error_components/leader/150-170/y_e", 0.0999998422354977),
    ("path_error_components/leader/150-170/z_e", 0.4148195399927309),
    ("path_error_components/leader/230-300/x_e", 0.00999995168464737),
    ("path_error_components/leader/230-300/y_e", 0.09999951684647371),
    ("path_error_components/leader/230-300/z_e", 0.020051863408059905),
    ("path_error_components/f1/0-20/x_e", 0.01),
    ("path_error_components/f1/0-20/y_e", 8.1),
    ("path_error_components/f1/0-20/z_e", 0.02),
    ("path_error_components/f1/130-150/x_e", 0.009999780147841182),
    ("path_error_components/f1/130-150/y_e", 0.09999780147841181),
    ("path_error_components/f1/130-150/z_e", 0.019999560295682364),
    ("path_error_components/f1/150-170/x_e", 3.592056356115546),
    ("path_error_components/f1/150-170/y_e", 0.0999998422354977),
    ("path_error_components/f1/150-170/z_e", 0.4148195399927309),
    ("path_error_components/f1/230-300/x_e", 0.00999995168464737),
    ("path_error_components/f1/230-300/y_e", 0.09999951684647371),
    ("path_error_components/f1/230-300/z_e", 0.020051863408059905),
    ("path_error_components/f2/0-20/x_e", 0.01),
    ("path_error_components/f2/0-20/y_e", 7.1),
    ("path_error_components/f2/0-20/z_e", 0.02),
    ("path_error_components/f2/130-150/x_e", 0.009999780147841182),
    ("path_error_components/f2/130-150/y_e", 0.09999780147841181),
    ("path_error_components/f2/130-150/z_e", 0.019999560295682364),
    ("path_error_components/f2/150-170/x_e", 2.875525045541743),
    ("path_error_components/f2/150-170/y_e", 0.0999998422354977),
    ("path_error_components/f2/150-170/z_e", 0.4148195399927309),
    ("path_error_components/f2/230-300/x_e", 0.00999995168464737),
    ("path_error_components/f2/230-300/y_e", 0.09999951684647371),
    ("path_error_components/f2/230-300/z_e", 0.020051863408059905),
    ("switch_peak/f1", 3.592056356115546),
    ("switch_peak/f2", 2.875525045541743),
    ("distances/leader-f1/100-150/min", 5.0),
    ("distances/leader-f1/100-150/max", 5.0),
    ("distances/leader-f1/100-150/target", 5.0),
    ("distances/leader-f1/230-300/min", 13.928388277184089),
    ("distances/leader-f1/230-300/max", 13.928388277184148),
    ("distances/leader-f1/230-300/target", 7.0710678118654755),
    ("distances/leader-f1/at_end/t", 299.90000000000003),
    ("distances/leader-f1/at_end/value", 13.928388277184105),
    ("distances/leader-f1/at_end/target", 7.0710678118654755),
    ("distances/leader-f1/at_end/error", 6.8573204653186295),
    ("distances/leader-f2/100-150/min", 5.0),
    ("distances/leader-f2/100-150/max", 5.0),
    ("distances/leader-f2/100-150/target", 5.0),
    ("distances/leader-f2/230-300/min", 7.071067811865448),
    ("distances/leader-f2/230-300/max", 7.071067811865503),
    ("distances/leader-f2/230-300/target", 7.0710678118654755),
    ("distances/leader-f2/at_end/t", 299.90000000000003),
    ("distances/leader-f2/at_end/value", 7.071067811865472),
    ("distances/leader-f2/at_end/target", 7.0710678118654755),
    ("distances/leader-f2/at_end/error", -3.552713678800501e-15),
    ("distances/f1-f2/100-150/min", 10.0),
    ("distances/f1-f2/100-150/max", 10.0),
    ("distances/f1-f2/100-150/target", 10.0),
    ("distances/f1-f2/230-300/min", 12.806248474865649),
    ("distances/f1-f2/230-300/max", 12.806248474865747),
    ("distances/f1-f2/230-300/target", 10.0),
    ("distances/f1-f2/at_end/t", 299.90000000000003),
    ("distances/f1-f2/at_end/value", 12.80624847486569),
    ("distances/f1-f2/at_end/target", 10.0),
    ("distances/f1-f2/at_end/error", 2.80624847486569),
    ("targets/0/leader-f1", 5.0),
    ("targets/0/leader-f2", 5.0),
    ("targets/0/f1-f2", 10.0),
    ("targets/1/leader-f1", 7.0710678118654755),
    ("targets/1/leader-f2", 7.0710678118654755),
    ("targets/1/f1-f2", 10.0),
    ("mean_surge/leader/20-75", 2.5),
    ("mean_surge/leader/75-150", 2.5),
    ("mean_surge/leader/230-300", 2.5),
    ("mean_surge/f1/20-75", 2.5700000000000003),
    ("mean_surge/f1/75-150", 2.45),
    ("mean_surge/f1/230-300", 2.7619689031960912),
    ("mean_surge/f2/20-75", 2.4299999999999997),
    ("mean_surge/f2/75-150", 2.55),
    ("mean_surge/f2/230-300", 2.3011168785806793),
    ("surge_range/f1/75-150/min", 2.050789308628691),
    ("surge_range/f1/75-150/max", 2.8492106913713093),
    ("surge_range/f2/75-150/min", 2.1507893086286907),
    ("surge_range/f2/75-150/max", 2.949210691371309),
    ("circle_radius/leader/230-300", 60.00000000000023),
    ("circle_radius/f1/230-300", 66.28725367670653),
    ("circle_radius/f2/230-300", 55.22680508593658),
    ("observer_error_rms/leader/230-300/u", 0.0030000000000000005),
    ("observer_error_rms/leader/230-300/q", 0.0030000000000000005),
    ("observer_error_rms/leader/230-300/r", 0.0030000000000000005),
    ("observer_error_rms/f1/230-300/u", 0.0030000000000000005),
    ("observer_error_rms/f1/230-300/q", 0.0030000000000000005),
    ("observer_error_rms/f1/230-300/r", 0.0030000000000000005),
    ("observer_error_rms/f2/230-300/u", 0.0030000000000000005),
    ("observer_error_rms/f2/230-300/q", 0.0030000000000000005),
    ("observer_error_rms/f2/230-300/r", 0.0030000000000000005),
    ("max_observer_error_after_switch/leader/u", 0.30000000000000004),
    ("max_observer_error_after_switch/leader/q", 0.30000000000000004),
    ("max_observer_error_after_switch/leader/r", 0.30000000000000004),
    ("max_observer_error_after_switch/f1/u", 0.30000000000000004),
    ("max_observer_error_after_switch/f1/q", 0.30000000000000004),
    ("max_observer_error_after_switch/f1/r", 0.30000000000000004),
    ("max_observer_error_after_switch/f2/u", 0.30000000000000004),
    ("max_observer_error_after_switch/f2/q", 0.30000000000000004),
    ("max_observer_error_after_switch/f2/r", 0.30000000000000004),
    ("aoi/f1/mean", 0.04999999999999999),
    ("aoi/f1/max", 0.05),
    ("aoi/f1/median", 0.05),
    ("aoi/f1/p95", 0.05),
    ("aoi/f2/mean", 0.04999999999999999),
    ("aoi/f2/max", 0.05),
    ("aoi/f2/median", 0.05),
    ("aoi/f2/p95", 0.05),
    ("run/t_first", 0.0),
    ("run/t_last", 299.90000000000003),
    ("run/n_samples", 3000),
    ("run/dt", 0.09999999999999432),
    ("run/switch_time", 150.0),
    ("run/vehicles", ["leader", "f1", "f2"]),
    ("run/sample_period", None),
]

OBSERVER_MARKDOWN = (
    "# Case 1: observer comparison (docs/math.md §8, §13.1)",
    "",
    "## Path error y_e (m): max \\|y_e\\| / RMS per window",
    "",
    "| observer | 0-20 s | 20-50 s | 50-100 s | 100-150 s | 150-200 s |",
    "|---|---|---|---|---|---|",
    "| FOSMO | 40 / 40 | 0.3 / 0.3 | 0.3 / 0.3 | 0.3 / 0.3 | 0.3 / 0.3 |",
    "| SMO | 40 / 40 | 0.45 / 0.45 | 0.45 / 0.45 | 0.45 / 0.45 | 0.45 / 0.45 |",
    "| NDO | 40 / 40 | 0.6 / 0.6 | 0.6 / 0.6 | 0.6 / 0.6 | 0.6 / 0.6 |",
    "",
    "## Path error z_e (m): max \\|z_e\\| / RMS per window",
    "",
    "| observer | 0-20 s | 20-50 s | 50-100 s | 100-150 s | 150-200 s |",
    "|---|---|---|---|---|---|",
    "| FOSMO | 7.1 / 7.1 | 0.1 / 0.1 | 0.1 / 0.1 | 0.1 / 0.1 | 0.1 / 0.1 |",
    "| SMO | 7.1 / 7.1 | 0.1 / 0.1 | 0.1 / 0.1 | 0.1 / 0.1 | 0.1 / 0.1 |",
    "| NDO | 7.1 / 7.1 | 0.1 / 0.1 | 0.1 / 0.1 | 0.1 / 0.1 | 0.1 / 0.1 |",
    "",
    "## Estimation error G − Ĝ, channels u / q / r (m/s², rad/s², rad/s²), t > 5 s",
    "",
    (
        "Jump seconds: [j, j + 1) s after each disturbance jump (50, 100 s), where the error "
        "equals the jump of G."
    ),
    "",
    (
        "| observer | RMS, jumps excluded | RMS, all samples | max, jumps excluded | RMS 5-50 s | "
        "RMS 51-100 s | RMS 101-200 s |"
    ),
    "|---|---|---|---|---|---|---|",
    (
        "| FOSMO | 0.001 / 0.001 / 0.001 | 0.101 / 0.101 / 0.101 | 0.001 / 0.001 / 0.001 | 0.001 / "
        "0.001 / 0.001 | 0.001 / 0.001 / 0.001 | 0.001 / 0.001 / 0.001 |"
    ),
    (
        "| SMO | 0.002 / 0.002 / 0.002 | 0.101 / 0.101 / 0.101 | 0.002 / 0.002 / 0.002 | 0.002 / "
        "0.002 / 0.002 | 0.002 / 0.002 / 0.002 | 0.002 / 0.002 / 0.002 |"
    ),
    (
        "| NDO | 0.0359 / 0.0359 / 0.0359 | 0.107 / 0.107 / 0.107 | 0.05 / 0.05 / 0.05 | 0.003 / "
        "0.003 / 0.003 | 0.003 / 0.003 / 0.003 | 0.05 / 0.05 / 0.05 |"
    ),
    "",
    "## Surge, control effort, final estimates",
    "",
    (
        "| observer | surge settling, 2 % (s) | max \\|τ_X\\| (N) | max \\|τ_M\\| (N·m) | max "
        "\\|τ_N\\| (N·m) | final α̂ (rad) | final β̂ (rad) | final u (m/s) |"
    ),
    "|---|---|---|---|---|---|---|---|",
    "| FOSMO | 6.44 | 2500 | 2600 | 2300 | -0.049 | -0.174 | 2.55 |",
    "| SMO | 6.44 | 2500 | 2600 | 2300 | -0.049 | -0.174 | 2.55 |",
    "| NDO | 6.44 | 2500 | 2600 | 2300 | -0.049 | -0.174 | 2.55 |",
    "",
    "## Paper claims (docs/math.md §10, §13.1), checked from the metrics above",
    "",
    (
        "- **(a) Estimation error ranks FOSMO < SMO < NDO over the whole run (t > 5 s)** → "
        "**reproduced**. RMS of G − Ĝ, jump seconds excluded, FOSMO / SMO / NDO: u: 0.001 / 0.002 "
        "/ 0.0359 (holds; all samples 0.101 / 0.101 / 0.107, holds); q: 0.001 / 0.002 / 0.0359 "
        "(holds; all samples 0.101 / 0.101 / 0.107, holds); r: 0.001 / 0.002 / 0.0359 (holds; all "
        "samples 0.101 / 0.101 / 0.107, holds)."
    ),
    (
        "- **(b) Position errors differ between the methods after 20 s (paper: NDO largest)** → "
        "**reproduced**. They differ in max|y_e| 20-50 s, max|y_e| 50-100 s, max|y_e| 100-150 s, "
        "max|y_e| 150-200 s, ordered FOSMO / SMO / NDO; largest spread between FOSMO / SMO / NDO: "
        "0.3 m (50.0 %), at max|y_e| in 20-50 s."
    ),
    (
        "- **(c) The NDO's estimation degrades after 100 s** → **reproduced**. NDO RMS of G − Ĝ, "
        "jump seconds excluded: u: 101-200 s 0.05, larger than 5-50 s 0.003, 51-100 s 0.003; q: "
        "101-200 s 0.05, larger than 5-50 s 0.003, 51-100 s 0.003; r: 101-200 s 0.05, larger than "
        "5-50 s 0.003, 51-100 s 0.003."
    ),
    (
        "- **(d) All methods bring the vehicle onto the helix** → **reproduced**. Largest of "
        "max|x_e|, max|y_e|, max|z_e| in the last window (threshold 1 m): FOSMO 0.3 m (150-200 s), "
        "SMO 0.45 m (150-200 s), NDO 0.6 m (150-200 s)."
    ),
    (
        "- **(e) With the FOSMO the surge reaches its set point fastest (2 % band)** → **not "
        "reproduced**. Settling time: FOSMO 6.44 s, SMO 6.44 s, NDO 6.44 s."
    ),
    (
        "- **(f) The FOSMO's surge fluctuates least after 20 s; the SMO's and NDO's speed "
        "oscillations are strongest after 100 s** → **not reproduced**. Largest window max of |u − "
        "u_d| after 20 s: FOSMO 5.79e-05 m/s (in 20-50 s), SMO 5.79e-05 m/s (in 20-50 s), NDO "
        "5.79e-05 m/s (in 20-50 s); FOSMO least: no; the others peak after 100 s: no."
    ),
    "",
)

FORMATION_MARKDOWN = (
    "# Case 2: formation comparison (docs/math.md §9, §13.2)",
    "",
    (
        "Path error = max(\\|x_e\\|, \\|y_e\\|, \\|z_e\\|) per sample; windows [a, b) in s; "
        "observer errors in m/s² (u) and rad/s² (q, r). Windows the runs do not cover are left out."
    ),
    "",
    "| metric | B-tanh | A-tanh |",
    "|---|---|---|",
    "| max \\|s̃\\| F1 / F2, 20-75 s (rad) | 0 / 0 | 0 / 0 |",
    "| max \\|s̃\\| F1 / F2, 75-150 s (rad) | 0 / 0 | 0 / 0 |",
    "| max \\|s̃\\| F1 / F2, 230-300 s (rad) | 0.02 / 0.02 | 0.2 / 0.2 |",
    "| max path error L / F1 / F2, 0-20 s (m) | 4.10 / 8.10 / 7.10 | 4.10 / 8.10 / 7.10 |",
    ("| max path error L / F1 / F2, 130-150 s (before the switch) (m) | 0.1 / 0.1 / 0.1 | 0.1 / 0.1 / 0.1 |"),
    ("| max path error L / F1 / F2, 150-170 s (switch) (m) | 0.415 / 3.59 / 2.876 | 0.415 / 3.59 / 2.876 |"),
    "| max path error L / F1 / F2, 230-300 s (m) | 0.1 / 0.1 / 0.1 | 0.1 / 0.1 / 0.1 |",
    ("| RMS path error L / F1 / F2, 230-300 s (m) | 0.0705 / 0.0705 / 0.0705 | 0.0705 / 0.0705 / 0.0705 |"),
    (
        "| distances L–F1 / L–F2 / F1–F2, 100-150 s (target 5.00 / 5.00 / 10) (m) | 5.00–5.00 / "
        "5.00–5.00 / 10–10 | 5.00–5.00 / 5.00–5.00 / 10–10 |"
    ),
    (
        "| distances L–F1 / L–F2 / F1–F2, 230-300 s (target 7.07 / 7.07 / 10) (m) | 7.07–7.07 / "
        "7.07–7.07 / 10.00–10 | 13.9–13.9 / 7.07–7.07 / 12.8–12.8 |"
    ),
    (
        "| distances L–F1 / L–F2 / F1–F2 at the end, t = 299.90 s (target 7.07 / 7.07 / 10) (m) | "
        "7.07 / 7.07 / 10 | 13.9 / 7.07 / 12.8 |"
    ),
    "| mean surge L / F1 / F2, 20-75 s (m/s) | 2.500 / 2.570 / 2.430 | 2.500 / 2.570 / 2.430 |",
    "| mean surge L / F1 / F2, 75-150 s (m/s) | 2.500 / 2.450 / 2.550 | 2.500 / 2.450 / 2.550 |",
    ("| mean surge L / F1 / F2, 230-300 s (m/s) | 2.500 / 2.716 / 2.301 | 2.500 / 2.762 / 2.301 |"),
    ("| surge range F1 / F2, 75-150 s (m/s) | 2.051–2.849 / 2.151–2.949 | 2.051–2.849 / 2.151–2.949 |"),
    ("| track radius on the circle L / F1 / F2, 230-300 s (m) | 60 / 65.2 / 55.2 | 60 / 66.3 / 55.2 |"),
    "| RMS of G − Ĝ (u / q / r) L, 230-300 s | 0.003 / 0.003 / 0.003 | 0.003 / 0.003 / 0.003 |",
    "| RMS of G − Ĝ (u / q / r) F1, 230-300 s | 0.003 / 0.003 / 0.003 | 0.003 / 0.003 / 0.003 |",
    "| RMS of G − Ĝ (u / q / r) F2, 230-300 s | 0.003 / 0.003 / 0.003 | 0.003 / 0.003 / 0.003 |",
    ("| max \\|G − Ĝ\\| (u / q / r) L, 1 s after the switch | 0.3 / 0.3 / 0.3 | 0.3 / 0.3 / 0.3 |"),
    ("| max \\|G − Ĝ\\| (u / q / r) F1, 1 s after the switch | 0.3 / 0.3 / 0.3 | 0.3 / 0.3 / 0.3 |"),
    ("| max \\|G − Ĝ\\| (u / q / r) F2, 1 s after the switch | 0.3 / 0.3 / 0.3 | 0.3 / 0.3 / 0.3 |"),
    (
        "| age of information F1 / F2: mean / max (s) | 0.05 / 0.05 ; 0.05 / 0.05 | 0.05 / 0.05 ; "
        "0.05 / 0.05 |"
    ),
    "",
    "## Paper claims (docs/math.md §10 Case 2, §13.2), checked from the metrics above",
    "",
    "- **(a) The formation is held in both phases (distances within 25 % of the targets)**",
    (
        "  - B-tanh: **reproduced**. 100-150 s: leader-f1 5.00–5.00 (target 5.00), leader-f2 "
        "5.00–5.00 (target 5.00), f1-f2 10–10 (target 10) m; worst leader-f1 0.0 %; 230-300 s: "
        "leader-f1 7.07–7.07 (target 7.07), leader-f2 7.07–7.07 (target 7.07), f1-f2 10.00–10 "
        "(target 10) m; worst f1-f2 0.0 %."
    ),
    (
        "  - A-tanh: **not reproduced**. 100-150 s: leader-f1 5.00–5.00 (target 5.00), leader-f2 "
        "5.00–5.00 (target 5.00), f1-f2 10–10 (target 10) m; worst leader-f1 0.0 %; 230-300 s: "
        "leader-f1 13.9–13.9 (target 7.07), leader-f2 7.07–7.07 (target 7.07), f1-f2 12.8–12.8 "
        "(target 10) m; worst leader-f1 97.0 %."
    ),
    ("- **(b) The followers' initial path errors are clearly larger than the leader's (×1.2, 0-20 s)**"),
    "  - B-tanh: **reproduced**. max path error 0-20 s L / F1 / F2: 4.10 / 8.10 / 7.10 m.",
    "  - A-tanh: **reproduced**. max path error 0-20 s L / F1 / F2: 4.10 / 8.10 / 7.10 m.",
    ("- **(c) The switch causes a short rise of the path errors, then all vehicles settle to one level**"),
    (
        "  - B-tanh: **reproduced**. largest rise of a component, 130-150 s → 150-170 s: L z_e "
        "0.02 → 0.415 m, F1 x_e 0.01 → 3.59 m, F2 x_e 0.01 → 2.876 m (each ×1.5 or more: yes); max "
        "path error L / F1 / F2 150-170 s 0.415 / 3.59 / 2.876 m, 230-300 s 0.1 / 0.1 / 0.1 m "
        "(back below 1/1.5 of the switch peak: yes); settled spread 0 m (one level if ≤ max(0.1 m, "
        "50 % of the largest) and all below 1 m: yes)."
    ),
    (
        "  - A-tanh: **reproduced**. largest rise of a component, 130-150 s → 150-170 s: L z_e "
        "0.02 → 0.415 m, F1 x_e 0.01 → 3.59 m, F2 x_e 0.01 → 2.876 m (each ×1.5 or more: yes); max "
        "path error L / F1 / F2 150-170 s 0.415 / 3.59 / 2.876 m, 230-300 s 0.1 / 0.1 / 0.1 m "
        "(back below 1/1.5 of the switch peak: yes); settled spread 0 m (one level if ≤ max(0.1 m, "
        "50 % of the largest) and all below 1 m: yes)."
    ),
    (
        "- **(d) Phase 1: the followers' speeds vary symmetrically about the leader's on the bends "
        "(one above, one below; sides swap on the next bend)**"
    ),
    (
        "  - B-tanh: **reproduced**. mean surge minus the leader's, 20-75 s: F1 +0.070, F2 -0.070 "
        "m/s; 75-150 s: F1 -0.050, F2 +0.050 m/s (opposite signs: yes; sides swap: yes); surge "
        "range 75-150 s F1 2.051–2.849; F2 2.151–2.949 m/s about the leader's 2.500 m/s "
        "(straddles: yes)."
    ),
    (
        "  - A-tanh: **reproduced**. mean surge minus the leader's, 20-75 s: F1 +0.070, F2 -0.070 "
        "m/s; 75-150 s: F1 -0.050, F2 +0.050 m/s (opposite signs: yes; sides swap: yes); surge "
        "range 75-150 s F1 2.051–2.849; F2 2.151–2.949 m/s about the leader's 2.500 m/s "
        "(straddles: yes)."
    ),
    "- **(e) Phase 2: speeds are ordered by the radius of each vehicle's circle (230-300 s)**",
    (
        "  - B-tanh: **reproduced**. radius F1 65.2 m, L 60.0 m, F2 55.2 m; mean surge F1 2.716 "
        "m/s, L 2.500 m/s, F2 2.301 m/s; order by radius F1 > L > F2, by speed F1 > L > F2."
    ),
    (
        "  - A-tanh: **reproduced**. radius F1 66.3 m, L 60.0 m, F2 55.2 m; mean surge F1 2.762 "
        "m/s, L 2.500 m/s, F2 2.301 m/s; order by radius F1 > L > F2, by speed F1 > L > F2."
    ),
    ("- **(f) The disturbance estimates are good overall and lose accuracy briefly at the switch**"),
    (
        "  - B-tanh: **reproduced**. largest RMS of G − Ĝ over the channels, 230-300 s: L 0.003, "
        "F1 0.003, F2 0.003 (good if < 0.02: yes); largest error in the 1 s after the switch: L "
        "0.3, F1 0.3, F2 0.3 (> ×3 the RMS: yes)."
    ),
    (
        "  - A-tanh: **reproduced**. largest RMS of G − Ĝ over the channels, 230-300 s: L 0.003, "
        "F1 0.003, F2 0.003 (good if < 0.02: yes); largest error in the 1 s after the switch: L "
        "0.3, F1 0.3, F2 0.3 (> ×3 the RMS: yes)."
    ),
    ("- **(g) Law (B) keeps the triangle where law (A) leaves a steady s̃ (docs/math.md §7.3, §13.2)**"),
    (
        "  - B-tanh vs A-tanh: **reproduced**. 230-300 s: worst distance deviation B-tanh 0.0 %, "
        "A-tanh 97.0 % (tolerance 25 %); max|s̃| (RMS) F1 B-tanh 0.02 (0.02), A-tanh 0.2 (0.2); F2 "
        "B-tanh 0.02 (0.02), A-tanh 0.2 (0.2); A's s̃ steady and ×3 B's: yes."
    ),
    "",
)

FORMATION_MARKDOWN_SHORT = (
    "# Case 2: formation comparison (docs/math.md §9, §13.2)",
    "",
    (
        "Path error = max(\\|x_e\\|, \\|y_e\\|, \\|z_e\\|) per sample; windows [a, b) in s; "
        "observer errors in m/s² (u) and rad/s² (q, r). Windows the runs do not cover are left out."
    ),
    "",
    "| metric | B-tanh |",
    "|---|---|",
    "| max \\|s̃\\| F1 / F2, 20-75 s (rad) | 0 / 0 |",
    "| max \\|s̃\\| F1 / F2, 75-150 s (rad) | 0 / 0 |",
    "| max path error L / F1 / F2, 0-20 s (m) | 4.10 / 8.10 / 7.10 |",
    "| max path error L / F1 / F2, 130-150 s (before the switch) (m) | 0.1 / 0.1 / 0.1 |",
    "| max path error L / F1 / F2, 150-170 s (switch) (m) | 0.415 / 3.59 / 2.876 |",
    (
        "| distances L–F1 / L–F2 / F1–F2, 100-150 s (target 5.00 / 5.00 / 10) (m) | 5.00–5.00 / "
        "5.00–5.00 / 10–10 |"
    ),
    (
        "| distances L–F1 / L–F2 / F1–F2 at the end, t = 159.90 s (target 7.07 / 7.07 / 10) (m) | "
        "7.07 / 7.07 / 10.00 |"
    ),
    "| mean surge L / F1 / F2, 20-75 s (m/s) | 2.500 / 2.570 / 2.430 |",
    "| mean surge L / F1 / F2, 75-150 s (m/s) | 2.500 / 2.450 / 2.550 |",
    "| surge range F1 / F2, 75-150 s (m/s) | 2.051–2.849 / 2.151–2.949 |",
    "| max \\|G − Ĝ\\| (u / q / r) L, 1 s after the switch | 0.3 / 0.3 / 0.3 |",
    "| max \\|G − Ĝ\\| (u / q / r) F1, 1 s after the switch | 0.3 / 0.3 / 0.3 |",
    "| max \\|G − Ĝ\\| (u / q / r) F2, 1 s after the switch | 0.3 / 0.3 / 0.3 |",
    "| age of information F1 / F2: mean / max (s) | 0.05 / 0.05 ; 0.05 / 0.05 |",
    "",
    "## Paper claims (docs/math.md §10 Case 2, §13.2), checked from the metrics above",
    "",
    "- **(a) The formation is held in both phases (distances within 25 % of the targets)**",
    "  - B-tanh: **skipped**. the run covers 1 of the windows 100-150, 230-300 s",
    ("- **(b) The followers' initial path errors are clearly larger than the leader's (×1.2, 0-20 s)**"),
    "  - B-tanh: **reproduced**. max path error 0-20 s L / F1 / F2: 4.10 / 8.10 / 7.10 m.",
    ("- **(c) The switch causes a short rise of the path errors, then all vehicles settle to one level**"),
    "  - B-tanh: **skipped**. needs a switch and the windows before, after it and 230-300 s",
    (
        "- **(d) Phase 1: the followers' speeds vary symmetrically about the leader's on the bends "
        "(one above, one below; sides swap on the next bend)**"
    ),
    (
        "  - B-tanh: **reproduced**. mean surge minus the leader's, 20-75 s: F1 +0.070, F2 -0.070 "
        "m/s; 75-150 s: F1 -0.050, F2 +0.050 m/s (opposite signs: yes; sides swap: yes); surge "
        "range 75-150 s F1 2.051–2.849; F2 2.151–2.949 m/s about the leader's 2.500 m/s "
        "(straddles: yes)."
    ),
    "- **(e) Phase 2: speeds are ordered by the radius of each vehicle's circle (230-300 s)**",
    "  - B-tanh: **skipped**. needs a switch and the 230-300 s window",
    ("- **(f) The disturbance estimates are good overall and lose accuracy briefly at the switch**"),
    "  - B-tanh: **skipped**. needs a switch and the 230-300 s window",
    ("- **(g) Law (B) keeps the triangle where law (A) leaves a steady s̃ (docs/math.md §7.3, §13.2)**"),
    "  - **skipped**. needs a law-B and a law-A variant",
    "",
)
