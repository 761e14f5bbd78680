"""What a run directory of ``shoal run`` recorded, read the one way that ``shoal analyze``,
``shoal run --resume`` and ``shoal info`` share: the directory itself, a run's record
(``run.json`` or ``<log>.run.json``) and the scenario and observer in its log's header.

Light on purpose (no engine, no numerics): ``shoal info`` imports it to list a directory.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coordinator.errors import ScenarioError
from coordinator.recording.run_record import read_record, record_path
from coordinator.recording.runlog import RunLog, read_log
from coordinator.scenario.spec import Scenario, from_dict


def run_directory(path: Path) -> Path:
    """``path`` if it is a directory, else a ``ScenarioError`` that says there is none."""
    if not path.is_dir():
        raise ScenarioError(f"{path}: no such run directory")
    return path


def run_record(log_path: Path) -> dict[str, Any] | None:
    """The record of the run logged in ``log_path``, or None if it has none; ``ValueError`` if the
    record is not a JSON object."""
    path = record_path(log_path)
    return read_record(path) if path.is_file() else None


@dataclass(frozen=True)
class LoggedRun:
    """A run log read back with the scenario and the observer its header names."""

    log: RunLog
    scenario: Scenario
    observer: str


def logged_run(path: Path, purpose: str) -> LoggedRun:
    """The run log at ``path``, its scenario and observer; a ``ScenarioError`` ``"<path>: cannot
    <purpose>: <why>"`` if the file is no run log or its header lacks them."""
    try:
        log = read_log(path)
        sc = from_dict(tomllib.loads(log.header["scenario_toml"]), f"{path.name}: scenario_toml")
        return LoggedRun(log, sc, str(log.header["observer"]))
    except (ValueError, KeyError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot {purpose}: {exc}") from None
