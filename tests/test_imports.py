"""The package's imports form no cycle.

Every module of ``src/drrs`` is read with :mod:`ast` (nothing is imported):
its module-level imports and the imports inside its functions, ``import x``
and ``from x import y``, relative imports resolved, and ``from pkg import
name`` read as an import of the submodule ``pkg.name`` when there is one. A
package's ``__init__`` is a node of its own (``drrs.cli`` is
``drrs/cli/__init__.py``), and ``import drrs.x`` is an edge to ``drrs.x`` only.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "drrs"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted((SRC / PACKAGE).rglob("*.py"))}


def _inside(name: str) -> bool:
    return name == PACKAGE or name.startswith(PACKAGE + ".")


def _target(name: str, modules: dict[str, Path]) -> str | None:
    """The longest module of the package that ``name`` starts with."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def _imports(name: str, path: Path, modules: dict[str, Path]) -> Iterator[tuple[str, int]]:
    """``(imported module, line)`` for every drrs-internal import of one module."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if _inside(alias.name):
                    target = _target(alias.name, modules)
                    if target is not None:
                        yield target, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                if node.level > 1:
                    base = base[: len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if not _inside(source):
                continue
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                target = sub if sub in modules else _target(source, modules)
                if target is not None:
                    yield target, node.lineno


def _graph() -> dict[str, dict[str, int]]:
    """Each module's drrs-internal imports, with the line of the first one."""
    modules = _modules()
    graph: dict[str, dict[str, int]] = {}
    for name, path in modules.items():
        edges: dict[str, int] = {}
        for target, line in _imports(name, path, modules):
            edges.setdefault(target, line)
        graph[name] = edges
    return graph


def _components(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """Strongly connected components (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work: list[tuple[str, Iterator[str]]] = [(root, iter(graph[root]))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(graph[child])))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                out.append(sorted(component))
    return out


def _describe(component: list[str], graph: dict[str, dict[str, int]]) -> str:
    members = set(component)
    lines = [" <-> ".join(component)]
    for name in component:
        for target, line in sorted(graph[name].items()):
            if target in members:
                lines.append(f"    {name} (line {line}) imports {target}")
    return "\n".join(lines)


def test_the_graph_sees_the_package() -> None:
    graph = _graph()
    for name in ("drrs", "drrs.cli", "drrs.cli.parser"):
        assert name in graph
    assert "drrs.params" in graph["drrs"]
    assert "drrs.cli.parser" in graph["drrs.cli"]


def test_no_import_cycle() -> None:
    graph = _graph()
    cycles = [c for c in _components(graph) if len(c) > 1 or c[0] in graph[c[0]]]
    assert not cycles, "import cycles in the package:\n" + "\n".join(
        _describe(c, graph) for c in cycles
    )


def test_only_the_command_line_imports_the_command_line() -> None:
    graph = _graph()
    cli = f"{PACKAGE}.cli"
    offenders = [
        f"{name} (line {line}) imports {target}"
        for name, edges in sorted(graph.items())
        if name != cli
        and not name.startswith(cli + ".")
        and name not in (f"{PACKAGE}.__main__", f"{PACKAGE}._entry")  # the console script
        for target, line in sorted(edges.items())
        if target == cli or target.startswith(cli + ".")
    ]
    assert not offenders, "modules outside drrs.cli import it:\n" + "\n".join(offenders)
