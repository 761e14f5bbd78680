"""Benchmark: per-step cost of one vehicle at h = 1 ms, as whole runs (not a test).

    .venv/bin/python bench/bench_step.py [--duration 200] [--observers fosmo,smo,ndo] [--case2 300]

Prints a table: wall time, real-time factor, µs per step and resident memory sampled during the run
(it must stay flat: the fractional memory is a fixed-size SOE state, the recorder preallocated).
With ``--case2 D`` it then runs Case 2 (3 AUVs, FOSMO, in-process engine) for D s and reports the
cost per vehicle-step next to the single-vehicle FOSMO figure of the same invocation, so the
overhead of the formation layer and the message path shows as a ratio.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

from coordinator.engines.inprocess import run_formation, run_single
from coordinator.scenario.spec import load
from vehicle import compiled
from vehicle.runtime import warm_up

ROOT = Path(__file__).resolve().parents[1]


def rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=200.0)
    ap.add_argument("--observers", default="fosmo,smo,ndo")
    ap.add_argument(
        "--case2", type=float, default=0.0, metavar="D", help="also run Case 2 for D simulated seconds"
    )
    args = ap.parse_args()
    warm = warm_up()  # compile or load the kernels first: the runs below measure the steps only
    sc = load(ROOT / "scenarios" / "case1.toml", [f"run.duration={args.duration}"])
    print(
        f"# bench_step: Case 1, {args.duration:g} s at dt = {sc.run.dt * 1e3:g} ms, one vehicle, in-process"
    )
    print(f"# python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores")
    print(f"# kernels {'compiled (numba)' if compiled.JIT else 'interpreted'}, ready in {warm:.2f} s")
    print("| observer | wall (s) | real-time factor | µs per step | RSS at 10 % / 50 % / 100 % (MiB) |")
    print("|---|---|---|---|---|")
    per_step: dict[str, float] = {}
    for name in args.observers.split(","):
        marks: dict[int, float] = {}

        def progress(done: float, total: float, marks: dict[int, float] = marks) -> None:
            pct = round(100 * done / total)
            if pct in (10, 50, 100) and pct not in marks:
                marks[pct] = rss_mib()

        t0 = time.perf_counter()
        run_single(sc, name, progress=progress)
        wall = time.perf_counter() - t0
        mem = " / ".join(f"{marks.get(p, float('nan')):.1f}" for p in (10, 50, 100))
        per_step[name] = wall / sc.run.steps * 1e6
        print(f"| {name} | {wall:.2f} | {args.duration / wall:.1f} | {per_step[name]:.1f} | {mem} |")
    if args.case2 > 0:
        sc2 = load(ROOT / "scenarios" / "case2.toml", [f"run.duration={args.case2}"])
        t0 = time.perf_counter()
        res = run_formation(sc2, "fosmo")
        wall = time.perf_counter() - t0
        n = len(res.vehicles)
        us = wall / (sc2.run.steps * n) * 1e6
        print()
        print(f"# Case 2: {n} AUVs, {args.case2:g} s, FOSMO, in-process engine, ideal channel (10 Hz)")
        print("| run | wall (s) | real-time factor | µs per vehicle-step | ratio to one FOSMO vehicle |")
        print("|---|---|---|---|---|")
        ref = per_step.get("fosmo", float("nan"))
        print(f"| case2 | {wall:.2f} | {args.case2 / wall:.1f} | {us:.1f} | {us / ref:.2f} |")


if __name__ == "__main__":
    main()
