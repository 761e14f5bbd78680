"""Benchmark: the cost of the sonar-equation receiver (not a test).

    .venv/bin/python bench/bench_phy.py [--n 200000] [--repeat 5] [--duration 60] [--runs 3]

Prints (1) µs per message of ``PhyParams.per_at`` alone and of ``links.draws`` + ``links.decide``
for a ``Sonar`` link (without fading, Rician) against the presets' loss models, best of
``--repeat``; (2) the in-process wall time of ``case2_bursty`` for ``--duration`` simulated
seconds without and with a ``[channel.phy]`` receiver (the worked example's, on top of the
preset's Gilbert–Elliott loss), and of ``case2_aloha`` with it by collision and by SINR, ``--runs``
rounds alternating; (3) µs per delivery decision on a
shared medium (``Medium.fate`` of a frame overlapped by 0, 1 or 4 others among 8 heard, and
``interference.signal_of``, what the SINR rule adds per heard message), collision against SINR.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import tomllib
from pathlib import Path
from typing import Any

from channel import links
from channel.interference import signal_of
from channel.medium import Medium, MediumSpec
from channel.phy import PhyParams
from coordinator.engines.inprocess import run_formation
from coordinator.scenario.spec import from_dict

ROOT = Path(__file__).resolve().parents[1]
BURSTY = links.PRESETS["bursty_shallow_v1"]
MODELS = {
    "bursty_shallow_v1 (RangeLoss + GE)": BURSTY,
    "short_range_fast_v1 (Bernoulli)": links.PRESETS["short_range_fast_v1"],
    "Sonar + GE, no fading": links.LinkModel(
        preamble_s=0.005, header_bytes=8, bitrate_bps=2400.0, loss=links.Sonar(PhyParams(), BURSTY.loss.base)  # type: ignore[union-attr]
    ),
    "Sonar + GE, Rician K = 10": links.LinkModel(
        preamble_s=0.005, header_bytes=8, bitrate_bps=2400.0,
        loss=links.Sonar(PhyParams(fading="rician"), BURSTY.loss.base),  # type: ignore[union-attr]
    ),
}  # fmt: skip


def _best(f: object, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()  # type: ignore[operator]
        best = min(best, time.perf_counter() - t0)
    return best


def per_message(n: int, repeat: int) -> None:
    p = PhyParams()
    t = _best(lambda: [p.per_at(500.0 + k % 7000, 2400.0, 384) for k in range(n)], repeat)
    print(f"| PhyParams.per_at alone | {t / n * 1e6:.2f} |")
    for name, model in MODELS.items():
        m = links.draws_per_message(model)

        def run(model: links.LinkModel = model, m: int = m) -> None:
            rng, state = links.link_rng(1, 0, 1), links.LinkState()
            for k in range(n):
                _, state = links.decide(model, state, links.draws(rng, m), 0.1 * k, 500.0 + k % 7000, 40)

        print(f"| draws + decide, {name} | {_best(run, repeat) / n * 1e6:.2f} |")


def medium_decisions(n: int, repeat: int) -> None:
    """``Medium.fate`` of frame (0, 0) on air over [1000, 1165), with ``overlap`` other frames
    overlapping it (1000-step spacing keeps the rest apart), by collision and by SINR."""
    model = MODELS["Sonar + GE, no fading"]
    rng, state = links.link_rng(1, 0, 1), links.LinkState()
    signals = []
    for k in range(8):
        u = links.draws(rng, 5)
        d, state = links.decide(model, state, u, 0.0, 100.0 + 400.0 * k, 40)
        signals.append(signal_of(model, u, 100.0 + 400.0 * k, 40, d))
    for overlap in (0, 1, 4):
        for rule in ("collision", "sinr"):
            medium = Medium(MediumSpec(access="aloha", interference=rule), 165, 0, PhyParams())  # type: ignore[arg-type]
            for k, sig in enumerate(signals):
                start = 1000 + (20 * k if 0 < k <= overlap else (0 if k == 0 else 3000 * k))
                medium.hear(start, start + 165, k, 0, sig)
            t = _best(lambda m=medium: [m.fate(1000, 1165, 0, 0) for _ in range(n)], repeat)
            print(f"| Medium.fate, {overlap} overlapping of 8 heard, {rule} | {t / n * 1e6:.2f} |")
    u = links.draws(rng, 5)
    d, _ = links.decide(model, state, u, 0.0, 500.0, 40)
    t = _best(lambda: [signal_of(model, u, 500.0, 40, d) for _ in range(n)], repeat)
    print(f"| interference.signal_of (per heard message) | {t / n * 1e6:.2f} |")


def case2_walls(duration: float, runs: int) -> None:
    """Alternating in-process runs: ``case2_bursty`` without and with the receiver, and
    ``case2_aloha`` with it, by collision and by SINR."""
    cases: dict[str, Any] = {}
    for name, phy, rule in (("case2_bursty", None, None), ("case2_bursty", {}, None),
                            ("case2_aloha", {}, "collision"), ("case2_aloha", {}, "sinr")):  # fmt: skip
        raw = tomllib.loads((ROOT / "scenarios" / f"{name}.toml").read_text(encoding="utf-8"))
        raw["run"]["duration"] = duration
        if phy is not None:
            raw["channel"]["phy"] = phy
        if rule is not None:
            raw["channel"]["medium"]["interference"] = rule
        label = f"{name} {duration:g} s, " + ("without phy" if phy is None else "with phy")
        cases[label + ("" if rule is None else f", {rule}")] = from_dict(raw)
    run_formation(next(iter(cases.values())))  # warm-up: compile and cache the kernels
    walls: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(runs):
        for name, sc in cases.items():
            t0 = time.perf_counter()
            run_formation(sc)
            walls[name].append(time.perf_counter() - t0)
    for name, w in walls.items():
        print(f"| {name} | " + ", ".join(f"{x:.2f}" for x in w) + f" | {min(w):.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=200_000, help="messages per model and run")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--duration", type=float, default=60.0, help="simulated s of each Case 2 run")
    ap.add_argument("--runs", type=int, default=3, help="rounds of the Case 2 runs, alternating")
    args = ap.parse_args()
    print(f"# bench_phy: python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores")
    print(f"| per message ({args.n} messages, best of {args.repeat}) | µs |")
    print("|---|---|")
    per_message(args.n, args.repeat)
    print()
    print(f"| one delivery decision on a medium ({args.n} calls, best of {args.repeat}) | µs |")
    print("|---|---|")
    medium_decisions(args.n, args.repeat)
    print()
    print("| in-process run | wall s per run | best |")
    print("|---|---|---|")
    case2_walls(args.duration, args.runs)


if __name__ == "__main__":
    main()
