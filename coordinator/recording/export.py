"""Export a run log for other tools: ``shoal export RUN_DIR --format csv|parquet``.

Every run of either engine leaves a run log, so every run directory exports the same way.

CSV: one file per vehicle, ``RUN_DIR/export/<vehicle name>.csv``. The header row holds the
telemetry field names of the run header (``header["fields"]``), then one row per recorded
sample, in window order. Values are written with ``repr``, the shortest text that reads back as
the same float64, so ``float(text)`` restores every value bit for bit (``nan``, ``inf`` included).
The units and meanings of the columns go to the sidecar ``RUN_DIR/export/units.csv`` (field,
unit, description).

Parquet (needs pyarrow: ``pip install 'shoal[parquet]'``): one file per vehicle,
``RUN_DIR/export/<vehicle name>.parquet``, float64 columns in the same order, each with its unit
and meaning in the column's field metadata (``unit``, ``description``), and the run id, vehicle,
observer and engine in the schema metadata.

A log cut short by a crash exports what it holds.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np

from coordinator.recording.runlog import RunLog, read_log
from vehicle.fields import BY_NAME

FORMATS = ("csv", "parquet")


def _vehicles(log: RunLog) -> tuple[list[str], list[str]]:
    """(vehicle names, telemetry fields) of the log's header, checked for use as file names."""
    names = log.header.get("vehicles")
    fields = log.header.get("fields")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ValueError(f"{log.path}: the header has no list of vehicle names")
    if not isinstance(fields, list) or not fields or not all(isinstance(f, str) for f in fields):
        raise ValueError(f"{log.path}: the header has no list of telemetry field names")
    for name in names:
        if not name or name in (".", "..") or "/" in name or "\\" in name or "\0" in name:
            raise ValueError(f"{log.path}: vehicle name {name!r} cannot be used as a file name")
    if len(set(names)) != len(names):
        raise ValueError(f"{log.path}: vehicle names are not unique: {names}")
    return names, fields


def _unit(field: str) -> tuple[str, str]:
    """(unit, description) of a column (``vehicle.fields.RECORDED``); empty for a field it lacks."""
    rec = BY_NAME.get(field)
    return ("", "") if rec is None else (rec.unit, rec.description)


def _write_csv(path: Path, fields: list[str], tel: dict[str, np.ndarray], log: RunLog, vehicle: str) -> None:
    columns = [tel[f].tolist() for f in fields]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(fields)
        w.writerows([repr(v) for v in row] for row in zip(*columns, strict=True))


def _write_parquet(
    path: Path, fields: list[str], tel: dict[str, np.ndarray], log: RunLog, vehicle: str
) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = pa.schema(
        [
            pa.field(f, pa.float64(), metadata={"unit": _unit(f)[0], "description": _unit(f)[1]})
            for f in fields
        ],
        metadata={
            "run_id": log.run_id,
            "vehicle": vehicle,
            "observer": str(log.header.get("observer", "")),
            "engine": str(log.header.get("engine", "distributed")),
        },
    )
    table = pa.Table.from_arrays([pa.array(tel[f], pa.float64()) for f in fields], schema=schema)
    pq.write_table(table, path)


def export(
    run_dir: Path, log_name: str = "run.mcap", subdir: str | None = None, fmt: str = "csv"
) -> list[Path]:
    """Write ``RUN_DIR/export/[<subdir>/]<vehicle>.<fmt>`` for every vehicle of the log (and the
    units sidecar of a CSV export); returns the vehicles' paths.

    Raises ``ValueError`` naming the problem when the log is missing or corrupt, when its
    header lacks the vehicle names or the telemetry fields, when a vehicle name cannot be a file
    name, or when the format is unknown; ``ImportError`` saying what to install for Parquet.
    """
    if fmt not in FORMATS:
        raise ValueError(f"--format: must be one of {list(FORMATS)}, got {fmt!r}")
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401  (only to say what is missing before anything is written)
        except ImportError:
            raise ImportError(
                "shoal export --format parquet needs pyarrow: pip install 'shoal[parquet]'"
            ) from None
    run_dir = Path(run_dir)
    log = read_log(run_dir / log_name)  # ValueError for a missing, foreign or corrupt log
    names, fields = _vehicles(log)
    out_dir = run_dir / "export" if subdir is None else run_dir / "export" / subdir
    out_dir.mkdir(parents=True, exist_ok=True)
    write: Callable[[Path, list[str], dict[str, np.ndarray], RunLog, str], None] = (
        _write_csv if fmt == "csv" else _write_parquet
    )
    paths = []
    for i, name in enumerate(names):
        path = out_dir / f"{name}.{fmt}"
        tmp = path.with_suffix(f".{fmt}.tmp")
        write(tmp, fields, log.telemetry(i), log, name)
        tmp.replace(path)
        paths.append(path)
    if fmt == "csv":
        with (out_dir / "units.csv").open("w", newline="", encoding="utf-8") as f:
            csv.writer(f).writerows([("field", "unit", "description"), *((k, *_unit(k)) for k in fields)])
    return paths


def export_csv(run_dir: Path, log_name: str = "run.mcap", subdir: str | None = None) -> list[Path]:
    """``export`` as CSV."""
    return export(run_dir, log_name, subdir, "csv")
