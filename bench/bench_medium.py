"""Benchmark: what a shared medium, an event trigger and checkpoints cost a run (not a test).

    .venv/bin/python bench/bench_medium.py [--duration 300] [--repeat 3]

Case 2 in process, side by side in one run: the paper's periodic exchange on independent links,
then the shipped examples with TDMA (one window per slot), ALOHA (one window per frame) and a
static trigger, and the default run without checkpoints. The table gives the lockstep windows,
the best and median wall time of the whole run (log and read-back included) and the ratio of
the best to the plain run's best. The runs are interleaved, every case once per round (the
machine is noisy and drifts: compare the ratios).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from coordinator.engines.clock import lockstep_windows
from coordinator.engines.inprocess import run_formation
from coordinator.scenario.builtin import resolve_scenario_path
from coordinator.scenario.spec import load
from vehicle.kernels import prepare_kernels

CASES = (
    ("case2 (independent links, periodic)", "case2", 10.0),
    ("case2_tdma (0.25 s slots)", "case2_tdma", 10.0),
    ("case2_aloha (one frame a second)", "case2_aloha", 10.0),
    ("case2_triggered (static trigger)", "case2_triggered", 10.0),
    ("case2, no checkpoints", "case2", 0.0),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=300.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    prepare_kernels()
    print(f"# bench_medium: {args.duration:g} s of Case 2 in process, {args.repeat} runs each, "
          f"{os.cpu_count()} cores")  # fmt: skip
    print("| run | windows | best (s) | median (s) | best / plain best |")
    print("|---|---|---|---|---|")
    scenarios = [load(resolve_scenario_path(name), [f"run.duration={args.duration}"]) for _, name, _ in CASES]
    walls: list[list[float]] = [[] for _ in CASES]
    for _ in range(args.repeat):  # interleaved: every case once per round, so drift hits them alike
        for j, (sc, (_, _, every)) in enumerate(zip(scenarios, CASES, strict=True)):
            t0 = time.perf_counter()
            run_formation(sc, "fosmo", checkpoint_every=every)
            walls[j].append(time.perf_counter() - t0)
    base = min(walls[0])
    for (label, _, _), sc, w in zip(CASES, scenarios, walls, strict=True):
        print(f"| {label} | {len(lockstep_windows(sc))} | {min(w):.2f} | {statistics.median(w):.2f} | "
              f"{min(w) / base:.2f} |")  # fmt: skip


if __name__ == "__main__":
    main()
