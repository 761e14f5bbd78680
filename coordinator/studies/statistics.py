"""Statistics shared by the reports: half-open time windows, max and RMS, trajectory checks, and
the mean of replications with its Student t confidence interval.

Pure functions on numpy arrays. A trajectory is a ``dict[str, np.ndarray]`` of 1-D float arrays of
one length N sampled at the step times t_k, s (keys and units in ``coordinator.studies.observers.report``
and ``coordinator.studies.formation.report``).

Conventions
-----------
* Every window is half-open, [a, b) in s. A sample whose time lies within ``T_EPS`` below a window
  edge is treated as lying on the edge, so t_k = k·dt rounding never moves a sample across a
  boundary.
* A window that holds no sample is omitted by the callers, never filled with NaN.
* Every statistic is a plain Python float, so the records built from them can be written with
  ``json.dumps``.
* Replications (``MeanCI``, docs/outputs.md §4): n independent values x_1..x_n of one quantity,
  their mean x̄, sample standard deviation s (ddof = 1) and the Student t interval
  x̄ ± t_{1−α/2, n−1} · s / √n, which covers the true mean with probability 1 − α when the x_i are
  normal (and approximately otherwise, by the central limit theorem).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

#: Tolerance, s, for placing samples on window edges.
T_EPS = 1e-9
#: Observer channels the paper compares (u, q, r): the G_c / Gh_c keys of a trajectory.
OBSERVER_CHANNELS: tuple[str, ...] = ("u", "q", "r")
#: Path-error components: metric name -> trajectory key (m, docs/math.md §2.3).
PATH_ERROR_KEYS: Mapping[str, str] = MappingProxyType({"x_e": "xe", "y_e": "ye", "z_e": "ze"})

#: A half-open time window [a, b), s.
Window = tuple[float, float]
#: Confidence level of the intervals of replications (``MeanCI``).
CONFIDENCE = 0.95


def window_label(a: float, b: float) -> str:
    """Label of the window [a, b) in s, e.g. ``"20-50"``."""
    return f"{a:g}-{b:g}"


def window_start(label: str) -> float:
    """Start, s, of a window label ``"a-b"``."""
    return float(label.split("-", 1)[0])


def in_window(t: np.ndarray, a: float, b: float) -> np.ndarray:
    """Boolean mask of the samples t (s) in [a, b), with edges snapped by ``T_EPS``."""
    return (t >= a - T_EPS) & (t < b - T_EPS)


def covered_windows(t: np.ndarray, windows: Sequence[Window]) -> list[tuple[str, np.ndarray]]:
    """(label, mask) of every window [a, b) in s that holds a sample of t, in the order of ``windows``."""
    out = []
    for a, b in windows:
        m = in_window(t, a, b)
        if m.any():
            out.append((window_label(a, b), m))
    return out


def median_spacing(t: np.ndarray) -> float:
    """Median spacing of the sample times t, s; 0 for a single sample."""
    return float(np.median(np.diff(t))) if t.size > 1 else 0.0


@dataclass(frozen=True)
class MaxRms:
    """max |x| and RMS sqrt(mean(x²)) of a signal over a window, in the units of the signal."""

    max: float
    rms: float

    @classmethod
    def of(cls, x: np.ndarray) -> MaxRms:
        """Statistics of a non-empty array."""
        return cls(max=float(np.max(np.abs(x))), rms=float(np.sqrt(np.mean(np.square(x)))))

    @classmethod
    def from_dict(cls, d: Mapping[str, float]) -> MaxRms:
        """Inverse of ``as_dict``."""
        return cls(max=d["max"], rms=d["rms"])

    def as_dict(self) -> dict[str, float]:
        """``{"max": ., "rms": .}``."""
        return {"max": self.max, "rms": self.rms}


@dataclass(frozen=True)
class Span:
    """Smallest and largest value of a signal over a window, in the units of the signal."""

    min: float
    max: float

    @classmethod
    def of(cls, x: np.ndarray) -> Span:
        """Range of a non-empty array."""
        return cls(min=float(np.min(x)), max=float(np.max(x)))

    @classmethod
    def from_dict(cls, d: Mapping[str, float]) -> Span:
        """Inverse of ``as_dict``."""
        return cls(min=d["min"], max=d["max"])

    def as_dict(self) -> dict[str, float]:
        """``{"min": ., "max": .}``."""
        return {"min": self.min, "max": self.max}


def window_stats(t: np.ndarray, x: np.ndarray, windows: Sequence[Window]) -> dict[str, dict[str, float]]:
    """max |x| and RMS of x over half-open time windows.

    Parameters
    ----------
    t : (N,) array
        Sample times, s, increasing.
    x : (N,) array
        Signal, any unit.
    windows : sequence of (a, b)
        Windows [a, b) in s.

    Returns
    -------
    dict
        ``{window_label(a, b): {"max": max|x|, "rms": sqrt(mean(x²))}}`` in the units of x, in the
        order of ``windows``. Windows that hold no sample are omitted (docs/math.md §13.1 tables use
        the same per-window statistics).
    """
    return {w: st.as_dict() for w, st in window_max_rms(t, x, windows).items()}


def window_max_rms(t: np.ndarray, x: np.ndarray, windows: Sequence[Window]) -> dict[str, MaxRms]:
    """``window_stats`` as records: ``{window label: MaxRms}`` in the units of x."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError(f"window_stats: t and x must be 1-D of one length, got {t.shape} and {x.shape}")
    for a, b in windows:
        if not b > a:
            raise ValueError(f"window_stats: empty window [{a}, {b})")
    return {w: MaxRms.of(x[m]) for w, m in covered_windows(t, windows)}


