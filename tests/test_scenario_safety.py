"""A scenario file is data: no endpoint, no write outside --out, no overwrite, the CLI's limits."""

import functools
import os
import re
import socket
from pathlib import Path

import pytest

import drrs.montecarlo
import drrs.sampled
import drrs.scenario.run
import drrs.simulation
from drrs.cli import main
from drrs.errors import ConfigError
from drrs.scenario import load_scenario, run_scenario


def _write(folder: Path, text: str, name: str = "s.toml") -> Path:
    p = folder / name
    p.write_text(text)
    return p


def _listing(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: a file's bytes, a symlink's target, a folder's mark."""
    out: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        key = str(p.relative_to(folder))
        if p.is_symlink():
            out[key] = "-> " + os.readlink(p)
        elif p.is_dir():
            out[key] = "dir"
        else:
            out[key] = p.read_bytes()
    return out


def _one_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


@pytest.fixture
def no_work(monkeypatch):
    """Every entry point of a run or a study fails the test if it is entered."""

    def refuse(module, name):
        @functools.wraps(getattr(module, name))  # the signature the checks read
        def entered(*args, **kwargs):
            raise AssertionError(f"{name} was entered")

        monkeypatch.setattr(module, name, entered)

    refuse(drrs.simulation, "simulate")
    refuse(drrs.sampled, "simulate_sampled")
    refuse(drrs.montecarlo, "run_study")
    refuse(drrs.montecarlo.study, "run_study")
    # the names the scenario runner holds itself
    for name in ("simulate", "simulate_sampled", "run_study"):
        refuse(drrs.scenario.run, name)


@pytest.fixture
def no_network(monkeypatch):
    """A Dask client or any socket connection fails the test."""
    import distributed

    def connect(*args, **kwargs):
        raise AssertionError("a connection was opened")

    monkeypatch.setattr(distributed, "Client", connect)
    monkeypatch.setattr(socket, "create_connection", connect)
    monkeypatch.setattr(socket.socket, "connect", connect)


# --- 1. a file never names an endpoint ------------------------------------------------


@pytest.mark.parametrize(
    ("text", "sets"),
    [
        ('kind = "montecarlo"\nn = 2\nscheduler = "tcp://203.0.113.7:8786"\n', []),
        ('kind = "montecarlo"\nn = 2\nscheduler = "local"\n', []),
        ('kind = "montecarlo"\nn = 2\n', ["scheduler=tcp://203.0.113.7:8786"]),
        ('duration = 1\nscheduler = "tcp://203.0.113.7:8786"\n', []),
    ],
)
def test_a_scheduler_in_the_file_is_refused(tmp_path, capsys, no_work, no_network, text, sets):
    path = _write(tmp_path, text)
    argv = ["run-scenario", str(path), "--out", str(tmp_path / "out")]
    argv += [a for s in sets for a in ("--set", s)]
    assert main(argv) == 2
    err = _one_error(capsys)
    assert "scheduler: a scenario file does not choose the Dask scheduler" in err
    assert "--scheduler tcp://" in err
    assert not (tmp_path / "out").exists()
    with pytest.raises(ConfigError, match="scheduler"):
        load_scenario(path, sets)


def test_the_scheduler_comes_from_the_command_line(tmp_path, capsys, monkeypatch, no_network):
    seen = {}

    def study(**kwargs):
        seen.update(kwargs)
        return {"controller": kwargs["controller"], "successes": 1, "n": kwargs["n"]}

    monkeypatch.setattr(drrs.scenario.run, "run_study", study)
    path = _write(tmp_path, 'kind = "montecarlo"\nn = 1\n')
    argv = ["run-scenario", str(path), "--out", str(tmp_path / "out")]
    assert main([*argv, "--scheduler", "local"]) == 0
    assert seen["scheduler"] == "local"
    assert main(argv) == 0
    assert seen["scheduler"] is None
    # From Python, the same.
    run_scenario(load_scenario(path), tmp_path / "out", scheduler="local")
    assert seen["scheduler"] == "local"
    capsys.readouterr()
    # A run has no scheduler to give.
    run = _write(tmp_path, "duration = 1\n", "run.toml")
    assert main(["run-scenario", str(run), "--scheduler", "local", "--out", str(tmp_path)]) == 2
    assert "--scheduler applies to a montecarlo scenario" in _one_error(capsys)


# --- 2. every output inside --out -----------------------------------------------------


@pytest.mark.parametrize(
    ("table", "key", "name"),
    [
        ("[output]\ncsv", "output.csv", "ABSOLUTE"),
        ("[output]\ncsv", "output.csv", "../victim.csv"),
        ("[output]\nfigure", "output.figure", "sub/../../victim.pdf"),
        ("[output]\ncsv", "output.csv", "a\\nb.csv"),
        ("[output]\ncsv", "output.csv", "a\\u0000b.csv"),
        ("[output]\ncsv", "output.csv", "~/victim.csv"),
        ('kind = "montecarlo"\n[output]\njson', "output.json", "../victim.json"),
        ('kind = "montecarlo"\n[output]\nfigure', "output.figure", "ABSOLUTE"),
        ('kind = "montecarlo"\nstore', "store", "../victim.sqlite"),
        ('kind = "montecarlo"\nstore', "store", "ABSOLUTE"),
    ],
)
def test_a_name_leading_out_is_refused(tmp_path, capsys, no_work, table, key, name):
    suffix = {"output.csv": ".csv", "output.json": ".json", "store": ".sqlite"}.get(key, ".png")
    if name == "ABSOLUTE":
        name = str(tmp_path / f"victim{suffix}")
    folder = tmp_path / "folder"
    folder.mkdir()
    path = _write(tmp_path, f'{table} = "{name}"\n')
    before = _listing(tmp_path)
    assert main(["run-scenario", str(path), "--out", str(folder / "out")]) == 2
    err = _one_error(capsys)
    assert f": {key}: " in err
    assert "--out" in err
    assert _listing(tmp_path) == before


@pytest.mark.parametrize("kind", ["folder", "file", "store"])
def test_a_symlink_leading_out_is_refused(tmp_path, capsys, no_work, kind):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "victim.csv").write_text("precious\n")
    out = tmp_path / "out"
    out.mkdir()
    if kind == "folder":
        (out / "link").symlink_to(outside, target_is_directory=True)
        text, key = '[output]\ncsv = "link/victim.csv"\n', "output.csv"
    elif kind == "file":
        (out / "run.csv").symlink_to(outside / "victim.csv")
        text, key = '[output]\ncsv = "run.csv"\n', "output.csv"
    else:
        (out / "link").symlink_to(outside, target_is_directory=True)
        text, key = 'kind = "montecarlo"\nstore = "link/s.sqlite"\n', "store"
    path = _write(tmp_path, text)
    before = _listing(tmp_path)
    # Even --overwrite does not write through a symlink leading out.
    for extra in ([], ["--overwrite"]):
        assert main(["run-scenario", str(path), "--out", str(out), *extra]) == 2
        err = _one_error(capsys)
        assert f": {key} " in err
        assert "leads outside the --out folder" in err
        assert _listing(tmp_path) == before


