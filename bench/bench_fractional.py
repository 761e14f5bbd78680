"""Benchmark of the online fractional operators (vehicle/fractional.py; docs/fractional.md §6 "Cost").

Not a test: prints a Markdown table of µs per step of ``soe_step`` and ``SOEOperator.step`` (the
Python driver of the recursion that the tests use, tests/unit/fractional_driver.py) for
5 channels at dt = 1 ms and 10 ms (ε = 1e-9, horizon 300 s), with the number of SOE terms P, and
the memory (tracemalloc and RSS) before and after 100 000 steps, which must stay flat.

Run from the repository root::

    .venv/bin/python bench/bench_fractional.py
"""

from __future__ import annotations

import gc
import os
import platform
import sys
import time
import tracemalloc
from collections.abc import Callable

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "unit")]  # the driver as the tests import it

from fractional_driver import SOEOperator, soe_init, soe_step  # noqa: E402 (path set above)

from vehicle.fractional import SOEKernel, SOEState  # noqa: E402

CHANNELS = 5
HORIZON = 300.0  # s
EPS = 1e-9
TIMED_STEPS = 2_000  # per repeat (short chunks: the minimum is robust to other load)
REPEATS = 50
MEMORY_STEPS = 100_000


def rss_kib() -> float:
    """Current resident set size (KiB), from /proc/self/statm (Linux); NaN elsewhere."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
    except OSError:
        return float("nan")
    return pages * os.sysconf("SC_PAGE_SIZE") / 1024.0


def inputs(n: int, dt: float, x0_zero: bool) -> list[np.ndarray]:
    """Five smooth channels sampled at t_k = k·dt (x_0 = 0 if requested, the observer case)."""
    t = np.arange(n) * dt
    x = np.stack([np.sin(t), np.cos(t) - 1.0, t * np.exp(-t), 0.1 * t, np.sin(3 * t) ** 2], axis=1)
    if not x0_zero:
        x = x + 1.0
    return list(x)


def warm_state(kernel: SOEKernel, x: list[np.ndarray]) -> SOEState:
    st = soe_init(kernel, CHANNELS)
    for xi in x[:3]:  # past the n = 0, 1 start-up branches
        _, _, st = soe_step(kernel, st, xi)
    return st


def time_functional(kernel: SOEKernel, xs: list[np.ndarray]) -> float:
    """Best-of-REPEATS µs per soe_step call."""
    best = float("inf")
    for _ in range(REPEATS):
        st = warm_state(kernel, xs)
        t0 = time.perf_counter()
        for x in xs:
            _, _, st = soe_step(kernel, st, x)
        best = min(best, time.perf_counter() - t0)
    return best / len(xs) * 1e6


def time_operator(dt: float, xs: list[np.ndarray]) -> float:
    """Best-of-REPEATS µs per SOEOperator.step call."""
    best = float("inf")
    for _ in range(REPEATS):
        op = SOEOperator(-0.5, dt, HORIZON, EPS, channels=CHANNELS)
        for x in xs[:3]:
            op.step(x)
        step: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] = op.step
        t0 = time.perf_counter()
        for x in xs:
            step(x)
        best = min(best, time.perf_counter() - t0)
    return best / len(xs) * 1e6


def memory_run(kernel: SOEKernel, dt: float) -> tuple[float, float, float, float, float]:
    """(tracemalloc KiB after 1 000 steps, after 100 000 steps, peak; RSS KiB at the same points).

    The inputs are generated on the fly so that only the operator's memory is measured.
    """
    gc.collect()
    tracemalloc.start()
    st = soe_init(kernel, CHANNELS)
    x = np.empty(CHANNELS)
    phase = np.arange(CHANNELS, dtype=np.float64)
    before_tm = before_rss = 0.0
    for n in range(MEMORY_STEPS):
        np.sin(n * dt + phase, out=x)
        _, _, st = soe_step(kernel, st, x)
        if n == 999:
            gc.collect()
            before_tm, before_rss = tracemalloc.get_traced_memory()[0] / 1024.0, rss_kib()
            tracemalloc.reset_peak()
    gc.collect()
    after_tm, peak_tm = (v / 1024.0 for v in tracemalloc.get_traced_memory())
    after_rss = rss_kib()
    tracemalloc.stop()
    return before_tm, after_tm, peak_tm, before_rss, after_rss


def main() -> None:
    print("$ .venv/bin/python bench/bench_fractional.py")
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
        f"{os.cpu_count()} CPUs; {CHANNELS} channels, m = -0.5, eps = {EPS:g}, horizon = {HORIZON:g} s; "
        f"best of {REPEATS} x {TIMED_STEPS} steps"
    )
    print()
    print("| dt (s) | P | x_0 | soe_step (µs/step) | SOEOperator.step (µs/step) |")
    print("|---|---|---|---|---|")
    warm = SOEKernel.build(-0.5, 0.01, HORIZON, EPS)
    time_functional(warm, inputs(TIMED_STEPS, 0.01, True))  # warm-up (caches, CPU clock), discarded
    kernels = {}
    for dt in (0.001, 0.01):
        kernel = SOEKernel.build(-0.5, dt, HORIZON, EPS)
        kernels[dt] = kernel
        for x0_zero in (True, False):
            xs = inputs(TIMED_STEPS + 3, dt, x0_zero)
            us_f = time_functional(kernel, xs[3:])
            us_o = time_operator(dt, xs[3:])
            label = "0 (observer)" if x0_zero else "≠ 0"
            print(f"| {dt:g} | {kernel.P} | {label} | {us_f:.1f} | {us_o:.1f} |")
    print()
    print(f"Memory over {MEMORY_STEPS} soe_step calls (tracemalloc current/peak; RSS from /proc/self/statm):")
    print()
    print(
        "| dt (s) | tracemalloc after 1e3 steps (KiB) | after 1e5 steps (KiB) | peak (KiB) "
        "| RSS after 1e3 (KiB) | RSS after 1e5 (KiB) |"
    )
    print("|---|---|---|---|---|---|")
    for dt, kernel in kernels.items():
        b_tm, a_tm, p_tm, b_rss, a_rss = memory_run(kernel, dt)
        print(f"| {dt:g} | {b_tm:.1f} | {a_tm:.1f} | {p_tm:.1f} | {b_rss:.0f} | {a_rss:.0f} |")


if __name__ == "__main__":
    main()
