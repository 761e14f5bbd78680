"""Export a run log for other tools (docs/design.md §8: ``shoal export RUN_DIR --format csv``).

CSV: one file per vehicle, ``RUN_DIR/export/<vehicle name>.csv``. The header row holds the
telemetry field names of the run header (``header["fields"]``), then one row per recorded
sample, in window order. Values are written with ``repr``, the shortest text that reads back as
the same float64, so ``float(text)`` restores every value bit for bit (``nan``, ``inf`` included).
A log cut short by a crash exports what it holds.
"""

from __future__ import annotations

import csv
from pathlib import Path

from coordinator.recording.runlog import read_log


def export_csv(run_dir: Path, log_name: str = "run.mcap", subdir: str | None = None) -> list[Path]:
    """Write ``RUN_DIR/export/[<subdir>/]<vehicle>.csv`` for every vehicle of the log; returns the paths.

    Raises ``ValueError`` naming the problem when the log is missing or corrupt, when its
    header lacks the vehicle names or the telemetry fields, or when a vehicle name cannot be a
    file name.
    """
    run_dir = Path(run_dir)
    log = read_log(run_dir / log_name)  # ValueError for a missing, foreign or corrupt log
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
    out_dir = run_dir / "export" if subdir is None else run_dir / "export" / subdir
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, name in enumerate(names):
        tel = log.telemetry(i)
        columns = [tel[f].tolist() for f in fields]
        path = out_dir / f"{name}.csv"
        tmp = path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(fields)
            w.writerows([repr(v) for v in row] for row in zip(*columns, strict=True))
        tmp.replace(path)
        paths.append(path)
    return paths
