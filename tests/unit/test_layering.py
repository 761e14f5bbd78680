"""docs/design.md §2: the numerics import no transport, and imports point channel ← vehicle ←
coordinator ← shoal (the public API, which nothing imports)."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RANK = {"channel": 0, "vehicle": 1, "coordinator": 2, "shoal": 3}  # shoal: the public API, on top
NUMERICS = [
    "model", "paths", "guidance", "fractional", "observers", "control", "agent", "formation", "member",
]  # fmt: skip


def test_numerics_do_not_import_transport() -> None:
    mods = ", ".join(f"vehicle.{m}" for m in NUMERICS)
    code = f"import sys, {mods}; print(sorted({{'zenoh', 'msgpack'}} & set(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT, timeout=60
    )
    assert out.stdout.strip() == "[]"


def test_a_vehicle_process_never_imports_scipy_special(tmp_path: Path) -> None:
    """What a vehicle process does before its first window (import its shell, read its setup, load
    the kernels with its own configuration, build its runtime) leaves out ``scipy.special``: the
    observer arrives built, and that import alone costs each vehicle process 0.2 s of start-up."""
    import pickle

    from coordinator.scenario.spec import load
    from coordinator.scenario.vehicles import vehicle_setups

    setup = tmp_path / "f1.setup"
    sc = load(ROOT / "scenarios" / "case2.toml", ["run.duration=1"])
    setup.write_bytes(pickle.dumps(vehicle_setups(sc, "fosmo")[1]))
    code = (
        "import pickle, sys, vehicle.process\n"
        "from vehicle.runtime import warm_up\n"
        f"s = pickle.loads(open({str(setup)!r}, 'rb').read())\n"
        "warm_up((s.member, s.x0)); s.runtime()\n"
        "print(sorted(m for m in sys.modules if m.startswith('scipy.special')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT, timeout=300
    )
    assert out.stdout.strip() == "[]", out.stdout[:200]


def _top_level_imports(f: Path) -> set[str]:
    tops = set()
    for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            tops |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            tops.add(node.module.split(".")[0])
    return tops


def test_imports_point_down() -> None:
    checked = 0
    for pkg, rank in RANK.items():
        for f in (ROOT / pkg).rglob("*.py"):
            for top in _top_level_imports(f):
                assert RANK.get(top, -1) <= rank, f"{f.relative_to(ROOT)} imports {top}"
            checked += 1
    assert checked >= 10


# coordinator's sub-packages, ranked: a module may import from its own rank or below only
SUB_RANK = {
    "errors": 0, "scenario": 1, "recording": 2, "engines": 3, "plots": 3, "studies": 4,
    "runs": 5, "sweep": 6, "cli": 7,
}  # fmt: skip


def _coordinator_imports(f: Path) -> list[tuple[str, list[str]]]:
    """(module, names) of every ``coordinator.*`` import in ``f``, lazy ones included."""
    out = []
    for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("coordinator"):
            out.append((node.module, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names if a.name.startswith("coordinator")]
    return out


def _sub(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_coordinator_sub_packages_import_downwards_only() -> None:
    checked = 0
    for f in (ROOT / "coordinator").rglob("*.py"):
        rel = f.relative_to(ROOT / "coordinator").with_suffix("")
        own = rel.parts[0] if rel.parts[0] != "__init__" else "errors"
        assert own in SUB_RANK, f"coordinator/{rel}: a sub-package the layering test does not rank"
        for module, names in _coordinator_imports(f):
            targets = [module] if _sub(module) else [f"coordinator.{n}" for n in names]
            for target in targets:
                sub = _sub(target)
                assert SUB_RANK.get(sub, 99) <= SUB_RANK[own], f"coordinator/{rel} imports {target}"
                checked += 1
    assert checked > 50


def test_no_private_name_crosses_modules() -> None:
    offenders = []
    for pkg in RANK:
        for f in (ROOT / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
                if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in RANK:
                    offenders += [f"{f.relative_to(ROOT)}: {node.module}.{a.name}" for a in node.names
                                  if a.name.startswith("_")]  # fmt: skip
    assert offenders == []


def test_no_two_public_classes_share_a_name() -> None:
    seen: dict[str, str] = {}
    clashes = []
    for pkg in RANK:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            for node in ast.parse(f.read_text(encoding="utf-8")).body:
                if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                    where = str(f.relative_to(ROOT))
                    if node.name in seen:
                        clashes.append(f"{node.name}: {seen[node.name]} and {where}")
                    seen.setdefault(node.name, where)
    assert len(seen) > 30 and clashes == []


EXTERNAL = re.compile(
    r"\.\./shared|\b(?:PAPER|DESIGN|FRACTIONAL|CHANNELS|ZENOH|STYLE)\.md\b|\b[Ii]ssues? #?\d+"
)


def test_the_repository_stands_alone() -> None:
    """No tracked file cites a specification outside the repository or a planning issue number:
    the mathematics, design, channel and Zenoh notes are in docs/."""
    files = subprocess.run(
        ["git", "ls-files"], capture_output=True, text=True, check=True, cwd=ROOT, timeout=60
    ).stdout.split()
    offenders = []
    for name in files:
        path = ROOT / name
        if path.suffix not in (".py", ".md", ".toml", ".cfg", ".txt") and path.name not in (
            "Makefile",
            "run",
        ):
            continue
        text = path.read_bytes().decode("utf-8", errors="replace")
        offenders += [f"{name}:{i}" for i, line in enumerate(text.splitlines(), 1) if EXTERNAL.search(line)]
    assert len(files) > 50 and offenders == [], offenders
