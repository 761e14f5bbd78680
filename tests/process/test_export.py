"""``shoal export`` of an in-process and a distributed run of one scenario: the same content, with units."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.zenoh, pytest.mark.timeout(300)]
pq = pytest.importorskip("pyarrow.parquet", reason="the Parquet export needs pyarrow (shoal[parquet])")

VEHICLES = ("leader", "f1", "f2")


def _shoal(*args: str) -> subprocess.CompletedProcess[str]:
    res = subprocess.run([sys.executable, "-m", "coordinator.cli", *args], capture_output=True, text=True,
                         timeout=240)  # fmt: skip
    assert res.returncode == 0, res.stderr
    return res


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("export")
    out = {}
    for engine in ("inprocess", "distributed"):
        out[engine] = base / engine
        _shoal(
            "run",
            "case2_bursty",
            "--engine",
            engine,
            "--set",
            "run.duration=4",
            "-q",
            "--no-figures",
            "-o",
            str(out[engine]),
        )
        for fmt in ("csv", "parquet"):
            _shoal("export", str(out[engine]), "--format", fmt)
    return out


def test_csv_exports_of_both_engines_are_identical_with_units(runs: dict[str, Path]) -> None:
    a, b = (runs[e] / "export" for e in ("inprocess", "distributed"))
    for name in (*VEHICLES, "units"):
        assert (a / f"{name}.csv").read_bytes() == (b / f"{name}.csv").read_bytes(), name
    with (a / "units.csv").open(encoding="utf-8") as f:
        units = {row[0]: row[1] for row in csv.reader(f)}
    assert units["field"] == "unit" and units["x"] == "m" and units["tau_M"] == "N*m" and units["aoi"] == "s"
    with (a / "f1.csv").open(encoding="utf-8") as f:
        header = next(csv.reader(f))
    assert set(header) <= set(units) and "s_tilde" in header


def test_parquet_exports_equal_the_csv_and_carry_units(runs: dict[str, Path]) -> None:
    for engine, run in runs.items():
        for name in VEHICLES:
            table = pq.read_table(run / "export" / f"{name}.parquet")
            with (run / "export" / f"{name}.csv").open(encoding="utf-8") as f:
                rows = list(csv.reader(f))
            data = np.array([[float(v) for v in r] for r in rows[1:]])
            assert table.column_names == rows[0]
            for j, col in enumerate(rows[0]):
                assert table.column(col).to_numpy().tobytes() == data[:, j].tobytes(), (engine, name, col)
            meta = table.schema.field("u").metadata
            assert meta[b"unit"] == b"m/s" and meta[b"description"] == b"body velocity u"
            assert table.schema.metadata[b"vehicle"] == name.encode()
            assert table.schema.metadata[b"engine"] == engine.encode()
    with np.load(runs["inprocess"] / "trajectories" / "B-tanh" / "f2.npz") as z:
        t = pq.read_table(runs["distributed"] / "export" / "f2.parquet")
        assert t.column("x").to_numpy().tobytes() == z["x"].tobytes()
