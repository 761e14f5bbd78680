"""The result of a run, read back from its run log: the same for every engine.

Each vehicle's trajectory is the concatenation of its telemetry blocks, window by window, up to
the first window missing from the log; a lost vehicle's ends with the last window it completed.
For a log on disk the trajectories live in a file beside it, mapped and already unlinked
(``file_backed``): their pages are the page cache's, which the kernel writes back and reclaims
under memory pressure, so the coordinator's anonymous memory does not grow with the run.
The channel counts come from the last acks, the channel decisions from the events blocks, and
what each process refused (``channel.auth``) from the coordinator, the recorder and the last
telemetry block of each vehicle.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from channel import keys, wire
from coordinator.engines.clock import lockstep_windows
from coordinator.engines.lockstep import LockstepOutcome
from coordinator.engines.results import FormationResult, RunResult
from coordinator.recording.runlog import RunLog
from coordinator.scenario.spec import Scenario
from vehicle.fields import FORMATION_FIELDS, TAU_NAMES
from vehicle.trajectory import Trajectory


def file_backed(directory: Path) -> Callable[[tuple[int, int]], np.ndarray]:
    """An allocator of float64 arrays (zeros) mapped from an unlinked temporary file in ``directory``."""

    def empty(shape: tuple[int, int]) -> np.ndarray:
        if not shape[0] * shape[1]:
            return np.zeros(shape)  # nothing to map
        with tempfile.TemporaryFile(dir=directory) as f:
            f.truncate(shape[0] * shape[1] * 8)
            return np.memmap(f, dtype=np.float64, mode="r+", shape=shape)  # the mapping outlives f

    return empty


def read_back(
    sc: Scenario,
    observer: str,
    log: RunLog,
    outcome: LockstepOutcome,
    rejected_by_coordinator: dict[str, int],
) -> FormationResult:
    """The ``FormationResult`` of the run of ``sc`` recorded in ``log``, as ``outcome`` ended it."""
    lost = {x.index: x for x in outcome.lost}
    vehicles: dict[str, RunResult] = {}
    problems: list[str] = []
    rate, every = sc.run.rate, sc.run.rate // sc.run.record_rate
    n_windows = len(lockstep_windows(sc))
    for i, v in enumerate(sc.vehicles):
        until = lost[i].window if i in lost else n_windows  # a lost vehicle: the windows it completed
        have = log.windows(i).tolist()
        whole = next((w for w, got in enumerate(have) if w != got), len(have))  # up to the first gap
        if whole < until:
            problems.append(f"vehicle {v.name}: the log lacks its telemetry from window {whole} on, "
                            f"which it acked; its trajectory ends there")  # fmt: skip
            until = whole
        tel = log.telemetry(i, until, file_backed(log.path.parent) if log.path.is_file() else np.empty)
        traj = Trajectory({k: tel[k] for k in FORMATION_FIELDS})
        if i in lost:
            traj = traj.head(-(-round(lost[i].t_s * rate) // every))
        tmax = {name: float(x) for name, x in zip(TAU_NAMES, tel["tau_abs_max"], strict=True)}
        vehicles[v.name] = RunResult(v.name, observer, traj, tmax, outcome.wall_s)
        recorded = log.counts.get(keys.path_param(log.run_id, i), 0)
        sent = outcome.acks[i].sent if i in outcome.acks else 0
        if recorded != sent and not (i in lost and recorded > sent):  # a lost one may have sent more
            problems.append(
                f"vehicle {v.name}: published {sent} coordination messages, the log holds {recorded}"
            )
    none = wire.Ack(0, 0, 0)
    channel = {
        v.name: {"delivered": a.delivered, "superseded": a.superseded, "invalid": a.invalid}
        for i, v in enumerate(sc.vehicles)
        for a in [outcome.acks.get(i, none)]
    }
    events = {
        v.name: log.events_array(i, lost[i].window if i in lost else None) for i, v in enumerate(sc.vehicles)
    }
    rejected = {"coordinator": rejected_by_coordinator, "recorder": log.rejected_counts()}
    rejected.update({v.name: log.rejections(i) for i, v in enumerate(sc.vehicles)})
    sent_by = {v.name: outcome.acks[i].sent if i in outcome.acks else 0 for i, v in enumerate(sc.vehicles)}
    return FormationResult(observer, vehicles, channel, outcome.wall_s, events, tuple(problems),
                           outcome.lost, rejected, sent_by)  # fmt: skip
