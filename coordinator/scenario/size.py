"""How large a run is before it starts, and a refusal of one beyond the machine.

``estimate`` counts what a scenario asks for: vehicles, control steps, recorded samples, the bytes of
its run log and of ``view.mcap``, the memory the read-back of the log needs, and a wall time from
the measured step cost (BENCHMARKS.md §3, §6). ``check`` refuses a run whose memory or disk needs
exceed the machine, or that would take longer than ``MAX_HOURS``, with the numbers and what to
change; ``shoal run --allow-large`` runs it anyway. ``sweep_size`` does the same for a whole sweep
(``shoal sweep --allow-large``).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from coordinator.errors import ScenarioError
from coordinator.scenario.spec import Scenario
from vehicle.fields import ROW_FIELDS

BYTES_PER_SAMPLE = 8 * ROW_FIELDS * 1.1  # telemetry rows plus their share of message framing
VIEW_BYTES_PER_SAMPLE = 900  # one JSON line per sample in view.mcap, before compression (~2× smaller)
# peak resident memory of the coordinator reading a run back, per byte of its log, mapped pages
# included: 617 MiB for the 442 MB log of 60 simulated minutes (BENCHMARKS.md §13); the streaming
# reader keeps an index and maps the trajectories (3.0 when the log was read whole)
READ_BACK_FACTOR = 1.5
STEP_S = {"inprocess": 7.5e-6, "distributed": 12.0e-6}  # wall s per vehicle-step, Case 2 (BENCHMARKS.md)
MAX_HOURS = 24.0
MEMORY_SHARE = 0.5  # of the physical memory


@dataclass(frozen=True)
class RunSize:
    """What a run of a scenario asks for (counts; bytes; seconds of wall time)."""

    runs: int
    vehicles: int
    steps: int  # per vehicle and run
    samples: int  # recorded per vehicle and run
    log_bytes: float  # per run
    view_bytes: float  # per run
    memory_bytes: float  # peak, while one run's log is read back
    seconds: float  # every run, one after the other

    def describe(self) -> str:
        runs = f"{self.runs} run(s) of " if self.runs > 1 else ""
        log, view, memory = _bytes(self.log_bytes), _bytes(self.view_bytes), _bytes(self.memory_bytes)
        logs = f"a run log of about {log} (and {view} of view.mcap)" if self.view_bytes else (
            f"run logs of about {log} each" if self.log_bytes else "no run logs kept"
        )  # fmt: skip
        return (f"{runs}{self.vehicles} vehicle(s) × {self.steps:.3g} steps, {self.samples:.3g} recorded "
                f"samples per vehicle, {logs}, about {memory} of memory, and about "
                f"{_duration(self.seconds)}")  # fmt: skip


def _bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    if s < 3 * 86400:
        return f"{s / 3600:.1f} h"
    if s < 3 * 365 * 86400:
        return f"{s / 86400:.0f} days"
    return f"{s / (365 * 86400):.3g} years"


def estimate(sc: Scenario, engine: str, runs: int = 1) -> RunSize:
    """The size of ``runs`` runs of ``sc`` on ``engine`` (module docstring)."""
    n, steps = len(sc.vehicles), sc.run.steps
    samples = -(-steps // (sc.run.rate // sc.run.record_rate))
    log = n * samples * BYTES_PER_SAMPLE
    return RunSize(
        runs, n, steps, samples, log, n * samples * VIEW_BYTES_PER_SAMPLE / 2, log * READ_BACK_FACTOR,
        runs * n * steps * STEP_S.get(engine, STEP_S["distributed"]),
    )  # fmt: skip


def sweep_size(scenarios: Sequence[Scenario], engine: str, jobs: int) -> RunSize:
    """The size of a sweep of ``scenarios`` run ``jobs`` at a time on ``engine``: the largest run's
    counts, its memory times ``jobs``, the logs the distributed engine writes to disk
    (``runs × log_bytes`` is their sum; an in-process run's log is a scratch file in the temporary
    directory, deleted once read back), no view.mcap, and the wall time of every run shared among
    the jobs."""
    sizes = [estimate(sc, engine) for sc in scenarios]
    scratch = engine == "inprocess"
    per_job = max(s.memory_bytes for s in sizes)
    return RunSize(
        len(sizes), max(s.vehicles for s in sizes), max(s.steps for s in sizes),
        max(s.samples for s in sizes), 0.0 if scratch else sum(s.log_bytes for s in sizes) / len(sizes),
        0.0, jobs * per_job, sum(s.seconds for s in sizes) / jobs,
    )  # fmt: skip


def physical_memory() -> float:
    """Bytes of physical memory (``inf`` where the system does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def free_disk(where: Path) -> float:
    """Bytes free on the file system that will hold ``where`` (its nearest existing parent)."""
    p = where.resolve()
    while not p.exists() and p != p.parent:
        p = p.parent
    return float(shutil.disk_usage(p).free)


def check(
    sc: Scenario,
    size: RunSize,
    run_dir: Path,
    memory: float | None = None,
    disk: float | None = None,
    sweep: bool = False,
) -> None:
    """Refuse a run (or a ``sweep``) of ``size`` that this machine cannot hold or finish in
    ``MAX_HOURS``."""
    memory = physical_memory() if memory is None else memory
    disk = free_disk(run_dir) if disk is None else disk
    beyond = []
    if size.memory_bytes > MEMORY_SHARE * memory:
        beyond.append(f"it needs more than half of this machine's {_bytes(memory)} of memory")
    if size.runs * (size.log_bytes + size.view_bytes) > disk:
        beyond.append(f"its logs need more than the {_bytes(disk)} free on disk")
    if size.seconds > MAX_HOURS * 3600:
        beyond.append(f"it would take more than {MAX_HOURS:g} h")
    if beyond:
        raise ScenarioError(
            f"{sc.name}: this {'sweep' if sweep else 'run'} is too large for this machine: "
            f"{size.describe()}; {'; '.join(beyond)}. "
            "Shorten run.duration, lower run.record_rate or the number of vehicles, or pass --allow-large "
            "to run it anyway"
        )
