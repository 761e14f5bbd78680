"""docs/design.md §2: the numerics import no transport, and imports point channel ← vehicle ← coordinator."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RANK = {"channel": 0, "vehicle": 1, "coordinator": 2}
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
