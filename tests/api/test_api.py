"""``import shoal`` against ``shoal run``: the same run gives the same files, a run the command
line made reads back as the API's own, the tables carry the names and units of vehicle/fields.py
and channel/events.py, and bad input raises the line the command line prints."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

import shoal
from channel.events import Outcome
from coordinator.cli import main
from shoal.tables import EVENT_COLUMNS
from vehicle.fields import BY_NAME, FIELDS, FORMATION_FIELDS

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]

SECONDS = 2.0


def without_wall_times(obj: Any) -> Any:
    """``obj`` without its ``wall_s`` keys: the wall-clock seconds of a run, the one part of
    metrics.json that differs between two runs of the same scenario."""
    if isinstance(obj, dict):
        return {k: without_wall_times(v) for k, v in obj.items() if k != "wall_s"}
    if isinstance(obj, list):
        return [without_wall_times(v) for v in obj]
    return obj


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[shoal.Run, Path]:
    """Case 2 for SECONDS s through the API and through ``shoal run``."""
    d = tmp_path_factory.mktemp("api")
    api = shoal.run(shoal.load_scenario("case2", set={"run.duration": SECONDS}), out=d / "api")
    argv = ["run", "case2", "--engine", "inprocess", "--set", f"run.duration={SECONDS}", "-o", str(d / "cli")]
    assert main([*argv, "-q"]) == 0
    return api, d / "cli"


def test_the_api_and_the_command_line_write_the_same_run(runs: tuple[shoal.Run, Path]) -> None:
    api, cli = runs
    npz = sorted(p.relative_to(cli) for p in (cli / "trajectories").rglob("*.npz"))
    assert npz == sorted(p.relative_to(api.run_dir) for p in (api.run_dir / "trajectories").rglob("*.npz"))
    assert len(npz) == 3
    for p in npz:
        assert (api.run_dir / p).read_bytes() == (cli / p).read_bytes(), p
    a = json.loads((api.run_dir / "metrics.json").read_text())
    c = json.loads((cli / "metrics.json").read_text())
    assert a != c  # the wall times differ ...
    assert without_wall_times(a) == without_wall_times(c)  # ... and nothing else
    assert api.metrics == a
    assert sorted(p.name for p in api.figures()) == sorted(p.name for p in (cli / "figures").rglob("*.png"))


def test_open_run_reads_a_command_line_run_as_the_api_run(runs: tuple[shoal.Run, Path]) -> None:
    api, cli = runs
    opened = shoal.open_run(cli)
    assert (opened.kind, opened.variants, opened.vehicles) == (
        "formation",
        ("B-tanh",),
        ("leader", "f1", "f2"),
    )
    for v in api.vehicles:
        a, c = api.trajectory(v), opened.trajectory(v, "B-tanh")
        pd.testing.assert_frame_equal(a, c)
        assert a.attrs == c.attrs
    pd.testing.assert_frame_equal(api.events, opened.events)
    assert without_wall_times(api.metrics) == without_wall_times(opened.metrics)


def test_a_trajectory_has_the_recorded_fields_and_their_units(runs: tuple[shoal.Run, Path]) -> None:
    df = runs[0].trajectory("f1")
    assert df.index.name == "t" and list(df.columns) == list(FORMATION_FIELDS[1:])
    assert df.attrs["units"] == {f: BY_NAME[f].unit for f in FORMATION_FIELDS}
    assert df.attrs["descriptions"] == {f: BY_NAME[f].description for f in FORMATION_FIELDS}
    assert len(df) == SECONDS * 100 and df.index[1] - df.index[0] == pytest.approx(0.01)
    assert df.attrs["units"]["s_tilde"] == "1" and df.attrs["units"]["aoi"] == "s"


def test_the_events_have_named_columns_and_outcome_labels(runs: tuple[shoal.Run, Path]) -> None:
    api, _ = runs
    ev = api.events
    assert tuple(ev.columns) == EVENT_COLUMNS and len(ev) > 0
    assert set(ev["outcome"]) <= {o.label for o in Outcome} and "delivered" in set(ev["outcome"])
    assert set(ev["receiver"]) == set(api.vehicles) and set(ev["variant"]) == {"B-tanh"}
    assert (ev["src"] == [api.vehicles[i] for i in ev["src_index"]]).all()
    delivered = ev[ev["outcome"] == "delivered"].groupby("receiver").size().to_dict()
    channel = api.metrics["variants"]["B-tanh"]["channel"]
    assert delivered == {v: channel[v]["delivered"] for v in api.vehicles}


def test_figures_are_drawn_again_into_another_directory(runs: tuple[shoal.Run, Path], tmp_path: Path) -> None:
    api, _ = runs
    again = api.figures(tmp_path / "again")
    assert sorted(p.name for p in again) == sorted(p.name for p in api.figures())
    assert all(p.parent == tmp_path / "again" and p.stat().st_size > 0 for p in again)


def cli_stderr(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    capsys.readouterr()
    assert main(argv) == 2
    return capsys.readouterr().err.strip()


@pytest.mark.parametrize(
    ("call", "argv"),
    [
        (lambda: shoal.load_scenario("case9"), ["validate", "case9"]),
        (
            lambda: shoal.load_scenario("case2", set={"run.bogus": 1}),
            ["validate", "case2", "--set", "run.bogus=1"],
        ),
        (
            lambda: shoal.run("case2", set={"run.duration": -1.0}),
            ["run", "case2", "--set", "run.duration=-1.0"],
        ),
        (lambda: shoal.run("case2", engine="bogus"), ["run", "case2", "--set", "run.engine=bogus"]),
        (lambda: shoal.open_run("/nonexistent/run"), ["analyze", "/nonexistent/run"]),
    ],
    ids=["unknown-scenario", "bad-key", "bad-value", "bad-engine", "no-run-directory"],
)
def test_bad_input_raises_the_line_the_command_line_prints(
    call: Any, argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(shoal.ScenarioError) as exc:
        call()
    assert str(exc.value) == cli_stderr(argv, capsys)


def test_a_case1_run_selects_the_observer_as_its_variant(capfd: pytest.CaptureFixture[str]) -> None:
    r = shoal.run("case1", set={"run.duration": 1.0, "run.observers": ["fosmo", "ndo"]})
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")  # quiet by default
    assert (r.kind, r.variants, r.vehicles) == ("observers", ("fosmo", "ndo"), ("auv0",))
    fosmo, ndo = r.trajectory("auv0"), r.trajectory("auv0", variant="ndo")
    assert list(fosmo.columns) == list(FIELDS[1:]) and len(fosmo) == len(ndo) == 100
    assert not fosmo["Gh_u"].equals(ndo["Gh_u"])  # two observers, two estimates
    assert r.events.empty and tuple(r.events.columns) == EVENT_COLUMNS
    with pytest.raises(shoal.ScenarioError, match="no variant 'smo'"):
        r.trajectory("auv0", "smo")
    run_dir = r.run_dir
    assert run_dir.is_dir()
    del r
    assert not run_dir.exists()  # a temporary run directory goes with its Run


TINY_SWEEP = """\
base = "case2"
[set]
"run.duration" = 1.0
"channel.model" = "acoustic"
[grid]
"channel.drop_prob" = [0.0, 0.5]
[analysis]
settle_s = 0.5
"""


def test_a_sweep_returns_the_rows_of_its_results_csv(tmp_path: Path) -> None:
    (tmp_path / "tiny.toml").write_text(TINY_SWEEP)
    table = shoal.sweep(tmp_path / "tiny.toml", jobs=1, out=tmp_path / "out")
    with (tmp_path / "out" / "results.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(table.columns) == list(rows[0]) and len(table) == len(rows) == 2
    assert list(table["channel.drop_prob"]) == [0.0, 0.5] and list(table["error"]) == ["", ""]
    for got, want in zip(table.to_dict("records"), rows, strict=True):
        for k, v in want.items():
            assert (
                str(got[k]) == v or (v == "" and pd.isna(got[k])) or float(got[k]) == pytest.approx(float(v))
            )
    assert list(table.columns[:4]) == ["run", "channel.drop_prob", "replication", "seed"]
    with pytest.raises(shoal.ScenarioError, match=r"^replications: must be an integer >= 1 .*, got 0$"):
        shoal.sweep(tmp_path / "tiny.toml", replications=0)


def test_a_sweep_runs_each_point_replications_times(tmp_path: Path) -> None:
    (tmp_path / "tiny.toml").write_text(TINY_SWEEP)
    table = shoal.sweep(tmp_path / "tiny.toml", jobs=1, replications=2, out=tmp_path / "out")
    assert list(table["run"]) == ["r000-00", "r000-01", "r001-00", "r001-01"]
    assert list(table["replication"]) == [0, 1, 0, 1] and list(table["seed"]) == [0, 1, 0, 1]
    assert list(table["error"]) == [""] * 4
    assert "\nreplications = 2\n" in (tmp_path / "out" / "sweep.toml").read_text()
