"""``shoal run --resume`` refuses what it cannot do in one line with exit status 2, before it
touches anything."""

from __future__ import annotations

from pathlib import Path

import pytest

from coordinator.cli import main


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["run"], "give a SCENARIO"),
        (["run", "--resume", "{d}", "--set", "run.duration=3"], "--set cannot be given"),
        (["run", "case2", "--resume", "{d}"], "SCENARIO cannot be given"),
        (["run", "--resume", "{d}/nowhere"], "no such run directory"),
        (["run", "--resume", "{d}"], "no runs.json here"),
        (["run", "case2", "--checkpoint-every", "-1"], "--checkpoint-every must be a finite number"),
    ],
    ids=["no-scenario", "resume-with-set", "resume-with-scenario", "no-dir", "no-plan", "bad-interval"],
)
def test_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], says: str
) -> None:
    before = sorted(tmp_path.rglob("*"))
    assert main([a.replace("{d}", str(tmp_path)) for a in args]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1, err
    assert sorted(tmp_path.rglob("*")) == before


def test_resuming_a_completed_observer_comparison_keeps_every_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "case1"
    assert (
        main(["run", "case1", "--engine", "inprocess", "-q", "--set", "run.duration=2", "-o", str(out)]) == 0
    )
    logs = {p.name: p.stat().st_mtime_ns for p in out.glob("run-*.mcap")}
    capsys.readouterr()
    assert main(["run", "--resume", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("completed (ok), kept as it is") == 3 and len(logs) == 3
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("run-*.mcap")} == logs
    assert not (out / "interrupted").exists()
