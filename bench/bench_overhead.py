"""Benchmark: what a run costs around the compiled step, per source tree, side by side (not a test).

    .venv/bin/python bench/bench_overhead.py [--tree DIR ...] [--repeats 2] [--duration 300]
        [--sweep sweep_loss_delay] [--no-sweep] [--no-view]

For every tree given (default: this one), alternating the trees ``--repeats`` times, in a fresh
interpreter with ``PYTHONPATH`` at that tree:

* **Case 2 in-process**: one FOSMO vehicle alone for ``--duration`` s (``run_single``, the bare
  compiled step), then Case 2 (3 AUVs) for the same time on the in-process engine
  (``run_formation``). The compute floor is 3 × the FOSMO step's cost × the steps; the ratio is
  Case 2's wall over it.
* **view.mcap**: ``write_view`` of that Case 2 result with a run log kept, its CPU time
  (``time.process_time``, so threads count) against the CPU of the run itself, and its size
  against the run log's.
* **sweep**: ``shoal sweep SWEEP -q -j 2`` (the command as typed), runs per minute over its wall
  and over half its CPU time (the command and its workers): the rate two idle cores would give,
  which a machine shared with other jobs cannot show in its wall time.

Pass the tree of an earlier commit (``git worktree add /tmp/perf-base REV``) to compare before and
after. Prints one Markdown table per measure, best / median of the repeats.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
from pathlib import Path
import coordinator
assert Path(coordinator.__file__).resolve().parents[1] == Path(sys.argv[1]).resolve(), coordinator.__file__
from coordinator.engines.inprocess import run_formation, run_single
from coordinator.recording.view import write_view
from coordinator.scenario.spec import load
from vehicle.runtime import warm_up
tree, duration, out, view = Path(sys.argv[1]), float(sys.argv[2]), Path(sys.argv[3]), sys.argv[4] == "1"
warm_up()
load_ = lambda d: load(tree / "scenarios" / "case2.toml", [f"run.duration={d}"])
run_formation(load_(1.0), "fosmo")  # everything imported and warm
sc = load_(duration)
c0, t0 = time.process_time(), time.perf_counter()
run_single(sc, "fosmo")
single, single_cpu = time.perf_counter() - t0, time.process_time() - c0
log = out / "run.mcap"
c0, t0 = time.process_time(), time.perf_counter()
res = run_formation(sc, "fosmo", log_path=log)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
row = {"single": single, "single_cpu": single_cpu, "steps": sc.run.steps, "n": len(res.vehicles),
       "wall": wall, "cpu": cpu, "log_bytes": log.stat().st_size}
if view:
    c0 = time.process_time()
    p = write_view({v: r.traj for v, r in res.vehicles.items()}, res.events, sc.run.rate, out / "view.mcap")
    row.update(view_cpu=time.process_time() - c0, view_bytes=p.stat().st_size)
print(json.dumps(row))
"""


def case2(tree: Path, duration: float, tmp: Path, view: bool) -> dict[str, float]:
    out = Path(tempfile.mkdtemp(dir=tmp))
    env = {**os.environ, "PYTHONPATH": str(tree)}
    argv = [sys.executable, "-c", CHILD, str(tree), str(duration), str(out), "1" if view else "0"]
    p = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=1800, cwd=tree)  # -c: cwd first
    shutil.rmtree(out, ignore_errors=True)
    if p.returncode != 0:
        raise SystemExit(f"bench_overhead: {tree}: {p.stderr.strip().splitlines()[-1:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def sweep(tree: Path, name: str, tmp: Path) -> tuple[float, float]:
    """(runs per minute over the wall time, runs per minute that its CPU time allows on 2 cores) of
    ``shoal sweep NAME -q -j 2`` on ``tree``: the CPU of the command and its workers (waited for,
    so counted in this process's children), halved, as the wall time of two idle cores."""
    out = Path(tempfile.mkdtemp(dir=tmp)) / "sweep"
    env = {**os.environ, "PYTHONPATH": str(tree)}
    c0, t0 = _children_cpu(), time.perf_counter()
    argv = [sys.executable, "-m", "coordinator.cli", "sweep", name, "-o", str(out), "-q", "-j", "2"]
    p = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=1800, cwd=tree)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    shutil.rmtree(out.parent, ignore_errors=True)
    if p.returncode != 0:
        raise SystemExit(f"bench_overhead: sweep on {tree}: {p.stderr.strip().splitlines()[-1:]}")
    runs = int(json.loads(p.stdout)["runs"])
    return 60 * runs / wall, 60 * runs / (cpu / 2)


