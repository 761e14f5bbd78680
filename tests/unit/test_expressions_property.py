"""Property tests of disturbance expressions as a scenario gives them: whatever the text, loading
the scenario either succeeds or refuses it with a one-line ``ScenarioError``, quickly, and an
accepted expression evaluates in the compiled program exactly as Python evaluates it on floats."""

from __future__ import annotations

import ast
import math
import time
from collections.abc import Callable

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from coordinator.errors import ScenarioError  # noqa: E402
from coordinator.scenario.builtin import resolve_scenario_path  # noqa: E402
from coordinator.scenario.spec import load  # noqa: E402
from vehicle.expressions import compile_expression, evaluate  # noqa: E402

CASE1 = resolve_scenario_path("case1")
FUNCS = ("sin", "cos", "tan", "exp", "sqrt", "tanh", "abs")
LEAVES = st.one_of(
    st.just("t"), st.just("pi"),
    st.floats(min_value=-1e3, max_value=1e3, allow_nan=False).map(repr),
    st.integers(min_value=-50, max_value=50).map(str),
)  # fmt: skip


def _tree(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    binary = st.tuples(children, st.sampled_from(["+", "-", "*", "/", "**"]), children).map(
        lambda x: f"({x[0]} {x[1]} {x[2]})"
    )
    call = st.tuples(st.sampled_from(FUNCS), children).map(lambda x: f"{x[0]}({x[1]})")
    unary = children.map(lambda x: f"-({x})")
    return st.one_of(binary, call, unary)


EXPRESSIONS = st.recursive(LEAVES, _tree, max_leaves=40)
FLOAT_LEAVES = st.one_of(
    st.just("t"), st.just("pi"), st.floats(min_value=-1e3, max_value=1e3, allow_nan=False).map(repr)
)  # fmt: skip
FLOAT_EXPRESSIONS = st.recursive(FLOAT_LEAVES, _tree, max_leaves=40)  # Python evaluates these on floats
NOISE = st.text(alphabet="t()+-*/.,0123456789eEsincoxpqrabh _[]{}'\"\\=;:", max_size=80)


def _load(expr: str) -> None:
    quoted = expr.replace("\\", "\\\\").replace("'", "\\'")
    load(CASE1, [f"disturbance.1.tau_q='{quoted}'", "run.duration=60"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(EXPRESSIONS, NOISE))
def test_any_expression_is_accepted_or_refused_in_one_line_quickly(expr: str) -> None:
    t0 = time.perf_counter()
    try:
        _load(expr)
    except ScenarioError as exc:
        line = str(exc)
        assert "\n" not in line and line.startswith("case1.toml: ") or line.startswith("--set"), line
    assert time.perf_counter() - t0 < 5.0  # a refusal or an acceptance, never a long computation


def _python(expr: str, t: float) -> float | complex:
    env = {f: getattr(math, f) for f in FUNCS if f != "abs"} | {"abs": abs, "pi": math.pi, "t": float(t)}
    value: float | complex = eval(expr, {"__builtins__": {}}, env)  # noqa: S307 (generated arithmetic only)
    return value


def _program(expr: str, t: float) -> float:
    code, consts, depth = compile_expression(expr, "x")
    program = np.array(code, dtype=np.int64).reshape(-1, 2)
    return evaluate(program, np.array(consts, dtype=np.float64), 0, len(program), t, np.empty(max(depth, 1)))


def _first_failure(node: ast.expr, t: float) -> tuple[str, str] | None:
    """The innermost sub-expression (its text) that Python cannot evaluate on floats although it
    evaluates its operands, and how it fails: ``ZeroDivisionError``, ``OverflowError``,
    ``ValueError`` (a math domain error) or ``complex``; None if Python evaluates all of it."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.expr) and (found := _first_failure(child, t)) is not None:
            return found
    text = ast.unparse(node)
    try:
        value = _python(text, t)
    except (ArithmeticError, ValueError) as exc:
        return text, "complex" if _complex_power(node, t) else type(exc).__name__
    return (text, "complex") if isinstance(value, complex) else None


def _complex_power(node: ast.expr, t: float) -> bool:
    """A negative base to a non-integer power: a complex power (nan in the program, as in C's
    ``pow``) even where Python, computing the complex number, overflows first."""
    if not (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow)):
        return False
    base, power = (_python(ast.unparse(x), t) for x in (node.left, node.right))
    return isinstance(base, float) and isinstance(power, float) and base < 0 and not power.is_integer()


#: What the program gives where Python fails (module docstring: inf or nan instead): a division
#: by zero gives ±inf or nan (0/0), an overflow ±inf, a domain error or a complex power nan.
NON_FINITE: dict[str, Callable[[float], bool]] = {
    "ZeroDivisionError": lambda x: math.isinf(x) or math.isnan(x),
    "OverflowError": math.isinf,
    "ValueError": math.isnan,
    "complex": math.isnan,
}


@settings(max_examples=150, deadline=None)
@given(FLOAT_EXPRESSIONS, st.floats(min_value=0.0, max_value=300.0))
def test_the_compiled_program_gives_what_python_gives_on_floats(expr: str, t: float) -> None:
    """Where Python evaluates the expression, the program gives the same float; where Python
    raises or gives a complex number, the program gives inf or nan at the innermost operation
    that fails (the non-finite value may then vanish further out: ``tanh(exp(1000))`` is 1.0)."""
    failure = _first_failure(ast.parse(expr, mode="eval").body, t)
    if failure is None:
        want = _python(expr, t)
        assert isinstance(want, float)
        got = _program(expr, t)
        assert got == want or (math.isnan(got) and math.isnan(want)), (expr, t, got, want)
    else:
        text, how = failure
        got = _program(text, t)
        assert NON_FINITE[how](got), (expr, text, how, t, got)


@pytest.mark.parametrize(
    ("expr", "how"),
    [("1 / (t - t)", "ZeroDivisionError"), ("0.0 ** -(t + 1)", "ZeroDivisionError"),
     ("exp(t + 1000)", "OverflowError"), ("(t + 10.0) ** 400", "OverflowError"),
     ("sin(exp(t + 1000))", "OverflowError"), ("sqrt(-1 - t)", "ValueError"),
     ("(-8.0 - t) ** 0.5", "complex"), ("(-14.0 - t) ** 269.5", "complex")],
)  # fmt: skip
def test_where_python_fails_the_program_gives_inf_or_nan(expr: str, how: str) -> None:
    """The cases the property test above draws only now and then, each once."""
    failure = _first_failure(ast.parse(expr, mode="eval").body, 0.5)
    assert failure is not None and failure[1] == how, failure
    assert NON_FINITE[how](_program(failure[0], 0.5)), failure
