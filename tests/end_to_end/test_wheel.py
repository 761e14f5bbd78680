"""A wheel built from the repository works on its own: ``shoal run case1`` from an installed wheel.

The wheel is built from a copy of the sources (so the build writes nothing into the repository)
with the test environment's setuptools and no network (``--no-build-isolation --no-index``), and
installed without its dependencies into a new virtual environment. Those dependencies (numpy,
scipy, numba, Zenoh, …) are not downloaded again: one ``.pth`` file in the new environment adds
the test environment's site-packages directory to the end of ``sys.path``. A path line of a
``.pth`` file is only appended to ``sys.path``; the ``.pth`` files inside that directory are not
run, so the editable install of shoal there (``__editable__.shoal-*.pth`` and its finder, which
map ``coordinator`` to the source tree) stays inert. The test checks that: every module of
shoal and the built-in scenarios load from the new environment, and neither the repository nor
the editable finder is in sight. The run starts in a directory outside the repository.

Compiled kernels go to a temporary ``SHOAL_CACHE_DIR``: numba keys its cache by the location and
time stamp of the source files, which are new for every installed wheel, so the first run
compiles (about 30 s of the test's time) whatever the cache.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from importlib import metadata
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("vehicle", "channel", "coordinator", "shoal")
SOURCES = ("pyproject.toml", "README.md", *PACKAGES, "scenarios")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

_PROBE = r"""
import importlib, json, pkgutil, sys
from importlib import metadata, resources

files = {}
for top in ("vehicle", "channel", "coordinator"):
    pkg = importlib.import_module(top)
    files[top] = pkg.__file__
    for info in pkgutil.walk_packages(pkg.__path__, top + "."):
        if not info.name.endswith(".__main__"):
            files[info.name] = importlib.import_module(info.name).__file__
scenarios = resources.files("coordinator") / "scenarios"
print(json.dumps({
    "files": files,
    "scenarios": sorted(f.name for f in scenarios.iterdir() if f.name.endswith(".toml")),
    "scenario_dir": str(scenarios),
    "sys_path": sys.path,
    "meta_path": [repr(f) for f in sys.meta_path],
    "modules": sorted(m for m in sys.modules if "editable" in m),
    "dist": str(metadata.distribution("shoal").locate_file("")),
    "dist_version": metadata.version("shoal"),
}))
"""


def _copy_sources(dest: Path) -> Path:
    junk = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
    dest.mkdir()
    for name in SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=junk)
        else:
            shutil.copy2(src, dest / name)
    return dest


def _dependency_dirs() -> list[str]:
    """The site-packages directories of this environment, where shoal's dependencies are."""
    dirs = list(dict.fromkeys(sysconfig.get_path(k) for k in ("purelib", "platlib")))
    for d in dirs:
        assert not (Path(d) / "coordinator").exists(), f"{d} holds a copy of coordinator"
    return dirs


def _run(cmd: list[str | Path], **kw: Any) -> subprocess.CompletedProcess[str]:
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert res.returncode == 0, f"{cmd}: exit {res.returncode}\n{res.stdout}\n{res.stderr}"
    return res


def _inside(path: str | Path, root: Path) -> bool:
    return Path(path).resolve().is_relative_to(root.resolve())


_ZIPPED = r"""
import sys
import coordinator
from coordinator.scenario.builtin import builtin_dir, builtin_names, resolve_scenario_path
from coordinator.scenario.spec import load
from coordinator.sweep.spec import load_sweep

assert coordinator.__file__.startswith(sys.argv[1]), coordinator.__file__
assert {"case1", "case2", "sweep_loss_delay"} <= set(builtin_names())
sc = load(resolve_scenario_path("case1"), ["run.duration=1"])
sweep = load_sweep("sweep_loss_delay")
print(sc.name, sweep.base.name, builtin_dir())
"""


def test_every_package_is_listed_for_the_wheel() -> None:
    """pyproject.toml lists shoal's packages one by one (it maps ``coordinator.scenarios`` to the
    top-level ``scenarios/``): the list is every package of the tree, and ``scenarios/`` is no
    package of its own (a top-level ``scenarios`` would clash with another distribution)."""
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    on_disk = {
        ".".join(f.parent.relative_to(ROOT).parts)
        for pkg in PACKAGES
        for f in (ROOT / pkg).rglob("__init__.py")
    }
    assert set(setuptools["packages"]) == on_disk | {"coordinator.scenarios"}
    assert setuptools["package-dir"] == {"coordinator.scenarios": "scenarios"}
    assert not (ROOT / "scenarios" / "__init__.py").exists()


