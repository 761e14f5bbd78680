"""The header of a run log: what the run was, stored before its first message (``runlog``)."""

from __future__ import annotations

from typing import Any

from coordinator.scenario.spec import Scenario, to_toml
from vehicle.fields import FORMATION_FIELDS
from vehicle.runtime import STATE_FIELDS


def run_header(sc: Scenario, observer: str, run_id: str, engine: str) -> dict[str, Any]:
    """The run header: run id, the resolved scenario (TOML), the telemetry and state field names,
    the vehicles, the control rate (Hz), the observer, the engine and the versions that ran it."""
    return {
        "run_id": run_id, "scenario_toml": to_toml(sc), "fields": list(FORMATION_FIELDS),
        "state_fields": list(STATE_FIELDS),
        "vehicles": [v.name for v in sc.vehicles], "rate": sc.run.rate, "observer": observer,
        "engine": engine, "versions": dict(sc.provenance),
    }  # fmt: skip