def test_a_symlink_staying_inside_is_accepted(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "real").mkdir(parents=True)
    (out / "link").symlink_to(out / "real", target_is_directory=True)
    path = _write(tmp_path, 'duration = 0.2\n[output]\ncsv = "link/run.csv"\n')
    assert main(["run-scenario", "--explore", "--explore", str(path), "--out", str(out)]) == 0
    assert (out / "real" / "run.csv").is_file()


# --- 3. nothing existing is replaced without --overwrite ------------------------------

OLD = b"precious, not to be replaced\n"


@pytest.mark.parametrize(
    ("text", "existing"),
    [
        ('duration = 0.2\n[output]\ncsv = "victim.csv"\nfigure = "victim.png"\n', "victim.csv"),
        ('duration = 0.2\n[output]\ncsv = "victim.csv"\n', "victim.csv.json"),
        ('duration = 0.2\n[output]\nfigure = "victim.png"\n', "victim.png"),
        ('duration = 0.2\n[output]\nfigure = "victim.svg"\n', "victim.svg"),
        ('duration = 0.2\n[output]\nfigure = "sub/victim.pdf"\n', "sub/victim.pdf"),
        ('kind = "montecarlo"\nn = 1\n[output]\njson = "victim.json"\n', "victim.json"),
        ('kind = "montecarlo"\nn = 1\n[output]\nfigure = "victim.pdf"\n', "victim.pdf"),
        ('kind = "montecarlo"\nn = 1\nstore = "victim.csv"\n', "victim.csv"),
    ],
)
def test_an_existing_file_is_kept_without_overwrite(tmp_path, capsys, no_work, text, existing):
    out = tmp_path / "out"
    (out / existing).parent.mkdir(parents=True)
    (out / existing).write_bytes(OLD)
    path = _write(tmp_path, text)
    before = _listing(tmp_path)
    assert main(["run-scenario", str(path), "--out", str(out)]) == 2
    err = _one_error(capsys)
    assert "exists" in err
    assert "--overwrite" in err
    assert _listing(tmp_path) == before
    with pytest.raises(ConfigError, match="exists"):
        run_scenario(load_scenario(path), out)
    assert _listing(tmp_path) == before


