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


_CACHED = """
import json, os, sys
import numba.core.config
from vehicle import compiled, model

at_import = {"cache dir made": os.path.exists(sys.argv[1]), "numba CACHE_DIR": numba.core.config.CACHE_DIR}
model.sgn(2.0)
stats = model.sgn.stats
print(json.dumps({**at_import, "path": stats.cache_path, "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values()), "warm": compiled.cache_is_warm()}))
"""


def test_kernels_are_cached_in_shoals_directory_opened_at_first_compile(tmp_path: Path) -> None:
    """Importing sets no numba configuration and makes no directory; the first call compiles into
    ``$SHOAL_CACHE_DIR/kernels-<hash>``, and a second process loads the kernel from there."""
    root = tmp_path / "kernels"
    env = {**os.environ, "SHOAL_CACHE_DIR": str(root)}
    for name in ("SHOAL_JIT", "NUMBA_CACHE_DIR"):
        env.pop(name, None)
    runs = [
        json.loads(
            subprocess.run(
                [sys.executable, "-c", _CACHED, str(root)],
                env=env, capture_output=True, text=True, check=True, timeout=120,
            ).stdout
        )
        for _ in range(2)
    ]  # fmt: skip
    first, second = runs
    assert first["cache dir made"] is False and first["numba CACHE_DIR"] == ""
    path = Path(first["path"])
    assert path.parent.parent == root and path.parent.name.startswith("kernels-")
    assert (first["misses"], first["hits"], first["warm"]) == (1, 0, True)
    assert (second["misses"], second["hits"], second["path"]) == (0, 1, first["path"])
