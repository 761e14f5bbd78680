"""The vehicle kernels made ready before a run: compiled once into the disk cache, else loaded
from it (docs/numerics.md §1, docs/design.md §3).

A distributed run prepares them in the coordinator before it starts any vehicle process, so that
N vehicles never compile at once; ``shoal compile`` does it ahead of any run.
"""

from __future__ import annotations

import sys

from vehicle import compiled
from vehicle.runtime import warm_up


def prepare_kernels() -> float:
    """Compile the vehicle kernels if this version of them is not in the disk cache yet (saying so
    on stderr, since it takes a while once), else load them; returns the seconds it took."""
    if compiled.JIT and not compiled.cache_is_warm():
        print(f"shoal: compiling the vehicle kernels into {compiled.cache_dir()} (once per version, "
              "about 30 s on two cores)", file=sys.stderr, flush=True)  # fmt: skip
    return warm_up()
