"""``shoal link-budget``: the sonar equation's rows for a scenario, and one-line errors."""

from __future__ import annotations

import csv
import io

import pytest

from coordinator.cli import main

PHY = ["--set", "channel.model='acoustic'", "--set", "channel.phy.frequency_khz=25"]


def test_link_budget_prints_the_parameters_then_one_row_per_range(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["link-budget", "case2", *PHY, "--range", "1000,6540,6770,6970,9000"]) == 0
    out = capsys.readouterr().out.splitlines()
    params = [line for line in out if line.startswith("#")]
    assert "# frequency_khz = 25.0" in params and any(p.startswith("# bitrate_bps") for p in params)
    rows = list(csv.DictReader(io.StringIO("\n".join(x for x in out if not x.startswith("#")))))
    assert [float(r["range_m"]) for r in rows] == [1000.0, 6540.0, 6770.0, 6970.0, 9000.0]
    per = [float(r["per"]) for r in rows]
    assert per == sorted(per) and per[0] < 1e-6 and per[-1] > 0.999  # the cliff of docs/channels.md §8
    snr = [float(r["snr_db"]) for r in rows]
    assert snr == sorted(snr, reverse=True)


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--range", "500"], "no [channel.phy] table"),
        ([*PHY, "--range", "5,x"], "--range"),
    ],
)
def test_link_budget_refuses_bad_input_in_one_line(
    args: list[str], says: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["link-budget", "case2", *args]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1
