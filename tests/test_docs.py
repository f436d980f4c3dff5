"""The documentation site and the code the README and the docs print.

The site builds strictly with no warning, and no raw Sphinx markup reaches its
pages. Every ```python block of ``README.md`` and of the pages under ``docs/``
runs as written (one script a page, in a temporary folder); the tutorials'
``drrs ...`` shell lines run too. Every other command line the pages print
(```bash, ```sh, ```console blocks and 4-space indented blocks that start with
a command) is checked without running it: ``drrs ...`` lines are parsed by the
command line's own parser, other programs' lines name scripts, modules and
extras that exist. ``$ ...`` transcripts run and print what the page shows.

Markers, on the line before a block: ``<!-- requires: NAME -->`` (run only
when the requirement is met) and ``<!-- not-run: reason -->`` (a block too
long to run; its shell lines are still checked). A ```text block is a usage
synopsis or output, not a command, and is not checked.
"""

import contextlib
import html.parser
import importlib.util
import inspect
import io
import os
import re
import shlex
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("mkdocs")
pytest.importorskip("material")
pytest.importorskip("mkdocstrings")

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
TUTORIALS = sorted((DOCS / "tutorials").glob("*.md"))
PAGES = [ROOT / "README.md", *sorted(p for p in DOCS.rglob("*.md") if "_hooks" not in p.parts)]
OPEN_FENCE = re.compile(r"^(?P<indent>[ \t]*)(?P<fence>```|~~~)(?P<lang>[\w-]*)")
MARKER = re.compile(r"<!-- (?P<kind>requires|not-run): (?P<arg>.*?) -->\s*$")
SHELL_LANGS = {"bash", "sh", "shell", "console"}
COMMAND_START = re.compile(r"^(\$ |drrs |python3? |\.venv/bin/|PYTHONPATH=)")
RAW_ROLE = re.compile(r":(func|class|meth|mod|data|attr|exc|obj):")


def _page_id(page):
    return str(page.relative_to(ROOT)).removeprefix("docs/").removesuffix(".md")


def _env():
    # The scripts import the package of this checkout, whatever is installed.
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", MPLBACKEND="Agg", PYTHONPATH=str(ROOT / "src"))
    return env


class _SiteText(html.parser.HTMLParser):
    """A page's text outside code, and the text of each of its paragraphs."""

    def __init__(self):
        super().__init__()
        self.text, self.paragraphs, self._code, self._p = [], [], 0, None

    def handle_starttag(self, tag, attrs):
        if tag in ("code", "pre", "script", "style"):
            self._code += 1
        elif tag == "p":
            self._p = []

    def handle_endtag(self, tag):
        if tag in ("code", "pre", "script", "style"):
            self._code -= 1
        elif tag == "p" and self._p is not None:
            self.paragraphs.append("".join(self._p))
            self._p = None

    def handle_data(self, data):
        if self._p is not None:
            self._p.append(data)
        if not self._code:
            self.text.append(data)


def test_site_builds_strict(tmp_path):
    site = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
         "-d", str(site)],
        capture_output=True, text=True, env=_env(), cwd=ROOT, timeout=120,
    )  # fmt: skip
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-3000:]
    warnings = [line for line in log.splitlines() if "WARNING" in line]
    assert not warnings, "\n".join(warnings)
    api = (site / "api" / "simulation" / "index.html").read_text()
    assert "drrs.simulation.simulate" in api
    assert "Raises" in api  # numpydoc sections rendered
    assert 'href="../plant/#drrs.model"' in api  # a role, :mod:`drrs.model`, became a link
    for tut in TUTORIALS:
        assert (site / "tutorials" / tut.stem / "index.html").is_file()
    raw = []
    for page in sorted(site.rglob("*.html")):
        parsed = _SiteText()
        parsed.feed(page.read_text())
        where = page.relative_to(site)
        text = "".join(parsed.text)
        for m in RAW_ROLE.finditer(text):
            raw.append(f"{where}: ...{text[max(m.start() - 60, 0) : m.end() + 40]!r}")
        for p in parsed.paragraphs:
            if p.rstrip().endswith("::"):
                raw.append(f"{where}: a paragraph ends in '::': {p[-100:]!r}")
    assert not raw, "raw Sphinx markup in the site:\n" + "\n".join(raw[:40])


def _nav_pages(nav):
    for item in nav:
        for v in item.values() if isinstance(item, dict) else [item]:
            if isinstance(v, list):
                yield from _nav_pages(v)
            else:
                yield v


