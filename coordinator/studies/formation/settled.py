"""Formation statistics over an analysis window: the trajectory metrics of a sweep point (docs/outputs.md §4).

Over the samples at ``since_s`` ≤ t < ``until_s`` (the sweep's [settle_s, until_s), edges snapped
by ``T_EPS``): the coordination error s̃ per
follower (rad), the distance error |p_a − p_b| − |ι_a − ι_b| per analysed pair against the phase's
target (m, ``geometry.analysis_pairs``), the path error max(|x_e|, |y_e|, |z_e|) of every vehicle
(m), the followers' age of information (s) and their true coordination and slot errors
(``coordination``: e_c in path-parameter units, ρ_0·e_c and the slot errors in m). Pooled
statistics pool every sample of every follower, pair or vehicle. An empty window gives NaN. Pure
functions on the trajectories.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from coordinator.studies.formation.coordination import (
    CoordinationSamples,
    CoordinationStats,
    coordination_samples,
)
from coordinator.studies.formation.geometry import (
    Traj,
    Vec3,
    pair_label,
    path_error,
    phase_at,
    target_distances,
)
from coordinator.studies.statistics import MaxRms, in_window
from vehicle.formation import PathPlan


def max_rms(x: np.ndarray) -> MaxRms:
    """max |x| and RMS of x, NaN for an empty array."""
    return MaxRms.of(x) if x.size else MaxRms(math.nan, math.nan)


@dataclass(frozen=True)
class SettledMetrics:
    """The statistics of the module docstring: per follower ``s_tilde`` (rad), per pair label
    ``distance_error`` (m), and the pooled ``s_tilde_all``, ``distance_error_all`` and
    ``path_error_all``; ``aoi`` the followers' age-of-information samples, follower after follower, s;
    ``coordination`` per follower and ``coordination_all`` pooled, the true coordination and slot
    errors (``coordination.CoordinationStats``)."""

    s_tilde: Mapping[str, MaxRms]
    s_tilde_all: MaxRms
    distance_error: Mapping[str, MaxRms]
    distance_error_all: MaxRms
    path_error_all: MaxRms
    aoi: np.ndarray
    coordination: Mapping[str, CoordinationStats]
    coordination_all: CoordinationStats


def distance_errors(
    trajs: Mapping[str, Traj],
    iotas: Mapping[str, Sequence[Vec3]],
    pairs: Sequence[tuple[str, str]],
    switch_time: float | None,
    keep: np.ndarray,
) -> dict[str, np.ndarray]:
    """Per pair label, distance − target at the samples ``keep``, m (the target of each sample's phase)."""
    t = np.asarray(trajs[next(iter(trajs))]["t"], dtype=float)[keep]
    n_phases = 1 if switch_time is None else 2
    targets = [target_distances(iotas, p, pairs=pairs) for p in range(n_phases)]
    phase = phase_at(t, switch_time)
    pos = {
        n: np.stack([np.asarray(trajs[n][k], float)[keep] for k in ("x", "y", "z")])
        for n in dict.fromkeys(n for ab in pairs for n in ab)
    }
    out = {}
    for a, b in pairs:
        p = pair_label(a, b)
        tgt = np.array([tg[p] for tg in targets])[phase]
        out[p] = np.linalg.norm(pos[a] - pos[b], axis=0) - tgt
    return out


def settled_metrics(
    trajs: Mapping[str, Traj],
    iotas: Mapping[str, Sequence[Vec3]],
    pairs: Sequence[tuple[str, str]],
    plan: PathPlan,
    rate: int,
    since_s: float,
    until_s: float = math.inf,
) -> SettledMetrics:
    """``SettledMetrics`` over ``since_s`` ≤ t < ``until_s``, s; ``trajs`` leader first, all sampled
    at the same times; ``plan`` the nominal paths (its switch time, s, phases the targets), ``rate``
    control steps per s."""
    switch_time = plan.switch_time
    names = list(trajs)
    t = np.asarray(trajs[names[0]]["t"], dtype=float)
    keep = in_window(t, since_s, until_s)
    st = {f: np.asarray(trajs[f]["s_tilde"], dtype=float)[keep] for f in names[1:]}
    dist = distance_errors(trajs, iotas, pairs, switch_time, keep)
    path = [path_error(trajs[n])[keep] for n in names]
    aoi = [np.asarray(trajs[f]["aoi"], dtype=float)[keep] for f in names[1:]]
    coord = coordination_samples(trajs, iotas, plan, rate, keep)
    return SettledMetrics(
        s_tilde={f: max_rms(x) for f, x in st.items()},
        s_tilde_all=max_rms(np.concatenate(list(st.values()))),
        distance_error={p: max_rms(e) for p, e in dist.items()},
        distance_error_all=max_rms(np.concatenate(list(dist.values()))),
        path_error_all=max_rms(np.concatenate(path)),
        aoi=np.concatenate(aoi),
        coordination={f: CoordinationStats.of(e) for f, e in coord.items()},
        coordination_all=CoordinationStats.of(CoordinationSamples.pooled(list(coord.values()))),
    )
