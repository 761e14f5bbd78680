"""Benchmark: how long the command line takes to answer ``--help`` and ``--version`` (not a test).

    .venv/bin/python bench/bench_cli.py [--repeat 10]

Each command runs in a fresh interpreter, as a user types it; the table gives best, median and
worst wall time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SHOAL = Path(sys.executable).with_name("shoal")


def _time(cmd: list[str], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, timeout=60)
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args()
    print(f"# bench_cli: {SHOAL}, {args.repeat} runs each, {os.cpu_count()} cores")
    print("| command | best (s) | median (s) | worst (s) |")
    print("|---|---|---|---|")
    for extra in (["--help"], ["--version"], ["run", "--help"]):
        t = _time([str(SHOAL), *extra], args.repeat)
        print(f"| shoal {' '.join(extra)} | {min(t):.3f} | {statistics.median(t):.3f} | {max(t):.3f} |")


if __name__ == "__main__":
    main()
