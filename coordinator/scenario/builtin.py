"""The built-in scenarios shipped with shoal, found by name (``case1``, ``case2``, …).

In the repository they are the ``*.toml`` files of ``scenarios/``, beside ``vehicle/``,
``channel/`` and ``coordinator/``. A wheel installs them as package data, in
``coordinator/scenarios/`` (pyproject.toml maps that package to ``scenarios/``; there is no
top-level package ``scenarios``, a name taken by another distribution). :func:`_root` looks in the
installed place first, with ``importlib.resources`` (so a wheel, a zip archive or any other
installation finds its own files), and otherwise in the source tree that ``coordinator`` is
imported from (a checkout on ``PYTHONPATH`` or an editable install). Scenario and sweep files are
read by path (a sweep names its base scenario relative to its own directory), so
:func:`builtin_dir` gives a directory on the file system: that directory itself, or, when it is
inside an archive, a copy of its files in a temporary directory made on first use and removed when
the process exits.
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

SUFFIX = ".toml"
_CHECKOUT = Path(__file__).resolve().parents[2]


def _tomls(d: Traversable) -> list[Traversable]:
    return [f for f in d.iterdir() if f.name.endswith(SUFFIX) and f.is_file()] if d.is_dir() else []


@functools.cache
def _root() -> Traversable:
    """Where the built-in files are: installed with shoal, else in ``scenarios/`` of the source tree."""
    installed = resources.files("coordinator") / "scenarios"
    if _tomls(installed) or not (_CHECKOUT / "pyproject.toml").is_file():
        return installed
    return _CHECKOUT / "scenarios"


def _files() -> list[Traversable]:
    return _tomls(_root())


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
    root = _root()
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
