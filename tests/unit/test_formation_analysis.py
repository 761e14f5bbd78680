"""Tests of coordinator.studies.formation (Case 2 metrics, claims, comparison.md) and a smoke test of
coordinator.studies.formation.figures.

Synthetic formations with closed-form answers: a leader on a straight line until the switch and
on a 60 m starboard circle after it, followers placed exactly at p_l + R(ψ) ι of the phase; no
simulation is run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from coordinator.studies.formation.claims import formation_claims
from coordinator.studies.formation.geometry import fit_circle, path_error, phase_at, target_distances
from coordinator.studies.formation.markdown import formation_comparison_markdown
from coordinator.studies.formation.metrics import formation_record

DT = 0.1  # s: coarser than the engine's 10 ms, to keep the tests fast
SW = 150.0  # s, switch time
R0 = 60.0  # m, circle radius
U0 = 2.5  # m/s, leader speed
IOTAS = {
    "leader": ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    "f1": ((0.0, -5.0, 0.0), (-5.0, -5.0, 0.0)),
    "f2": ((0.0, 5.0, 0.0), (-5.0, 5.0, 0.0)),
}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _rot(psi: np.ndarray, v: tuple[float, float, float]) -> np.ndarray:
    """R_z(ψ) v for every ψ, shape (3, N)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1], np.full_like(psi, v[2])])


def make_formation(
    t_end: float = 300.0,
    *,
    init_amp: tuple[float, float, float] = (4.0, 8.0, 7.0),
    switch_bump: bool = True,
    f1_lag: float = 0.0,
    s_tilde: dict[str, dict[tuple[float, float], float]] | None = None,
    dt: float = DT,
) -> dict[str, dict[str, np.ndarray]]:
    """Leader, F1 (port / outer), F2 (starboard / inner) sampled at t_k = k·dt < t_end.

    * Leader: x = U0 t on the line (heading 0) for t ≤ SW, then a starboard circle of radius R0.
    * Followers at p_l + R_z(ψ) ι of the phase (phase 1 for t > SW); ``f1_lag`` m moves F1 back
      along the path in phase 1 (a distorted triangle).
    * Path errors: y_e = A exp(−t/3) + 0.1 cos(t/2) with A from ``init_amp`` (L, F1, F2);
      x_e = 0.01 cos(t/2), plus for the followers a 5 m / 4 m spike after the switch decaying in
      0.3 s; z_e = 0.02 cos(t/2), plus 0.4 exp(−(t − SW)/10) on every vehicle after the switch
      (if ``switch_bump``).
    * Surge: leader U0; followers U0 ± (0.07 in 20-75 s, −0.05 in 75-150 s) ± 0.4 sin(2πt/5)
      before the switch; ω·radius after it.
    * s̃: piecewise constants per window ``{follower: {(a, b): value}}``, else 0.
    * G_c = sin t, Ĝ_c = G_c − 0.003, except −0.3 in [SW, SW + 1) s.
    * AoI 0.05 s for the followers.
    """
    t = np.arange(0.0, t_end - 1e-9, dt)
    late = t > SW
    w = U0 / R0
    ang = np.where(late, w * (t - SW), 0.0)
    lx = np.where(late, U0 * SW + R0 * np.sin(ang), U0 * t)
    ly = np.where(late, R0 - R0 * np.cos(ang), 0.0)
    psi = ang
    lead = np.stack([lx, ly, np.zeros_like(t)])
    names = ("leader", "f1", "f2")
    out: dict[str, dict[str, np.ndarray]] = {}
    bump_x = {"leader": 0.0, "f1": 5.0, "f2": 4.0}
    for i, n in enumerate(names):
        i0, i1 = IOTAS[n]
        i1 = (i1[0] - (f1_lag if n == "f1" else 0.0), i1[1], i1[2])
        pos = lead + np.where(late, _rot(psi, i1), _rot(psi, i0))
        dsw = np.where(late, t - SW, 0.0)
        xe = 0.01 * np.cos(t / 2) + np.where(late, bump_x[n] * np.exp(-dsw / 0.3), 0.0)
        ye = init_amp[i] * np.exp(-t / 3) + 0.1 * np.cos(t / 2)
        ze = 0.02 * np.cos(t / 2) + (np.where(late, 0.4 * np.exp(-dsw / 10), 0.0) if switch_bump else 0.0)
        sign = {"leader": 0.0, "f1": 1.0, "f2": -1.0}[n]
        off = np.where(t < 75.0, 0.07, -0.05) + 0.4 * np.sin(2 * np.pi * t / 5)
        radius = math.hypot(R0 - i1[1], i1[0])
        u = np.where(late, w * radius, U0 + sign * off)
        st = np.zeros_like(t)
        for (a, b), val in (s_tilde or {}).get(n, {}).items():
            st[(t >= a - 1e-9) & (t < b - 1e-9)] = val
        tr: dict[str, np.ndarray] = {
            "t": t,
            "x": pos[0],
            "y": pos[1],
            "z": pos[2],
            "xe": xe,
            "ye": ye,
            "ze": ze,
            "theta": np.zeros_like(t),
            "psi": psi.copy(),
            "u": u,
            "u_d": u.copy(),
            "xf": pos[0] - xe,
            "yf": pos[1] - ye,
            "zf": pos[2] - ze,
            "s": U0 * t / 3.0,  # every vehicle at the leader's s: true coordination error 0
            "s_tilde": st,
            "s_hat_l": np.zeros_like(t),
            "aoi": np.full_like(t, 0.0 if n == "leader" else 0.05),
        }
        if n == "leader":  # the leader's reference path is the exact line/circle (circle fit)
            tr["xf"], tr["yf"], tr["zf"] = lx.copy(), ly.copy(), np.zeros_like(t)
        for c in ("u", "q", "r"):
            g = np.sin(t)
            err = np.where((t >= SW - 1e-9) & (t < SW + 1 - 1e-9), 0.3, 0.003)
            tr[f"G_{c}"] = g
            tr[f"Gh_{c}"] = g - err
        out[n] = tr
    return out