def best_median(xs: list[float], fmt: str, high: bool = False) -> str:
    best = max(xs) if high else min(xs)
    return f"{best:{fmt}} / {statistics.median(xs):{fmt}}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", action="append", type=Path, help="a source tree (repeat; default: this one)")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--sweep", default="sweep_loss_delay")
    ap.add_argument("--no-sweep", action="store_true")
    ap.add_argument("--no-view", action="store_true")
    args = ap.parse_args()
    trees = [t.resolve() for t in (args.tree or [ROOT])]
    runs: dict[Path, list[dict[str, float]]] = {t: [] for t in trees}
    rates: dict[Path, list[tuple[float, float]]] = {t: [] for t in trees}
    tmp = Path(tempfile.mkdtemp(prefix="shoal-bench-overhead-"))
    try:
        for _ in range(args.repeats):
            for t in trees:
                runs[t].append(case2(t, args.duration, tmp, not args.no_view))
                if not args.no_sweep:
                    rates[t].append(sweep(t, args.sweep, tmp))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    load = os.getloadavg()[0]
    print(f"# bench_overhead: Case 2 in-process, {args.duration:g} s, FOSMO; best / median of "
          f"{args.repeats}, {os.cpu_count()} cores, load average {load:.1f} at the end")  # fmt: skip
    print("| tree | FOSMO step (µs) | compute floor (s) | Case 2 wall (s) | wall / floor | CPU / CPU floor |")
    print("|---|---|---|---|---|---|")
    for t, rs in runs.items():
        floors = [r["single"] * r["n"] for r in rs]
        ratio = [r["wall"] / f for r, f in zip(rs, floors, strict=True)]
        cpu_ratio = [r["cpu"] / (r["single_cpu"] * r["n"]) for r in rs]
        step = [r["single"] / r["steps"] * 1e6 for r in rs]
        print(f"| {t} | {best_median(step, '.2f')} | {best_median(floors, '.2f')} | "
              f"{best_median([r['wall'] for r in rs], '.2f')} | {best_median(ratio, '.2f')} | "
              f"{best_median(cpu_ratio, '.2f')} |")  # fmt: skip
    if not args.no_view:
        print()
        print("| tree | view CPU (s) | run CPU (s) | view / (run + view) CPU | run.mcap (MB) "
              "| view.mcap (MB) | view / run size |")  # fmt: skip
        print("|---|---|---|---|---|---|---|")
        for t, rs in runs.items():
            share = [r["view_cpu"] / (r["cpu"] + r["view_cpu"]) for r in rs]
            print(f"| {t} | {best_median([r['view_cpu'] for r in rs], '.2f')} | "
                  f"{best_median([r['cpu'] for r in rs], '.2f')} | {best_median(share, '.1%')} | "
                  f"{rs[0]['log_bytes'] / 1e6:.1f} | {rs[0]['view_bytes'] / 1e6:.1f} | "
                  f"{rs[0]['view_bytes'] / rs[0]['log_bytes']:.2f} |")  # fmt: skip
    if not args.no_sweep:
        print()
        print(f"| tree | `shoal sweep {args.sweep} -q -j 2`: runs per minute (wall) | the same from its CPU "
              "time on 2 cores |")  # fmt: skip
        print("|---|---|---|")
        for t, xs in rates.items():
            by_wall = best_median([x[0] for x in xs], ".0f", high=True)
            by_cpu = best_median([x[1] for x in xs], ".0f", high=True)
            print(f"| {t} | {by_wall} | {by_cpu} |")


if __name__ == "__main__":
    main()
