"""The command line: outputs, and one-line errors with exit code 2 for bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

from drrs.cli import main


def run(args, capsys):
    code = main(args)
    return code, capsys.readouterr()


def test_simulate_writes_csv(tmp_path, capsys):
    out = tmp_path / "r.csv"
    code, _ = run(
        [
            "simulate",
            "--controller",
            "oracle",
            "--set",
            "beta_a=pi/3",
            "--set",
            "beta_b=-pi/3",
            "--command",
            "step:0.3,0.2",
            "--duration",
            "1",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 0
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (101, 13)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--set", "beta_a=0", "--set", "beta_b=0"], "singular rotor geometry"),
        (["--set", "beta_b=pi/4"], "singular rotor geometry"),
        (["--set", "J1=-1"], "J1=-1.0 must be positive"),
        (["--set", "kf=nan"], "kf=nan is not finite"),
        (["--set", "J1=0.05"], "triangle inequality"),
        (["--set", "mass=3"], "unknown parameter 'mass'"),
        (["--set", "kf"], "expected NAME=VALUE"),
        (["--set", "kf=abc"], "is not a number"),
        (["--command", "step:1.45,0"], "phi_v limit"),
        (["--command", "step:1,2,3"], "malformed command"),
        (["--command", "sine"], "malformed command"),
        (["--duration", "0"], "positive"),
        (["--duration", "-2"], "positive"),
        (["--controller", "magic"], "invalid choice: 'magic'"),
    ],
)
def test_bad_input_one_line_exit_2_no_file(tmp_path, capsys, args, needle):
    out = tmp_path / "never.csv"
    code, cap = run(
        [
            "simulate",
            *args,
            "--duration" if "--duration" not in args else "--dt",
            "1" if "--duration" not in args else "0.001",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 2
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert needle in lines[0]
    assert "Traceback" not in cap.err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_argparse_errors_are_one_line():
    proc = subprocess.run(
        [sys.executable, "-m", "drrs.cli", "simulate", "--duration", "x", "--out", "a.csv"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "Traceback" not in proc.stderr


def test_paper_end_to_end_short(tmp_path, capsys):
    out = tmp_path / "results"
    code, cap = run(["paper", "--out", str(out), "--duration", "2", "--jobs", "2"], capsys)
    assert code == 0
    names = {p.name for p in out.iterdir()}
    expected = {
        "step_response.png",
        "step_estimates.png",
        "harmonic_response.png",
        "harmonic_estimates.png",
        "sweep_inertia.png",
        "sweep_motor.png",
        "sweep_beta.png",
        "metrics.json",
    }
    assert names == expected
    for n in expected - {"metrics.json"}:
        assert (out / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads((out / "metrics.json").read_text())
    runs = data["runs"]
    assert set(runs) == {
        "step",
        "harmonic",
        "inertia_x0.1",
        "inertia_x0.5",
        "inertia_x1.5",
        "inertia_x2",
        "motor_x0.5",
        "motor_x10",
        "motor_x100",
        "motor_x1000",
        "beta_a_pi/8",
        "beta_a_pi/6",
        "beta_a_pi/4",
        "beta_a_pi/3",
    }
    for name, entry in runs.items():
        for key in (
            "final_error",
            "max_abs_rotor_speed",
            "theta_hat_final",
            "theta_true",
            "status",
        ):
            assert key in entry, (name, key)
        assert len(entry["theta_hat_final"]) == 6
        if name == "harmonic":
            assert len(entry["rms_error_after_10s"]) == 2
        else:
            assert len(entry["settling_time_2pct"]) == 2
            assert len(entry["overshoot"]) == 2
    assert "14/14 experiments" in cap.err  # progress was shown


def test_paper_bad_duration(tmp_path, capsys):
    code, cap = run(["paper", "--out", str(tmp_path / "x"), "--duration", "-1"], capsys)
    assert code == 2
    assert len(cap.err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("controller", ["paper", "oracle"])
def test_cli_simulate_with_set_agrees_with_independent_implementation(tmp_path, capsys, controller):
    import math

    import independent

    out = tmp_path / "run.csv"
    sets = ["kf=1e-2", "ktau=2e-3", "J2=0.021", "J3=0.0215", "beta_a=pi/5", "beta_b=-pi/3"]
    args = ["simulate", "--controller", controller, "--command", "step:0.5,0.9", "--duration", "6"]
    for s in sets:
        args += ["--set", s]
    code, _ = run([*args, "--out", str(out)], capsys)
    assert code == 0
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    plant = (6.25e-4, 0.021, 0.0215, 1e-2, 2e-3, 1.0, math.pi / 5, -math.pi / 3)
    _, x, th = independent.simulate(
        plant, adaptive=controller == "paper", step=[0.5, 0.9], duration=6.0, t_eval=data[:, 0]
    )
    assert np.max(np.abs(data[:, 1:3] - x[:, :2])) < 1e-3
    np.testing.assert_allclose(data[:, 7:13], th, atol=1e-5)


def test_out_that_is_a_folder_is_refused(tmp_path, capsys):
    code, cap = run(["simulate", "--duration", "0.1", "--out", str(tmp_path)], capsys)
    assert code == 2
    assert "is a folder" in cap.err
    assert list(tmp_path.iterdir()) == []
