"""The documentation site: a strict build (links and anchors checked) and runnable tutorials."""

import importlib.util
import inspect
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
BLOCK = re.compile(
    r"(?:<!-- requires: (?P<req>[\w-]+) -->\s*\n)?```(?P<lang>python|bash)\n(?P<code>.*?)```",
    re.DOTALL,
)


def _env():
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", MPLBACKEND="Agg")
    env.pop("PYTHONPATH", None)
    return env


def test_site_builds_strict(tmp_path):
    site = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f", str(ROOT / "mkdocs.yml"),
         "-d", str(site)],
        capture_output=True, text=True, env=_env(), cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    api = (site / "api" / "simulation" / "index.html").read_text()
    assert "drrs.simulation.simulate" in api
    assert "Raises" in api  # numpydoc sections rendered
    for tut in TUTORIALS:
        assert (site / "tutorials" / tut.stem / "index.html").is_file()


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


def _script(page):
    """The page's code as one Python script, and the requirements it lacks.

    Shell lines (``drrs ...``) become calls of :func:`drrs.cli.main` in the
    same process; the whole runs under ``if __name__ == "__main__":``, as the
    worker processes of ``drrs paper`` and Dask import the main module.
    """
    lines = ["from drrs.cli import main as _drrs"]
    skipped = []
    n_python = 0
    for m in BLOCK.finditer(page.read_text()):
        req, lang, code = m.group("req"), m.group("lang"), m.group("code")
        if req and not _requirement_met(req):
            skipped.append(req)
            continue
        if lang == "python":
            n_python += 1
            lines.append(code)
            continue
        for cmd in code.strip().splitlines():
            argv = shlex.split(cmd)
            assert argv[0] == "drrs", f"{page.name}: shell lines must be drrs commands: {cmd}"
            lines.append(f"assert _drrs({argv[1:]!r}) == 0, {cmd!r}")
    body = textwrap.indent("\n".join(lines), "    ")
    return 'if __name__ == "__main__":\n' + body + "\n", n_python, skipped


@pytest.mark.parametrize("page", TUTORIALS, ids=lambda p: p.stem)
def test_tutorial_runs_as_written(page, tmp_path):
    script, n_python, skipped = _script(page)
    if n_python == 0 and skipped:
        pytest.skip(f"{page.name} needs {', '.join(skipped)}")
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    path = tmp_path / "tutorial.py"
    path.write_text(script)
    proc = subprocess.run(
        [sys.executable, str(path)], capture_output=True, text=True, cwd=tmp_path, env=_env(),
        timeout=180,
    )  # fmt: skip
    assert proc.returncode == 0, (proc.stdout[-2000:], proc.stderr[-4000:])
