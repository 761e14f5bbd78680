"""The observer study, the shared study modules and the run orchestration keep no mutable state at
module level: every value a module assigns at its top level is immutable (a mapping is a read-only
proxy, a sequence a tuple) and no function rebinds a module's name (``global``), so no call can
change what the next one sees."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MODULES = [
    "coordinator.studies.statistics",
    "coordinator.studies.claims",
    "coordinator.studies.markdown",
    "coordinator.studies.observers.metrics",
    "coordinator.studies.observers.claims",
    "coordinator.studies.observers.markdown",
    "coordinator.studies.observers.report",
    "coordinator.studies.observers.figures",
    "coordinator.runs.observers",
    "coordinator.runs.analyze",
    "coordinator.runs.recorded",
    "coordinator.runs.resume",
    "coordinator.runs.info",
    "coordinator.runs.phases",
    "coordinator.runs.progress",
]
MUTABLE = (dict, list, set, bytearray)


def _tree(module: str) -> ast.Module:
    return ast.parse((ROOT / (module.replace(".", "/") + ".py")).read_text(encoding="utf-8"))


def _assigned(module: str) -> list[str]:
    """The names a module assigns at its top level (not those it imports)."""
    tree = _tree(module)
    names = []
    for node in tree.body:
        targets = (
            node.targets
            if isinstance(node, ast.Assign)
            else [node.target]
            if isinstance(node, ast.AnnAssign)
            else []
        )
        names += [t.id for t in targets if isinstance(t, ast.Name)]
    return names


@pytest.mark.parametrize("module", MODULES)
def test_no_mutable_value_at_module_level(module: str) -> None:
    mod = importlib.import_module(module)
    mutable = [n for n in _assigned(module) if isinstance(getattr(mod, n), MUTABLE)]
    assert mutable == [], f"{module}: mutable module-level values {mutable}"
    assert not any(isinstance(node, ast.Global) for node in ast.walk(_tree(module))), module
