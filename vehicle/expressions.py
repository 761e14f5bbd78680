"""Disturbance expressions of time t: checked, translated into a postfix program, evaluated compiled.

A scenario gives each disturbance channel as arithmetic of ``t`` (docs/math.md §8, §9): numbers,
``t``, ``pi``, ``+ - * / **``, unary ``-``/``+``, and one-argument calls of sin, cos, tan, exp,
sqrt, tanh, abs. :func:`check_expression` refuses anything else. :func:`compile_expression` turns
the checked syntax tree into a postfix (stack) program of ``(opcode, argument)`` pairs over float64
constants, which :func:`evaluate` runs inside the compiled step: no Python call per evaluation.

The program does, operation by operation, what Python's evaluation of the same expression does on
floats (the same order, the same C library functions), so it gives the same number. Where Python
raises (``1/0``, ``sqrt(-1)``, an overflow), the program gives inf or nan instead; the scenario
check refuses expressions that are not finite over their phase before a run starts.
"""

from __future__ import annotations

import ast
import math

import numpy as np
import numpy.typing as npt

from vehicle.compiled import inlined

__all__ = ["FUNCTIONS", "check_expression", "compile_expression", "evaluate"]

# Opcodes. CONST pushes consts[arg]; T pushes t; the binary operators pop b then a and push a ∘ b;
# the unary ones replace the top of the stack.
CONST, T, ADD, SUB, MUL, DIV, POW, NEG = range(8)
SIN, COS, TAN, EXP, SQRT, TANH, ABS = range(8, 15)

FUNCTIONS = {"sin": SIN, "cos": COS, "tan": TAN, "exp": EXP, "sqrt": SQRT, "tanh": TANH, "abs": ABS}
CONSTANTS = {"pi": math.pi}
_BINARY = {ast.Add: ADD, ast.Sub: SUB, ast.Mult: MUL, ast.Div: DIV, ast.Pow: POW}
_ALLOWED_NODES = (
    ast.Expression, ast.BinOp, ast.UnaryOp, ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow,
    ast.USub, ast.UAdd, ast.Constant, ast.Name, ast.Load, ast.Call,
)  # fmt: skip

MAX_CHARS = 1000  # an expression longer than this is refused: scenarios spell out physics, not data
MAX_DEPTH = 40  # levels of the syntax tree (Python's parser itself fails near 200)

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


def check_expression(text: str, where: str) -> ast.Expression:
    """Parse an expression of time ``t`` (s) and refuse anything but arithmetic.

    Raises ``ValueError`` naming ``where`` and the offending part.
    """
    if len(text) > MAX_CHARS:
        raise ValueError(f"{where}: an expression must be at most {MAX_CHARS} characters, got {len(text)}")
    try:
        tree = ast.parse(text.strip() or "0", mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"{where}: not an expression of t: {text!r} ({exc.msg})") from None
    except (RecursionError, MemoryError):  # nesting the parser itself cannot hold
        raise ValueError(f"{where}: an expression must nest at most {MAX_DEPTH} levels deep") from None
    if (depth := _depth(tree)) > MAX_DEPTH:
        raise ValueError(f"{where}: an expression must nest at most {MAX_DEPTH} levels deep, got {depth}")
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED_NODES):
            raise ValueError(f"{where}: {type(node).__name__} not allowed in {text!r}")
        if isinstance(node, ast.Constant) and (
            isinstance(node.value, bool) or not isinstance(node.value, int | float)
        ):
            raise ValueError(f"{where}: only numbers allowed, got {node.value!r} in {text!r}")
        if (
            isinstance(node, ast.Name)
            and node.id != "t"
            and node.id not in FUNCTIONS
            and node.id not in CONSTANTS
        ):
            allowed = ", ".join(["t", *CONSTANTS, *FUNCTIONS])
            raise ValueError(f"{where}: unknown name {node.id!r} in {text!r} (allowed: {allowed})")
        if isinstance(node, ast.Call) and (
            not isinstance(node.func, ast.Name)
            or node.func.id not in FUNCTIONS
            or len(node.args) != 1
            or node.keywords
        ):
            raise ValueError(f"{where}: only one-argument calls of {sorted(FUNCTIONS)} allowed in {text!r}")
        if isinstance(node, ast.Name) and node.id in FUNCTIONS and not _is_callee(tree, node):
            raise ValueError(f"{where}: {node.id} must be called, as {node.id}(...), in {text!r}")
    return tree


