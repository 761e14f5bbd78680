"""A sweep with replications (docs/outputs.md §4): 2 points × 2 replications of a short Case 2 with
``[vary]`` draws. Two runs of it give the same results.csv but for wall_s; the replication and seed
columns follow k and the replications differ; an interrupted sweep resumes to the same table."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pytest

from coordinator.cli import main

pytestmark = [pytest.mark.slow, pytest.mark.timeout(400)]

SWEEP = """\
base = "case2"
replications = 2
[set]
"run.duration" = 5.0
"run.seed" = 3
"run.observers" = ["ndo"]
"channel.model" = "acoustic"
"vary.pose_sd" = [1.0, 1.0, 0.2, 0.05]
"vary.disturbance_phase_s" = [0.0, 10.0]
"vary.disturbance_amplitude" = [0.8, 1.2]
[grid]
"channel.drop_prob" = [0.0, 0.5]
[analysis]
settle_s = 1.0
"""


def rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("replications")
    (d / "s.toml").write_text(SWEEP)
    assert main(["sweep", str(d / "s.toml"), "-o", str(d / "out"), "-j", "2", "--quiet"]) == 0
    return d


def test_the_rows_say_replication_and_seed(swept: Path) -> None:
    table = rows(swept / "out")
    assert list(table[0])[:4] == ["run", "channel.drop_prob", "replication", "seed"]
    assert [(r["run"], r["replication"], r["seed"]) for r in table] == [
        ("r000-00", "0", "3"), ("r000-01", "1", "4"), ("r001-00", "0", "3"), ("r001-01", "1", "4"),
    ]  # fmt: skip
    assert all(r["error"] == "" for r in table)
    # the replications are different situations: the path error differs at either loss
    assert table[0]["path_err_rms"] != table[1]["path_err_rms"]
    assert table[2]["path_err_rms"] != table[3]["path_err_rms"]
    assert "\nreplications = 2\n" in (swept / "out" / "sweep.toml").read_text()


def test_a_sweep_with_replications_is_deterministic(swept: Path) -> None:
    assert main(["sweep", str(swept / "s.toml"), "-o", str(swept / "again"), "-j", "1", "--quiet"]) == 0
    assert rows(swept / "again") == rows(swept / "out")


def test_a_sweep_with_replications_resumes_to_the_same_table(swept: Path, tmp_path: Path) -> None:
    shutil.copytree(swept / "out", tmp_path / "out")
    text = (tmp_path / "out" / "results.csv").read_text()
    (tmp_path / "out" / "results.csv").write_text(text[:-30])  # the last row, cut short by a kill
    assert main(["sweep", "--resume", str(tmp_path / "out"), "-j", "1", "--quiet"]) == 0
    assert rows(tmp_path / "out") == rows(swept / "out")
