"""A vehicle whose window raises: the fault that tests/process/test_raising_window.py injects.

``raising_window(index, w)`` is a ``VehicleService._window`` that raises ``RuntimeError`` in
vehicle ``index``'s window ``w`` (a test patches it in for the in-process engine). As a script it
is a ``--launch`` prefix for the distributed engine, so the product needs no hook for it::

    python raising.py INDEX W {index} COMMAND...

runs COMMAND in this process: the patched vehicle if COMMAND is vehicle INDEX's (``-m vehicle``),
else as it is (``exec``).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

from channel import wire
from vehicle.service import VehicleService


def raising_window(index: int, w: int) -> Callable[[VehicleService, wire.Grant], None]:
    """``VehicleService._window``, except that vehicle ``index`` raises in window ``w``."""
    original = VehicleService._window

    def window(self: VehicleService, g: wire.Grant) -> None:
        if self.index == index and g.w == w:
            raise RuntimeError(f"injected in window {w}")
        original(self, g)

    return window


if __name__ == "__main__":
    index, w, me, *cmd = sys.argv[1:]
    if me != index or cmd[1:3] != ["-m", "vehicle"]:
        os.execv(cmd[0], cmd)
    from vehicle import process

    VehicleService._window = raising_window(int(index), int(w))  # type: ignore[method-assign]
    sys.exit(process.main(cmd[3:]))
