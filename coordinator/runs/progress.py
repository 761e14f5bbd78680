"""The status line of a command that runs simulations: progress and real-time factor on stderr."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from typing import TextIO

Say = Callable[[str], None]  # one status line for the user (stderr), suppressed by --quiet


def say_stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def say_nothing(line: str) -> None:
    pass


class ProgressLine:
    """One status line on stderr for one or more concurrent runs: simulated time and real-time factor.

    Called as ``progress(name, done, total)`` (simulated seconds). On a terminal the line is
    redrawn in place; in a log one line is written per 10 % of the slowest run; ``quiet``: none.
    """

    def __init__(self, names: Sequence[str], stream: TextIO | None = None, quiet: bool = False) -> None:
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.done = dict.fromkeys(names, 0.0)
        self.total = dict.fromkeys(names, 1.0)
        self.t0 = time.perf_counter()
        self.tty = self.stream.isatty()
        self._last_decile = -1

    def __call__(self, name: str, done: float, total: float) -> None:
        self.done[name], self.total[name] = done, total
        if self.quiet:
            return
        frac = min(self.done[n] / self.total[n] for n in self.done)
        finished = all(self.done[n] >= self.total[n] for n in self.done)
        decile = int(10 * frac)
        if not self.tty and decile == self._last_decile and not finished:
            return
        self._last_decile = decile
        wall = time.perf_counter() - self.t0
        sim = sum(self.done.values())
        parts = "  ".join(f"{n} {100 * self.done[n] / self.total[n]:3.0f}%" for n in self.done)
        bar = "#" * int(25 * frac) + "." * (25 - int(25 * frac))
        line = f"[{bar}] {parts}  {sim / wall if wall > 0 else 0.0:6.1f} sim-s per wall-s  {wall:5.1f} s"
        end = "\n" if finished or not self.tty else "\r"
        print(line, end=end, file=self.stream, flush=True)
