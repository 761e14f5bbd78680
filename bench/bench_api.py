"""Benchmark: what ``import shoal`` adds to a run against the command line (not a test).

    .venv/bin/python bench/bench_api.py [--scenario case2] [--duration 5] [--repeats 3]

In one interpreter, after one warm-up run of each (imports, the kernels' disk cache), runs the
same scenario in-process through ``shoal.run`` and through ``shoal run`` (``coordinator.cli.main``,
its summary sent to /dev/null), alternating which goes first, ``--repeats`` times, each into a
fresh run directory; prints the wall time of every call, the median of each and their difference.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import shoal
from coordinator.cli import main


def timed(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main_bench() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="case2")
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default 5)")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    overrides = {"run.duration": a.duration}
    argv = ["run", a.scenario, "--engine", "inprocess", "--set", f"run.duration={a.duration}", "-q"]
    with tempfile.TemporaryDirectory(prefix="bench-api-") as tmp, open(os.devnull, "w") as null:
        runs = iter(range(10**6))

        def api() -> None:
            shoal.run(a.scenario, set=overrides, out=Path(tmp) / f"api-{next(runs)}")

        def cli() -> None:
            with contextlib.redirect_stdout(null):
                assert main([*argv, "-o", str(Path(tmp) / f"cli-{next(runs)}")]) == 0

        api(), cli()  # warm-up: imports and the kernels' disk cache
        times: dict[str, list[float]] = {"api": [], "cli": []}
        print(f"{a.scenario}, {a.duration:g} s in-process, {a.repeats} repeats, alternating")
        print(f"{'repeat':>6}  {'first':>5}  {'shoal.run s':>11}  {'shoal run s':>11}")
        for r in range(a.repeats):
            order = [("api", api), ("cli", cli)] if r % 2 == 0 else [("cli", cli), ("api", api)]
            for name, fn in order:
                times[name].append(timed(fn))
            print(f"{r:>6}  {order[0][0]:>5}  {times['api'][-1]:11.2f}  {times['cli'][-1]:11.2f}")
    m_api, m_cli = statistics.median(times["api"]), statistics.median(times["cli"])
    print(f"median  {'':>5}  {m_api:11.2f}  {m_cli:11.2f}   API - CLI: {m_api - m_cli:+.2f} s "
          f"({100 * (m_api - m_cli) / m_cli:+.1f} %)")  # fmt: skip


if __name__ == "__main__":
    main_bench()
