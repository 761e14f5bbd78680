"""Closed-loop step-size study of Case 1 (not a test): where the default h = 1 ms sits.

    .venv/bin/python bench/bench_step_size.py [--steps-ms 4,2,1,0.5,0.25] [--observers fosmo,smo,ndo]

Runs the whole 200 s Case 1 at each step h (rate 1/h steps per second, samples at 50 Hz, which
every rate divides) and prints, per observer and h: the path-error maxima max(|x_e|, |y_e|,
|z_e|) per window (m), the RMS of the observer error Ĝ − G on u, q, r after 5 s with the
disturbance-jump seconds excluded (m/s², rad/s²), the final α̂ and β̂ (rad), and the wall time.
A second table gives the differences to the finest step, and the observed order
log2(|d(2h)| / |d(h)|) of the final α̂, β̂ and of the path-error maximum of the last window,
where d(h) = value(h) − value(h_min), and log2(RMS(2h) / RMS(h)) of the observer error on u, which
itself goes to zero with h (the chattering of the discontinuous reaching laws under forward
Euler). The SOE horizon follows the run length; ε = 1e-9.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from coordinator.engines.inprocess import run_single
from coordinator.scenario.spec import load
from coordinator.studies.observers.metrics import OBSERVER_WINDOWS, ObserverMetrics, observer_metrics
from coordinator.studies.statistics import OBSERVER_CHANNELS as CHANNELS
from coordinator.studies.statistics import window_label
from vehicle.runtime import warm_up

ROOT = Path(__file__).resolve().parents[1]
WINDOWS = tuple(window_label(a, b) for a, b in OBSERVER_WINDOWS)


def run(h_ms: float, observer: str) -> tuple[ObserverMetrics, float]:
    rate = round(1000.0 / h_ms)
    sc = load(ROOT / "scenarios" / "case1.toml", [f"run.rate={rate}", "run.record_rate=50"])
    t0 = time.perf_counter()
    r = run_single(sc, observer)
    wall = time.perf_counter() - t0
    return observer_metrics(r.traj, r.tau_abs_max), wall


def path_max(m: ObserverMetrics, window: str) -> float:
    return max(v.max for v in m.path_error[window].values())


def channel_rms(m: ObserverMetrics, c: str) -> float:
    """RMS of the observer error on channel c, jump seconds excluded (m/s², rad/s²); NaN if it has
    no samples."""
    rms = m.channel_error[c].rms_excluding_jumps
    return math.nan if rms is None else rms


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps-ms", default="4,2,1,0.5,0.25")
    ap.add_argument("--observers", default="fosmo,smo,ndo")
    args = ap.parse_args()
    steps = [float(x) for x in args.steps_ms.split(",")]
    warm_up()
    print("# bench_step_size: Case 1, 200 s, record rate 50 Hz; path-error maxima max(|x_e|,|y_e|,|z_e|) (m)")
    head = " | ".join(f"max e {w} s" for w in WINDOWS)
    print(f"| observer | h (ms) | {head} | RMS Ĝ−G u / q / r | final α̂ (rad) | final β̂ (rad) | wall (s) |")
    print("|---" * (len(WINDOWS) + 6) + "|")
    results: dict[tuple[str, float], ObserverMetrics] = {}
    for obs in args.observers.split(","):
        for h in steps:
            m, wall = run(h, obs)
            results[obs, h] = m
            errs = " | ".join(f"{path_max(m, w):.4g}" for w in WINDOWS)
            rms = " / ".join(f"{channel_rms(m, c):.3g}" for c in CHANNELS)
            print(
                f"| {obs} | {h:g} | {errs} | {rms} | {m.final.alpha_hat:.6g} | {m.final.beta_hat:.6g} "
                f"| {wall:.2f} |"
            )
    print()
    print("# differences to the finest step h_min and the observed order log2(|d(2h)| / |d(h)|)")
    print("| observer | h (ms) | d α̂ | d β̂ | d max e 150-200 s | order α̂ | order β̂ | order e | order RMS u |")
    print("|---|---|---|---|---|---|---|---|---|")
    finest = min(steps)
    for obs in args.observers.split(","):
        ref = results[obs, finest]

        def diffs(h: float, obs: str = obs, ref: ObserverMetrics = ref) -> tuple[float, float, float]:
            m = results[obs, h]
            return (
                m.final.alpha_hat - ref.final.alpha_hat,
                m.final.beta_hat - ref.final.beta_hat,
                path_max(m, WINDOWS[-1]) - path_max(ref, WINDOWS[-1]),
            )

        for h in sorted(steps, reverse=True):
            if h == finest:
                continue
            d = diffs(h)
            coarser = 2.0 * h
            order = [math.nan] * 4
            if coarser in steps:
                dc = diffs(coarser)
                order = [
                    math.log2(abs(a) / abs(b)) if a and b else math.nan for a, b in zip(dc, d, strict=True)
                ]
                rms = [channel_rms(results[obs, x], "u") for x in (coarser, h)]
                order.append(math.log2(rms[0] / rms[1]))
            cells = " | ".join(f"{v:.3g}" for v in d)
            ords = " | ".join("–" if math.isnan(o) else f"{o:.2f}" for o in order)
            print(f"| {obs} | {h:g} | {cells} | {ords} |")


if __name__ == "__main__":
    main()
