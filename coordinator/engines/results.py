"""What a run returns, whichever engine ran it: per-vehicle results, losses and the failure error.

``RunResult.traj`` is the vehicle's ``vehicle.trajectory.Trajectory``: ``vehicle.fields.FIELDS``
(``FORMATION_FIELDS`` in formation runs) with their units, sampled every ``rate // record_rate``
steps with the values at t_k before the step; ``tau_abs_max`` holds the exact per-step maxima of
|τ| (N, N·m, N·m) and ``FormationResult.events`` the channel decisions (``channel.events``); the
run record of docs/outputs.md §1.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vehicle.trajectory import Trajectory

Progress = Callable[[float, float], None]  # (simulated seconds done, total)


class RunFailed(RuntimeError):
    """The run could not complete; the message says which process or vehicle and why."""


class WriteFailed(RunFailed):
    """A file of the run could not be written (a full disk, any ``OSError``): the message, one
    line, names the file, the error, the simulated time reached and what of the log is kept."""


@dataclass(frozen=True)
class Loss:
    """A vehicle that stopped before the end of a run (``run.on_vehicle_loss = "continue"``).

    Its trajectory ends at ``t_s``: the start of the window ``window`` it did not complete.
    """

    vehicle: str
    index: int
    window: int
    t_s: float  # s, simulated
    reason: str
    detected_at: float | None = None  # Unix time (s) the coordinator noticed (distributed engine)

    def as_dict(self) -> dict[str, object]:
        return {"vehicle": self.vehicle, "index": self.index, "window": self.window, "t_s": self.t_s,
                "reason": self.reason, "detected_at": self.detected_at}  # fmt: skip


@dataclass(frozen=True)
class RunResult:
    vehicle: str
    observer: str
    traj: Trajectory
    tau_abs_max: dict[str, float]
    wall_s: float


@dataclass(frozen=True)
class FormationResult:
    observer: str
    vehicles: dict[str, RunResult]
    channel: dict[str, dict[str, int]]  # per receiver: delivered, superseded, invalid counts
    wall_s: float
    events: dict[str, np.ndarray]  # per receiver: its channel decisions (channel.events.EVENT_DTYPE)
    errors: tuple[str, ...] = ()  # problems found after the run (e.g. messages missing from the log)
    lost: tuple[Loss, ...] = ()  # vehicles that stopped early, in the order they stopped
    rejected: dict[str, dict[str, int]] = field(default_factory=dict)  # per process: dropped, by reason
    sent: dict[str, int] = field(default_factory=dict)  # per vehicle: coordination messages it sent
