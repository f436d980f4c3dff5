"""Controllers by name: built-ins, entry points, run-time registration, worker processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import drrs
from drrs.control import registry
from drrs.control.designs import OracleController
from drrs.control.registry import (
    controller_names,
    ensure_registered,
    make_controller,
    register_controller,
    worker_reference,
)
from drrs.errors import ConfigError
from drrs.montecarlo import run_study

SRC = str(Path(drrs.__file__).parents[1])
BUILTINS = ("ctc", "lqr", "oracle", "paper", "pid", "robust")

FAKE_PKG = '''
from drrs.control.designs import OracleController


def make_fake(params, plant="gimbal"):
    """A third-party factory: the oracle under another name."""
    return OracleController(params, plant=plant)
'''


def _fake_distribution(root: Path, entry_points: str) -> Path:
    """An installed distribution ``fake-pkg`` made by hand: a package and its dist-info."""
    (root / "fake_pkg").mkdir(parents=True)
    (root / "fake_pkg" / "__init__.py").write_text(FAKE_PKG)
    info = root / "fake_pkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-pkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(entry_points)
    return root


@pytest.fixture
def clean_registry():
    """Run-time registrations and listed entry points of a test are forgotten after it."""
    before = dict(registry._REGISTERED)
    yield
    registry._REGISTERED.clear()
    registry._REGISTERED.update(before)
    registry.refresh_entry_points()


def _without_name(report):
    out = json.loads(json.dumps(report))
    out.pop("controller")
    for r in out["runs"]:
        r.pop("controller")
    return out


def test_builtins_are_listed_first_and_unknown_names_list_them():
    assert controller_names()[:6] == BUILTINS
    with pytest.raises(ConfigError) as err:
        make_controller("nope", drrs.preset("paper"))
    names = "ctc, lqr, oracle, paper, pid, robust"
    assert f"unknown controller 'nope'; choose one of {names}" in str(err)
    for name in BUILTINS:
        assert worker_reference(name) is None  # any process finds it by name
    with pytest.raises(ConfigError, match="unknown controller 'nope'"):
        worker_reference("nope")


def test_builtins_are_the_declarations_of_the_modules_read_not_imported(tmp_path):
    (tmp_path / "mine.py").write_text(
        'raise RuntimeError("imported")\nCONTROLLERS = {"b_ctl": "make_b", "a_ctl": "make_a"}\n'
    )
    (tmp_path / "typed.py").write_text('CONTROLLERS: dict[str, str] = {"c_ctl": "make_c"}\n')
    (tmp_path / "other.py").write_text("NOT_CONTROLLERS = {'x': 'y'}\n")
    found = registry.declared_controllers(tmp_path, "pkg")
    assert found == {
        "a_ctl": "pkg.mine:make_a",
        "b_ctl": "pkg.mine:make_b",
        "c_ctl": "pkg.typed:make_c",
    }
    assert tuple(registry.BUILTIN) == BUILTINS


def test_entry_points_are_listed_loaded_lazily_and_cannot_shadow_builtins(
    tmp_path, monkeypatch, clean_registry
):
    root = _fake_distribution(
        tmp_path,
        "[drrs.controllers]\n"
        "fake = fake_pkg:make_fake\n"
        "robust = fake_pkg:make_fake\n"
        "broken = fake_pkg:missing\n",
    )
    monkeypatch.syspath_prepend(str(root))
    registry.refresh_entry_points()
    names = controller_names()
    assert names[:6] == BUILTINS
    assert set(names[6:]) == {"fake", "broken"}
    p = drrs.preset("paper")
    fake = make_controller("fake", p, plant="paper")
    assert type(fake) is OracleController
    assert fake.structure == "paper"
    # an entry point named like a built-in is ignored
    assert type(make_controller("robust", p)).__name__ == "RobustController"
    with pytest.raises(ConfigError, match=r"'broken' .*fake_pkg:missing.* cannot be loaded"):
        make_controller("broken", p)
    assert worker_reference("fake") is None


def test_entry_point_controller_runs_on_the_command_line_with_two_jobs(tmp_path):
    root = _fake_distribution(tmp_path / "site", "[drrs.controllers]\nfake = fake_pkg:make_fake\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), SRC]), MPLBACKEND="Agg")
    out = tmp_path / "mc.json"
    argv = ["montecarlo", "--controller", "fake", "--n", "4", "--seed", "5", "--jobs", "2"]
    proc = subprocess.run(
        [sys.executable, "-m", "drrs.cli", *argv, "--quiet", "--out", str(out)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert report["controller"] == "fake"
    assert [r["controller"] for r in report["runs"]] == ["fake"] * 8
    # the fake factory is the oracle: the same runs as the oracle's, in this process
    oracle = run_study(controller="oracle", n=4, seed=5, jobs=1)
    assert _without_name(report) == _without_name(oracle)


def test_run_time_factory_of_a_module_runs_over_two_processes(
    tmp_path, monkeypatch, clean_registry
):
    (tmp_path / "rt_factories.py").write_text(FAKE_PKG)
    monkeypatch.syspath_prepend(str(tmp_path))  # spawned workers get this sys.path
    import rt_factories

    register_controller("rt-oracle", rt_factories.make_fake)
    assert "rt-oracle" in controller_names()
    assert worker_reference("rt-oracle") == "rt_factories:make_fake"
    report = run_study(controller="rt-oracle", n=2, seed=3, jobs=2)
    oracle = run_study(controller="oracle", n=2, seed=3, jobs=1)
    assert report["controller"] == "rt-oracle"
    assert _without_name(report) == _without_name(oracle)


def test_ensure_registered_brings_a_factory_back_from_its_module_path(clean_registry):
    register_controller("again", registry._import("drrs.control.designs:make_oracle"))
    ref = worker_reference("again")
    assert ref == "drrs.control.designs:make_oracle"
    del registry._REGISTERED["again"]  # as in a fresh worker
    with pytest.raises(ConfigError, match="unknown controller 'again'"):
        make_controller("again", drrs.preset("paper"))
    ensure_registered("again", ref)
    assert type(make_controller("again", drrs.preset("paper"))) is OracleController
    ensure_registered("paper", None)  # found by name: nothing to do
    assert "paper" not in registry._REGISTERED


def test_lambda_or_local_factory_over_processes_is_one_clear_line(clean_registry):
    def local(params):
        return OracleController(params)

    register_controller("lam", lambda params: OracleController(params))
    register_controller("local", local)
    for name, what in (("lam", "<lambda>"), ("local", "<locals>")):
        with pytest.raises(ConfigError) as err:
            run_study(controller=name, n=2, seed=1, jobs=2)
        msg = str(err.value)
        assert "\n" not in msg
        assert f"controller {name!r}" in msg
        assert what in msg
        assert "entry point of the group 'drrs.controllers'" in msg
        assert "module-level function" in msg
    # in this process the name is enough
    assert run_study(controller="lam", n=1, seed=1, jobs=1)["n"] == 1


def test_the_command_line_refuses_a_lambda_registered_before_main(tmp_path):
    script = textwrap.dedent(f"""
        import sys
        from drrs.cli import main
        from drrs.control.designs import OracleController, register_controller

        register_controller("lam", lambda params: OracleController(params))
        out = {str(tmp_path / "mc.json")!r}
        sys.exit(main(["montecarlo", "--controller", "lam", "--n", "2", "--jobs", "2",
                       "--quiet", "--out", out]))
    """)
    env = dict(os.environ, PYTHONPATH=SRC, MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=False
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "lambda" in lines[0]
    assert "entry point" in lines[0]
    assert "Traceback" not in proc.stderr


def test_factory_of_any_callable_kind_is_given_the_plant_it_asks_for(clean_registry):
    """A factory asks for ``plant`` by its signature; an unhashable callable object works too."""
    seen: list[str] = []

    class Factory:
        __hash__ = None  # type: ignore[assignment]  # an unhashable callable

        def __call__(self, params, plant="gimbal"):
            seen.append(plant)
            return OracleController(params, plant=plant)

    register_controller("unhashable", Factory())
    register_controller("no-plant", lambda params: OracleController(params))
    params = drrs.preset("paper")
    for _ in range(2):  # the second call reads the remembered answer
        assert isinstance(make_controller("unhashable", params, plant="paper"), OracleController)
        # called with the plant, this factory would raise TypeError
        assert isinstance(make_controller("no-plant", params, plant="paper"), OracleController)
    assert seen == ["paper", "paper"]
