"""``shoal info RUN_DIR``: what a run directory holds, per run log, the way ``ros2 bag info`` does.

For each run log: its size and whether it was finished, the run id, engine, observer and status,
the vehicles, the simulated span, the rate and the number of windows, the wall-clock span, the
vehicles lost (who, when, why), what the recorder and the coordinator refused, the errors the
read-back finds (telemetry missing from the log, messages published but not recorded), and the
messages per key.
"""

from __future__ import annotations

import time
from pathlib import Path

from coordinator.errors import ScenarioError
from coordinator.recording.run_record import COMPLETED
from coordinator.recording.runlog import RunLog, read_log, run_logs
from coordinator.runs.recorded import run_directory, run_record


def _when(t: object) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(float(t))) if isinstance(t, int | float) else "?"


def _refused(counts: dict[str, int]) -> str:
    return ", ".join(f"{n} {reason}" for reason, n in counts.items()) or "none"


def log_info(path: Path) -> list[str]:
    """The lines ``shoal info`` prints for the run log at ``path``."""
    try:
        log = read_log(path)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    record = run_record(path) or {}
    h = log.header
    vehicles = [str(v) for v in h.get("vehicles", [])]
    size = path.stat().st_size
    state = "complete" if log.complete else "cut short: a crash or a kill"
    engine, observer = h.get("engine", "distributed"), h.get("observer", "?")
    lines = [
        f"{path.name}  ({size / 2**20:.2f} MiB, {state})",
        f"  run id      {log.run_id}   engine {engine}   observer {observer}"
        f"   status {record.get('status', 'unknown (no run.json)')}",
        f"  vehicles    {', '.join(vehicles)}",
    ]
    lines += _span(log, vehicles)
    lines.append(f"  wall clock  {_when(record.get('start'))} – {_when(record.get('end'))}")
    lost = "; ".join(
        f"{x['vehicle']} at t = {x['t_s']:.3f} s ({x['reason']})" for x in record.get("lost") or []
    )
    lines.append(f"  lost        {lost or 'none'}")
    lines.append(f"  refused     recorder: {_refused(log.rejected_counts())}; "
                 f"coordinator: {_refused(record.get('rejected') or {})}")  # fmt: skip
    lines.append(f"  errors      {'; '.join(_errors(path, record)) or 'none'}")
    total = sum(log.counts.values())
    lines.append(f"  messages    {total} on {len(log.counts)} keys")
    width = max((len(k) for k in log.counts), default=0) - len(log.run_id) - 7
    root = f"shoal/{log.run_id}/"
    for key in sorted(log.counts):
        lines.append(f"    {key.removeprefix(root):<{width}}  {log.counts[key]:>8}")
    return lines


def _span(log: RunLog, vehicles: list[str]) -> list[str]:
    """The simulated span of the telemetry and the windows per vehicle."""
    rate = log.header.get("rate")
    windows = [len(log.windows(i)) for i in range(len(vehicles))]
    ends = []
    for i in range(len(vehicles)):
        tel = log.telemetry(i)
        if len(tel["t"]):
            ends.append(float(tel["t"][-1]))
    until = f"{max(ends):.3f} s (last sample)" if ends else "no telemetry"
    return [f"  simulated   0 – {until} at {rate} steps/s; windows recorded per vehicle {windows}"]


def _errors(path: Path, record: dict[str, object]) -> list[str]:
    """What the read-back of a completed run finds wrong (nothing to check for one that failed)."""
    if record.get("status") not in COMPLETED:
        return []
    from coordinator.runs.analyze import recorded_result

    try:
        return list(recorded_result(path)[2].errors)
    except ScenarioError as exc:
        return [str(exc)]


def info(run_dir: Path) -> list[str]:
    """The lines of ``shoal info RUN_DIR``: every run log of the directory."""
    logs = run_logs(run_directory(run_dir))
    if not logs:
        raise ScenarioError(f"{run_dir}: no run log (*.mcap) here")
    lines = [f"{run_dir}: {len(logs)} run log(s)"]
    for p in logs:
        lines += ["", *log_info(p)]
    return lines
