"""Every input gets its documented answer: one clear line, never a traceback, a hang or NaN.

Each case was found by feeding the package hostile inputs. The Python API
answers with a :class:`~drrs.errors.DrrsError` (a ``ConfigError``,
``CommandError`` or ``ParameterError``) whose message names the argument; the
command line with exit code 2, one line on standard error and no file. A
case that used to hang is shown to be refused before any work starts: the
entry point of the work is replaced by one that fails if it is entered.
"""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

import drrs
import drrs.cli.scenario
import drrs.cli.simulate
import drrs.montecarlo.study
import drrs.sampled.loop
import drrs.simulation
from drrs.checks import LAG_RANGE, WEIGHT_RANGE, ArgumentTypeError
from drrs.cli import main
from drrs.commands import MAX_COMMAND_ROWS, SampledCommand, parse_command
from drrs.control.base import OuterLoop
from drrs.control.baselines import LQRController
from drrs.control.outer import rig_gain
from drrs.effects import EFFECT_RANGES, RigEffects
from drrs.errors import CommandError, ConfigError, DrrsError, ParameterError
from drrs.montecarlo import run_study
from drrs.rig import SimulatedRig
from drrs.rig.interface import RigError
from drrs.rig.simulated import MAX_ADVANCE
from drrs.sampled import simulate_sampled
from drrs.validate import check_output_path, estimate_run
from drrs.verdict import EXIT_LIMIT, EXIT_NONFINITE, STATUS_EXIT

PAPER = drrs.preset("paper")


def _never(*args, **kwargs):
    raise AssertionError("the work started: the input should have been refused before it")


