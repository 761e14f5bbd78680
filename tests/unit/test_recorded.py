"""What a run directory recorded, read one way by ``shoal analyze``, ``--resume`` and ``info``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from coordinator.errors import ScenarioError
from coordinator.runs.recorded import logged_run, run_directory, run_record


def test_a_missing_run_directory_is_named(tmp_path: Path) -> None:
    assert run_directory(tmp_path) == tmp_path
    with pytest.raises(ScenarioError, match="nowhere: no such run directory$"):
        run_directory(tmp_path / "nowhere")


def test_the_record_of_a_run_is_next_to_its_log(tmp_path: Path) -> None:
    assert run_record(tmp_path / "run-ndo.mcap") is None
    (tmp_path / "run-ndo.run.json").write_text(json.dumps({"status": "ok"}), encoding="utf-8")
    assert run_record(tmp_path / "run-ndo.mcap") == {"status": "ok"}
    (tmp_path / "run.json").write_text("[]", encoding="utf-8")
    with pytest.raises(ValueError, match="not a run record"):
        run_record(tmp_path / "run.mcap")


def test_what_is_no_run_log_says_what_could_not_be_done(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    path.write_bytes(b"not mcap")
    with pytest.raises(ScenarioError, match=f"^{path}: cannot resume from this run log: "):
        logged_run(path, "resume from this run log")


@pytest.mark.parametrize("plan", ["[]", '{"kind": "observers"}', '{"kind": "x", "runs": {"a": "run-a"}}'])
def test_a_plan_that_is_no_run_plan_is_refused(tmp_path: Path, plan: str) -> None:
    from coordinator.runs.analyze import read_plan

    (tmp_path / "runs.json").write_text(plan, encoding="utf-8")
    with pytest.raises(ScenarioError, match="runs.json: not a run plan"):
        read_plan(tmp_path)
