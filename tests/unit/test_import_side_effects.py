"""Importing a module of shoal changes no process-wide state.

A library module that chose matplotlib's backend, added a warnings filter, installed a signal
handler, wrote to ``os.environ`` or set numba's configuration when imported would change the
program that imports it (a notebook, a test runner, another tool). Such settings belong in the
functions that a command's ``main`` calls. The check runs in two fresh interpreters. The first
imports every module of ``vehicle``, ``channel`` and ``coordinator`` and lists the other modules
that this loaded. The second imports those first (what numpy, scipy, numba, Zenoh or matplotlib do
when imported is theirs: scipy.special adds a warnings filter, for one), takes a snapshot of the
process-wide settings, imports every module of shoal and compares. A module that cannot be
imported fails the check with its error. The check is itself checked on a package made to break
these rules.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("vehicle", "channel", "coordinator", "shoal")

_PROBE = r"""
import faulthandler, hashlib, importlib, json, logging, os, pkgutil, signal, sys, threading, warnings

mode, tops = sys.argv[1], sys.argv[2:]
ours = lambda name: name.split(".", 1)[0] in tops
loaded_at_start = set(sys.modules)
if mode == "check":
    for name in json.loads(sys.stdin.read()):
        importlib.import_module(name)
import matplotlib, numpy, numba.core.config


def snapshot():
    root = logging.getLogger()
    return {
        # the raw rcParams: reading rcParams["backend"] would resolve (and so set) the backend
        "matplotlib rcParams": {k: repr(v) for k, v in dict.items(matplotlib.rcParams)},
        "matplotlib.pyplot imported": "matplotlib.pyplot" in sys.modules,
        "warnings.filters": [repr(f) for f in warnings.filters],
        "signal handlers": {
            signal.Signals(s).name: repr(signal.getsignal(s))
            for s in sorted(signal.valid_signals())
            if s in set(signal.Signals) and signal.getsignal(s) is not None
        },
        # digests, so that a report names the variables changed and shows none of the values
        "os.environ": {k: hashlib.sha256(v.encode()).hexdigest()[:12] for k, v in os.environ.items()},
        "numpy error handling": numpy.geterr(),
        "numba config": {k: repr(v) for k, v in vars(numba.core.config).items() if k.isupper()},
        "root logger": [root.level, [repr(h) for h in root.handlers]],
        "sys.excepthook": repr(sys.excepthook),
        "threading.excepthook": repr(threading.excepthook),
        "sys.path": list(sys.path),
        "recursion limit": sys.getrecursionlimit(),
        "faulthandler": faulthandler.is_enabled(),
    }


before = snapshot()
imported = []
for top in tops:
    pkg = importlib.import_module(top)
    imported.append(top)

    def failed(name):
        raise ImportError(f"cannot import {name}")

    for info in pkgutil.walk_packages(pkg.__path__, top + ".", onerror=failed):
        if info.name.rsplit(".", 1)[-1] == "__main__":  # runs a command when imported, by design
            continue
        importlib.import_module(info.name)
        imported.append(info.name)
after = snapshot()
changed = {k: {"before": before[k], "after": after[k]} for k in before if before[k] != after[k]}
others = [m for m in list(sys.modules) if m not in loaded_at_start and not ours(m)]
print(json.dumps({"imported": imported, "changed": changed, "others": others}, default=repr))
"""


def _probe(mode: str, preload: list[str], packages: tuple[str, ...] = PACKAGES, cwd: Path = ROOT) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}  # else "Agg" is set beforehand
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, mode, *packages],
        input=json.dumps(preload),
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=240,
    )
    assert out.returncode == 0, out.stderr
    result: dict = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def _lines(value: object, was: object) -> str:
    if isinstance(value, dict) and isinstance(was, dict):
        keys = sorted(k for k in value.keys() | was.keys() if value.get(k) != was.get(k))
        return "; ".join(f"{k}: {was.get(k, '(unset)')!r} -> {value.get(k, '(unset)')!r}" for k in keys)
    if isinstance(value, list) and isinstance(was, list):
        return f"added {[v for v in value if v not in was]}, removed {[v for v in was if v not in value]}"
    return f"{was!r} -> {value!r}"


def test_importing_every_module_changes_no_global_state() -> None:
    deps = _probe("list", [])["others"]
    assert "zenoh" in deps and "scipy" in deps
    result = _probe("check", deps)
    imported = set(result["imported"])
    on_disk = {
        ".".join(f.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        for pkg in PACKAGES
        for f in (ROOT / pkg).rglob("*.py")
        if f.name != "__main__.py"
    }
    assert on_disk <= imported, f"modules not imported by the check: {sorted(on_disk - imported)}"
    changed = result["changed"]
    if changed:
        pytest.fail(
            "importing shoal's modules changed process-wide state:\n"
            + "\n".join(
                f"  {what}: {_lines(diff['after'], diff['before'])}" for what, diff in changed.items()
            )
        )


def test_the_check_sees_numba_config_and_environment_set_at_import(tmp_path: Path) -> None:
    pkg = tmp_path / "rulebreaker"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "settings.py").write_text(
        "import os\nimport numba.core.config\n"
        "numba.core.config.CACHE_DIR = '/nowhere'\nos.environ['RULEBREAKER'] = '1'\n"
    )
    changed = _probe("check", [], ("rulebreaker",), tmp_path)["changed"]
    assert changed.keys() == {"numba config", "os.environ"}, changed
    assert "RULEBREAKER" in _lines(changed["os.environ"]["after"], changed["os.environ"]["before"])
    assert "CACHE_DIR" in _lines(changed["numba config"]["after"], changed["numba config"]["before"])


def test_the_check_reports_a_module_that_cannot_be_imported(tmp_path: Path) -> None:
    with pytest.raises(AssertionError, match="no_such_module"):
        _probe("check", ["no_such_module"], ("json",), tmp_path)
