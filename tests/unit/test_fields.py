"""docs/outputs.md §1: the one table of recorded fields (``vehicle.fields``), what is derived from it,
and the run record's trajectory (``vehicle.trajectory.Trajectory``)."""

from __future__ import annotations

import pickle
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vehicle import fields
from vehicle.fields import COLUMN, FIELDS, FORMATION_FIELDS, RECORDED, ROW_FIELDS, TAU_NAMES, RecordedField
from vehicle.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]


def test_every_field_has_a_unique_name_a_unit_and_a_description() -> None:
    names = [f.name for f in RECORDED]
    assert len(set(names)) == len(names)
    for f in RECORDED:
        assert f.name.isidentifier(), f  # a column of a Parquet file, a key of an .npz, a JSON property
        assert f.unit and f.description, f


def test_the_layouts_come_from_the_table() -> None:
    assert tuple(f.name for f in RECORDED) == FORMATION_FIELDS and len(RECORDED) == ROW_FIELDS
    assert FORMATION_FIELDS[: len(FIELDS)] == FIELDS  # a formation member records a vehicle's fields first
    assert FORMATION_FIELDS[len(FIELDS) :] == ("s_hat_l", "s_tilde", "aoi")
    assert [COLUMN[n] for n in FORMATION_FIELDS] == list(range(ROW_FIELDS))
    assert TAU_NAMES == ("tau_X", "tau_M", "tau_N")


def test_the_blocks_the_kernel_writes_are_contiguous_in_the_table() -> None:
    """``run_window`` writes each block from its first column on, in the order of the table."""
    blocks = {
        fields.COL_STATE: ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r"),
        fields.COL_ERROR: ("xe", "ye", "ze"),
        fields.COL_PATH_POINT: ("xf", "yf", "zf"),
        fields.COL_TAU: TAU_NAMES,
        fields.COL_G: ("G_u", "G_v", "G_w", "G_q", "G_r"),
        fields.COL_G_HAT: ("Gh_u", "Gh_v", "Gh_w", "Gh_q", "Gh_r"),
    }
    for first, names in blocks.items():
        assert FORMATION_FIELDS[first : first + len(names)] == names
    written = {j for first, names in blocks.items() for j in range(first, first + len(names))}
    single = [
        getattr(fields, n) for n in dir(fields) if n.startswith("COL_") and getattr(fields, n) not in blocks
    ]
    assert written.isdisjoint(single) and len(single) == len(set(single))
    assert sorted(written | set(single)) == list(range(ROW_FIELDS))  # every column is written once


def test_the_table_is_a_leaf_module() -> None:
    """Importable by the kernels and by the coordinator alike: it loads no numba and no transport."""
    code = "import sys, vehicle.fields; print(sorted({'numba', 'zenoh', 'msgpack'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_docs_outputs_lists_every_recorded_field_with_its_unit() -> None:
    """The run record's table in docs/outputs.md §1 is the table of ``vehicle.fields``, row by row."""
    text = (ROOT / "docs" / "outputs.md").read_text(encoding="utf-8")
    text = text[text.index("### The run record") : text.index("## 2. ")]  # §1's table, not §4's columns
    listed = [RecordedField(*m) for m in re.findall(r"^\| `(\w+)` \| ([^|]+?) \| ([^|]+?) \|$", text, re.M)]
    assert listed == list(RECORDED)


def _trajectory(n: int = 4) -> Trajectory:
    return Trajectory({name: np.arange(n, dtype=np.float64) + j for j, name in enumerate(FORMATION_FIELDS)})


def test_a_trajectory_is_a_mapping_of_named_columns_in_table_order() -> None:
    traj = _trajectory()
    assert list(traj) == list(FORMATION_FIELDS) and len(traj) == ROW_FIELDS and traj.samples == 4
    assert traj["x"].tolist() == [1.0, 2.0, 3.0, 4.0] and "aoi" in traj and "nope" not in traj
    assert dict(traj.items()).keys() == set(FORMATION_FIELDS)
    assert {k: col[:2] for k, col in traj.items()}["t"].tolist() == [0.0, 1.0]
    shuffled = Trajectory({name: traj[name] for name in reversed(FIELDS)})
    assert list(shuffled) == list(FIELDS)  # always the table's order
    with pytest.raises(KeyError):
        traj["nope"]


def test_a_trajectory_names_the_unit_and_description_of_each_column() -> None:
    traj = _trajectory().select(FIELDS)
    assert list(traj) == list(FIELDS) and traj.fields == RECORDED[: len(FIELDS)]
    assert (traj.unit("t"), traj.unit("tau_M"), traj.unit("G_q"), traj.unit("s")) == (
        "s",
        "N*m",
        "rad/s^2",
        "1",
    )
    assert traj.description("psi") == "yaw angle"
    with pytest.raises(KeyError):
        traj.unit("aoi")  # a formation field this single-vehicle trajectory does not hold


def test_a_trajectory_keeps_its_arrays_and_pickles() -> None:
    columns = {"t": np.array([0.0, 0.01]), "x": np.array([1.0, 2.0])}
    traj = Trajectory(columns)
    assert traj["x"] is columns["x"] and traj.head(1)["x"].tolist() == [1.0] and traj.head(1).samples == 1
    back = pickle.loads(pickle.dumps(traj))
    assert isinstance(back, Trajectory) and all(back[k].tobytes() == traj[k].tobytes() for k in traj)


def test_a_trajectory_saves_as_npz(tmp_path: Path) -> None:
    traj = _trajectory()
    np.savez(tmp_path / "v.npz", **traj)
    with np.load(tmp_path / "v.npz") as z:
        assert list(z.files) == list(FORMATION_FIELDS) and z["s"].tobytes() == traj["s"].tobytes()


def test_a_trajectory_holds_only_recorded_fields_of_one_length() -> None:
    with pytest.raises(ValueError, match="not recorded"):
        Trajectory({"t": np.zeros(2), "speed": np.zeros(2)})
    with pytest.raises(ValueError, match="different lengths"):
        Trajectory({"t": np.zeros(2), "x": np.zeros(3)})
