"""``shoal sweep`` end to end: a tiny grid through the CLI writes the table and the figures; delivery
falls with the loss probability; a rerun (serial, from the resolved sweep.toml) gives the same rows;
the distributed engine gives the in-process rows; invalid sweeps fail up front, naming the key, and
write nothing."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coordinator.cli import main
from coordinator.engines.inprocess import run_formation
from coordinator.scenario.spec import load
from coordinator.sweep.metrics import point_metrics
from coordinator.sweep.window import AnalysisWindow

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]

TINY = """\
base = "case2"
[set]
"run.duration" = 4.0
"run.observers" = ["ndo"]
"channel.model" = "acoustic"
[grid]
"channel.drop_prob" = [0.0, 0.5]
"channel.latency_s" = [0.0, 0.5]
"run.seed" = [0, 1]
[analysis]
settle_s = 1.0
compare = "channel.latency_s"
"""
KEYS = ["channel.drop_prob", "channel.latency_s", "run.seed"]
METRICS = [
    "s_tilde_rms", "s_tilde_max", "dist_err_rms", "dist_err_max", "path_err_rms", "delivery",
    "delivery_whole_run", "delivered", "dropped", "superseded", "delay_mean_s", "aoi_mean_s",
    "aoi_p95_s", "aoi_max_s", "s_tilde_rms_f1", "s_tilde_max_f2", "dist_err_rms_leader-f1",
    "dist_err_rms_f1-f2", "delivery_leader", "delivery_f2",
]  # fmt: skip


def shoal(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "coordinator.cli", *args], capture_output=True, text=True, timeout=timeout
    )


def read_rows(out: Path, name: str = "results.csv") -> list[dict[str, str]]:
    with (out / name).open(newline="") as f:
        return list(csv.DictReader(f))


def without_wall(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("sweep")
    (d / "tiny.toml").write_text(TINY)
    res = shoal("sweep", str(d / "tiny.toml"), "-o", str(d / "out"))
    assert res.returncode == 0, res.stderr
    assert "8/8 runs" in res.stderr
    return d, d / "out"


def test_tiny_sweep_writes_the_table_and_the_figures(tiny: tuple[Path, Path]) -> None:
    _, out = tiny
    rows = read_rows(out)
    assert len(rows) == 8
    cols = list(rows[0])
    assert cols[: 1 + len(KEYS)] == ["run", *KEYS] and cols[-2:] == ["wall_s", "error"]
    assert set(METRICS) <= set(cols)
    # grid order: the first key slowest, the seed fastest
    assert [r["run"] for r in rows] == [f"r{i:03d}" for i in range(8)]
    assert [(float(r[KEYS[0]]), float(r[KEYS[1]]), int(r[KEYS[2]])) for r in rows] == [
        (p, lat, s) for p in (0.0, 0.5) for lat in (0.0, 0.5) for s in (0, 1)
    ]
    for r in rows:
        assert r["error"] == ""
        assert all(math.isfinite(float(r[m])) for m in METRICS), r
        assert float(r["wall_s"]) > 0
    # latency 0.5 s shows in the delay and the age of information (AoI ≥ delay)
    for r in rows:
        lat = float(r["channel.latency_s"])
        assert lat < float(r["delay_mean_s"]) < lat + 0.1
        assert float(r["aoi_p95_s"]) >= float(r["delay_mean_s"])
    figs = {p.name for p in (out / "figures").iterdir()}
    assert figs == {
        "error_vs_channel.drop_prob.png", "error_vs_channel.latency_s.png",
        "heatmap_channel.drop_prob_channel.latency_s.png", "delivery_ratio.png", "aoi_hist.png",
    }  # fmt: skip
    assert all((out / "figures" / f).stat().st_size > 10_000 for f in figs)
    assert (out / "base.toml").is_file() and 'base = "base.toml"' in (out / "sweep.toml").read_text()
    with np.load(out / "aoi_samples.npz") as z:
        assert sorted(z.files) == [r["run"] for r in rows]
        assert all(z[k].size > 0 and np.all(z[k] > 0) for k in z.files)


def test_the_summary_holds_each_grid_points_replications(tiny: tuple[Path, Path]) -> None:
    """summary.csv: the two seeds of each point; paired.csv: latency 0.5 s against none, per loss."""
    rows, summary, paired = (read_rows(tiny[1], f) for f in ("results.csv", "summary.csv", "paired.csv"))
    assert len(summary) == 4 and list(summary[0])[:4] == [*KEYS[:2], "n", "n_failed"]
    for s, pair in zip(summary, zip(rows[::2], rows[1::2], strict=True), strict=True):
        assert (s["n"], s["n_failed"]) == ("2", "0")
        x = np.array([float(r["dist_err_rms"]) for r in pair])
        assert float(s["dist_err_rms_mean"]) == pytest.approx(x.mean(), rel=1e-12)
        assert float(s["dist_err_rms_std"]) == pytest.approx(x.std(ddof=1), rel=1e-12)
        assert float(s["dist_err_rms_ci_low"]) <= x.min() <= x.max() <= float(s["dist_err_rms_ci_high"])
    assert [(p["channel.drop_prob"], p["channel.latency_s"], p["baseline"], p["n"]) for p in paired] == [
        ("0.0", "0.5", "0.0", "2"), ("0.5", "0.5", "0.0", "2")
    ]  # fmt: skip
    for p in paired:  # the delay grows by the latency
        low, mean, high = (float(p[f"delay_mean_s_diff_{s}"]) for s in ("ci_low", "mean", "ci_high"))
        assert 0.4 < mean < 0.6 and low <= mean <= high


def test_delivery_ratio_falls_with_drop_prob(tiny: tuple[Path, Path]) -> None:
    rows = read_rows(tiny[1])
    for r in rows:
        ratio = float(r["delivery"])
        if float(r["channel.drop_prob"]) == 0.0:
            assert ratio == 1.0 and int(r["dropped"]) == 0
        else:
            assert 0.3 < ratio < 0.7 and int(r["dropped"]) > 0, r
        assert int(r["delivered"]) > 0
    for lat in (0.0, 0.5):  # at the same latency, loss ages the information
        same = [r for r in rows if float(r["channel.latency_s"]) == lat]
        lossless = [float(r["aoi_mean_s"]) for r in same if float(r["channel.drop_prob"]) == 0.0]
        lossy = [float(r["aoi_mean_s"]) for r in same if float(r["channel.drop_prob"]) == 0.5]
        assert max(lossless) < min(lossy)


def test_rerun_gives_identical_rows(tiny: tuple[Path, Path]) -> None:
    """Same seeds, same rows: here serially, in this process, from the resolved sweep.toml."""
    d, out = tiny
    again = d / "again"
    assert main(["sweep", str(out / "sweep.toml"), "-o", str(again), "--jobs", "1"]) == 0
    first, second = read_rows(out), read_rows(again)
    assert without_wall(second) == without_wall(first)
    # the seed changes the lossy channel's realisation (and nothing else)
    lossy = [r for r in first if float(r["channel.drop_prob"]) == 0.5]
    assert lossy[0]["dropped"] != lossy[1]["dropped"] or lossy[2]["dropped"] != lossy[3]["dropped"]


def test_point_metrics_agree_with_the_run(scenarios_dir: Path) -> None:
    over = ["run.duration=3", "run.observers=['ndo']", "channel.model='acoustic'", "channel.drop_prob=0.3"]
    sc = load(scenarios_dir / "case2.toml", over)
    res = run_formation(sc, "ndo")
    out = point_metrics(sc, res, AnalysisWindow(0.0))
    row = out.row
    assert row["delivered"] == sum(c["delivered"] for c in res.channel.values())
    assert row["superseded"] == sum(c["superseded"] for c in res.channel.values())
    st = np.concatenate([res.vehicles[f].traj["s_tilde"] for f in ("f1", "f2")])
    assert row["s_tilde_rms"] == pytest.approx(float(np.sqrt(np.mean(st**2))))
    assert row["s_tilde_max"] == float(np.max(np.abs(st)))
    tr = {n: res.vehicles[n].traj for n in ("leader", "f1")}
    d = np.hypot(tr["leader"]["x"] - tr["f1"]["x"], tr["leader"]["y"] - tr["f1"]["y"])
    d = np.hypot(d, tr["leader"]["z"] - tr["f1"]["z"])
    assert row["dist_err_rms_leader-f1"] == pytest.approx(float(np.sqrt(np.mean((d - 5.0) ** 2))))
    aoi = np.concatenate([res.vehicles[f].traj["aoi"] for f in ("f1", "f2")])
    assert row["aoi_mean_s"] == pytest.approx(float(aoi.mean()))
    assert out.aoi.size == aoi.size


@pytest.mark.zenoh
def test_distributed_sweep_gives_the_in_process_rows(tmp_path: Path) -> None:
    text = TINY.replace('"run.duration" = 4.0', '"run.duration" = 2.0').replace(
        "settle_s = 1.0", "settle_s = 0.5"
    )
    text = text.replace('"channel.latency_s" = [0.0, 0.5]\n', "").replace('"run.seed" = [0, 1]\n', "")
    text = text.replace('compare = "channel.latency_s"\n', "")
    (tmp_path / "s.toml").write_text(text + 'engine = "distributed"\n')
    res = shoal("sweep", str(tmp_path / "s.toml"), "-o", str(tmp_path / "dist"))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "dist" / "runs" / "r001" / "run.mcap").stat().st_size > 0
    argv = ["sweep", str(tmp_path / "s.toml"), "-o", str(tmp_path / "inproc"), "--engine", "inprocess"]
    assert main(argv) == 0
    dist, inproc = read_rows(tmp_path / "dist"), read_rows(tmp_path / "inproc")
    assert len(dist) == 2 and without_wall(dist) == without_wall(inproc)


def _fails(tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]) -> str:
    (tmp_path / "bad.toml").write_text(text)
    out = tmp_path / "out"
    rc = main(["sweep", str(tmp_path / "bad.toml"), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert not out.exists(), "an invalid sweep must write nothing"
    return err


def test_invalid_grid_value_fails_up_front(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = TINY.replace('"channel.drop_prob" = [0.0, 0.5]', '"channel.drop_prob" = [0.0, 1.5]')
    err = _fails(tmp_path, text, capsys)
    assert "channel.drop_prob" in err and "1.5" in err and "[0, 1]" in err
    assert "grid point 5 of 8" in err and "nothing was run" in err


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("[grid]", "[grids]"), "top level: unknown keys ['grids']"),
        (("settle_s = 1.0", "settle = 1.0"), "analysis: unknown keys ['settle']"),
        (('"channel.drop_prob"', '"channel.drop_probability"'), "unknown keys ['drop_probability']"),
        (("[0.0, 0.5]", "[]"), "grid.channel.drop_prob: empty array"),
        (("[0.0, 0.5]", "0.5"), "grid.channel.drop_prob: must be an array of values"),
        (("settle_s = 1.0", "settle_s = 4.0"), "analysis.settle_s: 4 s leaves no samples"),
        (("settle_s = 1.0", "settle_s = 1.0\nuntil_s = 4.5"),
         "grid point 1 (r000): analysis.until_s: 4.5 s is past the run's end (run.duration = 4 s)"),
        (("settle_s = 1.0", "settle_s = 1.0\nuntil_s = 1.0"), "analysis.until_s: must be \"end\" or a"),
        (('"run.seed" = [0, 1]', '"run.seed" = [0, 0]'), "grid.run.seed: value 0 listed twice"),
        (('base = "case2"', 'base = "case9"'), "base: case9: no such scenario file"),
        (('"channel.model"', '"channel.latency_s" = 0.1\n"channel.model"'),
         "grid.channel.latency_s: also in [set]"),
        (('compare = "channel.latency_s"', 'compare = "run.duration"'),
         "analysis.compare: 'run.duration' is not swept; compare a swept key"),
    ],
)  # fmt: skip
def test_invalid_sweep_fails_clearly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], change: tuple[str, str], message: str
) -> None:
    old, new = change
    assert old in TINY
    assert message in _fails(tmp_path, TINY.replace(old, new, 1), capsys)


def test_non_empty_output_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "s.toml").write_text(TINY)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("earlier result")
    assert main(["sweep", str(tmp_path / "s.toml"), "-o", str(tmp_path / "out")]) == 2
    assert "not empty" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["keep.txt"]