def _one_line(code, capsys):
    """Exit code 2 and exactly one line on standard error, no traceback; the line."""
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail if a simulation is entered (either loop, through the API or the CLI)."""
    for target in (
        "drrs.simulation.make_controller",
        "drrs.sampled.loop.make_controller",
        "drrs.sampled.loop.PlantIntegrator",
        "drrs.fast.engine.simulate_fast",
        "drrs.cli.simulate.simulate",
        "drrs.cli.simulate.simulate_sampled",
    ):
        monkeypatch.setattr(target, _never)


# --- rotor lag ---------------------------------------------------------------------


def test_a_tiny_rotor_lag_is_refused_with_its_range():
    with pytest.raises(ParameterError, match=r"rotor_lag=1e-300 .*0 \(none\) or 0.001 to 1000 s"):
        RigEffects(rotor_lag=1e-300)
    # 0 is no lag; the bounds themselves are allowed
    assert RigEffects(rotor_lag=0.0).rotor_lag == 0.0
    assert RigEffects(rotor_lag=LAG_RANGE[0]).rotor_lag == LAG_RANGE[0]


def test_the_lag_a_controller_is_told_has_the_same_range(no_simulation):
    with pytest.raises(ConfigError, match=r"actuator_lag=1e-300 s .*0 \(no lag\) .*1e-06 to"):
        simulate_sampled(PAPER, actuator_lag=1e-300)
    with pytest.raises(ConfigError, match="lag=1e-300"):
        rig_gain(10.0, 1.0, 1e-300)


def test_drrs_run_refuses_a_tiny_rotor_lag(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("drrs.cli.rig.run_realtime", _never)
    monkeypatch.setattr("drrs.cli.rig.SimulatedRig", _never)
    rec = tmp_path / "rec.csv"
    code = main(
        [
            "run",
            "--preset",
            "quanser_aero2",
            "--duration",
            "0.1",
            "--effect",
            "rotor_lag=1e-300",
            "--record",
            str(rec),
        ]
    )
    assert "rotor_lag" in _one_line(code, capsys)
    assert list(tmp_path.iterdir()) == []


# --- csv: commands -------------------------------------------------------------------


def _long_file(tmp_path, rows):
    path = tmp_path / "long.csv"
    path.write_bytes(b"t,r_v,r_h\n" + b"0,0,0\n" * rows)
    return path


def test_a_command_file_over_the_row_limit_is_refused_before_parsing(tmp_path, monkeypatch):
    path = _long_file(tmp_path, MAX_COMMAND_ROWS + 1)
    monkeypatch.setattr("drrs.commands.sampled.csv.reader", _never)
    with pytest.raises(CommandError, match=rf"{MAX_COMMAND_ROWS + 2} rows, more than the "):
        SampledCommand.from_csv(path)
    with pytest.raises(CommandError, match="resample it"):
        parse_command(f"csv:{path}")


def test_a_sampled_command_over_the_row_limit_is_refused(monkeypatch):
    monkeypatch.setattr("scipy.interpolate.CubicSpline", _never)
    n = MAX_COMMAND_ROWS + 1
    with pytest.raises(CommandError, match=rf"{n} rows, more than the {MAX_COMMAND_ROWS}"):
        SampledCommand(np.arange(n, dtype=float), np.zeros((n, 2)))


def test_simulate_refuses_a_long_command_file(tmp_path, capsys, no_simulation):
    path = _long_file(tmp_path, MAX_COMMAND_ROWS + 1)
    out = tmp_path / "out.csv"
    code = main(["simulate", "--command", f"csv:{path}", "--duration", "1", "--out", str(out)])
    assert f"more than the {MAX_COMMAND_ROWS} a sampled command may have" in _one_line(code, capsys)
    assert not out.exists()


# --- LQR weights -------------------------------------------------------------------------


@pytest.mark.parametrize("weights", [(1e308, 1.0), (1.0, 1e308), (0.0, 1.0), (1e-300, 1.0)])
def test_lqr_weights_outside_their_range_are_refused(weights):
    q, r = weights
    name = "q_weight" if (q, r) != (1.0, 1e308) else "r_weight"
    with pytest.raises(ConfigError, match=rf"{name}=.* outside the allowed range"):
        OuterLoop(q_weight=q, r_weight=r)
    with pytest.raises(ConfigError, match=name):
        LQRController(PAPER, q_weight=q, r_weight=r)


def test_an_lqr_weight_ratio_outside_its_range_is_refused():
    low, high = WEIGHT_RANGE
    with pytest.raises(ConfigError, match="q_weight/r_weight"):
        OuterLoop(q_weight=high, r_weight=low)


def test_run_scenario_refuses_a_huge_q_weight(tmp_path, capsys, no_simulation):
    sc = tmp_path / "s.toml"
    sc.write_text(
        'duration = 1.0\n[controller]\nname = "paper"\nq_weight = 1e308\n[output]\ncsv = "r.csv"\n'
    )
    out = tmp_path / "out"
    code = main(["run-scenario", str(sc), "--out", str(out)])
    assert "q_weight" in _one_line(code, capsys)
    assert not (out / "r.csv").exists()


@pytest.mark.parametrize("rate", ["", "rate = 500.0\n"], ids=["continuous", "sampled"])
def test_run_scenario_refuses_rows_further_apart_than_can_be_counted(
    tmp_path, capsys, no_simulation, rate
):
    sc = tmp_path / "s.toml"
    sc.write_text(f'duration = 0.1\noutput_dt = 1e300\n{rate}[output]\ncsv = "r.csv"\n')
    out = tmp_path / "out"
    code = main(["run-scenario", str(sc), "--out", str(out)])
    assert "more than can be counted" in _one_line(code, capsys)
    assert not out.exists()


# --- the budget, through the Python API ---------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"duration": 1e308}, "more steps than can be counted"),
        ({"duration": 10**400}, "duration=int .* too large for a float"),
        ({"dt": 1e-300}, "would take about"),
        ({"output_dt": 1e-12}, "memory"),
        ({"output_dt": 1e300}, r"rows would be 1e\+302 steps apart, more than can be counted"),
    ],
)
def test_simulate_applies_the_budget(kwargs, needle, no_simulation):
    with pytest.raises(ConfigError, match=needle):
        drrs.simulate(PAPER, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"max_substep": 1e-12}, "would take about"),
        ({"duration": 1e308}, "more steps than can be counted"),
        ({"output_dt": 10**400}, "output_dt=int .* too large"),
        ({"output_dt": 1e300}, r"rows would be 5e\+302 steps apart"),  # 500 Hz
    ],
)
def test_simulate_sampled_applies_the_budget(kwargs, needle, no_simulation):
    with pytest.raises(ConfigError, match=needle):
        simulate_sampled(PAPER, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [({"duration": 1e300}, "would take about"), ({"n": 10**12}, "memory")],
)
def test_run_study_applies_the_budget(kwargs, needle, monkeypatch):
    monkeypatch.setattr(drrs.montecarlo.study, "sample_draws", _never)
    monkeypatch.setattr(drrs.montecarlo.study, "run_batch", _never)
    args = {"controller": "paper", "n": 2, "seed": 0, **kwargs}
    with pytest.raises(ConfigError, match=needle):
        run_study(**args)


def test_estimate_run_never_overflows():
    est = estimate_run(duration=1e308, dt=1e-300, output_dt=None)
    assert math.isinf(est.steps)
    assert est.rows == 2**62
    assert math.isinf(est.memory)


@pytest.mark.parametrize("rate", [[], ["--rate", "500"]], ids=["continuous", "sampled"])
def test_simulate_cli_refuses_rows_further_apart_than_can_be_counted(
    tmp_path, capsys, no_simulation, rate
):
    # 1e300 s / 10 ms steps: more steps between two rows than a 64-bit count holds
    out = tmp_path / "out.csv"
    code = main(["simulate", "--duration", "1", "--output-dt", "1e300", *rate, "--out", str(out)])
    assert "more than can be counted" in _one_line(code, capsys)
    assert list(tmp_path.iterdir()) == []
    # 2**53 steps of 10 ms apart is the most: just below, the estimate passes
    assert estimate_run(duration=1.0, dt=1e-2, output_dt=0.9 * 2**53 * 1e-2, rate=None).rows == 1


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--rate", "500", "--out", "o.csv"],
        ["run", "--record", "o.csv"],
        ["montecarlo", "--n", "1", "--out", "o.json"],
    ],
    ids=["simulate", "run", "montecarlo"],
)
def test_a_negative_seed_is_refused_in_one_line(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(drrs.montecarlo.study, "run_batch", _never)
    code = main([*argv, "--duration" if argv[0] != "montecarlo" else "--dt", "0.1", "--seed=-1"])
    assert "--seed: -1 must be a non-negative integer" in _one_line(code, capsys)
    assert list(tmp_path.iterdir()) == []


def test_the_api_refuses_a_negative_seed_as_a_config_error(monkeypatch):
    monkeypatch.setattr(drrs.montecarlo.study, "run_batch", _never)
    with pytest.raises(ConfigError, match=r"seed=-1 must be a non-negative integer"):
        run_study(controller="paper", n=1, seed=-1)
    with pytest.raises(ConfigError, match=r"seed=-3 must be a non-negative integer"):
        SimulatedRig(PAPER, seed=-3)
    SimulatedRig(PAPER, seed=np.random.default_rng(1))  # a generator is a seed too


def test_simulate_cli_refuses_a_duration_past_the_float_range(tmp_path, capsys, no_simulation):
    out = tmp_path / "out.csv"
    code = main(["simulate", "--duration", "1e308", "--out", str(out)])
    assert "more steps than can be counted" in _one_line(code, capsys)
    assert not out.exists()


# --- the simulated rig's clock ------------------------------------------------------------


class _Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_a_clock_jump_is_refused_not_integrated(monkeypatch):
    clock = _Clock()
    rig = SimulatedRig(PAPER, clock=clock)
    rig.read()
    clock.now += 0.5 * MAX_ADVANCE
    assert rig.read().t == pytest.approx(0.5 * MAX_ADVANCE)  # an ordinary interval
    monkeypatch.setattr(rig._plant, "advance", _never)
    clock.now += 1e6
    with pytest.raises(RigError, match=r"jumped 1e\+06 s .* the loop is 1e\+06 s late"):
        rig.read()
    with pytest.raises(RigError, match="jumped"):
        rig.write(np.zeros(2))
    rig.stop_motors()  # still stops, without running the plant through the jump
    assert rig.stopped


# --- shapes and types of the model's functions ---------------------------------------------


def test_dynamics_checks_its_arguments():
    with pytest.raises(ConfigError, match=r"^x must be 4 numbers .* shape \(3,\)"):
        drrs.dynamics(np.zeros(3), np.ones(2), PAPER)
    with pytest.raises(ConfigError, match=r"^omega_in must be 2 numbers"):
        drrs.dynamics(np.zeros(4), np.ones(3), PAPER)
    with pytest.raises(ArgumentTypeError, match=r"^params must be a drrs.PlantParams .*'paper'"):
        drrs.dynamics(np.zeros(4), np.ones(2), "paper")
    with pytest.raises(ConfigError, match="finite"):
        drrs.dynamics(np.array([np.nan, 0, 0, 0]), np.ones(2), PAPER)
    assert drrs.dynamics(np.zeros(4), np.ones(2), PAPER).shape == (4,)


# --- effects' magnitudes --------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(set(EFFECT_RANGES) - {"rest_pitch"}))
def test_each_effect_is_bounded_at_construction(name):
    high = EFFECT_RANGES[name][1]
    bound = re.escape(f"{high:g}")
    with pytest.raises(ParameterError, match=rf"^effect {name}=.* allowed range: give .*{bound}"):
        RigEffects(**{name: 1e300})
    RigEffects(**{name: high})  # the bound itself is allowed


def test_huge_noise_is_refused_before_any_loop():
    with pytest.raises(ParameterError, match=r"noise_std=1e\+300 .* 0 to 1 rad"):
        RigEffects(noise_std=1e300)


# --- run-scenario's exit code ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("status", "code"), [("phi_v_limit", EXIT_LIMIT), ("nonfinite", EXIT_NONFINITE)]
)
def test_run_scenario_exits_with_the_status_code(tmp_path, capsys, monkeypatch, status, code):
    res = SimpleNamespace(
        t=np.array([0.0, 0.001]),
        x=np.zeros((2, 4)),
        r=np.zeros((2, 2)),
        status=status,
        controller="paper",
        command="step",
        message="stopped",
    )
    monkeypatch.setattr(
        drrs.cli.scenario, "run_scenario", lambda *a, **k: {"result": res, "written": []}
    )
    sc = tmp_path / "s.toml"
    sc.write_text("duration = 1.0\n")
    assert main(["run-scenario", str(sc), "--out", str(tmp_path)]) == code
    assert status in capsys.readouterr().err


def test_run_scenario_of_a_run_stopped_early_does_not_exit_0(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_text('duration = 0.5\n[plant]\npreset = "paper"\nell = 1e15\n')
    code = main(["run-scenario", str(sc), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    status = next(s for s in ("phi_v_limit", "nonfinite", "unresolved") if f": {s} (" in err)
    assert code == STATUS_EXIT.get(status, EXIT_NONFINITE) != 0, err


# --- output names -------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["a\nb.csv", "a\rb.csv", "a\tb.csv", "a\x1bb.csv", "a\x7fb.csv"])
def test_an_output_name_with_a_control_character_is_refused(tmp_path, name):
    with pytest.raises(ConfigError, match="control character"):
        check_output_path(tmp_path / name, "--out")


def test_simulate_cli_refuses_a_newline_in_out(tmp_path, capsys, no_simulation):
    out = tmp_path / "a\nb.csv"
    code = main(["simulate", "--duration", "1", "--out", str(out)])
    assert "control character '\\n'" in _one_line(code, capsys)
    assert list(tmp_path.iterdir()) == []


def test_every_refusal_is_a_drrs_error():
    # the CLI turns exactly these into exit 2 with one line
    for exc in (ConfigError, CommandError, ParameterError, RigError, ArgumentTypeError):
        assert issubclass(exc, DrrsError)


# --- worker processes ------------------------------------------------------------------


def test_more_local_workers_than_the_bound_are_refused_before_any_work(tmp_path, capsys):
    import os

    from drrs.batch import JOBS_PER_CORE
    from drrs.montecarlo import run_study

    limit = JOBS_PER_CORE * (os.cpu_count() or 1)
    store = tmp_path / "s.sqlite"
    with pytest.raises(ConfigError, match=f"at most {limit} on this machine"):
        run_study(controller="oracle", n=2, seed=0, jobs=limit + 1, store=store)
    assert not store.exists()
    out = tmp_path / "mc.json"
    code = main(["montecarlo", "--controller", "oracle", "--n", "2", "--jobs", "1000000",
                 "--out", str(out), "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    assert "give --jobs 0 for one per core" in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()
    code = main(["paper", "--jobs", "1000000", "--out", str(tmp_path / "p"), "--quiet"])
    assert code == 2
    assert not (tmp_path / "p" / "metrics.json").exists()


@pytest.mark.parametrize("seed", [-1, 1.5, "x"])
def test_simulate_sampled_refuses_a_seed_that_is_not_one(seed):
    from drrs.sampled import simulate_sampled

    with pytest.raises(drrs.errors.DrrsError, match="seed"):
        simulate_sampled(drrs.preset("paper"), duration=0.1, rate=100.0, seed=seed)


def test_simulate_sampled_refuses_sample_times_that_are_not_times():
    from drrs.sampled import simulate_sampled

    with pytest.raises(drrs.errors.ConfigError, match="sample_times must be an array"):
        simulate_sampled(drrs.preset("paper"), duration=0.1, rate=100.0, sample_times="x")
