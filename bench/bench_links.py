"""Benchmark: µs per ``channel.links.decide`` call for each preset (not a test).

    .venv/bin/python bench/bench_links.py [--n 200000] [--distance 500] [--repeat 5]

Prints a Markdown table: ``decide`` alone on pre-drawn uniforms (best of ``--repeat`` runs), and
``draws(rng)`` + ``decide`` as a caller does it per message, plus the delivered share as a sanity check.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

from channel.links import DRAWS_PER_MESSAGE, PRESETS, LinkState, decide, draws, link_rng


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=200_000, help="messages per preset and run")
    ap.add_argument("--distance", type=float, default=500.0, help="src–dst distance, m")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    n, dist = args.n, args.distance
    print(f"# bench_links: {n} messages per preset, {dist:g} m, 24 B payload, best of {args.repeat}")
    print(f"# python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores")
    print("| preset | µs per decide | µs per draws + decide | delivered |")
    print("|---|---|---|---|")
    for name, model in PRESETS.items():
        u = link_rng(1, 0, 1).random((n, DRAWS_PER_MESSAGE)).tolist()
        best = best_rng = float("inf")
        delivered = 0
        for _ in range(args.repeat):
            state, ok = LinkState(), 0
            t0 = time.perf_counter()
            for k in range(n):
                dec, state = decide(model, state, u[k], 0.1 * k, dist, 24)
                ok += dec.delivered
            best = min(best, time.perf_counter() - t0)
            delivered = ok
            rng, state = link_rng(1, 0, 1), LinkState()
            t0 = time.perf_counter()
            for k in range(n):
                dec, state = decide(model, state, draws(rng), 0.1 * k, dist, 24)
            best_rng = min(best_rng, time.perf_counter() - t0)
        print(f"| {name} | {best / n * 1e6:.2f} | {best_rng / n * 1e6:.2f} | {delivered / n:.3f} |")


if __name__ == "__main__":
    main()
