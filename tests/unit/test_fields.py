"""docs/outputs.md §1: the one table of recorded fields (``vehicle.fields``) and what is derived from it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from vehicle import fields
from vehicle.fields import COLUMN, FIELDS, FORMATION_FIELDS, RECORDED, ROW_FIELDS, TAU_NAMES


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
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root)
    assert out.stdout.strip() == "[]"