def _depth(tree: ast.AST) -> int:
    """The depth of the syntax tree, counted without recursion (a deep tree must not overflow us)."""
    deepest, todo = 0, [(tree, 1)]
    while todo:
        node, d = todo.pop()
        deepest = max(deepest, d)
        todo += [(child, d + 1) for child in ast.iter_child_nodes(node)]
    return deepest


def _is_callee(tree: ast.Expression, name: ast.Name) -> bool:
    return any(isinstance(n, ast.Call) and n.func is name for n in ast.walk(tree))


def compile_expression(text: str, where: str) -> tuple[list[tuple[int, int]], list[float], int]:
    """The postfix program of a checked expression: (code, constants, stack depth needed).

    Integer literals become floats; Python folds constant sub-expressions of integers exactly,
    which can differ in the last bit from the float program only for integers beyond 2**53.
    """
    tree = check_expression(text, where)
    code: list[tuple[int, int]] = []
    consts: list[float] = []

    def const(value: float) -> None:
        code.append((CONST, len(consts)))
        consts.append(float(value))

    def emit(node: ast.AST) -> int:  # returns the stack depth the sub-expression needs
        if isinstance(node, ast.Expression):
            return emit(node.body)
        if isinstance(node, ast.Constant):
            value = node.value
            assert isinstance(value, int | float)  # check_expression refused anything else
            try:
                const(float(value))
            except OverflowError:
                raise ValueError(f"{where}: the number {value} is too large in {text!r}") from None
            return 1
        if isinstance(node, ast.Name):
            if node.id == "t":
                code.append((T, 0))
            else:
                const(CONSTANTS[node.id])
            return 1
        if isinstance(node, ast.UnaryOp):
            depth = emit(node.operand)
            if isinstance(node.op, ast.USub):
                code.append((NEG, 0))
            return depth
        if isinstance(node, ast.BinOp):
            da = emit(node.left)
            db = emit(node.right)
            code.append((_BINARY[type(node.op)], 0))
            return max(da, db + 1)
        if isinstance(node, ast.Call):
            assert isinstance(node.func, ast.Name)
            depth = emit(node.args[0])
            code.append((FUNCTIONS[node.func.id], 0))
            return depth
        raise AssertionError(f"unchecked node {type(node).__name__}")  # pragma: no cover

    depth = emit(tree)
    return code, consts, depth


@inlined
def evaluate(code: IntArray, consts: FloatArray, first: int, end: int, t: float, stack: FloatArray) -> float:
    """Run the program ``code[first:end]`` (rows of (opcode, argument)) at time ``t``.

    ``stack`` is scratch space of at least the program's depth (see :func:`compile_expression`).
    """
    top = -1
    for i in range(first, end):
        op = code[i, 0]
        if op == CONST:
            top += 1
            stack[top] = consts[code[i, 1]]
        elif op == T:
            top += 1
            stack[top] = t
        elif op <= POW:
            b = stack[top]
            top -= 1
            a = stack[top]
            if op == ADD:
                stack[top] = a + b
            elif op == SUB:
                stack[top] = a - b
            elif op == MUL:
                stack[top] = a * b
            elif op == DIV:
                stack[top] = a / b
            else:
                stack[top] = a**b
        else:
            a = stack[top]
            if op == NEG:
                stack[top] = -a
            elif op == SIN:
                stack[top] = math.sin(a)
            elif op == COS:
                stack[top] = math.cos(a)
            elif op == TAN:
                stack[top] = math.tan(a)
            elif op == EXP:
                stack[top] = math.exp(a)
            elif op == SQRT:
                stack[top] = math.sqrt(a)
            elif op == TANH:
                stack[top] = math.tanh(a)
            else:
                stack[top] = abs(a)
    return float(stack[0])
