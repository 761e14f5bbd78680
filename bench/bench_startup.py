"""Benchmark: the start-up of one vehicle process, compiled and interpreted (not a test).

    .venv/bin/python bench/bench_startup.py [--repeat 5] [--scenario coordinator/scenarios/case2.toml]

Times, in a fresh interpreter each time, what a vehicle process does before its first window
and the window itself: importing the engine and the process shell (numpy, scipy, zenoh, and numba
when compiled), loading and checking the scenario, building follower 1's runtime (its SOE kernel
included), loading the compiled kernels (``warm_up``), and one window of one step. Prints a
Markdown table of the best and the median of ``--repeat`` runs, wall and CPU (user + sys) seconds,
and the peak resident memory, for the compiled kernels (warm cache) and for ``SHOAL_JIT=0``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import json, resource, sys, time
t0 = time.perf_counter()
from coordinator.scenario.vehicles import vehicle_setups
from coordinator.scenario.spec import load
import vehicle.process  # the process shell: zenoh
from vehicle.runtime import warm_up
sc = load(sys.argv[1], [])
rt = vehicle_setups(sc, "fosmo")[1].runtime()
warm_up()
rt.run(0, 1, lambda m, p: None)
u = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"wall": time.perf_counter() - t0, "cpu": u.ru_utime + u.ru_stime,
                  "rss": u.ru_maxrss / 1024}))
"""


def measure(scenario: Path, jit: str, repeat: int) -> list[dict[str, float]]:
    env = {**os.environ, "SHOAL_JIT": jit}
    out = []
    for _ in range(repeat):
        p = subprocess.run(
            [sys.executable, "-c", CHILD, str(scenario)], env=env, capture_output=True, text=True, timeout=600
        )
        if p.returncode != 0:
            raise SystemExit(f"bench_startup: the child failed: {p.stderr.strip().splitlines()[-1:]}")
        out.append(json.loads(p.stdout.strip().splitlines()[-1]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--scenario", type=Path, default=ROOT / "coordinator" / "scenarios" / "case2.toml")
    args = ap.parse_args()
    subprocess.run([sys.executable, "-m", "coordinator.cli", "compile"], check=True, capture_output=True)
    print(f"# bench_startup: a vehicle process up to and through its first window, {args.scenario.name}, "
          f"follower 1, FOSMO; best / median of {args.repeat}")  # fmt: skip
    print("| kernels | wall (s) | CPU (s) | peak RSS (MiB) |")
    print("|---|---|---|---|")
    for name, jit in (("compiled (warm cache)", "1"), ("interpreted (SHOAL_JIT=0)", "0")):
        rows = measure(args.scenario, jit, args.repeat)
        w, c = [r["wall"] for r in rows], [r["cpu"] for r in rows]
        rss = max(r["rss"] for r in rows)
        wall = f"{min(w):.2f} / {statistics.median(w):.2f}"
        cpu = f"{min(c):.2f} / {statistics.median(c):.2f}"
        print(f"| {name} | {wall} | {cpu} | {rss:.0f} |")


if __name__ == "__main__":
    main()