def test_nav_lists_existing_pages_and_every_page():
    import yaml

    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    pages = set(_nav_pages(config["nav"]))
    assert all((DOCS / p).is_file() for p in pages)
    on_disk = {str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md") if "_hooks" not in p.parts}
    optional = {"model.md", "ecosystem.md"}
    assert on_disk - optional <= pages


def test_optional_pages_join_the_nav_when_present(tmp_path):
    spec = importlib.util.spec_from_file_location("nav_hook", DOCS / "_hooks" / "nav.py")
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    (tmp_path / "model.md").write_text("# Model\n")
    config = {"docs_dir": str(tmp_path), "nav": [{"Home": "index.md"}]}
    hook.on_config(config)
    assert config["nav"] == [{"Home": "index.md"}, {"The plant model": "model.md"}]
    hook.on_config(config)  # already listed: not added twice
    assert len(config["nav"]) == 2


def _requirement_met(req):
    if req == "simulate-plant":
        import drrs

        return "plant" in inspect.signature(drrs.simulate).parameters
    if req == "gymnasium-env":
        if importlib.util.find_spec("gymnasium") is None:
            return False
        try:
            import drrs.envs  # registers drrs/DRRS-v0
        except ImportError:
            return False
        import gymnasium

        return "drrs/DRRS-v0" in gymnasium.registry
    raise AssertionError(f"unknown requirement {req!r}")


def _blocks(page):
    """The page's code blocks: ``(lang, code, marker, line)``, ``marker`` a ``(kind, arg)`` or None.

    Fenced blocks keep their language (``""`` when none); a 4-space indented
    block whose first line starts with a command is a ``"shell"`` block.
    """
    lines = page.read_text().splitlines()
    out = []

    def marker(k):
        j = k - 1
        while j >= 0 and not lines[j].strip():
            j -= 1
        m = MARKER.search(lines[j]) if j >= 0 else None
        return (m["kind"], m["arg"]) if m else None

    i = 0
    while i < len(lines):
        fence = OPEN_FENCE.match(lines[i])
        if fence:
            j = i + 1
            while j < len(lines) and lines[j].strip() != fence["fence"]:
                j += 1
            code = textwrap.dedent("\n".join(lines[i + 1 : j]))
            out.append((fence["lang"], code + "\n", marker(i), i + 1))
            i = j + 1
            continue
        if lines[i].startswith("    ") and (i == 0 or not lines[i - 1].strip()):
            j = i
            while j < len(lines) and (lines[j].startswith("    ") or not lines[j].strip()):
                j += 1
            code = textwrap.dedent("\n".join(lines[i:j])).strip("\n")
            if COMMAND_START.match(code):
                out.append(("shell", code + "\n", marker(i), i + 1))
            i = j
            continue
        i += 1
    return out


def _script(page):
    """The page's Python code as one script, and the requirements it lacks.

    In a tutorial, shell lines (``drrs ...``) become calls of
    :func:`drrs.cli.main` in the same process; the whole runs under ``if
    __name__ == "__main__":``, as the worker processes of ``drrs paper`` and
    Dask import the main module.
    """
    lines = ["from drrs.cli import main as _drrs"]
    skipped = []
    n_python = 0
    for lang, code, marker, _ in _blocks(page):
        if marker and marker[0] == "requires" and not _requirement_met(marker[1]):
            skipped.append(marker[1])
            continue
        if marker and marker[0] == "not-run":
            continue
        if lang == "python":
            n_python += 1
            lines.append(code)
        elif lang in SHELL_LANGS and page in TUTORIALS:
            for cmd in code.strip().splitlines():
                argv = shlex.split(cmd)
                assert argv[0] == "drrs", f"{page.name}: shell lines must be drrs commands: {cmd}"
                lines.append(f"assert _drrs({argv[1:]!r}) == 0, {cmd!r}")
    body = textwrap.indent("\n".join(lines), "    ")
    return 'if __name__ == "__main__":\n' + body + "\n", n_python, skipped


RUN_PAGES = [p for p in PAGES if any(b[0] == "python" for b in _blocks(p)) or p in TUTORIALS]


@pytest.mark.parametrize("page", RUN_PAGES, ids=_page_id)
def test_page_runs_as_written(page, tmp_path):
    script, n_python, skipped = _script(page)
    if n_python == 0 and skipped:
        pytest.skip(f"{page.name} needs {', '.join(skipped)}")
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    path = tmp_path / "page.py"
    path.write_text(script)
    proc = subprocess.run(
        [sys.executable, str(path)], capture_output=True, text=True, cwd=tmp_path, env=_env(),
        timeout=180,
    )  # fmt: skip
    assert proc.returncode == 0, (proc.stdout[-2000:], proc.stderr[-4000:])


def _shell_lines(code):
    """``(command, output lines)`` of a shell block, with a line that ends in a
    backslash or is followed by an indented one joined to the next.

    In a transcript (lines starting with ``$ ``) the other lines are the
    output of the command before them; elsewhere every line but a comment is
    a command.
    """
    joined = re.sub(r"\\\n[ \t]*|\n[ \t]+(?=\S)", " ", code).splitlines()
    if any(line.startswith("$ ") for line in joined):
        out = []
        for line in joined:
            if line.startswith("$ "):
                out.append((line[2:], []))
            elif out and line.strip():
                out[-1][1].append(line)
        return out
    return [(line, None) for line in joined if line.strip() and not line.lstrip().startswith("#")]


def _variants(line):
    """A line's words with its optional ``[...]`` parts left out, and with them in.

    In an optional part, ``a|b`` stands for its first choice.
    """
    without = re.sub(r"\s*\[[^\[\]]*\]", "", line)

    def first_choices(m):
        return " ".join(w.split("|")[0] for w in m[1].split())

    with_ = re.sub(r"\[([^\[\]]*)\]", first_choices, line)
    return [shlex.split(v, comments=True) for v in dict.fromkeys([without, with_])]


def _parse_drrs(argv):
    """The error ``drrs`` prints for ``argv``, or None when the parser takes it."""
    from drrs.cli.parser import build_parser, join_vector_values

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            build_parser().parse_args(join_vector_values(argv))
    except SystemExit as exc:
        return f"exit {exc.code}: {err.getvalue().strip()}"
    return None


def _extras():
    """The extras ``pyproject.toml`` defines (no ``tomllib`` before Python 3.11)."""
    text = (ROOT / "pyproject.toml").read_text()
    section = text.split("[project.optional-dependencies]", 1)[1].split("\n[", 1)[0]
    return set(re.findall(r"^([\w-]+) = \[", section, re.MULTILINE))


def _check_command(words, previous):
    """What is wrong with one simple command (a list of words), or None.

    ``previous`` is the last ``drrs`` command of the block, which a ``...``
    word stands for (``drrs simulate ... --rate 100``).
    """
    while words and re.match(r"^[A-Z_]+=", words[0]):
        name, _, value = words.pop(0).partition("=")
        if name == "PYTHONPATH" and not (ROOT / value).exists():
            return f"PYTHONPATH={value}: no such folder"
    prog, args = Path(words[0]).name, words[1:]
    if prog == "drrs":
        if "..." in args:
            assert previous, "'...' with no command before it"
            i = args.index("...")
            args = [*args[:i], *previous[1 + i :], *args[i + 1 :]]  # the words before "..." repeat

        return _parse_drrs(args)
    if prog in ("python", "python3"):
        if args[:1] == ["-m"]:
            if args[1] == "venv":
                return None if len(args) == 3 else "python -m venv DIR"
            return None if importlib.util.find_spec(args[1]) else f"no module {args[1]}"
        script = ROOT / args[0]
        if not script.is_file():
            return f"no script {args[0]}"
        text = script.read_text()  # and that of the helper modules beside it that it imports
        for name in re.findall(r"^\s*(?:from|import) (\w+)", text, re.MULTILINE):
            if (script.parent / f"{name}.py").is_file():
                text += (script.parent / f"{name}.py").read_text()
        options = [w.split("=")[0] for w in args[1:] if w.startswith("--")]
        missing = [o for o in options if f'"{o}"' not in text]
        return f"{args[0]} has no option {', '.join(missing)}" if missing else None
    if prog == "pip":
        if args[:2] != ["install", "-e"]:
            return "pip: only 'pip install -e SPEC' is checked"
        spec = args[2]
        extras = set(re.findall(r"[\w-]+", spec.partition("[")[2]))
        return f"no extras {extras - _extras()}" if extras - _extras() else None
    if prog == "mkdocs":
        return None if args[:1] == ["build"] and (ROOT / "mkdocs.yml").is_file() else "mkdocs build"
    if prog in ("ruff", "mypy"):
        paths = [a for a in args[1 if prog == "ruff" else 0 :] if not a.startswith("-")]
        missing = [a for a in paths if not (ROOT / a).exists()]
        return f"no such path {missing}" if missing else None
    return f"unknown program {prog}"


SHELL_PAGES = [p for p in PAGES if any(b[0] in SHELL_LANGS | {"shell"} for b in _blocks(p))]


def _check_transcript(argv, output, capsys):
    """What is wrong with a ``$ drrs ...`` line of a transcript: run, it prints ``output``."""
    from drrs.cli import main

    capsys.readouterr()
    code = main(argv)
    printed = capsys.readouterr().err.strip().splitlines()
    expected = 2 if any(": error:" in line for line in output) else 0
    if printed != output or code != expected:
        return f"exit {code}, printed {printed}"
    return None


@pytest.mark.parametrize("page", SHELL_PAGES, ids=_page_id)
def test_page_commands_parse(page, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    errors = []
    for lang, code, _, lineno in _blocks(page):
        if lang not in SHELL_LANGS | {"shell"}:
            continue
        previous = None  # the block's last drrs command, which a "..." stands for
        for line, output in _shell_lines(code):
            for words in _variants(line):
                for command in " ".join(shlex.quote(w) for w in words).split(" '&&' "):
                    simple = shlex.split(command)
                    drrs = Path(simple[0]).name == "drrs"
                    if output is not None and drrs:
                        problem = _check_transcript(simple[1:], output, capsys)
                    else:
                        problem = _check_command(simple, previous)
                    if problem:
                        errors.append(f"line {lineno}: {line}: {problem}")
                    if drrs and "..." not in simple:
                        previous = simple
    assert not errors, "\n".join(errors)
