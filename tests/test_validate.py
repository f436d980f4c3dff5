"""Checks made before any work: argument types, numbers, paths, budgets, verdicts."""

import math
import os
import socket
from pathlib import Path

import numpy as np
import pytest

import drrs
from drrs.errors import ConfigError, DrrsError
from drrs.validate import (
    ArgumentTypeError,
    check_arguments,
    check_budget,
    check_output_path,
    check_scheduler,
    estimate_run,
    parse_number,
    parse_vector,
)
from drrs.verdict import EXIT_CODES, errors, judge, verdict

P = drrs.preset("paper")


# --- argument types ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"params": "paper"}, "params must be a drrs.PlantParams (e.g. drrs.preset('paper'))"),
        ({"params": {"J1": 1}}, "params must be a drrs.PlantParams"),
        ({"command": [0.3, 1]}, "command must be a drrs.Command"),
        ({"command": "step:0.3,1"}, "parse_command"),
        ({"controller": 3}, "controller must be a controller name"),
        ({"duration": "20"}, "duration must be a real number, got str '20'"),
        ({"duration": True}, "duration must be a real number"),
        ({"seed": 1.5}, "seed must be an integer"),
        ({"x0": "0,0,0,0"}, "x0 must be four numbers"),
        ({"x0": [0, 0, 0]}, "x0 must be four finite numbers"),
        ({"x0": [0, 0, math.nan, 0]}, "x0 must be four finite numbers"),
        ({"effects": "preset"}, "effects must be a drrs.effects.RigEffects"),
        ({"plant": "real"}, "plant='real': choose one of gimbal, paper"),
        ({"progress": "yes"}, "progress must be True or False"),
        ({"record": 5}, "record must be a file path"),
    ],
)
def test_check_arguments_names_the_argument_once(kwargs, needle):
    with pytest.raises(DrrsError) as info:
        check_arguments(**kwargs)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


def test_type_errors_are_both_drrs_and_type_errors():
    with pytest.raises(TypeError):
        check_arguments(params="paper")
    assert issubclass(ArgumentTypeError, ConfigError)


def test_check_arguments_accepts_good_values():
    check_arguments(
        params=P,
        controller="paper",
        command=drrs.Step([0.3, 1.0]),
        duration=20,
        dt=1e-3,
        output_dt=None,
        x0=np.zeros(4),
        effects=None,
        plant="gimbal",
        seed=np.int64(3),
        progress=True,
        record=Path("x.csv"),
    )


# --- numbers ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("0.785", 0.785),
        ("4e-3", 4e-3),
        ("pi/4", math.pi / 4),
        ("-3*pi/4", -3 * math.pi / 4),
        (" (1 + 2) * -pi ", -3 * math.pi),
        ("PI/2", math.pi / 2),
        ("-(-(2))", 2.0),
    ],
)
def test_parse_number_reads_numbers_and_pi(text, value):
    assert parse_number(text, "--set J1") == pytest.approx(value, rel=1e-15)


@pytest.mark.parametrize(
    "text",
    [
        "9**9**9**9",
        "1e999",
        "(" * 1000,
        "(" * 50 + "1" + ")" * 50,
        "__import__('os')",
        "abc",
        "",
        "1/0",
        "nan",
        "inf",
        "1e308*10",
        "2**10",
        "pi pi",
        "1" * 200,
        "9" * 60,
        "()",
        "+",
    ],
)
def test_parse_number_refuses_at_once_in_one_line(text):
    with pytest.raises(ConfigError) as info:
        parse_number(text, "--set J1")
    msg = str(info.value)
    assert msg.startswith("--set J1")
    assert "\n" not in msg


def test_parse_vector():
    assert parse_vector("0.1, -pi/8,0,0", "--x0", 4) == pytest.approx([0.1, -math.pi / 8, 0, 0])
    for bad in ("0,0,0", "0,,0,0", "0,0,0,0,0", "a,b,c,d"):
        with pytest.raises(ConfigError, match="--x0"):
            parse_vector(bad, "--x0", 4)


# --- output paths ----------------------------------------------------------------------


