"""A sweep's results.csv and AoI samples, written as each run finishes, and read back by --resume.

While a sweep runs, ``OUT/results.csv`` holds its header (the columns are fixed before any run:
``coordinator.sweep.grid.columns``) and one row per finished run, in the order the runs finish,
each flushed as it lands; the run's AoI samples go to ``OUT/aoi_samples/<run>.npy`` just before its
row. At the end the table is rewritten in grid order (atomically: a new file renamed over the
old) and the samples are gathered into ``OUT/aoi_samples.npz``. So an interrupted or killed sweep
leaves every finished run on disk, and ``shoal sweep --resume OUT`` reads them back here.

Values are written so that reading them back gives the same text: floats as ``repr`` (which
round-trips), integers in decimal, strings as they are, a missing value as an empty cell.
"""

from __future__ import annotations

import csv
import io
import os
import shutil
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from coordinator.errors import ScenarioError
from coordinator.scenario.spec import toml_value

RESULTS = "results.csv"
AOI_DIR = "aoi_samples"  # <run>.npy while the sweep runs
AOI_FILE = "aoi_samples.npz"
#: Columns whose text is kept as it is when a row is read back (the others are numbers).
TEXT_COLUMNS = ("run", "error")


def csv_value(v: Any) -> str:
    """The cell of one value (empty for None)."""
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    if isinstance(v, float):
        return repr(v)
    return toml_value(v)


def number(text: str) -> int | float:
    """A metric cell read back: an integer if it is written as one, else a float (``nan`` too)."""
    try:
        return int(text)
    except ValueError:
        return float(text)


def _line(row: Mapping[str, Any], columns: Sequence[str]) -> list[str]:
    return [csv_value(row.get(c)) for c in columns]


def write_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], path: Path) -> None:
    """``path`` holding ``columns`` and ``rows``, replaced in one rename (never half written)."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(columns)
        w.writerows(_line(r, columns) for r in rows)
    os.replace(tmp, path)


class ResultsFile:
    """``OUT/results.csv`` open for appending: ``add`` writes one finished run's row (and its AoI
    samples before it), flushed at once."""

    def __init__(self, out: Path, columns: Sequence[str], f: TextIO) -> None:
        self.out = out
        self.columns = list(columns)
        self._f = f
        self._w = csv.writer(f)
        (out / AOI_DIR).mkdir(exist_ok=True)

    def add(self, label: str, row: Mapping[str, Any], aoi: np.ndarray) -> None:
        """Record the run ``label``: its samples, then its row (so a row on disk has its samples)."""
        np.save(self.out / AOI_DIR / f"{label}.npy", aoi)
        self._w.writerow(_line(row, self.columns))
        self._f.flush()


@contextmanager
def appending(
    out: Path, columns: Sequence[str], kept: Sequence[Mapping[str, Any]] = ()
) -> Iterator[ResultsFile]:
    """Start ``OUT/results.csv`` anew with ``columns`` and the rows ``kept`` (a resumed sweep's
    finished runs), then append to it."""
    write_table(kept, columns, out / RESULTS)
    with (out / RESULTS).open("a", newline="", encoding="utf-8") as f:
        yield ResultsFile(out, columns, f)


#: The runs a resumed sweep keeps: by run, its row (values as read back) and its AoI samples.
Finished = dict[str, tuple[dict[str, Any], np.ndarray]]


def finish(
    out: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str], aoi: Mapping[str, np.ndarray]
) -> None:
    """The end of a sweep: results.csv rewritten with ``rows`` (grid order), the AoI samples
    gathered into aoi_samples.npz and their files of the sweep under way removed."""
    write_table(rows, columns, out / RESULTS)
    np.savez(out / AOI_FILE, **aoi)  # type: ignore[arg-type]  # numpy's stub types **kwds as bool
    shutil.rmtree(out / AOI_DIR, ignore_errors=True)


def load_aoi(out: Path, label: str) -> np.ndarray | None:
    """The AoI samples of run ``label``: from its file of a sweep under way, else from the
    aoi_samples.npz of a finished one; None if neither holds them."""
    part = out / AOI_DIR / f"{label}.npy"
    if part.is_file():
        return np.load(part)
    if (out / AOI_FILE).is_file():
        with np.load(out / AOI_FILE) as z:
            if label in z.files:
                return z[label]
    return None


def read_finished(out: Path, columns: Sequence[str], swept: Mapping[str, Mapping[str, Any]]) -> Finished:
    """The runs of ``OUT/results.csv`` that finished without an error and whose AoI samples are on
    disk; ``swept``: every run's swept values, which its row must repeat. No file: none. A header
    other than ``columns``, a row that is not one of the sweep's runs (once, with its swept values)
    or a cell that is not a number is a one-line error; a last line cut short by a kill is not a
    row."""
    path = out / RESULTS
    if not path.is_file():
        return {}
    text = path.read_text(encoding="utf-8")
    try:
        records = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise ScenarioError(f"{path}: not a CSV table: {exc}") from None
    if len(records) > 1 and (not text.endswith("\n") or len(records[-1]) < len(columns)):
        records.pop()  # the last row, cut short by a kill: its run is done again
    if not records or records[0] != list(columns):
        raise ScenarioError(
            f"{path}: its columns do not match {out / 'sweep.toml'} "
            f"{_first_difference(list(columns), records[0] if records else [])}; "
            "was it written by another sweep?"
        )
    kept: Finished = {}
    seen: set[str] = set()
    for line, rec in enumerate(records[1:], start=2):
        row = _record(path, line, columns, rec, swept, seen)
        aoi = load_aoi(out, row["run"])
        if row["error"] == "" and aoi is not None:
            kept[row["run"]] = (row, aoi)
    return kept


def _record(
    path: Path,
    line: int,
    columns: Sequence[str],
    rec: Sequence[str],
    swept: Mapping[str, Mapping[str, Any]],
    seen: set[str],
) -> dict[str, Any]:
    """Line ``line`` of ``path`` as a row: one of the sweep's runs, once, with its swept values
    (given as the sweep gives them) and numbers in the other cells (an empty one left out)."""
    where = f"{path}: line {line}"
    if len(rec) != len(columns):
        raise ScenarioError(f"{where}: {len(rec)} cells, the header has {len(columns)}")
    cells = dict(zip(columns, rec, strict=True))
    label = cells["run"]
    if label not in swept or label in seen:
        raise ScenarioError(
            f"{where}: run {label!r} is {'repeated' if label in seen else 'not of this sweep'}"
        )
    seen.add(label)
    row: dict[str, Any] = {"run": label, **swept[label]}
    for key, value in swept[label].items():
        if cells[key] != csv_value(value):
            raise ScenarioError(
                f"{where}: run {label} has {key} = {cells[key]}, the sweep gives {csv_value(value)}"
            )
    for c in columns:
        if c not in row and (cells[c] != "" or c == "error"):
            try:
                row[c] = cells[c] if c in TEXT_COLUMNS else number(cells[c])
            except ValueError:
                raise ScenarioError(f"{where}: {c} = {cells[c]!r} is not a number") from None
    return row


def _first_difference(expected: list[str], found: list[str]) -> str:
    """Where two headers part, for the message."""
    for i, (a, b) in enumerate(zip(expected, found, strict=False)):
        if a != b:
            return f"(column {i + 1} should be {a!r}, is {b!r})"
    return f"({len(expected)} columns expected, {len(found)} found)"
