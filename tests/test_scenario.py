"""Scenario files: every example runs; errors name the key and its line."""

from pathlib import Path

import numpy as np
import pytest

from drrs.cli import main
from drrs.commands import Steps
from drrs.control.designs import PaperController
from drrs.control.robust import RobustController
from drrs.errors import CommandError, ConfigError
from drrs.scenario import line_of, load_scenario, parse_set

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.toml"))
#: Shorter runs for the test (the files themselves are run as written otherwise).
SHORT = {
    "paper_step.toml": ["duration=2"],
    "aero2_robust.toml": ["duration=1"],
    "step_sequence.toml": ["duration=3", "command.steps=[[0, 0.3, 0.5], [1.5, -0.2, 1.0]]"],
    "montecarlo_small.toml": ["n=2", "jobs=1"],
}


def test_every_example_is_tested():
    assert {p.name for p in EXAMPLES} == set(SHORT)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(path, tmp_path, capsys):
    sets = [a for s in SHORT[path.name] for a in ("--set", s)]
    # shortened runs do not settle: explored (exit 0), the summary still judges them
    assert main(["run-scenario", "--explore", str(path), *sets, "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    written = sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".csv.json"))
    stem = path.stem
    if "montecarlo" in stem:
        assert written == [f"{stem}.json", f"{stem}.png"]
        assert "success" in err
    else:
        assert written == [f"{stem}.csv", f"{stem}.png"]
        data = np.loadtxt(tmp_path / f"{stem}.csv", delimiter=",", skiprows=1)
        assert data.shape[1] == 13
        assert ": completed " in err
        assert "track its command: RMS error over t in [" in err


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("duration = 2\n[plant]\nmass = 3\n", ":3: plant.mass: unknown key in [plant]"),
        ('duration = "long"\n', ":1: duration: expected a number"),
        ("duration = -1\n", ":1: duration: -1 must be positive"),
        ("phi_v_limit_deg = 95\n", ":1: phi_v_limit_deg: 95 must lie in (0, 90)"),
        ("color = 1\n", ":1: color: unknown key in the top level"),
        ('[controller]\nname = "magic"\n', ":2: controller.name: 'magic' is not one of"),
        ('[controller]\nname = "oracle"\ngamma = 3\n', ":3: controller.gamma: unknown key"),
        (
            '[controller]\nname = "paper"\n[controller.estimator]\ngamma = -3\n',
            ":4: controller.estimator.gamma: -3 must be positive",
        ),
        ('[command]\nkind = "ramp"\n', ":2: command.kind: 'ramp' is not one of"),
        ("[command]\nvalue = [1, 2, 3]\n", ":2: command.value: expected a list of 2 numbers"),
        (
            '[command]\nkind = "steps"\nsteps = [[1, 0, 0], [0.5, 0, 0]]\n',
            "command: step times must be non-negative and increasing",
        ),
        ('[plant]\nbeta_b = "pi/4"\n', ":2: plant.beta_b: singular rotor geometry"),
        ('[plant]\nJ1 = "x"\n', ":2: plant.J1: 'x' is not a number"),
        ("[effects]\nrotor_lag = 0.1\n", "effects: applies to the sampled loop only"),
        ("rate = 500\n[effects]\nrotor_lagg = 0.1\n", ":3: effects.rotor_lagg: unknown key"),
        ('[output]\ncsv = "run.txt"\n', ":2: output.csv: 'run.txt' must end in .csv"),
        ('kind = "montecarlo"\nn = 0\n', ":2: n: 0 must be at least 1"),
        ('kind = "montecarlo"\nduration = 5\n', ":2: duration: 5 s must exceed 10 s"),
        (
            'kind = "montecarlo"\n[controller]\nname = "robust"\nq_weight = 1\n',
            ":4: controller.q_weight: unknown key",
        ),
        ("duration = \n", "not valid TOML"),
    ],
)
def test_errors_name_key_and_line(tmp_path, capsys, text, needle):
    path = _write(tmp_path, text)
    assert main(["run-scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_set_overrides_and_their_errors(tmp_path, capsys):
    path = _write(tmp_path, '[command]\nkind = "step"\nvalue = [0.1, 0.2]\n')
    sc = load_scenario(path, ["duration=3", "command.value=[0.3, 0.4]", "plant.beta_a=pi/3"])
    assert sc.settings["duration"] == 3.0
    assert sc.settings["command"].value == (0.3, 0.4)
    assert sc.settings["params"].beta_a == pytest.approx(np.pi / 3)
    assert main(["run-scenario", str(path), "--set", "duration=abc"]) == 2
    assert "--set duration: expected a number" in capsys.readouterr().err
    assert main(["run-scenario", str(path), "--set", "duration"]) == 2
    assert "expected KEY=VALUE" in capsys.readouterr().err
    assert parse_set("controller.name=robust") == (["controller", "name"], "robust")
    assert parse_set("n=20") == (["n"], 20)


def test_missing_file(tmp_path, capsys):
    assert main(["run-scenario", str(tmp_path / "none.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_controller_settings_build_instances(tmp_path):
    path = _write(
        tmp_path,
        '[controller]\nname = "paper"\nq_weight = 5.0\n'
        "theta0 = [1, -1, 0.2, 0, 0, 0.2]\n[controller.estimator]\ngamma = 500.0\n",
    )
    ctrl = load_scenario(path).settings["controller"]
    assert isinstance(ctrl, PaperController)
    assert ctrl.estimator.gamma == 500.0
    np.testing.assert_allclose(ctrl.theta0, [1, -1, 0.2, 0, 0, 0.2])
    path = _write(tmp_path, '[controller]\nname = "robust"\nfrequency = 20.0\n')
    ctrl = load_scenario(path).settings["controller"]
    assert isinstance(ctrl, RobustController)
    assert ctrl.frequency == 20.0
    path = _write(tmp_path, '[controller]\nname = "robust"\n')
    assert load_scenario(path).settings["controller"] == "robust"


def test_step_sequence():
    cmd = Steps.from_rows([[0.0, 0.1, 0.2], [1.0, 0.5, -0.5], [2.0, -0.3, 0.0]])
    assert cmd.constant
    np.testing.assert_allclose(cmd.r(0.5), [0.1, 0.2])
    np.testing.assert_allclose(cmd.r(1.0), [0.5, -0.5])
    np.testing.assert_allclose(cmd.r_many([0.0, 1.5, 9.0]), [[0.1, 0.2], [0.5, -0.5], [-0.3, 0]])
    assert cmd.pitch_peak(1.5) == (1.0, 0.5)
    assert cmd.pitch_peak(0.5) == (0.0, 0.1)
    np.testing.assert_allclose(cmd.dr(0.3), 0.0)
    with pytest.raises(CommandError):
        Steps.from_rows([])
    with pytest.raises(CommandError):
        Steps.from_rows([[0, 1]])
    # the first row's value holds before its time
    late = Steps.from_rows([[2.0, 0.3, 0.0], [4.0, 0.1, 0.0]])
    np.testing.assert_allclose(late.r(1.0), [0.3, 0.0])
    np.testing.assert_allclose(late.r(4.5), [0.1, 0.0])
    with pytest.raises(CommandError, match="increas"):
        Steps.from_rows([[0.0, 0.1, 0.0], [1.0, 0.2, 0.0], [1.0, 0.3, 0.0]])


def test_step_sequence_past_the_pitch_limit_is_refused(tmp_path, capsys):
    path = _write(tmp_path, '[command]\nkind = "steps"\nsteps = [[0, 0.1, 0], [1, 1.5, 0]]\n')
    assert main(["run-scenario", str(path), "--set", "duration=2"]) == 2
    assert "phi_v limit" in capsys.readouterr().err


def test_line_of():
    text = "a = 1\n[plant]\nbeta_a = 2\n[controller.estimator]\ngamma = 3\n[x]\ny.z = 1\n"
    assert line_of(text, ["a"]) == 1
    assert line_of(text, ["plant"]) == 2
    assert line_of(text, ["plant", "beta_a"]) == 3
    assert line_of(text, ["controller", "estimator", "gamma"]) == 5
    assert line_of(text, ["nothing"]) is None


def test_run_refuses_a_file_as_output_folder(tmp_path, capsys):
    path = _write(tmp_path, "duration = 1\n")
    (tmp_path / "f").write_text("")
    assert main(["run-scenario", str(path), "--out", str(tmp_path / "f")]) == 2
    assert "is not a folder" in capsys.readouterr().err
    with pytest.raises(ConfigError):
        load_scenario(tmp_path)


def test_plant_model_reaches_the_run(tmp_path):
    path = _write(tmp_path, '[plant]\nmodel = "paper"\n[controller]\nname = "oracle"\n')
    from drrs.scenario import run_scenario

    res = run_scenario(load_scenario(path, ["duration=0.5"]), tmp_path)["result"]
    assert res.plant == "paper"
    path = _write(tmp_path, '[plant]\nmodel = "rod"\n')
    with pytest.raises(ConfigError, match=r":2: plant.model: 'rod' is not one of"):
        load_scenario(path)
    path = _write(tmp_path, 'kind = "montecarlo"\n[plant]\nmodel = "paper"\n')
    assert load_scenario(path).settings["extra"] == {"plant": "paper"}


def test_controller_with_settings_is_built_for_the_plant_model(tmp_path):
    path = _write(
        tmp_path, '[plant]\nmodel = "paper"\n[controller]\nname = "robust"\nfrequency = 20.0\n'
    )
    ctrl = load_scenario(path).settings["controller"]
    assert ctrl.structure == "paper"


def test_every_controller_is_configured_by_its_own_constructor(tmp_path):
    # pid's gains follow from its bandwidth by its design rule (pid_gains)
    from drrs.control.baselines import PIDController, pid_gains

    path = _write(tmp_path, '[controller]\nname = "pid"\nbandwidth = 3.0\n')
    ctrl = load_scenario(path).settings["controller"]
    assert isinstance(ctrl, PIDController)
    assert (ctrl.kp, ctrl.ki, ctrl.kd) == pid_gains(3.0)
    # a key the constructor does not take is refused, naming the keys it does
    path = _write(tmp_path, '[controller]\nname = "pid"\nq_weight = 3.0\n')
    with pytest.raises(ConfigError, match="known keys: bandwidth, name"):
        load_scenario(path)


def test_a_registered_controller_needs_nothing_declared_for_scenarios(tmp_path):
    import dataclasses as dc

    from drrs.control.designs import OracleController
    from drrs.control.registry import _REGISTERED, register_controller

    @dc.dataclass(frozen=True, eq=False)
    class Slow(OracleController):
        slowness: float = dc.field(default=1.0, kw_only=True)

    register_controller("slow-oracle", lambda params, plant="gimbal": Slow(params, plant=plant))
    try:
        path = _write(
            tmp_path, '[controller]\nname = "slow-oracle"\nslowness = 4.0\nq_weight = 2.0\n'
        )
        ctrl = load_scenario(path).settings["controller"]
        assert isinstance(ctrl, Slow)
        assert (ctrl.slowness, ctrl.q_weight, ctrl.r_weight) == (4.0, 2.0, 1.0)
    finally:
        _REGISTERED.pop("slow-oracle", None)
