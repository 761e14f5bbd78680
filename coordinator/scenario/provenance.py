"""What produced a run: versions and machine, stored with its scenario (docs/numerics.md §3)."""

from __future__ import annotations

import platform
import time
from dataclasses import replace
from importlib import metadata

from coordinator.scenario.spec import Scenario

DRAWN = ("replication", "vary")  # what a drawn scenario's provenance says (spec.from_dict)


def version(pkg: str) -> str:
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return "unknown"


def with_provenance(sc: Scenario) -> Scenario:
    """``sc`` with the versions and machine that produced its run (docs/numerics.md §3); the
    replication and ``[vary]`` a drawn scenario records (``coordinator.scenario.vary``) are kept."""
    import numpy as np

    from vehicle import compiled

    prov = (
        ("shoal", version("shoal")),
        ("python", platform.python_version()),
        ("numpy", np.__version__),
        ("numba", version("numba")),
        ("zenoh", version("eclipse-zenoh")),
        ("kernels", "compiled" if compiled.JIT else "interpreted"),
        ("machine", platform.machine()),
        ("created", time.strftime("%Y-%m-%dT%H:%M:%S%z")),
    )
    drawn = tuple((k, v) for k, v in sc.provenance if k in DRAWN)
    return replace(sc, provenance=prov + drawn)
