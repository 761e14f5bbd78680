"""The built-in scenarios shipped with shoal, found by name (``case1``, ``case2``, …).

They are package data: the ``*.toml`` files of the package ``coordinator.scenarios``, found with
``importlib.resources``, so that they are there wherever shoal is installed from (the source tree,
a wheel, a zip archive). Scenario and sweep files are read by path (a sweep names its base
scenario relative to its own directory), so :func:`builtin_dir` gives a directory on the file
system: the package's own, or, when the package is inside an archive, a copy of its files in a
temporary directory made on first use and removed when the process exits.
"""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from coordinator.errors import ScenarioError

PACKAGE = "coordinator.scenarios"
SUFFIX = ".toml"


def _files() -> list[Traversable]:
    return [f for f in resources.files(PACKAGE).iterdir() if f.name.endswith(SUFFIX) and f.is_file()]


def builtin_names() -> list[str]:
    """The names of the built-in scenario and sweep files, without ``.toml``, sorted."""
    return sorted(f.name.removesuffix(SUFFIX) for f in _files())


@functools.cache
def _extracted() -> Path:
    d = Path(tempfile.mkdtemp(prefix="shoal-scenarios-"))
    atexit.register(shutil.rmtree, d, ignore_errors=True)
    for f in _files():
        (d / f.name).write_bytes(f.read_bytes())
    return d


def builtin_dir() -> Path:
    """A directory of the file system that holds the built-in scenario files (module docstring)."""
    root = resources.files(PACKAGE)
    return root if isinstance(root, Path) else _extracted()


def resolve_scenario_path(arg: str) -> Path:
    """A file path as given, else the built-in scenario of that name (``case1`` or ``case1.toml``)."""
    p = Path(arg)
    if p.is_file():
        return p
    builtin = builtin_dir() / f"{arg.removesuffix(SUFFIX)}{SUFFIX}"
    if builtin.is_file():
        return builtin
    raise ScenarioError(
        f"{arg}: no such scenario file, and no built-in scenario of that name (built-in: {builtin_names()})"
    )
