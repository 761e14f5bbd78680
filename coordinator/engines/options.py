"""How to run a scenario: the engine options and their defaults (docs/design.md §7).

``EngineOptions`` is what ``coordinator.engines.dispatch.run_engine`` runs a scenario with, so
every engine option reaches every kind of run. This module imports only the standard library and
nothing of the engines (the command line reads its defaults before anything heavy loads, and every
engine may import it).
"""

from __future__ import annotations

import math
import shlex
import string
from dataclasses import dataclass

CHECKPOINT_EVERY_S = 10.0  # simulated seconds between two checkpoints of every vehicle (shoal run --resume)
HANG_TIMEOUT_S = 60.0  # no ack this long after a grant: the vehicle is hung (a window takes ~0.01–1 s)
ENGINES = ("distributed", "inprocess")
CLOCKS = ("lockstep", "realtime")
LAUNCH_FIELDS = ("role", "index", "name")  # the placeholders of --launch


@dataclass(frozen=True, slots=True)
class EngineOptions:
    """``engine``: distributed (one OS process per vehicle over Zenoh) or inprocess; for distributed
    runs an external router (``connect``) and the clock: ``lockstep`` (deterministic) or
    ``realtime`` at ``speed``× (grants paced to the wall clock); for both, how long a vehicle may
    take to ack a window before it counts as hung (``hang_timeout``, s), whether to serve the run
    live to Foxglove (``live``: a port of 127.0.0.1, 0 for any free one), and how often every vehicle
    checkpoints its state (``checkpoint_every``, simulated s; 0: never), which is what
    ``shoal run --resume`` continues an interrupted run from. ``launch``: a command prefix for every
    child of a distributed run (``launch_prefix``), e.g. ``ip netns exec shoal-{name}``."""

    engine: str = "distributed"
    connect: str | None = None
    clock: str = "lockstep"
    speed: float = 1.0
    hang_timeout: float = HANG_TIMEOUT_S
    live: int | None = None  # serve the run to Foxglove on this port of 127.0.0.1 (0: any free one)
    quiet: bool = False  # no status lines from the engine (warnings and errors still)
    checkpoint_every: float = CHECKPOINT_EVERY_S
    launch: str | None = None  # a command prefix for every child process (launch_prefix)

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be 'distributed' or 'inprocess', got {self.engine!r}")
        if self.clock not in CLOCKS:
            raise ValueError(f"clock must be 'lockstep' or 'realtime', got {self.clock!r}")
        if not (self.speed > 0 and math.isfinite(self.speed)):
            raise ValueError(f"speed must be a finite number > 0, got {self.speed}")
        if not (self.hang_timeout > 0 and math.isfinite(self.hang_timeout)):
            raise ValueError(
                f"--hang-timeout must be a finite number of seconds > 0, got {self.hang_timeout}"
            )
        if not (self.checkpoint_every >= 0 and math.isfinite(self.checkpoint_every)):
            raise ValueError(
                "--checkpoint-every must be a finite number of simulated seconds >= 0, "
                f"got {self.checkpoint_every}"
            )
        if self.live is not None and not 0 <= self.live <= 65535:
            raise ValueError(f"--live: a TCP port from 0 (any free one) to 65535, got {self.live}")
        if self.engine == "inprocess" and (self.connect or self.clock != "lockstep"):
            raise ValueError("--connect and --clock realtime need the distributed engine")
        if self.launch is not None:
            if self.engine == "inprocess":
                raise ValueError("--launch needs the distributed engine")
            launch_prefix(self.launch, "auv", "0", "x")  # a bad template fails here, before the run


def launch_prefix(template: str, role: str, index: str, name: str) -> list[str]:
    """The words ``--launch`` puts before one child's command: ``template`` split like a shell
    would (``shlex``, nothing is run through a shell), ``{role}`` (``recorder`` or ``auv``),
    ``{index}`` (the vehicle's index; the recorder: ``recorder``) and ``{name}`` (the vehicle's
    name; the recorder: ``recorder``) replaced in each word, ``{{``/``}}`` for a brace. A
    ``ValueError`` of one line for an empty prefix, bad quoting, or any other placeholder."""
    try:
        words = shlex.split(template)
        fields = [(f, spec, conv) for w in words for _, f, spec, conv in string.Formatter().parse(w)]
    except ValueError as exc:  # unbalanced quotes or braces
        raise ValueError(f"--launch {template!r}: {exc}") from None
    if not words:
        raise ValueError("--launch: an empty command prefix")
    for f, spec, conv in fields:
        if f is not None and (f not in LAUNCH_FIELDS or spec or conv):
            bad = "{" + f + ("!" + conv if conv else "") + (":" + spec if spec else "") + "}"
            raise ValueError(
                f"--launch {template!r}: {bad} is not a placeholder "
                "(use {role}, {index} or {name}; {{ and }} for a brace)"
            )
    values = {"role": role, "index": index, "name": name}
    return [w.format_map(values) for w in words]
