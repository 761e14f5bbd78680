"""Geometry of a formation: pair labels, per-sample path error, phases and target distances, circle fit.

Pure functions on numpy arrays (units m and s; docs/math.md §2.6, §9, §13.2).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence

import numpy as np

from coordinator.studies.statistics import T_EPS

Vec3 = Sequence[float]
Traj = Mapping[str, np.ndarray]


def pair_label(a: str, b: str) -> str:
    """Label of the vehicle pair (a, b), e.g. ``"leader-f1"``."""
    return f"{a}-{b}"


def path_error(traj: Traj) -> np.ndarray:
    """Path error max(|x_e|, |y_e|, |z_e|) per sample, m (docs/math.md §13.2)."""
    e = np.abs(np.stack([np.asarray(traj[k], float) for k in ("xe", "ye", "ze")]))
    return np.asarray(np.max(e, axis=0))


def phase_at(t: np.ndarray | float, switch_time: float | None) -> np.ndarray:
    """Formation phase (0 or 1) at time(s) t, s: 1 for t > switch_time (docs/math.md §9)."""
    tt = np.asarray(t, dtype=float)
    if switch_time is None:
        return np.zeros(tt.shape, dtype=int)
    return (tt > switch_time + T_EPS).astype(int)


def target_distances(
    iotas: Mapping[str, Sequence[Vec3]] | Sequence[Sequence[Vec3]],
    phase: int,
    names: Sequence[str] | None = None,
    *,
    pairs: Sequence[tuple[str, str]] | None = None,
) -> dict[str, float]:
    """Target distance of every vehicle pair in one formation phase, m (docs/math.md §2.6, §9).

    The reference point of vehicle i is p_f(s) + R_2 ι_i with one rotation R_2 (the leader's path
    frame) for all vehicles, so at equal s the distance between i and j is |R_2 (ι_i − ι_j)| =
    |ι_i − ι_j|, independent of the path direction.

    Parameters
    ----------
    iotas : dict or sequence
        ``{name: (ι phase 0, ι phase 1, ...)}``, or a sequence of such per-vehicle tuples in
        vehicle order (leader first); each ι is a 3-vector in the path frame, m.
    phase : int
        Path phase (0: S-curve, 1: circle).
    names : sequence of str, optional
        Vehicle names for a sequence ``iotas``; default ``leader, f1, f2, ...``. Ignored for a dict.
    pairs : sequence of (name, name), optional
        The pairs to give (``analysis_pairs``); default every pair.

    Returns
    -------
    dict
        ``{"a-b": |ι_a − ι_b|}`` in m, for every pair a before b in vehicle order (or ``pairs``).
    """
    if isinstance(iotas, Mapping):
        items = [(str(k), v) for k, v in iotas.items()]
    else:
        seq = list(iotas)
        nm = list(names) if names is not None else ["leader"] + [f"f{i}" for i in range(1, len(seq))]
        if len(nm) != len(seq):
            raise ValueError(f"target_distances: {len(seq)} vehicles but {len(nm)} names")
        items = list(zip(nm, seq, strict=True))
    out: dict[str, float] = {}
    by_name = dict(items)
    chosen = (
        itertools.combinations(items, 2)
        if pairs is None
        else [((a, by_name[a]), (b, by_name[b])) for a, b in pairs]
    )
    for (na, ia), (nb, ib) in chosen:
        if not 0 <= phase < min(len(ia), len(ib)):
            raise ValueError(f"target_distances: no formation vector for phase {phase} of {na} or {nb}")
        d = np.asarray(ia[phase], float) - np.asarray(ib[phase], float)
        out[pair_label(na, nb)] = float(np.linalg.norm(d))
    return out


def fit_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares circle through the points (x, y), m: centre (x_c, y_c) and radius.

    Algebraic (Kåsa) fit of x² + y² + D x + E y + F = 0. Collinear points give a huge radius.
    """
    a = np.column_stack([x, y, np.ones_like(x)])
    b = -(np.square(x) + np.square(y))
    (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    xc, yc = -d / 2.0, -e / 2.0
    r2 = xc * xc + yc * yc - f
    return float(xc), float(yc), float(math.sqrt(r2)) if r2 > 0 else math.inf


#: ``[analysis] pairs`` of a scenario: which vehicle pairs the metrics and figures analyse.
PAIR_MODES = ("neighbours", "all")


def analysis_pairs(iotas: Mapping[str, Sequence[Vec3]], mode: str = "neighbours") -> list[tuple[str, str]]:
    """The vehicle pairs (a, b), a before b in vehicle order (leader first), that the formation
    metrics and figures analyse (docs/scenarios.md ``[analysis]``).

    ``"all"``: every pair, N(N − 1)/2. ``"neighbours"`` (the default): the leader with every
    follower, and every follower with its nearest other follower(s) by target distance |ι_a − ι_b|
    (m) in some phase, ties within 1 mm all kept; at most a few pairs per follower, so O(N). For
    three vehicles this is every pair.
    """
    names = list(iotas)
    if mode == "all":
        return list(itertools.combinations(names, 2))
    if mode != "neighbours":
        raise ValueError(f"analysis pairs: must be one of {list(PAIR_MODES)}, got {mode!r}")
    keep = {(names[0], f) for f in names[1:]}
    followers = names[1:]
    for p in range(min(len(v) for v in iotas.values()) if len(followers) > 1 else 0):
        pos = np.array([np.asarray(iotas[f][p], float) for f in followers]).reshape(len(followers), 3)
        d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
        np.fill_diagonal(d, np.inf)
        for i, row in enumerate(d):
            for j in np.flatnonzero(row <= row.min() + 1e-3):
                a, b = sorted((i, int(j)))
                keep.add((followers[a], followers[b]))
    order = {n: k for k, n in enumerate(names)}
    return sorted(keep, key=lambda ab: (order[ab[0]], order[ab[1]]))
