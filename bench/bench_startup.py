"""Benchmark: the start-up of one vehicle process, compiled and interpreted (not a test).

    .venv/bin/python bench/bench_startup.py [--repeat 5] [--scenario scenarios/case2.toml]

Times, in a fresh interpreter each time, what ``python -m vehicle`` does before its first window
and the window itself: importing the process shell (numpy, zenoh, msgpack, and numba when
compiled), reading follower 1's setup (pickled by this script as ``shoal run`` does, its SOE kernel
built), loading the compiled kernels with its own configuration (``warm_up``), building its runtime
and one window of one step. Prints a Markdown table of the best and the median of ``--repeat``
runs, wall and CPU (user + sys) seconds, and the peak resident memory, for the compiled kernels
(warm cache) and for ``SHOAL_JIT=0``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import json, resource, sys, time
t0 = time.perf_counter()
import vehicle.process  # the process shell: zenoh
from vehicle.runtime import warm_up
with open(sys.argv[1], "rb") as f:
    setup = vehicle.process.read_setup(f, sys.argv[1])
warm_up((setup.member, setup.x0))
rt = setup.runtime()
rt.run(0, 1, lambda m, p: None)
u = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"wall": time.perf_counter() - t0, "cpu": u.ru_utime + u.ru_stime,
                  "rss": u.ru_maxrss / 1024}))
"""


SETUP = """
import pickle, sys
from coordinator.scenario.spec import load
from coordinator.scenario.vehicles import vehicle_setups
setup = vehicle_setups(load(sys.argv[1]), "fosmo")[1]
with open(sys.argv[2], "wb") as f:
    pickle.dump(setup, f, protocol=pickle.HIGHEST_PROTOCOL)
"""


def measure(setup: Path, jit: str, repeat: int) -> list[dict[str, float]]:
    env = {**os.environ, "SHOAL_JIT": jit}
    out = []
    for _ in range(repeat):
        p = subprocess.run(
            [sys.executable, "-c", CHILD, str(setup)], env=env, capture_output=True, text=True, timeout=600
        )
        if p.returncode != 0:
            raise SystemExit(f"bench_startup: the child failed: {p.stderr.strip().splitlines()[-1:]}")
        out.append(json.loads(p.stdout.strip().splitlines()[-1]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "case2.toml")
    args = ap.parse_args()
    subprocess.run([sys.executable, "-m", "coordinator.cli", "compile"], check=True, capture_output=True)
    print(f"# bench_startup: a vehicle process up to and through its first window, {args.scenario.name}, "
          f"follower 1, FOSMO; best / median of {args.repeat}")  # fmt: skip
    print("| kernels | wall (s) | CPU (s) | peak RSS (MiB) |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        setup = Path(tmp) / "f1.setup"
        # written by another interpreter: a child's peak RSS would include this one's (Linux keeps
        # the larger of the two across fork and exec)
        subprocess.run([sys.executable, "-c", SETUP, str(args.scenario), str(setup)], check=True, timeout=600)
        table(setup, args.repeat)


def table(setup: Path, repeat: int) -> None:
    for name, jit in (("compiled (warm cache)", "1"), ("interpreted (SHOAL_JIT=0)", "0")):
        rows = measure(setup, jit, repeat)
        w, c = [r["wall"] for r in rows], [r["cpu"] for r in rows]
        rss = max(r["rss"] for r in rows)
        wall = f"{min(w):.2f} / {statistics.median(w):.2f}"
        cpu = f"{min(c):.2f} / {statistics.median(c):.2f}"
        print(f"| {name} | {wall} | {cpu} | {rss:.0f} |")


if __name__ == "__main__":
    main()
