"""Benchmark: the distributed engine against the in-process one, measured side by side (not a test).

    .venv/bin/python bench/bench_distributed.py [--duration 300] [--scale 3,10,30] [--scale-duration 60]
        [--listen all,leader]

1. Case 2 (3 AUVs, FOSMO) in-process and distributed (lockstep): wall times, their ratio, start-up
   to the first window, and whether the recorded trajectories are bit-identical.
2. Scaling: N AUVs in line abreast (NDO, the cheapest observer) for D simulated seconds, in-process
   and distributed: windows per second and the barrier cost per window, estimated as
   (distributed lockstep wall − in-process wall / min(N, cores)) / windows.

Each table has a row per ``channel.listen`` given (every vehicle hears every other, or only the
leader's parameter), side by side in one invocation; "bit-identical" compares each distributed run
with the in-process run of the same rows, and the leader-only trajectories with those of "all".
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from coordinator.engines.clock import lockstep_windows
from coordinator.engines.distributed import run_distributed
from coordinator.engines.inprocess import run_formation
from coordinator.engines.results import FormationResult
from coordinator.scenario.spec import Scenario, VehicleSpec, load

ROOT = Path(__file__).resolve().parents[1]


def line_abreast(sc: Scenario, n: int) -> Scenario:
    """Leader + n − 1 followers 5 m apart to either side, same vectors in both path phases."""
    vs = [sc.vehicles[0]]
    for i in range(1, n):
        side = 5.0 * ((i + 1) // 2) * (1 if i % 2 else -1)
        iota = ((0.0, side, 0.0), (0.0, side, 0.0))
        vs.append(
            VehicleSpec(f"f{i}", (0.0, 2.0 + side, 0.0, 0.0, 0.0), sc.vehicles[0].initial_velocity, iota=iota)
        )
    return replace(sc, vehicles=tuple(vs))


def same_trajectories(a: FormationResult, b: FormationResult) -> bool:
    return all(
        a.vehicles[n].traj[k].tobytes() == r.tobytes()
        for n, v in b.vehicles.items()
        for k, r in v.traj.items()
    )


def one(sc: Scenario, observer: str, tmp: Path) -> dict[str, Any]:
    t0 = time.perf_counter()
    ref = run_formation(sc, observer)
    inproc = time.perf_counter() - t0
    d = tmp / f"n{len(sc.vehicles)}-{int(time.time() * 1e3)}"
    t0 = time.perf_counter()
    dist = run_distributed(sc, observer, d)
    total = time.perf_counter() - t0
    run = json.loads((d / "run.json").read_text())
    startup = run["startup_to_first_window_s"]
    same = same_trajectories(dist, ref)
    return {
        "inproc": inproc,
        "lockstep": dist.wall_s,
        "total": total,
        "startup": startup,
        "same": same,
        "ref": ref,
    }


def listening(sc: Scenario, listen: str) -> Scenario:
    return replace(sc, channel=replace(sc.channel, listen=listen))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--scale", default="3,10,30")
    ap.add_argument("--scale-duration", type=float, default=60.0)
    ap.add_argument("--latency-duration", type=float, default=60.0)
    ap.add_argument("--only-latency", action="store_true", help="run only the latency table")
    ap.add_argument("--listen", default="all,leader", help="channel.listen values, side by side")
    args = ap.parse_args()
    listens = args.listen.split(",")
    if args.only_latency:
        latency_table(args.latency_duration)
        return
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        sc = load(ROOT / "scenarios" / "case2.toml", [f"run.duration={args.duration}"])
        print(f"# Case 2, 3 AUVs, FOSMO, {args.duration:g} s; {cores} cores")
        print("| listen | engine | wall (s) | ratio to in-process | start-up (s) | bit-identical |")
        print("|---|---|---|---|---|---|")
        first = None
        for listen in listens:
            r = one(listening(sc, listen), "fosmo", Path(tmp))
            first = first or r["ref"]
            print(f"| {listen} | in-process | {r['inproc']:.2f} | 1.00 | – | – |")
            loop = r["lockstep"] / r["inproc"]
            print(f"| {listen} | distributed, lockstep loop | {r['lockstep']:.2f} | {loop:.2f} | – | – |")
            same = "yes" if r["same"] and same_trajectories(r["ref"], first) else "NO"
            ratio = r["total"] / r["inproc"]
            print(
                f"| {listen} | distributed, whole run | {r['total']:.2f} | {ratio:.2f} "
                f"| {r['startup']:.2f} | {same} |"
            )
        print()
        print(f"# Scaling: N AUVs line abreast, NDO, {args.scale_duration:g} s")
        print(
            "| N | listen | windows | in-process wall (s) | distributed lockstep wall (s) | windows/s "
            "| barrier per window (ms) | start-up (s) | bit-identical |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
        base = load(
            ROOT / "scenarios" / "case2.toml",
            [f"run.duration={args.scale_duration}", "run.observers=['ndo']"],
        )
        for n in (int(x) for x in args.scale.split(",")):
            first = None
            for listen in listens:
                sn = listening(line_abreast(base, n), listen)
                nw = len(lockstep_windows(sn))
                r = one(sn, "ndo", Path(tmp))
                first = first or r["ref"]
                barrier = (r["lockstep"] - r["inproc"] / min(n, cores)) / nw * 1e3
                same = "yes" if r["same"] and same_trajectories(r["ref"], first) else "NO"
                print(
                    f"| {n} | {listen} | {nw} | {r['inproc']:.2f} | {r['lockstep']:.2f} "
                    f"| {nw / r['lockstep']:.1f} | {barrier:.2f} | {r['startup']:.2f} | {same} |",
                    flush=True,
                )


def latency_table(duration: float) -> None:
    """Distributed Case 2 (FOSMO) with the ideal channel against a channel with 1 s of fixed latency:
    the lookahead lets windows grow from 0.1 s to 1 s, so the coordinator grants 10× fewer."""
    print(
        f"# Distributed Case 2, 3 AUVs, FOSMO, {duration:g} s: window length from the channel's minimum delay"
    )
    print("| channel | windows | lockstep wall (s) | windows/s | ratio to ideal |")
    print("|---|---|---|---|---|")
    base = None
    with tempfile.TemporaryDirectory() as tmp:
        for name, sets in (
            ("ideal (10 Hz, one-step delay)", []),
            (
                "acoustic, 1 s latency, no loss",
                ["channel.model='acoustic'", "channel.preset='ideal_v1'", "channel.latency_s=1.0"],
            ),
        ):
            sc = load(ROOT / "scenarios" / "case2.toml", [f"run.duration={duration}", *sets])
            nw = len(lockstep_windows(sc))
            res = run_distributed(sc, "fosmo", Path(tmp) / str(nw))
            base = base or res.wall_s
            print(f"| {name} | {nw} | {res.wall_s:.2f} | {nw / res.wall_s:.1f} | {res.wall_s / base:.2f} |")


if __name__ == "__main__":
    main()
