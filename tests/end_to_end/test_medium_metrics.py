"""What a run on a shared medium or with an event trigger reports (docs/outputs.md §3, §4): the
transmissions per vehicle, the losses on the medium per link, and the sweep columns and figures
of the message rate; a periodic run without a medium reports what it always did."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from coordinator.cli import main

pytestmark = pytest.mark.timeout(300)


IN_PROCESS = ["--engine", "inprocess", "-q", "--no-figures"]  # what is checked: metrics.json


def _metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())["variants"]["B-tanh"]


def test_a_tdma_run_reports_its_transmissions_and_no_losses_on_the_medium(tmp_path: Path) -> None:
    out = tmp_path / "tdma"
    assert main(["run", "case2_tdma", *IN_PROCESS, "--set", "run.duration=15", "-o", str(out)]) == 0
    m = _metrics(out)
    for name, tx in m["transmissions"].items():  # a 0.75 s cycle: 20 slots in 15 s, the first at its offset
        assert tx["sent"] == 20 and tx["per_s"] == pytest.approx(20 / 15), name
        assert tx["inter_event_min_s"] == pytest.approx(0.75) and tx["waited"] == 0, name
    for link, lm in m["links"].items():
        assert lm["dropped"]["collision"] == lm["dropped"]["half_duplex"] == 0, link
    assert sum(lm["dropped"]["loss"] for lm in m["links"].values()) > 0  # the link's own loss still applies


def test_a_periodic_run_without_a_medium_reports_what_it_did_before(tmp_path: Path) -> None:
    out = tmp_path / "plain"
    assert main(["run", "case2", *IN_PROCESS, "--set", "run.duration=3", "-o", str(out)]) == 0
    m = _metrics(out)
    assert "transmissions" not in m
    assert m["window"] == {"settle_s": 0.0, "until_s": 3.0}  # links, traffic: the whole run
    assert all(
        set(lm["dropped"]) == {"range", "loss", "outage", "topology"} and lm["superseded"] >= 0
        for lm in m["links"].values()
    )  # superseded messages were delivered late: counted apart from the dropped ones


def test_a_trigger_sweep_reports_the_message_rate_and_draws_it(tmp_path: Path) -> None:
    sweep = tmp_path / "trig.toml"
    sweep.write_text(
        'base = "case2"\n[set]\n"run.duration" = 20.0\n"trigger.rule" = "static"\n'
        '[grid]\n"trigger.c0" = [0.0, 0.3]\n"run.seed" = [0]\n[analysis]\nsettle_s = 10.0\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "-o", str(out), "-q"]) == 0
    rows = list(csv.DictReader((out / "results.csv").open()))
    rate = {float(r["trigger.c0"]): float(r["msgs_per_s"]) for r in rows}
    assert rate[0.0] == pytest.approx(10.0) and 0 < rate[0.3] < 1.0  # c0 = 0: every check, 0.1 s
    assert all(float(r["inter_event_p50_s"]) >= 0.1 - 1e-9 and r["lost_on_medium"] == "0" for r in rows)
    assert (out / "figures" / "error_vs_messages.png").is_file()
    assert (out / "figures" / "inter_event_times.png").is_file()
