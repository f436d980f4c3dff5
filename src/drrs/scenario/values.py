"""Typed values of a scenario file, and where in the file each key is (for messages)."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drrs.errors import ConfigError
from drrs.parsing import parse_number

# --- locating keys in the file ---------------------------------------------------

_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")


def line_of(text: str, key: Sequence[str]) -> int | None:
    """The 1-based line of ``key`` (a path of names) in TOML ``text``, if found.

    A table is found by its header, a key by ``name =`` inside its table, or
    as a dotted key; otherwise the first line assigning the last name.
    """
    if not key:
        return None
    want_table = ".".join(key)
    parent, name = ".".join(key[:-1]), key[-1]
    current = ""
    assign = re.compile(rf"^\s*(\"?){re.escape(name)}\1\s*=")
    dotted = re.compile(rf"^\s*{re.escape(want_table)}\s*=")
    lines = text.splitlines()
    for i, line in enumerate(lines, start=1):
        m = _HEADER.match(line)
        if m:
            current = m.group(1).replace(" ", "").replace('"', "")
            if current == want_table:
                return i
            continue
        if current == parent and assign.match(line):
            return i
        if current == "" and dotted.match(line):
            return i
    loose = re.compile(rf"(^|[\s{{,]){re.escape(name)}\s*=")
    for i, line in enumerate(lines, start=1):
        if loose.search(line.split("#", 1)[0]):
            return i
    return None


@dataclass
class _Context:
    """Where values come from, for error messages."""

    source: str
    text: str
    overridden: set[tuple[str, ...]] = field(default_factory=set)

    def where(self, key: Sequence[str]) -> str:
        k = tuple(key)
        dotted = ".".join(k)
        if any(k[: len(o)] == o for o in self.overridden):
            return f"--set {dotted}"
        line = line_of(self.text, k)
        return f"{self.source}:{line}: {dotted}" if line else f"{self.source}: {dotted}"

    def fail(self, key: Sequence[str], problem: str) -> ConfigError:
        return ConfigError(f"{self.where(key)}: {problem}")


# --- typed values ----------------------------------------------------------------


def _number(ctx: _Context, key: Sequence[str], v: Any, *, allow_pi: bool = False) -> float:
    if isinstance(v, bool):
        raise ctx.fail(key, f"expected a number, got {v!r}")
    if isinstance(v, (int, float)):
        x = float(v)
    elif allow_pi and isinstance(v, str):
        try:
            x = parse_number(v, ".".join(key))
        except ConfigError:
            raise ctx.fail(key, f'{v!r} is not a number (examples: 0.785, "pi/4")') from None
    else:
        raise ctx.fail(key, f"expected a number, got {type(v).__name__} {v!r}")
    if not math.isfinite(x):
        raise ctx.fail(key, f"{x} is not finite")
    return x


def _positive(ctx: _Context, key: Sequence[str], v: Any) -> float:
    x = _number(ctx, key, v)
    if x <= 0:
        raise ctx.fail(key, f"{x:g} must be positive")
    return x


def _int(ctx: _Context, key: Sequence[str], v: Any, *, lo: int = 0) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ctx.fail(key, f"expected an integer, got {v!r}")
    if v < lo:
        raise ctx.fail(key, f"{v} must be at least {lo}")
    return int(v)


def _str(ctx: _Context, key: Sequence[str], v: Any, choices: Sequence[str] | None = None) -> str:
    if not isinstance(v, str):
        raise ctx.fail(key, f"expected a string, got {v!r}")
    if choices is not None and v not in choices:
        raise ctx.fail(key, f"{v!r} is not one of {', '.join(choices)}")
    return v


def _vector(ctx: _Context, key: Sequence[str], v: Any, n: int) -> list[float]:
    if not isinstance(v, list) or len(v) != n:
        raise ctx.fail(key, f"expected a list of {n} numbers, got {v!r}")
    return [_number(ctx, key, x, allow_pi=True) for x in v]


def _table(ctx: _Context, key: Sequence[str], v: Any) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise ctx.fail(key, f"expected a table, got {v!r}")
    return v


def _only(
    ctx: _Context, key: Sequence[str], table: Mapping[str, Any], known: Sequence[str]
) -> None:
    for k in table:
        if k not in known:
            where = f"[{'.'.join(key)}]" if key else "the top level"
            raise ctx.fail(
                [*key, k], f"unknown key in {where}; known keys: {', '.join(sorted(known))}"
            )


# --- the parts of a scenario -----------------------------------------------------


def _relative_name(ctx: _Context, key: Sequence[str], name: str) -> str:
    """``name`` if it is a plain relative path (no ``..``, NUL or line break), else raise."""
    fix = "give a name relative to the --out folder, such as 'run.csv' or 'sub/run.csv'"
    if not name.strip() or any(c in name for c in "\0\n\r"):
        raise ctx.fail(key, f"{name[:60]!r} is empty or holds a NUL or line break; {fix}")
    p = Path(name)
    if p.is_absolute() or name.startswith("~"):
        raise ctx.fail(key, f"{name[:60]!r} is an absolute path; outputs stay inside --out: {fix}")
    if ".." in p.parts:
        raise ctx.fail(key, f"{name[:60]!r} climbs out with '..'; outputs stay inside --out: {fix}")
    return name
