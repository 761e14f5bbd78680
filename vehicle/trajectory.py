"""A vehicle's recorded trajectory: the run record's named columns, with their units.

One float64 column per recorded field (``vehicle.fields.RECORDED``, docs/outputs.md §1), in the
order of that table, sampled every ``rate // record_rate`` steps with the values at t_k before the
step. A single-vehicle run records ``FIELDS``, a formation member ``FORMATION_FIELDS``.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping

import numpy as np

from vehicle.fields import BY_NAME, FORMATION_FIELDS, RecordedField


class Trajectory(Mapping[str, np.ndarray]):
    """Read-only mapping of field name → column: ``traj["x"]``, the names in table order,
    ``items()``, ``np.savez(path, **traj)``; with each column's :meth:`unit` and :meth:`description`.

    ``ValueError`` for a name the table lacks or columns of different lengths."""

    __slots__ = ("_columns",)

    def __init__(self, columns: Mapping[str, np.ndarray]) -> None:
        unknown = [name for name in columns if name not in BY_NAME]
        if unknown:
            raise ValueError(f"not recorded fields (vehicle.fields.RECORDED): {unknown}")
        lengths = {name: len(col) for name, col in columns.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"columns of different lengths: {lengths}")
        self._columns = {name: columns[name] for name in FORMATION_FIELDS if name in columns}

    def __getitem__(self, name: str) -> np.ndarray:
        return self._columns[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)

    def __repr__(self) -> str:
        return f"Trajectory({self.samples} samples of {', '.join(self._columns)})"

    @property
    def fields(self) -> tuple[RecordedField, ...]:
        """The table's record (name, unit, description) of every column held, in order."""
        return tuple(BY_NAME[name] for name in self._columns)

    @property
    def samples(self) -> int:
        """The number of recorded samples (rows)."""
        return len(next(iter(self._columns.values()))) if self._columns else 0

    def unit(self, name: str) -> str:
        """The unit of column ``name`` ("1": dimensionless); ``KeyError`` if it is not held."""
        return self._field(name).unit

    def description(self, name: str) -> str:
        """What column ``name`` holds; ``KeyError`` if it is not held."""
        return self._field(name).description

    def select(self, names: Iterable[str]) -> Trajectory:
        """The columns ``names`` only (the same arrays)."""
        return Trajectory({name: self[name] for name in names})

    def head(self, n: int) -> Trajectory:
        """The first ``n`` samples of every column (views of the same arrays)."""
        return Trajectory({name: col[:n] for name, col in self._columns.items()})

    def _field(self, name: str) -> RecordedField:
        if name not in self._columns:
            raise KeyError(f"no column {name!r} in {self!r}")
        return BY_NAME[name]
