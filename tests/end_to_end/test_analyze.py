"""``shoal analyze RUN_DIR`` rebuilds a run's analysis from its logs; ``--quiet`` and ``--version``.

The runs are in-process (both engines write the same run directory, and the distributed one is
read back by the same code: tests/process/test_distributed.py).
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from coordinator.cli import main

pytestmark = pytest.mark.timeout(300)

RUN = ["run", "case2", "--engine", "inprocess", "--set", "run.duration=12", "--compare", "A-tanh"]


def _without_wall(m: Any) -> Any:
    """``metrics.json`` without the wall-clock times, which differ from run to run."""
    if isinstance(m, dict):
        return {k: _without_wall(v) for k, v in m.items() if k != "wall_s"}
    return m


@pytest.fixture(scope="module")
def done(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("analyze") / "run"
    assert main([*RUN, "-o", str(out), "--quiet"]) == 0
    return out


def test_analyze_rebuilds_the_analysis_byte_for_byte(done: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(done, copy)
    for gone in ("metrics.json", "comparison.md", "figures", "trajectories"):
        p = copy / gone
        shutil.rmtree(p) if p.is_dir() else p.unlink()
    assert main(["analyze", str(copy), "--quiet"]) == 0
    for name in ("metrics.json", "comparison.md"):
        assert (copy / name).read_bytes() == (done / name).read_bytes(), name
    figures = sorted(p.relative_to(copy) for p in (copy / "figures").rglob("*.png"))
    assert figures == sorted(p.relative_to(done) for p in (done / "figures").rglob("*.png"))
    assert len(figures) == 14
    for npz in (done / "trajectories").rglob("*.npz"):
        assert (copy / npz.relative_to(done)).read_bytes() == npz.read_bytes()


def test_no_figures_writes_the_same_run_directory_but_its_figures(
    done: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bare"
    assert main([*RUN, "-o", str(out), "--quiet", "--no-figures"]) == 0
    assert json.loads(capsys.readouterr().out)["figures"] == []
    assert [p for p in (out / "figures").rglob("*") if p.is_file()] == []
    assert (out / "comparison.md").read_bytes() == (done / "comparison.md").read_bytes()
    metrics = json.loads((out / "metrics.json").read_text())
    assert _without_wall(metrics) == _without_wall(json.loads((done / "metrics.json").read_text()))
    assert sorted(p.name for p in out.glob("view*.mcap")) == sorted(p.name for p in done.glob("view*.mcap"))
    for npz in (done / "trajectories").rglob("*.npz"):
        assert (out / npz.relative_to(done)).read_bytes() == npz.read_bytes()


def test_an_interrupted_analysis_is_finished_by_analyze(done: Path, tmp_path: Path) -> None:
    out = tmp_path / "interrupted"
    p = subprocess.Popen(
        [sys.executable, "-m", "coordinator.cli", *RUN, "-o", str(out)],
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    assert p.stderr is not None
    lines = []
    for line in p.stderr:  # the status line that says the analysis begins
        lines.append(line)
        if line.startswith("shoal: analysing"):
            p.send_signal(signal.SIGINT)
            break
    rest = p.stderr.read()
    assert p.wait(timeout=60) == 130, "".join(lines) + rest
    assert f"`shoal analyze {out}` finishes it" in rest
    assert main(["analyze", str(out), "--quiet", "--no-figures"]) == 0  # what is checked: the metrics
    rebuilt = json.loads((out / "metrics.json").read_text())
    assert _without_wall(rebuilt) == _without_wall(json.loads((done / "metrics.json").read_text()))


def test_analyze_refuses_what_is_not_a_run_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["analyze", str(tmp_path / "nowhere")]) == 2
    assert main(["analyze", str(tmp_path)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"{tmp_path / 'nowhere'}: no such run directory",
        f"{tmp_path}: no runs.json here; shoal analyze needs a run directory of shoal run",
    ]


def test_quiet_prints_the_summary_only(tmp_path: Path) -> None:
    res = subprocess.run(
        [sys.executable, "-m", "coordinator.cli", "run", "case1", "--engine", "inprocess", "--quiet",
         "--no-figures", "--set", "run.duration=2", "--set", "run.observers=['ndo']",
         "-o", str(tmp_path / "q")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    assert json.loads(res.stdout)["run_dir"] == str(tmp_path / "q")
    loud = subprocess.run(
        [sys.executable, "-m", "coordinator.cli", "run", "case1", "--engine", "inprocess", "--no-figures",
         "--set", "run.duration=2", "--set", "run.observers=['ndo']", "-o", str(tmp_path / "l")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert "shoal: analysing 1 run(s)" in loud.stderr and "ndo 100%" in loud.stderr


def test_version_names_shoal_and_its_core_dependencies() -> None:
    from importlib import metadata

    cmd = [sys.executable, "-m", "coordinator.cli", "--version"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0
    line = res.stdout.strip()
    assert line.startswith(f"shoal {metadata.version('shoal')} (Python ")
    assert (
        f"numba {metadata.version('numba')}" in line
        and f"eclipse-zenoh {metadata.version('eclipse-zenoh')}" in line
    )


def test_a_trajectory_cut_short_by_the_log_is_analysed_over_the_common_span(tmp_path: Path) -> None:
    """A vehicle whose log lacks its last telemetry (read-back names it in ``errors``) leaves the
    formation metrics over the span every vehicle covers, and the error in metrics.json."""
    from dataclasses import replace

    from coordinator.engines.inprocess import run_formation
    from coordinator.plots.style import FigureStyle
    from coordinator.plots.workers import FigureWorkers
    from coordinator.runs.formation import analyse_formation
    from coordinator.runs.progress import say_nothing
    from coordinator.scenario.builtin import resolve_scenario_path
    from coordinator.scenario.spec import load

    sc = load(resolve_scenario_path("case2"), ["run.duration=6"])
    res = run_formation(sc, "fosmo")
    f1 = res.vehicles["f1"]
    short = replace(f1, traj={k: v[:400] for k, v in f1.traj.items()})
    gap = (
        "vehicle f1: the log lacks its telemetry from window 41 on, which it acked; its trajectory ends there"
    )
    cut = replace(res, vehicles={**res.vehicles, "f1": short}, errors=(gap,))
    with FigureWorkers(style=FigureStyle(figures=False)) as workers:  # what is checked: the metrics
        summary = analyse_formation(sc, {"B-tanh": cut}, tmp_path, "inprocess", workers, say_nothing)
    m = json.loads((tmp_path / "metrics.json").read_text())["variants"]["B-tanh"]
    assert summary["errors"] == [f"B-tanh: {gap}"] and m["errors"] == [gap]
    assert m["distances"]["leader-f1"]["at_end"]["t"] == pytest.approx(f1.traj["t"][399])


def test_info_summarises_every_run_log(done: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", str(done)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{done}: 2 run log(s)\n")
    for log in ("run-B-tanh.mcap", "run-A-tanh.mcap"):
        assert f"\n{log}  (" in out
    assert out.count("engine inprocess   observer fosmo   status ok") == 2
    assert out.count("vehicles    leader, f1, f2") == 2 and out.count("errors      none") == 2
    assert "windows recorded per vehicle [121, 121, 121]" in out  # 12 s: [0, 1) then 0.1 s windows
    assert "    auv/1/s " in out and "    clock " in out


def test_info_refuses_a_directory_without_logs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == f"{tmp_path}: no run log (*.mcap) here"


@pytest.mark.parametrize(("fmt", "magic"), [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_figures_in_the_format_asked_for(tmp_path: Path, fmt: str, magic: bytes) -> None:
    out = tmp_path / fmt
    args = [
        "run",
        "case1",
        "--engine",
        "inprocess",
        "--set",
        "run.duration=6",
        "--set",
        "run.observers=['ndo']",
    ]
    assert main([*args, "--figure-format", fmt, "-q", "-o", str(out)]) == 0
    figures = sorted((out / "figures").iterdir())
    assert len(figures) == 6 and all(
        p.suffix == f".{fmt}" and p.read_bytes().startswith(magic) for p in figures
    )


def test_bad_figure_options_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "case1", "--dpi", "5", "-o", str(tmp_path / "x")]) == 2
    assert capsys.readouterr().err.strip() == "shoal run: --dpi: must be an integer from 20 to 1200, got 5"
    assert not (tmp_path / "x").exists()


def test_a_quiet_sweep_says_nothing_but_its_summary(tmp_path: Path) -> None:
    sweep = tmp_path / "s.toml"
    sweep.write_text('base = "case2"\n[set]\n"run.duration" = 2.0\n[grid]\n"run.seed" = [0, 1]\n'
                     '[analysis]\nsettle_s = 1.0\n')  # fmt: skip
    cmd = [sys.executable, "-m", "coordinator.cli", "sweep", str(sweep), "-q", "-o", str(tmp_path / "o")]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr
    assert res.stderr == "" and json.loads(res.stdout)["runs"] == 2
