"""Benchmark: memory and time of reading a run log back (not a test).

    .venv/bin/python bench/bench_readback.py RUN_DIR/run.mcap

Reads the log with ``read_log`` and every vehicle's ``telemetry()``, as the coordinator does after
a run, and prints the peak anonymous resident memory (RssAnon, sampled every 10 ms), the memory
in use after ``read_log`` alone, and the wall time. Use a long log to see the scaling, e.g. the
one ``bench/bench_soak.py --duration 3600`` leaves behind.
"""

from __future__ import annotations

import argparse
import re
import threading
import time
from pathlib import Path

from coordinator.recording.runlog import read_log


def rss_anon_mib() -> float:
    text = Path("/proc/self/status").read_text()
    match = re.search(r"RssAnon:\s+(\d+) kB", text)
    return int(match.group(1)) / 1024 if match else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log", type=Path, help="a run log (run.mcap)")
    a = ap.parse_args()
    peak = [rss_anon_mib()]
    done = threading.Event()

    def watch() -> None:
        while not done.wait(0.01):
            peak[0] = max(peak[0], rss_anon_mib())

    threading.Thread(target=watch, daemon=True).start()
    t0 = time.perf_counter()
    log = read_log(a.log)
    after_read = rss_anon_mib()
    n = len(log.header["vehicles"])
    rows = [len(log.telemetry(i)["t"]) for i in range(n)]
    wall = time.perf_counter() - t0
    done.set()
    peak[0] = max(peak[0], rss_anon_mib())
    size = a.log.stat().st_size / 2**20
    print(
        "| log (MiB) | vehicles | rows each | RssAnon after read_log (MiB) | peak RssAnon (MiB) | wall (s) |"
    )
    print("|---|---|---|---|---|---|")
    print(f"| {size:.0f} | {n} | {rows[0]} | {after_read:.0f} | {peak[0]:.0f} | {wall:.1f} |")


if __name__ == "__main__":
    main()
