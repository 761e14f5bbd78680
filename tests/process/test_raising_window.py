"""A vehicle whose window raises, in both engines (docs/design.md §3, §7): it alone is lost, with
the exception as the reason, at the window it raised in; with ``run.on_vehicle_loss = "continue"``
the others fly on to the end exactly as without it, with ``"abort"`` the run fails in one line
naming it. The fault comes from ``raising.py``: patched in here for the in-process engine, a
``--launch`` prefix of the vehicle process for the distributed one.
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import pytest
from raising import raising_window

from coordinator.engines.clock import lockstep_windows
from coordinator.engines.distributed import run_distributed
from coordinator.engines.inprocess import run_formation
from coordinator.engines.options import EngineOptions
from coordinator.engines.results import FormationResult, RunFailed
from coordinator.scenario.spec import Scenario, load
from vehicle.service import VehicleService

ROOT = Path(__file__).resolve().parents[2]
DURATION = 3.0  # s simulated
AT = 20  # the window f2 raises in
REASON = f"raised RuntimeError: injected in window {AT}"
HELPER = Path(__file__).with_name("raising.py")
LAUNCH = f"{shlex.quote(sys.executable)} {shlex.quote(str(HELPER))} 2 {AT} {{index}}"  # f2 raises


def _scenario(policy: str = "continue") -> Scenario:
    return load(
        ROOT / "scenarios" / "case2.toml",
        [f"run.duration={DURATION}", f"run.on_vehicle_loss='{policy}'"],
    )


@pytest.fixture(scope="module")
def reference() -> FormationResult:
    return run_formation(_scenario(), "fosmo")


def _check(got: FormationResult, ref: FormationResult, sc: Scenario) -> None:
    (loss,) = got.lost
    k0 = lockstep_windows(sc)[AT][0]
    assert (loss.vehicle, loss.index, loss.window, loss.t_s, loss.reason) == (
        "f2",
        2,
        AT,
        k0 / sc.run.rate,
        REASON,
    )
    for name in ("leader", "f1"):  # followers use only the leader's s: f2's loss changes nothing
        traj, want = got.vehicles[name].traj, ref.vehicles[name].traj
        assert traj["t"][-1] == DURATION - 1 / sc.run.record_rate
        assert all(traj[k].tobytes() == want[k].tobytes() for k in want), name
    rows = -(-k0 // (sc.run.rate // sc.run.record_rate))  # f2: every window before the one it raised in
    f2, want = got.vehicles["f2"].traj, ref.vehicles["f2"].traj
    assert all(f2[k].tobytes() == want[k][:rows].tobytes() for k in want)


def test_in_process_a_raising_window_loses_that_vehicle_alone(
    reference: FormationResult, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr(VehicleService, "_window", raising_window(2, AT))
    sc = _scenario()
    got = run_formation(sc, "fosmo", log_path=tmp_path / "run.mcap")
    _check(got, reference, sc)
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "lost" and [x["reason"] for x in record["lost"]] == [REASON]


def test_in_process_with_abort_a_raising_window_fails_the_run(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(VehicleService, "_window", raising_window(2, AT))
    with pytest.raises(RunFailed) as err:
        run_formation(_scenario("abort"), "fosmo")
    assert str(err.value) == (
        f"vehicle f2 lost at t = {lockstep_windows(_scenario())[AT][0] / 1000:.3f} s ({REASON}); "
        "run.on_vehicle_loss = 'abort' stops the run"
    )


@pytest.mark.zenoh
@pytest.mark.slow
@pytest.mark.timeout(180)
def test_distributed_a_raising_window_loses_that_vehicle_alone(
    reference: FormationResult, tmp_path: Path
) -> None:
    sc = _scenario()
    got = run_distributed(sc, "fosmo", tmp_path, EngineOptions(launch=LAUNCH, quiet=True))
    _check(got, reference, sc)
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "lost" and [x["reason"] for x in record["lost"]] == [REASON]
    f2 = next(p for p in record["processes"] if p["name"] == "run-f2")
    log = Path(f2["log"]).read_text()
    assert "Traceback" in log and f"shoal vehicle 2: stopped: {REASON}" in log


@pytest.mark.zenoh
@pytest.mark.slow
@pytest.mark.timeout(180)
def test_distributed_with_abort_a_raising_window_fails_the_run(tmp_path: Path) -> None:
    with pytest.raises(
        RunFailed, match=r"^vehicle f2 lost at t = [\d.]+ s \(raised RuntimeError: .*'abort' stops the run$"
    ):
        run_distributed(_scenario("abort"), "fosmo", tmp_path, EngineOptions(launch=LAUNCH, quiet=True))
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "failed"
