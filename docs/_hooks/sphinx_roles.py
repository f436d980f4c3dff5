"""Griffe extension: read the package's reST markup in docstrings as Markdown.

The docstrings of ``drrs`` are numpydoc written for Sphinx: they cross-reference
with roles (``:func:`drrs.preset```, ``:class:`~drrs.commands.Step```,
``:meth:`Controller.kernel```, ...) and introduce literal blocks with ``::``.
mkdocstrings renders docstrings as Markdown, where both show as raw text. Rather
than rewrite the docstrings, this extension rewrites each docstring's text once
the package is loaded (``on_package``, before any docstring is parsed):

* a role becomes an autorefs cross-reference ``[`display`][target]`` when its
  target is an object the API pages render. The target is resolved as Sphinx
  does: against the object's class and module and their parents (so
  ``Controller.kernel`` or ``preset`` work where those names are defined or
  imported), then as an absolute path, and ``.name`` or a dotted name also by
  a unique suffix match in the package. It links to the object's canonical
  path. ``~a.b.c`` displays ``c``, ``title <target>`` displays ``title``,
  ``!target`` does not link;
* a role whose target is not rendered anywhere (another package, a private
  or undocumented object, a module without an API page) becomes inline code,
  because autorefs reports an unresolved ``[display][target]`` as a warning,
  which fails ``mkdocs build --strict``;
* ``:math:`x``` becomes ``$x$`` (arithmatex);
* in the type of a numpydoc ``name : type`` line, which is shown as code, a
  role becomes its text;
* a paragraph ending in ``::`` ends in ``:`` (``text ::`` loses it, a lone
  ``::`` line goes), and the indented literal block after it becomes a fenced
  code block (indented to the next multiple of 4 spaces, so that it stays in
  a list item).

"Rendered" mirrors the handler's options in ``mkdocs.yml`` (``filters:
["!^_"]``, no undocumented members, no submodules): an object is rendered when
it is the identifier of a ``::: identifier`` line of a page under ``docs/``, or
a public, documented (non-module) member below one whose options do not say
``members: false``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from griffe import Alias, Extension, Module, Object

DOCS = Path(__file__).resolve().parent.parent
ROLE = re.compile(
    r"(?<![\w`]):(?:py:)?(?P<role>func|class|meth|mod|data|attr|exc|obj|const|math):"
    r"`(?P<body>[^`]+)`(?!`)"
)
DIRECTIVE = re.compile(r"^::: *(?P<ident>[\w.]+)[ \t]*\n(?P<opts>(?:[ \t]+\S.*\n?)*)", re.MULTILINE)
TYPE_LINE = re.compile(r"^(\s*\*{0,2}\w+(?:, \*{0,2}\w+)* : )(.*)$", re.MULTILINE)
FENCE = re.compile(r"^\s*(```|~~~)")


def rendered_identifiers(docs: Path = DOCS) -> dict[str, bool]:
    """The identifiers of the site's ``:::`` lines, each with whether its members show."""
    out: dict[str, bool] = {}
    for page in docs.rglob("*.md"):
        if "_hooks" in page.parts:
            continue
        for m in DIRECTIVE.finditer(page.read_text(encoding="utf-8")):
            members = not re.search(r"^\s*members:\s*(false|\[\s*\])\s*$", m["opts"], re.MULTILINE)
            out[m["ident"]] = out.get(m["ident"], False) or members
    return out


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def literal_blocks(text: str) -> list[tuple[str, bool]]:
    """Split ``text`` into ``(chunk, is_code)`` pieces, ``::`` literal blocks turned into fences."""
    lines = text.split("\n")
    pieces: list[tuple[str, bool]] = []
    prose: list[str] = []

    def flush() -> None:
        if prose:
            pieces.append(("\n".join(prose), False))
            prose.clear()

    i = 0
    while i < len(lines):
        line = lines[i]
        if FENCE.match(line):  # an existing fence: kept as it is
            flush()
            j = i + 1
            while j < len(lines) and not FENCE.match(lines[j]):
                j += 1
            pieces.append(("\n".join(lines[i : j + 1]), True))
            i = j + 1
            continue
        if not line.rstrip().endswith("::") or line.lstrip().startswith(">>>"):
            prose.append(line)
            i += 1
            continue
        base = _indent(line)
        head = line.rstrip()[:-2]
        if head.strip() == "":
            head = ""
        elif head.endswith((" ", "\t")):
            head = head.rstrip()
        else:
            head += ":"
        if head:
            prose.append(head)
        j = i + 1
        while j < len(lines) and not lines[j].strip():
            j += 1
        end = j
        while end < len(lines) and (not lines[end].strip() or _indent(lines[end]) > base):
            end += 1
        while end > j and not lines[end - 1].strip():
            end -= 1
        if end == j:  # no indented block follows: only the marker changes
            i += 1
            continue
        block = lines[j:end]
        cut = min(_indent(b) for b in block if b.strip())
        pad = " " * (-(-base // 4) * 4)  # Markdown nests by 4: a list item's ``1. `` text is at 3
        prose.append("")
        flush()
        fenced = [
            f"{pad}```text",
            *(pad + b[cut:] if b.strip() else "" for b in block),
            f"{pad}```",
        ]
        pieces.append(("\n".join(fenced), True))
        prose.append("")
        i = end
    flush()
    return pieces


class SphinxRoles(Extension):
    """Rewrite reST roles and ``::`` literal blocks in every docstring of a loaded package."""

    def __init__(self) -> None:
        super().__init__()
        self.rendered = rendered_identifiers()
        self.unresolved: list[tuple[str, str]] = []  # (object path, role text), for debugging

    def on_package(self, *, pkg: Module, loader: Any = None, **kwargs: Any) -> None:
        """Rewrite the docstring of every object of ``pkg``, once the package is loaded."""
        self._root = pkg
        self._collection = loader.modules_collection if loader is not None else {pkg.name: pkg}
        self._all = list(self._objects(pkg))
        for obj in self._objects(pkg):
            if obj.docstring is not None:
                obj.docstring.value = self.convert(obj.docstring.value, obj)
                obj.docstring.__dict__.pop("parsed", None)  # drop a cached parse, if any

    def _objects(self, obj: Object):
        yield obj
        for member in obj.members.values():
            if not isinstance(member, Alias):
                yield from self._objects(member)

    def convert(self, text: str, obj: Object) -> str:
        """The docstring ``text`` of ``obj`` with its roles and literal blocks rewritten."""
        # The type of a numpydoc ``name : type`` line shows as code: a role there keeps its text.
        text = TYPE_LINE.sub(lambda m: m[1] + ROLE.sub(lambda r: _display(r)[0], m[2]), text)
        return "".join(
            chunk if code else ROLE.sub(lambda m: self._role(m, obj), chunk)
            for chunk, code in _joined(text)
        )

    def _role(self, m: re.Match, obj: Object) -> str:
        if m["role"] == "math":
            return f"${' '.join(m['body'].split())}$"
        display, target = _display(m)
        code = f"`{display}`"
        if target.startswith("!"):
            return code
        found = self.resolve(target, obj)
        if found is None or not self.is_rendered(found):
            self.unresolved.append((obj.path, m[0]))
            return code
        return f"[{code}][{found.path}]"

    def resolve(self, target: str, obj: Object) -> Object | None:
        """The object ``target`` names, seen from ``obj``'s scopes, or ``None``."""
        relative = target.startswith(".")
        name = target.lstrip(".")
        scope: Object | None = obj if (obj.is_class or obj.is_module) else obj.parent
        while scope is not None:
            if (found := _lookup(scope, name)) is not None:
                return found
            scope = scope.parent
        if (found := _lookup(self._collection, name)) is not None:
            return found
        # ``.kernel``, or ``Controller.kernel`` where ``Controller`` is not imported
        if relative or "." in name:
            hits = [o for o in self._all if o.path.endswith("." + name)]
            if len(hits) == 1:
                return hits[0]
        return None

    def is_rendered(self, obj: Object) -> bool:
        """Whether the API pages render ``obj`` (under its own path)."""
        chain: list[Object] = []
        current: Object | None = obj
        while current is not None:
            if current.path in self.rendered:
                if current is obj:
                    return True
                return self.rendered[current.path] and all(
                    not o.is_module and not o.name.startswith("_") and o.has_docstrings
                    for o in chain
                )
            chain.append(current)
            current = current.parent
        return False


def _display(m: re.Match) -> tuple[str, str]:
    """The text a role shows and the target it names (``!`` kept: no link)."""
    body = " ".join(m["body"].split())
    title = re.match(r"(?P<title>.+?)\s*<(?P<target>[^<>]+)>$", body)
    if title:
        display, target = title["title"], title["target"]
    else:
        target, display = body, body.lstrip("~!")
        if body.startswith("~"):
            display = display.rsplit(".", 1)[-1]
    target = target.lstrip("~")
    return display, target[:-2] if target.endswith("()") else target


def _joined(text: str) -> list[tuple[str, bool]]:
    """``literal_blocks`` with the newlines between pieces restored."""
    pieces = literal_blocks(text)
    return [
        (chunk + ("\n" if k < len(pieces) - 1 else ""), code)
        for k, (chunk, code) in enumerate(pieces)
    ]


def _lookup(scope: Any, name: str) -> Object | None:
    try:
        found = scope[name]
        while isinstance(found, Alias):
            found = found.final_target
    except Exception:
        return None
    return found if isinstance(found, Object) else None