@pytest.mark.parametrize("figure", ["png", "svg", "pdf"])
def test_overwrite_replaces_every_file_of_a_run(tmp_path, capsys, figure):
    out = tmp_path / "out"
    out.mkdir()
    names = ["victim.csv", "victim.csv.json", f"victim.{figure}"]
    for name in names:
        (out / name).write_bytes(OLD)
    path = _write(
        tmp_path, f'duration = 0.2\n[output]\ncsv = "victim.csv"\nfigure = "victim.{figure}"\n'
    )
    assert (
        main(
            ["run-scenario", "--explore", "--explore", str(path), "--out", str(out), "--overwrite"]
        )
        == 0
    )
    for name in names:
        data = (out / name).read_bytes()
        assert data != OLD, name
        assert len(data) > 100, name
    assert sorted(p.name for p in out.iterdir()) == sorted(names)


def test_overwrite_replaces_every_file_of_a_study(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    names = ["victim.json", "victim.svg", "victim.sqlite"]
    for name in names:
        (out / name).write_bytes(OLD)
    path = _write(
        tmp_path,
        'kind = "montecarlo"\nn = 1\nstore = "victim.sqlite"\n[controller]\nname = "oracle"\n'
        '[output]\njson = "victim.json"\nfigure = "victim.svg"\n',
    )
    assert main(["run-scenario", str(path), "--out", str(out)]) == 2
    assert "exists" in _one_error(capsys)
    assert main(["run-scenario", str(path), "--out", str(out), "--overwrite"]) == 0
    for name in names:
        assert (out / name).read_bytes() != OLD, name
    assert (out / "victim.sqlite").read_bytes().startswith(b"SQLite format 3\x00")
    # The store it wrote is resumed by the same scenario; the other files need --overwrite.
    (out / "victim.json").unlink()
    (out / "victim.svg").unlink()
    assert main(["run-scenario", str(path), "--out", str(out)]) == 0


# --- 4. the command line's limits apply to the file -----------------------------------

_LIMIT = re.compile(r"this run (needs about \S+ \S+ of memory|would take about)")


def _limit_class(err: str) -> str:
    m = _LIMIT.search(err)
    assert m, err
    return m.group(1).split(" about")[0]


@pytest.mark.parametrize(
    ("text", "cli"),
    [
        ('kind = "montecarlo"\nn = 1000000000\n', ["montecarlo", "--n", "1000000000"]),
        (
            'kind = "montecarlo"\nn = 200000\ndt = 1e-5\n',
            ["montecarlo", "--n", "200000", "--dt", "1e-5"],
        ),
        (
            'kind = "montecarlo"\nn = 500000\nrate = 10000\n',
            ["montecarlo", "--n", "500000", "--rate", "10000"],
        ),
        ("duration = 1e9\n", ["simulate", "--duration", "1e9"]),
        ("dt = 1e-9\noutput_dt = 1e-9\n", ["simulate", "--dt", "1e-9", "--output-dt", "1e-9"]),
        ("rate = 1e10\noutput_dt = 0.01\n", ["simulate", "--rate", "1e10"]),
    ],
    ids=["mc-n", "mc-dt", "mc-rate", "run-duration", "run-dt", "run-rate"],
)
def test_the_command_lines_limits_apply(tmp_path, capsys, no_work, text, cli):
    out_cli = "x.json" if cli[0] == "montecarlo" else "x.csv"
    assert main([*cli, "--quiet", "--out", str(tmp_path / out_cli)]) == 2
    expected = _limit_class(_one_error(capsys))
    path = _write(tmp_path, text)
    before = _listing(tmp_path)
    assert main(["run-scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    err = _one_error(capsys)
    assert err.startswith(f"drrs run-scenario: error: {path}: this run ")
    assert _limit_class(err) == expected
    assert _listing(tmp_path) == before
    with pytest.raises(ConfigError, match="this run"):
        load_scenario(path)


def test_a_study_of_a_billion_plants_is_refused_from_python_too(tmp_path, no_work):
    path = _write(tmp_path, 'kind = "montecarlo"\nn = 1000000000\njobs = 100000\n')
    with pytest.raises(ConfigError, match=r"needs about .* of memory.*lower n"):
        load_scenario(path)


def test_jobs_from_a_file_are_at_most_the_cores(tmp_path):
    path = _write(tmp_path, 'kind = "montecarlo"\nn = 1\njobs = 100000\n')
    assert load_scenario(path).settings["jobs"] == (os.cpu_count() or 1)


def test_output_dt_below_dt_is_refused_as_on_the_command_line(tmp_path, capsys, no_work):
    path = _write(tmp_path, "dt = 0.02\noutput_dt = 0.01\n")
    assert main(["run-scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    assert ":2: output_dt: 0.01 s must not be smaller than dt 0.02 s" in _one_error(capsys)
