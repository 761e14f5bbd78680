"""Benchmark: sweep throughput on the process pool and on a local Dask cluster, side by side (not a test).

    .venv/bin/python bench/bench_sweep.py [--sweep sweep_loss_delay] [--jobs 2] [--repeat 3]

Runs ``shoal sweep SWEEP -q -j JOBS`` in a fresh interpreter, as a user types it, once on the local
process pool and once with ``--scheduler local`` (a Dask cluster of JOBS workers, one thread each),
the two alternating ``--repeat`` times so that the machine's drift falls on both. Prints a Markdown
table: the command's wall time (best / median), runs per minute over it, and the sweep's own wall
time from its first run to its figures (the ``wall_s`` of its summary). Needs ``shoal[cluster]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SHOAL = Path(sys.executable).with_name("shoal")
EXECUTORS = {"process pool": [], "local Dask cluster": ["--scheduler", "local"]}


def one_sweep(sweep: str, jobs: int, extra: list[str], out: Path) -> tuple[float, float, int]:
    """(command wall s, the sweep's own wall s, runs) of one ``shoal sweep`` into ``out``."""
    t0 = time.perf_counter()
    p = subprocess.run(
        [str(SHOAL), "sweep", sweep, "-o", str(out), "-q", "-j", str(jobs), *extra],
        capture_output=True, text=True, timeout=1800,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"bench_sweep: the sweep failed: {p.stderr.strip().splitlines()[-1:]}")
    summary = json.loads(p.stdout)
    return wall, float(summary["wall_s"]), int(summary["runs"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", default="sweep_loss_delay", help="sweep file or built-in name")
    ap.add_argument("--jobs", type=int, default=2, help="processes of the pool, workers of the cluster")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    subprocess.run([str(SHOAL), "compile"], check=True, capture_output=True)
    times: dict[str, list[tuple[float, float, int]]] = {name: [] for name in EXECUTORS}
    tmp = Path(tempfile.mkdtemp(prefix="shoal-bench-sweep-"))
    try:
        for i in range(args.repeat):
            for name, extra in EXECUTORS.items():
                times[name].append(
                    one_sweep(args.sweep, args.jobs, extra, tmp / f"{i}-{len(times[name])}-{name[0]}")
                )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"# bench_sweep: shoal sweep {args.sweep} -q -j {args.jobs}, best / median of {args.repeat}, "
          f"{os.cpu_count()} cores")  # fmt: skip
    print("| executor | command wall (s) | runs per minute | sweep wall, first run to figures (s) |")
    print("|---|---|---|---|")
    for name, rows in times.items():
        wall, own, runs = [r[0] for r in rows], [r[1] for r in rows], rows[0][2]
        rate = f"{60 * runs / min(wall):.0f} / {60 * runs / statistics.median(wall):.0f}"
        print(f"| {name} | {min(wall):.1f} / {statistics.median(wall):.1f} | {rate} | "
              f"{min(own):.1f} / {statistics.median(own):.1f} |")  # fmt: skip


if __name__ == "__main__":
    main()
