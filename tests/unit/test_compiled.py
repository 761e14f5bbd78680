"""The compiled kernels and the same source interpreted (SHOAL_JIT=0) give bit-identical runs.

A short Case 1 with each observer (its disturbance phases moved into the run) and a short Case 2
(its path switch moved into the run, so the tangent circle and the offset paths are exercised)
run once here, compiled, and once in a child interpreter with ``SHOAL_JIT=0``; every recorded
array and the |τ| maxima must agree byte for byte.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vehicle import compiled

CASE1 = ["run.duration=1.0", "disturbance.1.start=0.3", "disturbance.2.start=0.6", "run.record_rate=1000"]
CASE2 = ["run.duration=1.0", "switch.time=0.5", "run.record_rate=1000"]

_RUN = """
import json
import sys
import numpy as np
from coordinator.engines.inprocess import run_formation, run_single
from coordinator.scenario.spec import load

out, scenarios, case1, case2 = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), json.loads(sys.argv[4])
arrays = {}
sc = load(f"{scenarios}/case1.toml", case1)
for obs in ("fosmo", "smo", "ndo"):
    r = run_single(sc, obs)
    arrays.update({f"case1/{obs}/{k}": v for k, v in r.traj.items()})
    arrays[f"case1/{obs}/tau_abs_max"] = np.array(list(r.tau_abs_max.values()))
res = run_formation(load(f"{scenarios}/case2.toml", case2), "fosmo")
for name, r in res.vehicles.items():
    arrays.update({f"case2/{name}/{k}": v for k, v in r.traj.items()})
    arrays[f"case2/{name}/tau_abs_max"] = np.array(list(r.tau_abs_max.values()))
np.savez(out, **arrays)
"""


def _run(tmp_path: Path, scenarios_dir: Path, jit: str) -> dict[str, np.ndarray]:
    out = tmp_path / f"jit{jit}.npz"
    env = {**os.environ, "SHOAL_JIT": jit}
    subprocess.run(
        [sys.executable, "-c", _RUN, str(out), str(scenarios_dir), json.dumps(CASE1), json.dumps(CASE2)],
        env=env,
        check=True,
        timeout=240,
    )
    with np.load(out) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.slow
def test_compiled_and_interpreted_runs_are_bit_identical(tmp_path: Path, scenarios_dir: Path) -> None:
    assert compiled.JIT, "the suite runs the compiled kernels (SHOAL_JIT unset)"
    fast = _run(tmp_path, scenarios_dir, "1")
    slow = _run(tmp_path, scenarios_dir, "0")
    assert fast.keys() == slow.keys() and len(fast) == 3 * 37 + 3 * 40
    for key, a in fast.items():
        assert a.tobytes() == slow[key].tobytes(), key
    f1 = fast["case2/f1/s_tilde"]
    assert np.count_nonzero(f1) > 0.9 * f1.size  # the coordination law acted: not a trivial run
    assert fast["case1/fosmo/Gh_u"].tobytes() != fast["case1/smo/Gh_u"].tobytes()


def test_kernels_run_interpreted_when_asked() -> None:
    """With SHOAL_JIT=0 the decorator returns the Python function itself (for debugging, coverage)."""
    code = "from vehicle import compiled, model; print(compiled.JIT, type(model.lumped).__name__)"
    env = {**os.environ, "SHOAL_JIT": "0"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["False", "function"], out.stderr