def check_traj(traj: Mapping[str, np.ndarray], keys: Sequence[str], who: str) -> np.ndarray:
    """Validate a trajectory (present keys, 1-D, one length, increasing t); return t, s.

    ``who`` starts every error message (e.g. ``"formation_metrics: f1"``).
    """
    missing = [k for k in keys if k not in traj]
    if missing:
        raise KeyError(f"{who}: trajectory lacks keys {missing}")
    t = np.asarray(traj["t"], dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"{who}: t must be a non-empty 1-D array, got shape {t.shape}")
    bad = [k for k in keys if np.shape(traj[k]) != t.shape]
    if bad:
        raise ValueError(f"{who}: arrays {bad} do not have the shape {t.shape} of t")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ValueError(f"{who}: t must be strictly increasing")
    return t


@dataclass(frozen=True)
class MeanCI:
    """The mean of n replications and its Student t confidence interval, in the units of the values.

    ``std`` is the sample standard deviation (ddof = 1); ``ci_low``, ``ci_high`` =
    mean ∓ t_{(1+level)/2, n−1} · std / √n. n = 1: ``std`` and the interval are NaN (one value says
    nothing of the spread); n = 0: everything but n is NaN.
    """

    n: int
    mean: float
    std: float
    ci_low: float
    ci_high: float

    @classmethod
    def of(cls, values: Iterable[float], level: float = CONFIDENCE) -> MeanCI:
        """The statistics of ``values``, leaving out any that is not a finite number (NaN: a metric
        a run does not have)."""
        x = np.asarray(list(values), dtype=float)
        x = x[np.isfinite(x)]
        n = int(x.size)
        if n == 0:
            return cls(0, math.nan, math.nan, math.nan, math.nan)
        mean = float(x.mean())
        if n == 1:
            return cls(1, mean, math.nan, math.nan, math.nan)
        # the t quantile as scipy.stats.t.ppf evaluates it, without importing scipy.stats (0.5 to
        # 4 s) or its per-call overhead (30 times the evaluation); imported here, not by every report
        from scipy.special import stdtrit

        std = float(x.std(ddof=1))
        half = float(stdtrit(n - 1, (1 + level) / 2)) * std / math.sqrt(n)
        return cls(n, mean, std, mean - half, mean + half)
