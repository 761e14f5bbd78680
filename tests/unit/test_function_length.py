"""No function of the formation study, the formation runs, the sweep or the sweep figures is longer
than ``MAX_LINES`` lines unless a ``# long: <reason>`` comment on or above its ``def`` says why."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2] / "coordinator"
CHECKED = ["studies/formation", "runs/formation.py", "sweep", "plots/sweep.py"]
MAX_LINES = 60


def _long_functions(path: Path) -> list[str]:
    lines = path.read_text(encoding="utf-8").splitlines()
    out = []
    for node in ast.walk(ast.parse("\n".join(lines))):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
            length = (node.end_lineno or node.lineno) - first + 1
            around = lines[max(0, first - 2) : node.lineno]
            if length > MAX_LINES and not any("# long:" in line for line in around):
                out.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({length} lines)")
    return out


def test_functions_are_short_or_say_why() -> None:
    files = [
        f for c in CHECKED for f in ([ROOT / c] if c.endswith(".py") else sorted((ROOT / c).rglob("*.py")))
    ]
    assert len(files) > 10
    assert [x for f in files for x in _long_functions(f)] == []
