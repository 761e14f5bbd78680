"""What a run log holds that a run directory keeps nowhere else: the channel events."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coordinator.engines.results import Loss
from coordinator.runs.recorded import logged_run, run_record


def channel_events(log_path: Path) -> dict[str, np.ndarray]:
    """``{vehicle: its channel events}`` (structured arrays of ``channel.events.EVENT_DTYPE``) of
    the run logged in ``log_path``, as ``coordinator.engines.readback`` reads them: a vehicle
    lost mid-run up to the window it did not complete (its run record's ``lost``)."""
    run = logged_run(log_path, "read its channel events")
    record = run_record(log_path) or {}
    lost = {x.index: x.window for x in (Loss(**d) for d in record.get("lost", []))}
    return {v.name: run.log.events_array(i, lost.get(i)) for i, v in enumerate(run.scenario.vehicles)}