@pytest.mark.timeout(120)
def test_builtin_scenarios_load_from_a_zip_archive(tmp_path: Path) -> None:
    """From a zip, the built-in files are copied once into a temporary directory, removed at exit."""
    archive = tmp_path / "shoal.zip"
    with zipfile.ZipFile(archive, "w") as z:
        for pkg in PACKAGES:
            for f in sorted((ROOT / pkg).rglob("*")):
                if f.suffix == ".py":
                    z.write(f, f.relative_to(ROOT).as_posix())
        for f in sorted((ROOT / "scenarios").glob("*.toml")):  # where a wheel installs them
            z.write(f, f"coordinator/scenarios/{f.name}")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")} | {"PYTHONPATH": str(archive)}
    res = _run([sys.executable, "-c", _ZIPPED, archive], cwd=tmp_path, env=env, timeout=100)
    name, base, extracted = res.stdout.split()
    assert (name, base) == ("case1", "case2.toml")
    assert not _inside(extracted, ROOT) and not Path(extracted).exists()


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_installed_wheel_runs_case1_outside_the_repository(tmp_path: Path) -> None:
    import setuptools

    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    assert (major, minor) >= (77, 0), (
        f"setuptools {setuptools.__version__} is older than the build needs (pyproject.toml): "
        "install the test extras (pip install -e '.[test]')"
    )
    # no PYTHONPATH or the like: nothing but the environments themselves decides what is imported
    clean = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON") and k != "MPLBACKEND"}
    clean["PYTHONNOUSERSITE"] = "1"

    # 1. the wheel, from a copy of the sources
    src = _copy_sources(tmp_path / "src")
    dist = tmp_path / "dist"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check"]
    build = [*pip, "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q", "-w", dist, src]
    _run(build, cwd=tmp_path, env=clean, timeout=300)
    (wheel,) = dist.glob("shoal-*.whl")
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    expected = {p.relative_to(src).as_posix() for pkg in PACKAGES for p in (src / pkg).rglob("*.py")}
    expected |= {f"coordinator/scenarios/{p.name}" for p in (src / "scenarios").glob("*.toml")}
    assert "coordinator/scenarios/case1.toml" in expected
    assert expected <= names, f"missing from the wheel: {sorted(expected - names)}"

    # 2. a new environment with the wheel, and this environment's dependencies behind it
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=tmp_path, env=clean, timeout=120)
    py = venv / "bin" / "python"
    install = [*pip, "--python", py, "install", "--no-deps", "--no-index", "-q", wheel]
    _run(install, cwd=tmp_path, env=clean, timeout=300)
    purelib = "import sysconfig; print(sysconfig.get_path('purelib'))"
    site = Path(_run([py, "-c", purelib], cwd=tmp_path, env=clean).stdout.strip())
    assert _inside(site, venv) and (site / "coordinator" / "scenarios" / "case1.toml").is_file()
    (site / "shoal_test_dependencies.pth").write_text("\n".join(_dependency_dirs()) + "\n")

    env = clean | {
        "PATH": f"{venv / 'bin'}{os.pathsep}{clean.get('PATH', '')}",
        "VIRTUAL_ENV": str(venv),
        "SHOAL_CACHE_DIR": str(tmp_path / "kernels"),
    }
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    assert not _inside(elsewhere, ROOT)

    # 3. what that environment imports is the wheel
    info = json.loads(_run([py, "-c", _PROBE], cwd=elsewhere, env=env, timeout=120).stdout)
    assert set(info["files"]) >= {"coordinator.cli", "coordinator.scenario.builtin", "vehicle.compiled"}
    for module, file in info["files"].items():
        assert _inside(file, site), f"{module} is imported from {file}, not from the wheel"
    deps = set(_dependency_dirs())  # the dependencies' own directories (inside ROOT when .venv is)
    assert not any(_inside(p, ROOT) for p in info["sys_path"] if p and p not in deps), info["sys_path"]
    assert not info["modules"], f"the editable install is active: {info['modules']}"
    assert not any("editable" in f.lower() for f in info["meta_path"]), info["meta_path"]
    assert _inside(info["scenario_dir"], site)
    assert {"case1.toml", "case2.toml", "sweep_loss_delay.toml"} <= set(info["scenarios"])
    assert _inside(info["dist"], site) and info["dist_version"] == metadata.version("shoal")

    # 4. the command, as a user of the wheel would type it
    shoal = shutil.which("shoal", path=env["PATH"])
    assert shoal is not None and _inside(shoal, venv)
    out = tmp_path / "out"
    cmd = [shoal, "run", "case1", "--set", "run.duration=5", "--engine", "inprocess", "-o", out]
    _run(cmd, cwd=elsewhere, env=env, timeout=420)
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["observers"]) == {"fosmo", "smo", "ndo"}
    pngs = sorted((out / "figures").glob("*.png"))
    assert {"path_3d.png", "position_errors.png", "speed.png"} <= {p.name for p in pngs}
    for p in pngs:
        assert p.read_bytes()[:8] == PNG_MAGIC
    assert not list(elsewhere.iterdir()), "the run wrote into the working directory"