@pytest.fixture(scope="module")
def full() -> dict[str, dict[str, np.ndarray]]:
    return make_formation(
        s_tilde={
            "f1": {(20.0, 75.0): 0.02, (75.0, 150.0): -0.03, (230.0, 300.0): 0.025},
            "f2": {(20.0, 75.0): -0.04, (75.0, 150.0): 0.01, (230.0, 300.0): -0.01},
        }
    )


@pytest.fixture(scope="module")
def full_metrics(full: dict[str, dict[str, np.ndarray]]) -> dict:
    return formation_record(full, IOTAS, SW).as_dict()


# ------------------------------------------------------------------------------- geometry


def test_target_distances_known_offsets() -> None:
    iotas = [((0.0, 0.0, 0.0),), ((3.0, 4.0, 0.0),), ((0.0, 0.0, 12.0),)]
    d = target_distances(iotas, 0)
    assert d == pytest.approx({"leader-f1": 5.0, "leader-f2": 12.0, "f1-f2": 13.0})
    named = target_distances({"a": iotas[0], "b": iotas[1]}, 0)
    assert named == pytest.approx({"a-b": 5.0})
    assert target_distances(iotas, 0, names=["x", "y", "z"])["y-z"] == pytest.approx(13.0)


def test_target_distances_case2_phases() -> None:
    assert target_distances(IOTAS, 0) == pytest.approx({"leader-f1": 5.0, "leader-f2": 5.0, "f1-f2": 10.0})
    assert target_distances(IOTAS, 1) == pytest.approx(
        {"leader-f1": math.sqrt(50), "leader-f2": math.sqrt(50), "f1-f2": 10.0}
    )
    with pytest.raises(ValueError, match="phase 2"):
        target_distances(IOTAS, 2)


