"""Benchmark: what a formation run's analysis costs against its simulation, at N vehicles (not a test).

    .venv/bin/python bench/bench_analysis.py [--vehicles 30] [--duration 60] [--tree DIR ...]

Runs ``shoal run`` in-process on Case 2 widened to N AUVs in line abreast (the formation of
``bench_distributed.line_abreast``) once per source tree given (default: this one), alternating
the trees ``--repeats`` times, and prints per run the simulation's wall time (``wall_s`` of
metrics.json), the whole command's, the rest (start-up, read-back, metrics, figures: the analysis
side), and the size of metrics.json and of every figure. Pass the tree of an earlier commit
(``git worktree add /tmp/before REV``) to compare before and after side by side.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def case2_toml(tree: Path) -> Path:
    """The tree's own case2.toml (the scenarios moved to the top of the repository at one point)."""
    for p in (tree / "scenarios" / "case2.toml", tree / "coordinator" / "scenarios" / "case2.toml"):
        if p.is_file():
            return p
    raise SystemExit(f"bench_analysis: no case2.toml in {tree}")


def line_abreast_toml(base: str, n: int, duration: float) -> str:
    """Case 2 with a leader and n − 1 followers 5 m apart to either side, ``duration`` s."""
    head, _, tail = base.partition("[[vehicles]]")
    disturbances = tail[tail.index("[[disturbance]]") :]
    head = head.replace('name = "case2"', f'name = "case2-n{n}"')
    head = head.replace("duration = 300.0", f"duration = {duration}")
    vehicles = [
        '[[vehicles]]\nname = "leader"\ninitial_pose = [5.0, 2.0, 0.0, 0.0, 0.0]\n'
        "initial_velocity = [0.15, 0.0, 0.0, 0.0, 0.0]\nspeed = 2.5\n"
        "iota = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]\n"
    ]
    for i in range(1, n):
        side = 5.0 * ((i + 1) // 2) * (1 if i % 2 else -1)
        vehicles.append(
            f'[[vehicles]]\nname = "f{i}"\ninitial_pose = [0.0, {2.0 + side}, 0.0, 0.0, 0.0]\n'
            f"initial_velocity = [0.15, 0.0, 0.0, 0.0, 0.0]\n"
            f"iota = [[0.0, {side}, 0.0], [0.0, {side}, 0.0]]\n"
        )
    return head + "\n".join(vehicles) + "\n" + disturbances


def one(tree: Path, n: int, duration: float, tmp: Path, k: int) -> dict[str, object]:
    scenario = tmp / f"n{n}-{k}.toml"
    scenario.write_text(line_abreast_toml(case2_toml(tree).read_text(), n, duration))
    out = tmp / f"run-{k}"
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "coordinator.cli", "run", str(scenario), "--engine", "inprocess",
           "-q", "--allow-large", "-o", str(out)]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=tree, env=env, check=True, capture_output=True)
    whole = time.perf_counter() - t0
    metrics = json.loads((out / "metrics.json").read_text())
    sim = sum(v["wall_s"] for v in metrics["variants"].values())
    figures = {f.name: f.stat().st_size for f in sorted((out / "figures").glob("*.png"))}
    return {"tree": str(tree), "sim_s": sim, "whole_s": whole, "rest_s": whole - sim,
            "metrics_kb": (out / "metrics.json").stat().st_size / 1e3, "figures_kb": figures}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vehicles", type=int, default=30)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--tree", action="append", type=Path, help="a source tree to run (repeatable)")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    trees = [t.resolve() for t in (args.tree or [ROOT])]
    rows = []
    with tempfile.TemporaryDirectory(prefix="shoal-bench-analysis-") as tmp:
        for r in range(args.repeats):
            for j, tree in enumerate(trees):
                rows.append(one(tree, args.vehicles, args.duration, Path(tmp), r * len(trees) + j))
    print(f"N = {args.vehicles}, {args.duration:g} s simulated, in-process, shoal run")
    head = ("tree", "simulation s", "whole s", "rest s", "metrics kB", "figures kB")
    print(f"{head[0]:<28} {head[1]:>12} {head[2]:>8} {head[3]:>7} {head[4]:>10} {head[5]:>10}")
    for row in rows:
        figs = row["figures_kb"]
        assert isinstance(figs, dict)
        kb = sum(figs.values()) / 1e3
        print(f"{str(row['tree'])[-28:]:<28} {row['sim_s']:>12.1f} {row['whole_s']:>8.1f} "
              f"{row['rest_s']:>7.1f} {row['metrics_kb']:>10.0f} {kb:>10.0f}")  # fmt: skip
    for row in rows:
        figs = row["figures_kb"]
        assert isinstance(figs, dict)
        print(f"{row['tree']}: " + ", ".join(f"{k} {v / 1e3:.0f} kB" for k, v in figs.items()))


if __name__ == "__main__":
    main()
