"""A vehicle whose state stops being finite is stopped, not propagated (engine.py, runtime.py).

f2 starts at 1000 m/s: its state overflows within a second. Followers use only the leader's path
parameter, so with ``on_vehicle_loss = "continue"`` the leader and f1 must come out exactly as in
the run where nothing went wrong; f2's trajectory ends with the last window it completed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coordinator.engines.inprocess import run_formation
from coordinator.engines.results import RunFailed
from coordinator.scenario.spec import load
from vehicle import compiled

DIVERGE = "vehicles.2.initial_velocity=[1000.0, 0.0, 0.0, 0.0, 0.0]"


def test_a_diverging_vehicle_stops_and_the_others_go_on(scenarios_dir: Path) -> None:
    base = ["run.duration=2"]
    ref = run_formation(load(scenarios_dir / "case2.toml", base))
    res = run_formation(load(scenarios_dir / "case2.toml", [*base, DIVERGE]))
    (loss,) = res.lost
    assert loss.vehicle == "f2" and loss.index == 2 and "diverged" in loss.reason and "f2" in loss.reason
    assert 0.0 < loss.t_s < 1.0
    for name in ("leader", "f1"):
        for k, arr in ref.vehicles[name].traj.items():
            assert res.vehicles[name].traj[k].tobytes() == arr.tobytes(), (name, k)
    f2 = res.vehicles["f2"].traj
    assert len(f2["t"]) == -(-round(loss.t_s * 1000) // 10) and f2["t"][-1] < loss.t_s
    assert all(np.isfinite(col).all() for col in f2.values())  # nothing non-finite was kept
    assert np.all(res.events["f2"]["step"] < round(loss.t_s * 1000))  # its channel decisions end with it too


def test_with_abort_divergence_fails_the_run(scenarios_dir: Path) -> None:
    sc = load(scenarios_dir / "case2.toml", ["run.duration=2", DIVERGE, "run.on_vehicle_loss='abort'"])
    with pytest.raises(RunFailed, match="f2.*diverged.*'abort'"):
        run_formation(sc)


def test_overflow_in_the_arithmetic_is_divergence_too(scenarios_dir: Path) -> None:
    """An overflow gives inf in the compiled IEEE arithmetic, and the vehicle is stopped at the first
    recorded step after it; interpreted (``SHOAL_JIT=0``), Python raises OverflowError at once."""
    sc = load(scenarios_dir / "case2.toml", ["run.duration=1", DIVERGE.replace("1000.0", "1e10")])
    (loss,) = run_formation(sc).lost
    why = "state not finite" if compiled.JIT else "OverflowError"
    assert loss.vehicle == "f2" and why in loss.reason and loss.t_s < 0.02