def test_target_distance_is_rotation_invariant() -> None:
    rng = np.random.default_rng(1)
    for _ in range(5):
        a, b, c = rng.uniform(-math.pi, math.pi, 3)
        rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
        ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
        p = rng.normal(size=3) * 100
        pts = {n: p + rz @ ry @ np.array(v[1]) for n, v in IOTAS.items()}
        assert np.linalg.norm(pts["f1"] - pts["f2"]) == pytest.approx(target_distances(IOTAS, 1)["f1-f2"])
        assert np.linalg.norm(pts["leader"] - pts["f1"]) == pytest.approx(math.sqrt(50)), c


def test_phase_at_switch_is_exclusive() -> None:
    assert phase_at(np.array([149.99, 150.0, 150.01]), 150.0).tolist() == [0, 0, 1]
    assert phase_at(np.array([400.0]), None).tolist() == [0]


def test_fit_circle_and_path_error() -> None:
    a = np.linspace(0, 2, 50)
    xc, yc, r = fit_circle(3 + 60 * np.sin(a), -2 - 60 * np.cos(a))
    assert (xc, yc, r) == pytest.approx((3.0, -2.0, 60.0))
    pe = path_error({"xe": np.array([1.0, -3.0]), "ye": np.array([-2.0, 0.0]), "ze": np.array([0.5, 2.0])})
    assert pe.tolist() == [2.0, 3.0]


# -------------------------------------------------------------------------------- metrics


def test_s_tilde_windows(full_metrics: dict) -> None:
    st = full_metrics["s_tilde"]
    assert set(st) == {"f1", "f2"}
    assert list(st["f1"]) == ["20-75", "75-150", "230-300"]
    assert st["f1"]["20-75"] == pytest.approx({"max": 0.02, "rms": 0.02})
    assert st["f1"]["75-150"] == pytest.approx({"max": 0.03, "rms": 0.03})
    assert st["f2"]["20-75"]["max"] == pytest.approx(0.04)
    assert st["f2"]["230-300"] == pytest.approx({"max": 0.01, "rms": 0.01})


def test_distances_and_targets(full_metrics: dict) -> None:
    d = full_metrics["distances"]
    for p, tg0, tg1 in (("leader-f1", 5.0, 50**0.5), ("leader-f2", 5.0, 50**0.5), ("f1-f2", 10.0, 10.0)):
        assert d[p]["100-150"] == pytest.approx({"min": tg0, "max": tg0, "target": tg0})
        assert d[p]["230-300"] == pytest.approx({"min": tg1, "max": tg1, "target": tg1})
        assert d[p]["at_end"]["error"] == pytest.approx(0.0, abs=1e-9)
        assert d[p]["at_end"]["t"] == pytest.approx(299.9)
    assert full_metrics["targets"]["1"]["leader-f1"] == pytest.approx(50**0.5)


def test_path_error_surge_radius_observer(full_metrics: dict) -> None:
    m = full_metrics
    assert list(m["path_error"]["leader"]) == ["0-20", "130-150", "150-170", "230-300"]
    assert m["path_error"]["f1"]["0-20"]["max"] == pytest.approx(8.1)
    assert m["path_error_components"]["leader"]["150-170"]["z_e"] == pytest.approx(0.41, abs=0.01)
    assert m["switch_peak"]["f1"] == pytest.approx(5.0 * math.exp(-0.1 / 0.3) + 0.01, abs=0.02)
    assert m["mean_surge"]["leader"]["20-75"] == pytest.approx(U0)
    assert m["mean_surge"]["f1"]["20-75"] == pytest.approx(U0 + 0.07, abs=1e-6)
    assert m["mean_surge"]["f2"]["75-150"] == pytest.approx(U0 + 0.05, abs=1e-6)
    assert m["surge_range"]["f1"]["75-150"]["max"] == pytest.approx(U0 - 0.05 + 0.4, abs=1e-3)
    assert m["circle_radius"]["f1"]["230-300"] == pytest.approx(math.hypot(65, 5), rel=1e-6)
    assert m["circle_radius"]["f2"]["230-300"] == pytest.approx(math.hypot(55, 5), rel=1e-6)
    assert m["observer_error_rms"]["f2"]["230-300"]["q"] == pytest.approx(0.003)
    assert m["max_observer_error_after_switch"]["leader"] == pytest.approx({"u": 0.3, "q": 0.3, "r": 0.3})
    assert set(m["aoi"]) == {"f1", "f2"}
    assert m["aoi"]["f2"] == pytest.approx({"mean": 0.05, "max": 0.05, "median": 0.05, "p95": 0.05})
    json.dumps(m)


