"""No function or method of ``coordinator/`` is longer than 60 lines unless it says why.

A function's length runs from its ``def`` line to its last line: decorators are not counted, the
docstring is. A longer function is allowed when a comment ``# long: <reason>`` (with a reason) is
on its ``def`` line or on the line directly above it.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LIMIT = 60
_LONG = re.compile(r"#\s*long:\s*\S")


def long_functions(source: str, limit: int = LIMIT) -> list[tuple[int, str, int]]:
    """(line of ``def``, qualified name, length) of every function over ``limit`` lines without
    a ``# long: <reason>`` comment on its ``def`` line or the line above."""
    excused = {
        tok.start[0]
        for tok in tokenize.generate_tokens(io.StringIO(source).readline)
        if tok.type == tokenize.COMMENT and _LONG.match(tok.string)
    }
    found = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            name = prefix
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}."
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                length = (child.end_lineno or child.lineno) - child.lineno + 1
                if length > limit and not {child.lineno, child.lineno - 1} & excused:
                    found.append((child.lineno, name.removesuffix("."), length))
            visit(child, name)

    visit(ast.parse(source), "")
    return sorted(found)


def _function(lines: int, decorator: str = "", comment: str = "") -> str:
    """A function of ``lines`` lines (``def`` line and docstring included)."""
    body = "".join(f"    x{i} = {i}\n" for i in range(lines - 2))
    return f'{decorator}def f():{comment}\n    """Doc."""\n{body}'


def test_the_rule_on_made_up_sources() -> None:
    assert long_functions(_function(60)) == []
    assert long_functions(_function(61)) == [(1, "f", 61)]
    assert long_functions(_function(60, decorator="@a\n@b\n")) == []  # decorators are not counted
    assert long_functions(_function(61, comment="  # long: one table, read top to bottom")) == []
    assert long_functions("# long: a state machine\n" + _function(61)) == []
    assert long_functions(_function(61, comment="  # long:")) == [(1, "f", 61)]  # no reason given
    assert long_functions("# long: too far up\n\n" + _function(61)) == [(3, "f", 61)]
    method = "class C:\n" + "".join(f"    {line}\n" for line in _function(61).splitlines())
    assert long_functions(method) == [(2, "C.f", 61)]


def test_no_function_of_coordinator_is_over_60_lines_without_a_reason() -> None:
    offenders = [
        f"{path.relative_to(ROOT)}:{line}: {name} ({length} lines)"
        for path in sorted((ROOT / "coordinator").rglob("*.py"))
        for line, name, length in long_functions(path.read_text(encoding="utf-8"))
    ]
    assert not offenders, (
        f"functions over {LIMIT} lines (split them, or say why on the def line: # long: <reason>):\n  "
        + "\n  ".join(offenders)
    )
