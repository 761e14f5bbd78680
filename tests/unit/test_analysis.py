"""Tests of coordinator.studies.observers (Case 1 metrics, claims) and a smoke test of its figures.

Synthetic trajectories with closed-form answers; no simulation is run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from coordinator.studies.claims import CheckedClaim
from coordinator.studies.observers.claims import ObserverThresholds, paper_claims
from coordinator.studies.observers.markdown import comparison_markdown
from coordinator.studies.observers.metrics import (
    OBSERVER_WINDOWS,
    ObserverMetrics,
    observer_metrics,
    surge_settling_time,
)
from coordinator.studies.statistics import window_stats

DT = 0.01  # s, the engine's sampling period
TAU = {"tau_X": 2500.0, "tau_M": 2600.0, "tau_N": 2300.0}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def make_traj(
    t_end: float = 200.0,
    err: tuple[float, float, float] = (0.01, 0.01, 0.01),
    jump_err: float = 1.0,
    start_err: float = 5.0,
    ye_after20: float = 0.3,
) -> dict[str, np.ndarray]:
    """Case 1-like trajectory sampled at t_k = k·DT, k = 0 … t_end/DT − 1.

    G − Ĝ is ``start_err`` for t ≤ 5 s, ``err[i]`` in the i-th inter-jump segment, ``jump_err``
    in the jump seconds [50, 51) and [100, 101). y_e is 40 m before 20 s and ``ye_after20`` after.
    """
    n = int(round(t_end / DT))
    t = np.arange(n) * DT
    s = 0.56 * t
    xf, yf, zf = 45 * np.cos(0.1 * s), 45 * np.sin(0.1 * s), 0.5 * s
    e = np.where(t < 50, err[0], np.where(t < 100, err[1], err[2]))
    e = np.where(((t >= 50) & (t < 51)) | ((t >= 100) & (t < 101)), jump_err, e)
    e = np.where(t <= 5, start_err, e)
    g = np.sin(0.5 * t)
    u_d = np.full(n, 2.55)
    u = u_d * (1 - 0.5 * np.exp(-t / 2.0))
    traj = {
        "t": t,
        "x": xf + 0.1,
        "y": yf,
        "z": zf,
        "theta": np.zeros(n),
        "psi": np.zeros(n),
        "u": u,
        "v": np.zeros(n),
        "w": np.zeros(n),
        "q": np.zeros(n),
        "r": np.zeros(n),
        "s": s,
        "xe": np.where(t < 20, 44.7, 0.003),
        "ye": np.where(t < 20, 40.0, ye_after20),
        "ze": np.where(t < 20, -7.1, 0.1),
        "xf": xf,
        "yf": yf,
        "zf": zf,
        "alpha_hat": -0.049 * t / t[-1],
        "beta_hat": -0.174 * t / t[-1],
        "u_d": u_d,
        "q_d": np.zeros(n),
        "r_d": np.zeros(n),
        "tau_X": np.full(n, 180.0),
        "tau_M": np.zeros(n),
        "tau_N": np.zeros(n),
    }
    for c in ("u", "v", "w", "q", "r"):
        traj[f"G_{c}"] = g
        traj[f"Gh_{c}"] = g - e
    return traj


# ---------------------------------------------------------------------------- window_stats


def test_window_stats_closed_form() -> None:
    t = np.arange(4000) * DT  # 0 … 39.99 s
    x = np.where(t < 20, 2.0 * np.sin(2 * np.pi * t / 4.0), -3.0)  # 5 whole periods, then a constant
    st = window_stats(t, x, [(0.0, 20.0), (20.0, 40.0), (40.0, 60.0)])
    assert list(st) == ["0-20", "20-40"]  # [40, 60) holds no sample: omitted, not NaN
    assert st["0-20"]["max"] == pytest.approx(2.0, abs=1e-12)
    assert st["0-20"]["rms"] == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-12)
    assert st["20-40"] == {"max": 3.0, "rms": 3.0}


def test_window_stats_half_open_with_snapped_edges() -> None:
    t = np.array([19.99, 20.0 - 1e-12, 20.01])  # the middle sample is "20 s" after rounding
    x = np.array([1.0, 7.0, 2.0])
    st = window_stats(t, x, [(0.0, 20.0), (20.0, 50.0)])
    assert st["0-20"]["max"] == 1.0
    assert st["20-50"]["max"] == 7.0


def test_window_stats_rejects_mismatched_lengths() -> None:
    with pytest.raises(ValueError):
        window_stats(np.arange(3.0), np.arange(4.0), [(0.0, 1.0)])


# ---------------------------------------------------------------------------- observer_metrics


def test_path_error_windows_full_run() -> None:
    m = observer_metrics(make_traj(), TAU).as_dict()
    assert list(m["path_error"]) == ["0-20", "20-50", "50-100", "100-150", "150-200"]
    assert m["path_error"]["0-20"]["y_e"] == {"max": 40.0, "rms": 40.0}
    for w in ("20-50", "50-100", "100-150", "150-200"):
        assert m["path_error"][w]["y_e"]["max"] == pytest.approx(0.3)
        assert m["path_error"][w]["z_e"]["rms"] == pytest.approx(0.1)
        assert m["path_error"][w]["x_e"]["max"] == pytest.approx(0.003)


def test_jump_seconds_exclusion_changes_rms_predictably() -> None:
    m = observer_metrics(make_traj(err=(0.01, 0.01, 0.01), jump_err=1.0, start_err=5.0), TAU).as_dict()
    for c in ("u", "q", "r"):
        # Outside the jump seconds every sample with t > 5 s has |G − Ĝ| = 0.01.
        assert m["observer_error_rms"][c]["excluding_jumps"] == pytest.approx(0.01, rel=1e-12)
        assert m["observer_error_max_excluding_jumps"][c] == pytest.approx(0.01, rel=1e-12)
        # t > 5 s: k = 501 … 19999 (19499 samples), of which 2 × 100 lie in [50, 51) ∪ [100, 101).
        n_all, n_jump = 19499, 200
        expected = math.sqrt(((n_all - n_jump) * 0.01**2 + n_jump * 1.0**2) / n_all)
        assert m["observer_error_rms"][c]["all"] == pytest.approx(expected, rel=1e-12)


def test_jump_parameters_are_respected() -> None:
    traj = make_traj(jump_err=1.0)
    m = observer_metrics(traj, TAU, jumps=(50.0,), jump_excl=1.0).as_dict()  # only the first jump excluded
    # t > 5 s: 19499 samples; [50, 51) excluded (100); [100, 101) (100 samples of 1.0) now kept.
    assert m["observer_error_max_excluding_jumps"]["u"] == pytest.approx(1.0)
    kept_rms = math.sqrt((19299 * 0.01**2 + 100 * 1.0**2) / 19399)
    assert m["observer_error_rms"]["u"]["excluding_jumps"] == pytest.approx(kept_rms, rel=1e-12)
    all_rms = math.sqrt((19299 * 0.01**2 + 200 * 1.0**2) / 19499)
    assert m["observer_error_rms"]["u"]["all"] == pytest.approx(all_rms, rel=1e-12)
    assert list(m["observer_error_rms_segments"]["u"]) == ["5-50", "51-200"]


def test_segments_between_jumps() -> None:
    m = observer_metrics(make_traj(err=(0.01, 0.02, 0.03)), TAU).as_dict()
    seg = m["observer_error_rms_segments"]["q"]
    assert list(seg) == ["5-50", "51-100", "101-200"]
    assert seg["5-50"] == pytest.approx(0.01)
    assert seg["51-100"] == pytest.approx(0.02)
    assert seg["101-200"] == pytest.approx(0.03)


def test_short_run_omits_windows_and_is_json() -> None:
    m = observer_metrics(make_traj(t_end=30.0), TAU).as_dict()
    assert list(m["path_error"]) == ["0-20", "20-50"]  # 20-50 only partly covered, kept
    assert list(m["surge_error"]) == ["0-20", "20-50"]
    assert list(m["observer_error_rms_segments"]["u"]) == ["5-50"]
    assert m["run"]["t_last"] == pytest.approx(29.99)
    text = json.dumps(m, allow_nan=False)  # plain floats, no NaN anywhere
    assert json.loads(text) == m


def test_full_metrics_schema_and_types() -> None:
    m = observer_metrics(make_traj(), TAU).as_dict()
    assert set(m) >= {
        "path_error",
        "observer_error_rms",
        "observer_error_max_excluding_jumps",
        "final",
        "tau_max",
        "surge_settling_s",
    }
    assert m["tau_max"] == TAU
    assert m["final"]["alpha_hat"] == pytest.approx(-0.049)
    assert m["final"]["beta_hat"] == pytest.approx(-0.174)
    assert m["final"]["u"] == pytest.approx(2.55 * (1 - 0.5 * math.exp(-199.99 / 2.0)))

    def walk(x: object) -> None:
        if isinstance(x, dict):
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)
        else:
            assert x is None or type(x) in (float, int, str), type(x)

    walk(m)
    json.dumps(m, allow_nan=False)


def test_surge_settling_closed_form() -> None:
    traj = make_traj()
    # u = u_d (1 − 0.5 e^{−t/2}) is within 2 % once 0.5 e^{−t/2} ≤ 0.02, i.e. t ≥ 2 ln 25.
    exact = 2.0 * math.log(25.0)
    got = observer_metrics(traj, TAU).surge_settling_s
    assert got is not None and exact <= got < exact + DT + 1e-12


def test_surge_settling_none_and_start() -> None:
    t = np.arange(10) * DT
    u_d = np.full(10, 2.0)
    assert surge_settling_time(t, u_d, u_d) == 0.0
    u = u_d.copy()
    u[-1] = 1.0
    assert surge_settling_time(t, u, u_d) is None
    u = u_d.copy()
    u[3] = 1.0  # a late excursion resets the settling time
    assert surge_settling_time(t, u, u_d) == pytest.approx(0.04)


def test_missing_key_is_reported() -> None:
    traj = make_traj(t_end=10.0)
    del traj["Gh_q"]
    with pytest.raises(KeyError, match="Gh_q"):
        observer_metrics(traj, TAU)


# ---------------------------------------------------------------------------- claims


def _runs(
    ndo_err: tuple[float, float, float], ndo_ye: float = 0.3, smo_err: float = 0.002, smo_ye: float = 0.3
) -> dict[str, ObserverMetrics]:
    return {
        "fosmo": observer_metrics(make_traj(err=(0.001, 0.001, 0.001)), TAU),
        "smo": observer_metrics(make_traj(err=(smo_err, smo_err, smo_err), ye_after20=smo_ye), TAU),
        "ndo": observer_metrics(make_traj(err=ndo_err, ye_after20=ndo_ye), TAU),
    }


def _verdict(claims: list[CheckedClaim], cid: str) -> str:
    return next(c.verdict.outcome.value for c in claims if c.id == cid)


def test_claim_ndo_improves_after_100s_is_not_reproduced() -> None:
    claims = paper_claims(_runs(ndo_err=(0.03, 0.02, 0.005)))  # like docs/math.md §13.1
    assert _verdict(claims, "c") == "not reproduced"
    md = comparison_markdown(_runs(ndo_err=(0.03, 0.02, 0.005)))
    line = next(x for x in md.splitlines() if x.startswith("- **(c)"))
    assert "**not reproduced**" in line


def test_claim_ndo_degrades_after_100s_is_reproduced() -> None:
    claims = paper_claims(_runs(ndo_err=(0.003, 0.003, 0.05)))
    assert _verdict(claims, "c") == "reproduced"
    md = comparison_markdown(_runs(ndo_err=(0.003, 0.003, 0.05)))
    line = next(x for x in md.splitlines() if x.startswith("- **(c)"))
    assert "**reproduced**" in line


def test_claim_ranking() -> None:
    assert _verdict(paper_claims(_runs(ndo_err=(0.003, 0.003, 0.003))), "a") == "reproduced"
    # SMO worse than the NDO: the ranking fails in every channel.
    assert _verdict(paper_claims(_runs(ndo_err=(0.003,) * 3, smo_err=0.01)), "a") == "not reproduced"


def test_claim_position_errors_differ() -> None:
    same = paper_claims(_runs(ndo_err=(0.003,) * 3, ndo_ye=0.31))  # within 0.05 m
    assert _verdict(same, "b") == "not reproduced"
    assert "largest spread" in next(c.verdict.reason for c in same if c.id == "b")
    worse = paper_claims(_runs(ndo_err=(0.003,) * 3, ndo_ye=0.6))  # NDO 0.3 m larger
    # FOSMO and SMO agree exactly, so the ordering FOSMO < SMO < NDO is not strict: partly.
    assert _verdict(worse, "b") == "partly reproduced"
    ordered = paper_claims(_runs(ndo_err=(0.003,) * 3, smo_ye=0.45, ndo_ye=0.6))  # 0.3 < 0.45 < 0.6 m
    assert _verdict(ordered, "b") == "reproduced"


def test_claims_skip_missing_observers() -> None:
    runs = _runs(ndo_err=(0.003,) * 3)
    del runs["ndo"]
    claims = paper_claims(runs)
    assert _verdict(claims, "a") == "skipped"
    assert _verdict(claims, "c") == "skipped"
    assert _verdict(claims, "b") != "skipped"


def test_claim_sentences_quote_the_thresholds_of_their_checks() -> None:
    runs = _runs(ndo_err=(0.003, 0.003, 0.05))
    default = {c.id: c for c in paper_claims(runs)}
    moved = {c.id: c for c in paper_claims(runs, ObserverThresholds(after_s=30.0, converged_m=0.5))}
    for cid in ("b", "f"):
        assert "after 20 s" in default[cid].statement
        assert "after 30 s" in moved[cid].statement and "20 s" not in moved[cid].statement
    assert "(threshold 1 m)" in default["d"].verdict.reason
    assert "(threshold 0.5 m)" in moved["d"].verdict.reason and "1 m" not in moved["d"].verdict.reason


def test_claim_sentences_quote_the_windows_of_the_metrics() -> None:
    def late(e: float) -> ObserverMetrics:
        return observer_metrics(
            make_traj(err=(e, e, e)), TAU, jumps=(50.0, 120.0), jump_excl=2.0, t_obs_start=10.0
        )

    runs = {"fosmo": late(0.001), "smo": late(0.002), "ndo": late(0.003)}
    said = {c.id: c.statement for c in paper_claims(runs)}
    assert "(t > 10 s)" in said["a"] and "5 s" not in said["a"]
    assert said["c"].endswith("after 120 s") and "100 s" not in said["c"]
    assert "strongest after 120 s" in said["f"]
    md = comparison_markdown(runs)
    assert "t > 10 s" in md and "[j, j + 2) s after each disturbance jump (50, 120 s)" in md
    assert "[j, j + 1)" not in md and "t > 5 s" not in md


def test_comparison_markdown_rows_in_given_order() -> None:
    runs = _runs(ndo_err=(0.03, 0.02, 0.005))
    md = comparison_markdown({k: runs[k] for k in ("ndo", "fosmo", "smo")})
    rows = [x.split("|")[1].strip() for x in md.splitlines() if x.startswith("| ") and "observer" not in x]
    assert rows[:3] == ["NDO", "FOSMO", "SMO"]
    assert "## Paper claims" in md
    for w in OBSERVER_WINDOWS:
        assert f"{w[0]:g}-{w[1]:g} s" in md


# ---------------------------------------------------------------------------- plots (smoke)


def test_plot_case1_writes_pngs(tmp_path: Path) -> None:
    from coordinator.studies.observers.figures import observer_figures

    trajs = {
        k: make_traj(t_end=20.0, err=(e, e, e)) for k, e in (("fosmo", 0.001), ("smo", 0.002), ("ndo", 0.004))
    }
    paths = [fn(trajs, *args) for fn, args in observer_figures(tmp_path / "fig")]
    names = {p.name for p in paths}
    assert {
        "path_3d.png",
        "position_errors.png",
        "speed.png",
        "disturbance_estimates.png",
        "adaptive_angles.png",
    } <= names
    for p in paths:
        assert p.parent == tmp_path / "fig"
        data = p.read_bytes()
        assert len(data) > 1000 and data[:8] == PNG_MAGIC, p