def test_short_run_omits_windows() -> None:
    m = formation_record(make_formation(t_end=100.0), IOTAS, SW).as_dict()
    json.dumps(m)
    assert list(m["s_tilde"]["f1"]) == ["20-75", "75-150"]  # 75-150 only partly covered: kept
    assert list(m["path_error"]["leader"]) == ["0-20"]
    assert m["switch_peak"] == {}
    assert m["max_observer_error_after_switch"] == {}
    assert all(not v for v in m["circle_radius"].values())
    assert list(m["distances"]["f1-f2"]) == ["at_end"]
    assert list(m["mean_surge"]["f2"]) == ["20-75", "75-150"]
    verdicts = {c["id"]: c["verdict"] for c in formation_claims({"B-tanh": m})}
    assert verdicts == {
        "a": "skipped",
        "b": "reproduced",
        "c": "skipped",
        "d": "reproduced",
        "e": "skipped",
        "f": "skipped",
        "g": "skipped",
    }


def test_no_switch_uses_phase_0_targets() -> None:
    tr = make_formation(t_end=140.0)
    m = formation_record(tr, {n: v[:1] for n, v in IOTAS.items()}, None).as_dict()
    assert list(m["targets"]) == ["0"]
    assert "130-150" not in m["path_error"]["leader"]
    assert m["distances"]["f1-f2"]["at_end"]["target"] == pytest.approx(10.0)


def test_sample_period_drops_off_grid_samples() -> None:
    tr = make_formation(t_end=40.0, dt=0.01)
    for n in ("f1", "f2"):
        tr[n]["s_tilde"] = tr[n]["s_tilde"].copy()
        tr[n]["s_tilde"][3005] = 1.0  # t = 30.05 s: not a multiple of 0.1 s
    assert formation_record(tr, IOTAS, SW).as_dict()["s_tilde"]["f1"]["20-75"]["max"] == pytest.approx(1.0)
    m = formation_record(tr, IOTAS, SW, sample_period=0.1).as_dict()
    assert m["s_tilde"]["f1"]["20-75"]["max"] == pytest.approx(0.0)
    assert m["run"]["dt"] == pytest.approx(0.1)
    assert m["run"]["n_samples"] == 400


def test_bad_input_is_reported() -> None:
    tr = make_formation(t_end=30.0)
    with pytest.raises(KeyError, match="formation vectors"):
        formation_record(tr, {"leader": IOTAS["leader"]}, SW).as_dict()
    tr["f2"] = {k: v[:-1] for k, v in tr["f2"].items()}
    with pytest.raises(ValueError, match="not sampled at the leader's times"):
        formation_record(tr, IOTAS, SW).as_dict()
    del tr["f1"]["aoi"]
    with pytest.raises(KeyError, match="aoi"):
        formation_record(tr, IOTAS, SW).as_dict()


# --------------------------------------------------------------------------------- claims


def _verdicts(metrics_by_variant: dict) -> dict[tuple[str, str], str]:
    return {(c["id"], c["variant"]): c["verdict"] for c in formation_claims(metrics_by_variant)}


def test_claims_all_reproduced_on_ideal_formation(full_metrics: dict) -> None:
    v = _verdicts({"B-tanh": full_metrics})
    assert {k: x for k, x in v.items() if k[0] != "g"} == {(c, "B-tanh"): "reproduced" for c in "abcdef"}, (
        formation_comparison_markdown({"B-tanh": full_metrics})
    )
    assert v[("g", "")] == "skipped"


