"""The Pareto-front figure in a real sweep: Case 2 cut to 10 s, a periodic, a held-back static and a
dynamic trigger under two losses, two replications; ``figures/pareto.png`` is written, the static
rule without threshold held back by 1 s checked every 0.1 s is periodic exchange at 1 s (every
metric of every run equal to those of a comm period of 1 s), and the figure drawn from the sweep's
summary.csv has its intervals as error bars."""

from __future__ import annotations

import csv
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from coordinator.plots import pareto
from coordinator.sweep.results import number

pytestmark = [pytest.mark.slow, pytest.mark.timeout(400)]

TEMPLATE = """\
base = "case2"
replications = 2
[set]
"run.duration" = 10.0
"channel.model" = "acoustic"
"channel.preset" = "short_range_fast_v1"
"vary.pose_sd" = [0.5, 0.5, 0.1, 0.05]
[grid]
@SCHEMES@
"channel.drop_prob" = [0.0, 0.5]
[analysis]
settle_s = 4.0
"""
TINY = TEMPLATE.replace(
    "@SCHEMES@",
    '"trigger" = [{ rule = "periodic" }, { rule = "static", c0 = 0.0, min_interval_s = 1.0 }, '
    '{ rule = "dynamic", sigma = 10.0 }]',
)
#: The same runs with the periodic rule at a comm period of 1 s.
EVERY_SECOND = TEMPLATE.replace("@SCHEMES@", '"channel.comm_period" = [1.0]')
TRIGGERS = tomllib.loads(TINY)["grid"]["trigger"]


def _sweep(d: Path, name: str, text: str) -> Path:
    (d / f"{name}.toml").write_text(text)
    res = subprocess.run(
        [sys.executable, "-m", "coordinator.cli", "sweep", str(d / f"{name}.toml"), "-o", str(d / name),
         "-j", "2", "-q"], capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    return d / name


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _sweep(tmp_path_factory.mktemp("pareto"), "tiny", TINY)


def _csv(out: Path, name: str = "results.csv") -> list[dict[str, str]]:
    with (out / name).open(newline="") as f:
        return list(csv.DictReader(f))


def _summary(out: Path) -> list[dict[str, object]]:
    """summary.csv read back, the trigger cell parsed to its table as the sweep holds it."""
    rows = _csv(out, "summary.csv")
    keys = ("trigger", "channel.drop_prob")
    return [{k: tomllib.loads(f"t = {v}")["t"] if k in keys else number(v or "nan") for k, v in r.items()}
            for r in rows]  # fmt: skip


def test_the_sweep_draws_the_pareto_figure(swept: Path) -> None:
    assert (swept / "figures" / "pareto.png").stat().st_size > 10_000


def test_a_static_rule_held_back_by_one_second_is_periodic_at_one_second(swept: Path) -> None:
    """6 messages per vehicle in [4 s, 10 s) at every replication and loss (sending does not depend
    on the loss), against 10 a second for the periodic rule."""
    rows = _summary(swept)
    assert [r["trigger"] for r in rows] == [t for t in TRIGGERS for _ in range(2)]
    held = [r for r in rows if r["trigger"] == TRIGGERS[1]]
    assert [(r["msgs_per_s_mean"], r["msgs_per_s_std"]) for r in held] == [(1.0, 0.0)] * 2
    assert [r["msgs_per_s_mean"] for r in rows if r["trigger"] == TRIGGERS[0]] == [10.0, 10.0]


def test_the_held_back_static_rule_is_the_periodic_rule_at_its_interval(swept: Path) -> None:
    """Every metric of every run (replications and losses) equal, to the last digit."""
    periodic = _csv(_sweep(swept.parent, "every_second", EVERY_SECOND))
    held = [r for r in _csv(swept) if r["trigger"] == '{rule = "static", c0 = 0.0, min_interval_s = 1.0}']
    assert len(held) == len(periodic) == 4
    for a, b in zip(held, periodic, strict=True):
        same = {k: a[k] for k in a if k not in ("run", "trigger", "wall_s")}
        assert same == {k: b[k] for k in same}


def test_the_bars_of_the_sweeps_figure_are_its_summary_intervals(swept: Path) -> None:
    rows = _summary(swept)
    grid = [("trigger", TRIGGERS), ("channel.drop_prob", [0.0, 0.5])]
    fig = pareto.pareto_figure(rows, grid)
    groups = pareto.series(rows, grid)  # the held-back static rule is in the periodic series
    assert list(groups) == [
        (("rule", r), ("drop_prob", p)) for r in ("periodic", "dynamic") for p in ("0", "0.5")
    ]
    drawn = fig.axes[0].containers
    assert len(drawn) == 4 and [len(v) for v in groups.values()] == [2, 2, 1, 1]
    for c, points in zip(drawn, groups.values(), strict=True):
        ybars = np.array(c.lines[2][1].get_segments())
        want = [[r["coord_err_rms_ci_low"], r["coord_err_rms_ci_high"]] for r in points]
        assert ybars[:, :, 1].tolist() == want
