"""Numbers and settings read from text, without ``eval``.

* :func:`parse_number` reads a number from the command line or a file:
  numbers, ``pi``, ``+ - * /``, unary minus and parentheses, bounded in length
  and magnitude;
* :func:`parse_vector` reads a fixed number of them, comma-separated;
* :func:`parse_sets` reads the ``NAME=VALUE`` plant settings of ``--set``.

Every failure raises a :class:`~drrs.errors.ConfigError` (one clear line).
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Sequence

from drrs.errors import ConfigError
from drrs.params import PARAMETER_NAMES

#: Largest magnitude :func:`parse_number` accepts, for the value and every partial result.
MAX_MAGNITUDE = 1e15
#: Longest text :func:`parse_number` reads.
MAX_NUMBER_TEXT = 100

_BINOPS: dict[type[ast.operator], Callable[[float, float], float]] = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
}


class _NotANumber(Exception):
    pass


def _bounded(v: float) -> float:
    if not math.isfinite(v) or abs(v) > MAX_MAGNITUDE:
        raise _NotANumber("magnitude")
    return v


def _evaluate(node: ast.AST) -> float:
    if isinstance(node, ast.Expression):
        return _evaluate(node.body)
    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _NotANumber("constant")
        return _bounded(float(v))
    if isinstance(node, ast.Name) and node.id == "pi":
        return math.pi
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        return -_evaluate(node.operand)
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        a, b = _evaluate(node.left), _evaluate(node.right)
        if isinstance(node.op, ast.Div) and b == 0.0:
            raise _NotANumber("division by zero")
        return _bounded(_BINOPS[type(node.op)](a, b))
    raise _NotANumber("syntax")


def parse_number(text: str, what: str) -> float:
    """A number from the command line: a float, or an expression such as ``-3*pi/4``.

    Allowed: decimal numbers, ``pi``, ``+ - * /``, unary minus and parentheses,
    at most :data:`MAX_NUMBER_TEXT` characters; the value and every partial
    result must be finite and at most :data:`MAX_MAGNITUDE` in magnitude.
    Nothing is evaluated but these operations (no ``eval``).

    Raises
    ------
    ConfigError
        One line naming ``what`` and the text.
    """
    t = text.strip().lower()
    bad = ConfigError(
        f"{what}: {text[:40]!r} is not a number (examples: 0.785, 4e-3, pi/4, -3*pi/4)"
    )
    if not t or len(t) > MAX_NUMBER_TEXT:
        raise bad
    try:
        value = float(t)
    except ValueError:
        value = None
    if value is not None:
        if not math.isfinite(value) or abs(value) > MAX_MAGNITUDE:
            raise ConfigError(
                f"{what}={t} is not finite or too large (at most {MAX_MAGNITUDE:g} in magnitude)"
            )
        return value
    if "_" in t or not set(t) <= set("0123456789.e+-*/() pi"):
        raise bad
    try:
        tree = ast.parse(t, mode="eval")
        return _evaluate(tree)
    except _NotANumber as exc:
        if str(exc) in ("magnitude", "division by zero"):
            raise ConfigError(
                f"{what}={t} is not finite or too large (at most {MAX_MAGNITUDE:g} in magnitude)"
            ) from None
        raise bad from None
    except (SyntaxError, ValueError, RecursionError, MemoryError, OverflowError):
        raise bad from None


def parse_vector(text: str, what: str, size: int) -> list[float]:
    """``size`` comma-separated numbers (each as :func:`parse_number`)."""
    parts = text.split(",")
    if len(parts) != size or any(not p.strip() for p in parts):
        raise ConfigError(f"{what}: expected {size} comma-separated numbers, got {text[:60]!r}")
    return [parse_number(p, what) for p in parts]


def parse_sets(items: Sequence[str]) -> dict[str, float]:
    """Parse ``NAME=VALUE`` items of ``--set`` (values may use ``pi``, e.g. ``pi/4``)."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(f"--set {item[:60]!r}: expected NAME=VALUE, e.g. --set kf=4e-3")
        if name not in PARAMETER_NAMES:
            raise ConfigError(
                f"--set {item[:60]!r}: unknown parameter {name[:30]!r}; "
                f"settable names are {' '.join(PARAMETER_NAMES)}"
            )
        out[name] = parse_number(text, f"--set {name}")
    return out