def test_claim_formation_held_flips_with_a_lagging_follower(full_metrics: dict) -> None:
    lag = formation_record(make_formation(f1_lag=8.0), IOTAS, SW).as_dict()
    assert lag["distances"]["leader-f1"]["230-300"]["min"] == pytest.approx(math.hypot(13, 5))
    assert _verdicts({"A": lag})[("a", "A")] == "not reproduced"
    assert _verdicts({"B": full_metrics})[("a", "B")] == "reproduced"


def test_claim_initial_errors_flips() -> None:
    m = formation_record(make_formation(t_end=30.0, init_amp=(4.0, 8.0, 4.0)), IOTAS, SW).as_dict()
    assert _verdicts({"x": m})[("b", "x")] == "not reproduced"


def test_claim_switch_rise_flips() -> None:
    m = formation_record(make_formation(switch_bump=False), IOTAS, SW).as_dict()
    c = next(c for c in formation_claims({"x": m}) if c["id"] == "c")
    assert c["verdict"] == "not reproduced"
    assert "each ×1.5 or more: no" in c["detail"]


def test_claim_law_b_vs_a() -> None:
    b = formation_record(
        make_formation(s_tilde={"f1": {(230.0, 300.0): 0.02}, "f2": {(230.0, 300.0): -0.02}}), IOTAS, SW
    ).as_dict()
    a = formation_record(
        make_formation(f1_lag=8.0, s_tilde={"f1": {(230.0, 300.0): 0.2}, "f2": {(230.0, 300.0): -0.2}}),
        IOTAS,
        SW,
    ).as_dict()
    v = _verdicts({"B-tanh": b, "A-tanh": a, "B-arctan": b})
    assert v[("g", "B-tanh vs A-tanh")] == "reproduced"
    # The same runs with the labels swapped: "law A" now holds the triangle.
    assert _verdicts({"B-tanh": a, "A-tanh": b})[("g", "B-tanh vs A-tanh")] == "not reproduced"


def test_comparison_markdown(full_metrics: dict) -> None:
    md = formation_comparison_markdown({"B-tanh": full_metrics, "A-tanh": full_metrics})
    assert "| metric | B-tanh | A-tanh |" in md
    assert "max \\|s̃\\| F1 / F2, 230-300 s (rad) | 0.025 / 0.01 | 0.025 / 0.01 |" in md
    assert "(target 7.07 / 7.07 / 10)" in md
    assert "## Paper claims" in md
    assert "B-tanh: **reproduced**" in md
    # Identical variants: law A does not leave a larger s̃.
    assert "B-tanh vs A-tanh: **not reproduced**" in md
    short = formation_comparison_markdown(
        {"only": formation_record(make_formation(t_end=30.0), IOTAS, SW).as_dict()}
    )
    assert "230-300" not in short.split("## Paper claims")[0]
    assert "**skipped**" in short
    assert formation_comparison_markdown({}).endswith("No runs.\n")


# --------------------------------------------------------------------------- plots (smoke)


def test_plot_case2_writes_pngs(tmp_path: Path) -> None:
    from coordinator.plots.style import STYLE, FigureStyle
    from coordinator.studies.formation.figures import plot_formation_runs

    trajs = make_formation(t_end=200.0, dt=0.5)
    token = STYLE.set(FigureStyle("png", 30))  # a smoke test: small files, fast
    try:
        paths = plot_formation_runs(trajs, IOTAS, SW, tmp_path / "fig")
    finally:
        STYLE.reset(token)
    names = sorted(p.name for p in paths)
    assert names == sorted(
        [
            "formation_3d.png",
            "formation_xy.png",
            "position_errors.png",
            "speeds.png",
            "disturbance_estimates.png",
            "s_tilde.png",
            "distances.png",
        ]
    )
    for p in paths:
        assert p.read_bytes()[:8] == PNG_MAGIC
