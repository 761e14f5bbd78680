"""No import cycle between the modules of shoal, lazy imports included.

The graph has one node per module of ``vehicle``, ``channel`` and ``coordinator`` (a package is
its ``__init__``) and an edge for every import of another of them, wherever it is written: at the
top of the module or inside a function (an import put in a function to break a cycle still makes
one). ``from x import y`` is an edge to ``x.y`` when that is a module, else to ``x``; relative
imports are resolved against the importing module's package. Imports under ``if TYPE_CHECKING:``
are left out: they never run. A cycle is printed as the modules along it.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("vehicle", "channel", "coordinator")

Graph = Mapping[str, Iterable[str]]


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _runtime_imports(tree: ast.AST) -> Iterable[ast.Import | ast.ImportFrom]:
    """Every import statement of ``tree`` outside the body of an ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        stack.extend(ast.iter_child_nodes(node))


def imported_modules(module: str, is_package: bool, source: str, known: set[str]) -> set[str]:
    """The modules of ``known`` that ``module`` imports when it runs (module docstring)."""
    package = module if is_package else module.rpartition(".")[0]
    found = set()
    for node in _runtime_imports(ast.parse(source)):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                anchor = ".".join(parts[: max(len(parts) - node.level + 1, 0)])
                base = f"{anchor}.{base}" if base else anchor
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        for name in targets:
            while name and name not in known:  # `import a.b.c` of a non-module c: the nearest module
                name = name.rpartition(".")[0]
            if name and name != module:
                found.add(name)
    return found


def project_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """The import graph of the modules under ``root``'s packages."""
    files = {}
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = f.relative_to(root).with_suffix("").parts
            files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    known = set(files)
    return {
        name: imported_modules(name, f.name == "__init__.py", f.read_text(encoding="utf-8"), known)
        for name, f in files.items()
    }


def find_cycles(graph: Graph) -> list[list[str]]:
    """The cycles of ``graph``, each as its modules in import order with the first repeated at the
    end: in every strongly connected component of more than one node (Tarjan's algorithm,
    iterative), a shortest cycle through each node, each cycle once."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, edges = work[-1]
            nxt = next(edges, None)
            if nxt is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        components.append(component)
            elif nxt not in index:
                index[nxt] = low[nxt] = len(index)
                stack.append(nxt)
                on_stack.add(nxt)
                work.append((nxt, iter(sorted(graph.get(nxt, ())))))
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
    cycles: list[list[str]] = []
    for component in sorted(components, key=min):
        for node in sorted(component):
            cycle = _cycle_through(graph, set(component), node)
            first = cycle.index(min(cycle))
            cycle = [*cycle[first:-1], *cycle[:first], cycle[first]]  # the same cycle from its smallest name
            if cycle not in cycles:
                cycles.append(cycle)
    return cycles


def _cycle_through(graph: Graph, component: set[str], start: str) -> list[str]:
    """A shortest cycle through ``start`` inside ``component`` (breadth first)."""
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for nxt in sorted(graph.get(node, ())):
                if nxt == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [*reversed(path), start]
                if nxt in component and nxt not in came_from:
                    came_from[nxt] = node
                    following.append(nxt)
        frontier = following
    raise AssertionError(f"no cycle through {start}")  # pragma: no cover (a component has one)


def test_the_cycle_finder_finds_cycles_and_only_cycles() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"f"}, "f": {"e"}, "g": {"a"}}
    assert find_cycles(graph) == [["a", "b", "c", "a"], ["e", "f", "e"]]
    two = {"x": {"o"}, "o": {"x", "y"}, "y": {"o"}}  # two cycles through one module: both reported
    assert find_cycles(two) == [["o", "x", "o"], ["o", "y", "o"]]
    assert find_cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_the_graph_counts_lazy_relative_and_submodule_imports_but_not_type_checking_ones() -> None:
    known = {"p", "p.a", "p.b", "p.c", "p.d", "p.sub", "p.sub.e"}
    source = """
from __future__ import annotations
from typing import TYPE_CHECKING
import numpy
from . import b
from .sub.e import thing
if TYPE_CHECKING:
    from p import c
else:
    import p.d

def later():
    from p import sub
"""
    assert imported_modules("p.a", False, source, known) == {"p.b", "p.sub.e", "p.d", "p.sub"}
    assert imported_modules("p.sub", True, "from . import e\nfrom .. import a", known) == {"p.sub.e", "p.a"}


def test_no_import_cycle_between_the_modules_of_shoal() -> None:
    graph = project_graph()
    assert {"vehicle.compiled", "channel.wire", "coordinator.cli"} <= graph.keys()
    cycles = find_cycles(graph)
    assert not cycles, "import cycles (lazy imports included):\n" + "\n".join(
        "  " + " -> ".join(c) for c in cycles
    )