def test_output_path_checks(tmp_path):
    assert check_output_path(tmp_path / "new" / "deeper" / "a.csv", "--out").name == "a.csv"
    assert not (tmp_path / "new").exists()  # only checked, not created
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(ConfigError, match=r"--out .*file.txt/a.csv.*is not a folder"):
        check_output_path(tmp_path / "file.txt" / "a.csv", "--out")
    with pytest.raises(ConfigError, match="is a folder"):
        check_output_path(tmp_path, "--out")
    with pytest.raises(ConfigError, match=r"must name a \.json file"):
        check_output_path(tmp_path / "a.csv", "--out", suffix=".json")
    with pytest.raises(ConfigError, match="not a regular file"):
        check_output_path("/dev/null", "--out")
    assert list(tmp_path.iterdir()) == [tmp_path / "file.txt"]  # no probe left behind


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_is_refused_naming_the_users_path(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(ConfigError, match=r"--out '.*ro/a.csv': cannot write in folder"):
            check_output_path(ro / "a.csv", "--out")
    finally:
        ro.chmod(0o755)


# --- budgets --------------------------------------------------------------------------


def test_estimate_counts_steps_rows_and_bytes():
    est = estimate_run(duration=20.0, dt=1e-3, output_dt=0.01)
    assert est.steps == 20000
    assert est.rows == 2001
    assert 0.01 < est.seconds < 1.0
    sampled = estimate_run(duration=20.0, dt=1e-3, output_dt=0.01, rate=500.0)
    assert sampled.steps == 10000
    assert sampled.rows == 2001
    assert estimate_run(duration=20.0, dt=1e-3, output_dt=None, rate=500.0).rows == 10001
    # 10 000 periods of 2 us and two substeps of 0.3 us each, compiled; 0.1 ms each
    # on the reference loop (a lower bound of its measured 0.11-1.2 ms)
    from drrs.validate import SECONDS_PER_PERIOD_REFERENCE

    assert sampled.seconds == pytest.approx(10000 * (2e-6 + 2 * 3e-7))
    slow = estimate_run(duration=20.0, dt=1e-3, output_dt=0.01, rate=500.0, engine="reference")
    assert slow.seconds == pytest.approx(10000 * SECONDS_PER_PERIOD_REFERENCE) == 1.0


def test_budget_refuses_with_the_numbers(tmp_path):
    huge = estimate_run(duration=1e6, dt=1e-3, output_dt=0.01)
    with pytest.raises(ConfigError, match=r"needs about 120 GB of memory .* but 8 GB"):
        check_budget(huge, memory=8e9)
    slow = estimate_run(duration=20.0, dt=1e-3, output_dt=0.01, rate=1e10)
    with pytest.raises(ConfigError, match=r"would take about .* days"):
        check_budget(slow, memory=8e9)
    ok = estimate_run(duration=20.0, dt=1e-3, output_dt=0.01)
    assert check_budget(ok, out=tmp_path / "a.csv", memory=8e9) is ok


# --- scheduler addresses --------------------------------------------------------------


def _closed_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_scheduler_addresses():
    assert check_scheduler(None) is None
    assert check_scheduler("none") is None
    assert check_scheduler("local") == "local"
    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen()
        port = srv.getsockname()[1]
        assert check_scheduler(f"127.0.0.1:{port}") == f"tcp://127.0.0.1:{port}"
    for bad, needle in [
        ("foo", "is not a scheduler address"),
        ("http://localhost:8787", "web address (the Dask dashboard?)"),
        ("ftp://h:1", "unknown scheme 'ftp'"),
        ("tcp://host", "is not a scheduler address"),
        ("tcp://h:99999", "is not a scheduler address"),
        (f"tcp://127.0.0.1:{_closed_port()}", "cannot reach the Dask scheduler"),
    ]:
        with pytest.raises(ConfigError, match=bad.replace(".", r"\.")[:3]) as info:
            check_scheduler(bad)
        assert needle in str(info.value), (bad, str(info.value))


# --- verdicts -------------------------------------------------------------------------


def test_errors_against_the_command():
    t = np.linspace(0.0, 10.0, 11)
    r = np.tile([1.0, -1.0], (11, 1))
    y = np.zeros((11, 2))
    y[:, 0] = np.linspace(0.0, 1.0, 11)
    final, rms = errors(t, y, r)
    np.testing.assert_allclose(final, [0.0, 1.0])
    np.testing.assert_allclose(rms, [np.sqrt(np.mean((1 - y[:, 0]) ** 2)), 1.0])
    _, rms5 = errors(t, y, r, rms_from=5.0)
    np.testing.assert_allclose(rms5[0], np.sqrt(np.mean((1 - y[5:, 0]) ** 2)))


@pytest.mark.parametrize(
    ("status", "kw", "code"),
    [
        ("ok", {}, 0),
        ("ok", {"require_rms": 0.5}, 0),
        ("ok", {"require_rms": 0.05}, 6),
        ("ok", {"require_final": 0.05}, 6),
        ("ok", {"require_final": 0.2}, 0),
        ("phi_v_limit", {}, 3),
        ("phi_v_limit", {"require_rms": 10.0}, 3),
        ("nonfinite", {}, 4),
        ("tripped", {}, 5),
        ("completed", {}, 0),
        ("interrupted", {}, 130),
    ],
)
def test_judge_exit_codes(status, kw, code):
    v = judge(status, np.array([0.1, 0.05]), np.array([0.2, 0.1]), **kw)
    assert v.exit_code == code
    assert code in EXIT_CODES
    assert v.summary().startswith("final error [0.1, 0.05] rad, RMS error [0.2, 0.1] rad")


def test_verdict_of_a_result():
    res = drrs.simulate(P, controller="oracle", command=drrs.Step([0.3, 0.2]), duration=8.0)
    v = verdict(res)
    assert v.exit_code == 0
    assert np.all(v.final_error < 1e-3)
    assert np.all(v.rms_error > 0.01)  # the transient counts
    assert verdict(res, require_final=1e-3).exit_code == 0
    assert verdict(res, require_rms=1e-3).exit_code == 6
    assert np.all(verdict(res, rms_from=7.0).rms_error < 1e-2)
    with pytest.raises(ConfigError):
        verdict(res, require_rms=-1.0)


#: The one-line calls proposed for the public functions (see drrs.validate).
PROPOSED = {
    "drrs.simulation.simulate": "params controller command duration x0 dt output_dt phi_v_limit "
    "engine atol rtol",
    "drrs.sampled.simulate_sampled": "params controller command duration rate effects "
    "controller_params actuator_lag x0 output_dt max_substep phi_v_limit engine anti_windup",
    "drrs.sampled.PlantIntegrator": "params effects max_step",
    "drrs.montecarlo.run_study": "controller n seed dt jobs scheduler progress duration",
    "drrs.experiments.run_paper": "duration jobs progress",
    "drrs.rig.simulated.SimulatedRig": "params effects x0 seed max_substep",
    "drrs.rig.realtime.run_realtime": "duration record max_lateness fsync_every overwrite",
}


@pytest.mark.parametrize("where", sorted(PROPOSED))
def test_the_proposed_checks_match_the_signatures(where):
    import importlib
    import inspect

    from drrs.validate import CHECKS

    module, name = where.rsplit(".", 1)
    func = getattr(importlib.import_module(module), name)
    params = inspect.signature(func).parameters
    for arg in PROPOSED[where].split():
        assert arg in CHECKS, arg
        assert arg in params, (where, arg)
        default = params[arg].default
        if default is not inspect.Parameter.empty:
            check_arguments(**{arg: default})  # the defaults pass their own checks


def test_the_issues_api_examples_fail_with_one_clear_error():
    with pytest.raises(
        ArgumentTypeError, match=r"command must be a drrs.Command .* list \[0.3, 1\]"
    ):
        check_arguments(params=P, command=[0.3, 1])
    with pytest.raises(
        ArgumentTypeError, match=r"params must be a drrs.PlantParams .* str 'paper'"
    ):
        check_arguments(params="paper")
