"""The command line: outputs, and one-line errors with exit code 2 for bad input."""

import json
import math
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drrs.cli import DEFAULT_COMMAND, DEFAULT_CONTROLLER, DEFAULT_PRESET, build_parser, main
from drrs.rig import read_recording

#: ``drrs run`` is a real-time loop: on a loaded machine its samples start late,
#: and the supervisor's default lateness limit (100 ms) trips it. Tests of what a
#: run records, not of its timing, allow 10 s.
LOAD_TOLERANT = ("--max-lateness", "10")


def run(args, capsys):
    code = main(args)
    return code, capsys.readouterr()


def test_simulate_writes_csv(tmp_path, capsys):
    out = tmp_path / "r.csv"
    code, _ = run(
        [
            "simulate",
            "--explore",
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
        "plant_comparison.png",
        "compare_step.png",
        "compare_harmonic.png",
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
    assert "/34 experiments" in cap.err  # progress: both plant models and the comparison
    assert "drawing 10 figures into " in cap.err  # then the figures, said before they take time
    assert "drrs paper: 28 runs completed; " in cap.err
    assert " of 28 completed runs tracked their command (RMS error over the last 5 s" in cap.err
    assert "; largest final error" in cap.err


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
    args = [
        "simulate",
        "--explore",
        "--controller",
        controller,
        "--command",
        "step:0.5,0.9",
        "--duration",
        "6",
    ]
    for s in sets:
        args += ["--set", s]
    code, _ = run([*args, "--out", str(out)], capsys)
    assert code == 0
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    plant = (6.25e-4, 0.021, 0.0215, 1e-2, 2e-3, 1.0, math.pi / 5, -math.pi / 3)
    _, x, th = independent.simulate(
        plant,
        adaptive=controller == "paper",
        step=[0.5, 0.9],
        duration=6.0,
        t_eval=data[:, 0],
        model="gimbal",  # the command line's default plant
    )
    assert np.max(np.abs(data[:, 1:3] - x[:, :2])) < 1e-3
    np.testing.assert_allclose(data[:, 7:13], th, atol=1e-5)


def test_out_that_is_a_folder_is_refused(tmp_path, capsys):
    code, cap = run(["simulate", "--duration", "0.1", "--out", str(tmp_path)], capsys)
    assert code == 2
    assert "is a folder" in cap.err
    assert list(tmp_path.iterdir()) == []


# --- verdicts, exit codes, checks before computing, defaults ---------------------------


def cli(args, capsys):
    code = main(args)
    cap = capsys.readouterr()
    return code, cap.err.strip()


def test_version_and_help_show_defaults_and_exit_codes(capsys):
    import drrs

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"drrs {drrs.__version__}"
    for cmd in ("simulate", "run", "montecarlo", "paper", "replay"):
        assert main([cmd, "--help"]) == 0
        raw = capsys.readouterr().out
        text = " ".join(raw.split())
        assert "exit codes:" in text
        for code in ("0", "2", "3", "4", "5", "6", "130", "143"):
            assert f"\n  {code:>3}  " in raw, (cmd, code)
        if cmd in ("simulate", "run"):
            assert "(default: paper)" in text
            assert "default: step:pi/4,-pi/3" in text
            assert "(default: gimbal)" in text
        if cmd in ("montecarlo", "paper"):
            assert "(default: 0)" in text  # --jobs 0: one per core, for both


def test_simulate_and_run_share_their_defaults():
    parser = build_parser()
    sim = parser.parse_args(["simulate", "--out", "x.csv"])
    run = parser.parse_args(["run", "--record", "x.csv"])
    for name in ("preset", "controller", "command", "plant", "interp", "x0"):
        assert getattr(sim, name) == getattr(run, name), name
    assert (sim.preset, sim.controller, sim.command) == (
        DEFAULT_PRESET,
        DEFAULT_CONTROLLER,
        DEFAULT_COMMAND,
    )


def test_summary_says_completed_and_tracked_and_criteria_set_the_code(tmp_path, capsys):
    out = tmp_path / "a.csv"
    base = ["simulate", "--controller", "oracle", "--command", "step:0.3,0.2", "--duration", "8"]
    code, err = cli([*base, "--out", str(out)], capsys)
    # the oracle inverts the true plant: the LQR servo's 2 % settling is ~4.6 s,
    # so over the last 4 s of 8 (the judged window: the run's second half) it
    # holds the step
    assert code == 0, err
    assert "completed 8 s; tracked its command: RMS error over t in [4, 8] s [" in err
    assert "below 0.02 rad; 2 % settling [" in err
    assert "final error [" in err
    assert "RMS error [" in err
    code, err = cli([*base, "--require-final", "1e-3", "--out", str(out)], capsys)
    assert code == 0
    assert "criterion met" in err
    code, err = cli([*base, "--require-rms", "1e-3", "--out", str(out)], capsys)
    assert code == 6
    assert "criterion missed: RMS error" in err
    assert "above --require-rms 0.001" in err
    assert out.exists()  # the run completed: its CSV is written
    code, err = cli([*base, "--require-rms", "1e-3", "--rms-from", "7.5", "--out", str(out)],
                    capsys)  # fmt: skip
    assert code == 0
    # 1 s is too short to settle: completed, not tracked, exit 7 (0 when exploring)
    short = ["simulate", "--controller", "oracle", "--command", "step:0.3,0.2", "--duration", "1"]
    code, err = cli([*short, "--out", str(out)], capsys)
    assert code == 7, err
    assert "completed 1 s; did NOT track its command" in err
    assert "above 0.02 rad" in err
    code, err = cli([*short, "--explore", "--out", str(out)], capsys)
    assert code == 0
    assert "did NOT track its command" in err


def test_the_paper_controller_on_the_aero2_is_not_silently_ok(tmp_path, capsys):
    out = tmp_path / "a.csv"
    args = ["simulate", "--preset", "quanser_aero2", "--controller", "paper", "--command",
            "step:0.3,1.0", "--rate", "500", "--out", str(out)]  # fmt: skip
    code, err = cli(args, capsys)
    # the paper's design on the Aero 2 either does not track (exit 7, and the
    # summary says so and how far) or stops at the pitch limit (exit 3): never
    # a silent success
    assert code in (7, 3), err
    if code == 3:
        assert "phi_v_limit" in err
        assert out.exists()  # what happened up to the stop is written
    else:
        assert "did NOT track its command" in err
        final = [float(v) for v in err.split("final error [")[1].split("]")[0].split(",")]
        assert max(final) > 0.1
    code2, err = cli([*args, "--require-final", "0.05"], capsys)
    assert code2 == (6 if code == 7 else 3)
    if code == 7:
        assert "criterion missed: final error" in err


def test_pitch_limit_and_nonfinite_have_their_own_codes(tmp_path, capsys):
    out = tmp_path / "a.csv"
    code, err = cli(["simulate", "--x0", "1.35,0,2,0", "--duration", "2", "--out", str(out)],
                    capsys)  # fmt: skip
    assert code == 3
    assert "phi_v_limit" in err
    assert out.exists()  # what happened up to the stop is written
    code, err = cli(["simulate", "--set", "beta_a=-pi/4", "--set", "beta_b=pi/4", "--duration",
                     "10", "--out", str(out)], capsys)  # fmt: skip
    assert code == 4
    assert "nonfinite" in err


def test_x0_is_the_first_row_and_validated_like_a_command(tmp_path, capsys):
    out = tmp_path / "a.csv"
    code, _ = cli(["simulate", "--controller", "oracle", "--x0", "0.1,-0.2,0.3,0", "--duration",
                   "0.5", "--out", str(out), "--explore"], capsys)  # fmt: skip
    assert code == 0
    np.testing.assert_allclose(np.loadtxt(out, delimiter=",", skiprows=1)[0, 1:5],
                               [0.1, -0.2, 0.3, 0])  # fmt: skip
    for bad, needle in [("0,0,0", "expected 4 comma-separated numbers"),
                        ("1.5,0,0,0", "(85.9 deg) is at or past the phi_v limit of 80.0 deg"),
                        ("-1.5,0,0,0", "(-85.9 deg) is at or past the phi_v limit"),
                        ("0,0,0,0,0", "expected 4 comma-separated numbers"),
                        ("0;0;0;0", "expected 4 comma-separated numbers"),
                        ("a,0,0,0", "'a' is not a number"),
                        ("0,0,1e99,0", "is not finite or too large"),
                        ("nan,0,0,0", "is not finite")]:  # fmt: skip
        out.unlink(missing_ok=True)
        code, err = cli(["simulate", "--explore", "--x0", bad, "--out", str(out)], capsys)
        assert code == 2
        assert needle in err
        assert "--x0" in err or "x0[0]" in err
        assert len(err.splitlines()) == 1
        assert not out.exists()
    # the limit is --phi-v-limit's
    code, err = cli(["simulate", "--explore", "--x0", "0.9,0,0,0", "--phi-v-limit", "50",
                     "--out", str(out)],
                    capsys)  # fmt: skip
    assert code == 2
    assert "is at or past the phi_v limit of 50.0 deg" in err
    assert not out.exists()


def test_x0_may_start_with_a_minus(tmp_path, capsys):
    out = tmp_path / "a.csv"
    for spelling in (["--x0", "-pi/8,0.2,-0.3,0"], ["--x0=-pi/8,0.2,-0.3,0"]):
        args = ["simulate", "--controller", "oracle", *spelling, "--duration", "0.2", "--dt",
                "5e-3", "--output-dt", "0.05", "--out", str(out), "--explore"]  # fmt: skip
        code, err = cli(args, capsys)
        assert code == 0, err
        first = np.loadtxt(out, delimiter=",", skiprows=1)[0, 1:5]
        np.testing.assert_allclose(first, [-math.pi / 8, 0.2, -0.3, 0.0])


def test_only_a_list_after_x0_is_joined_to_it(tmp_path, capsys):
    from drrs.cli.parser import join_vector_values

    assert join_vector_values(["simulate", "--x0", "-1,0,0,0", "--quiet"]) == [
        "simulate", "--x0=-1,0,0,0", "--quiet"]  # fmt: skip
    unchanged = [["simulate", "--x0", "--quiet"], ["plot", "-a,b.csv"], ["--x0"],
                 ["simulate", "--command", "-1,0"]]  # fmt: skip
    for words in unchanged:
        assert join_vector_values(words) == words
    out = tmp_path / "a.csv"
    code, err = cli(["simulate", "--x0", "-1", "--out", str(out)], capsys)  # one number
    assert code == 2
    assert "--x0 PHI_V,PHI_H,DPHI_V,DPHI_H: expected 4 comma-separated numbers" in err
    assert not out.exists()


def test_x0_starts_a_sampled_run_there(tmp_path, capsys):
    out = tmp_path / "a.csv"
    code, err = cli(["simulate", "--controller", "oracle", "--rate", "100", "--effects", "none",
                     "--x0", "0.2,-0.4,0.1,0.05", "--duration", "0.2", "--out", str(out),
                     "--explore"],
                    capsys)  # fmt: skip
    assert code == 0, err
    np.testing.assert_allclose(np.loadtxt(out, delimiter=",", skiprows=1)[0, 1:5],
                               [0.2, -0.4, 0.1, 0.05])  # fmt: skip


def test_run_starts_the_rig_at_x0(tmp_path, capsys):
    rec = tmp_path / "r.csv"
    code, err = cli(["run", "--controller", "oracle", "--rate", "100", "--duration", "0.2",
                     "--effect", "noise_std=0", "--x0", "0.25,-0.5,0,0", "--record", str(rec),
                     *LOAD_TOLERANT, "--explore"],
                    capsys)  # fmt: skip
    assert code == 0, err
    r = read_recording(rec)
    assert r.meta["x0"] == [0.25, -0.5, 0.0, 0.0]
    # the first sample's encoder angles: the start state to the encoder's resolution
    first = [r.column("phi_v")[0], r.column("phi_h")[0]]
    np.testing.assert_allclose(first, [0.25, -0.5], atol=2e-3)
    rec.unlink()
    for bad, needle in [("1.2,0,0,0", "is at or past the phi_v limit of 60.0 deg"),
                        ("0,0,0", "expected 4 comma-separated numbers"),
                        ("0,inf,0,0", "is not finite")]:  # fmt: skip
        code, err = cli(["run", "--explore", "--x0", bad, "--record", str(rec)], capsys)
        assert code == 2
        assert needle in err
        assert not rec.exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--duration", "1e6"], "needs about 120 GB of memory"),
        (["--rate", "1e10"], "more than the 24.0 h allowed"),
        (["--set", "J1=9**9**9**9"], "is not a number"),
        (["--set", "J1=1e999"], "is not finite or too large"),
        (["--set", "J1=" + "(" * 1000], "is not a number"),
        (["--set", "J1=__import__('os')"], "is not a number"),
        (["--phi-v-limit", "95"], "between 0 and 90 deg"),
        (["--dt", "1e-3", "--output-dt", "1e-4"], "must not be smaller than --dt"),
        (["--rate", "300", "--output-dt", "0.005"], "not a multiple of the sample period"),
        (["--effect", "rotor_lag=0.1"], "give --rate HZ too"),
        (["--command-rate", "filtered"], "give --rate HZ too"),
        (["--command", "steps:1:0,0"], "first switch time must be 0"),
        (["--command", "step:1.5,0"], "phi_v limit"),
        (["--require-rms", "-1"], "must be a non-negative angle"),
        (["--dt", "nan"], "must be a positive finite number"),
    ],
)
def test_refused_before_any_work_in_one_line(tmp_path, capsys, monkeypatch, args, needle):
    import drrs.sampled
    import drrs.simulation

    def no_run(*a, **k):
        raise AssertionError("a run started before the input was checked")

    # before any work: neither engine is entered (a check, not a clock)
    monkeypatch.setattr(drrs.simulation, "simulate", no_run)
    monkeypatch.setattr(drrs.sampled, "simulate_sampled", no_run)
    out = tmp_path / "never.csv"
    code, err = cli(["simulate", *args, "--out", str(out)], capsys)
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert needle in err
    assert list(tmp_path.iterdir()) == []


def test_unwritable_out_is_refused_first_naming_the_users_path(tmp_path, capsys):
    (tmp_path / "f").write_text("a file")
    out = tmp_path / "f" / "o.csv"
    code, err = cli(["simulate", "--duration", "1e6", "--out", str(out)], capsys)
    assert code == 2
    assert f"--out {str(out)!r}" in err
    assert ".tmp" not in err
    code, err = cli(["simulate", "--out", "/dev/null"], capsys)
    assert code == 2
    assert "not a regular file" in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_out_folder(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code, err = cli(["simulate", "--out", str(ro / "a.csv")], capsys)
        assert code == 2
        assert "cannot write in folder" in err
    finally:
        ro.chmod(0o755)


def _closed_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--scheduler", "foo"], "is not a scheduler address"),
        (["--scheduler", "http://localhost:8787"], "the Dask dashboard"),
        (["--scheduler", f"tcp://127.0.0.1:{_closed_port()}"], "cannot reach the Dask scheduler"),
        (["--jobs", "-1"], "--jobs -1 must be 0"),
        (["--n", "0"], "--n 0 must be at least 1"),
        (["--n", "999999999999999999999999"], "of memory"),
        (["--controller", "magic"], "invalid choice"),
        (["--plant", "real"], "invalid choice"),
        (["--command-rate", "filtered"], "applies to the sampled loop: give --rate HZ too"),
        (["--rate", "500", "--command-rate", "late"], "invalid choice"),
    ],
)
def test_montecarlo_bad_options_one_line(tmp_path, capsys, extra, needle):
    out = tmp_path / "mc.json"
    code, err = cli(["montecarlo", "--n", "2", *extra, "--out", str(out)], capsys)
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert needle in err
    assert list(tmp_path.iterdir()) == []


def test_jobs_0_means_one_per_core_for_paper_and_montecarlo():
    from drrs.cli import _jobs

    assert _jobs(0) == (os.cpu_count() or 1)
    assert _jobs(3) == 3
    parser = build_parser()
    assert parser.parse_args(["paper", "--out", "d"]).jobs == 0
    assert parser.parse_args(["montecarlo", "--out", "m.json"]).jobs == 0


def test_run_applies_the_command_limits_of_simulate(tmp_path, capsys):
    rec = tmp_path / "r.csv"
    for command, needle in [("step:1.5,0", "reaches the phi_v limit of 60.0 deg"),
                            ("steps:0:0,0;0.1:1.2,0", "reaches the phi_v limit of 60.0 deg"),
                            ("harmonic:1.1,1", "reaches the phi_v limit of 60.0 deg")]:  # fmt: skip
        code, err = cli(["run", "--command", command, "--record", str(rec)], capsys)
        assert code == 2
        assert needle in err
        assert not rec.exists()


def test_replay_takes_the_model_from_the_recording(tmp_path, capsys):
    rec = tmp_path / "r.csv"
    code, err = cli(["run", "--preset", "quanser_aero2", "--controller", "oracle", "--command",
                     "step:0.3,1.0", "--rate", "100", "--duration", "0.5", "--effect",
                     "noise_std=0", "--record", str(rec), *LOAD_TOLERANT, "--explore"],
                    capsys)  # fmt: skip
    assert code == 0, err
    assert "final error [" in err
    meta = read_recording(rec).meta
    assert (meta["preset"], meta["plant"], meta["command_spec"]) == (
        "quanser_aero2", "gimbal", "step:0.3,1.0")  # fmt: skip
    assert main(["replay", "--record", str(rec)]) == 0
    out = capsys.readouterr().out
    assert "model (quanser_aero2, gimbal)" in out
    rms = [float(v) for v in out.split("RMS [")[1].split("]")[0].split(",")]
    assert max(rms) < 2e-3  # the same model: agreement to the encoder grid
    assert "recorded run against its command step:0.3,1.0: final error" in out
    for extra, needle in [
        (["--preset", "paper"], "--preset paper differs from the recording's preset quanser_aero2"),
        (["--plant", "paper"], "--plant paper differs from the recording's plant gimbal"),
        (["--set", "kf=1e-3"], "differs from the recording's sets"),
        (["--effect", "rotor_lag=0.5"], "rotor_lag 0.5 (recorded 0.16"),
        (["--effects", "none"], "rig effects differ from the recording's"),
    ]:
        code, err = cli(["replay", "--record", str(rec), *extra], capsys)
        assert code == 2, extra
        assert needle in err, (extra, err)
        assert len(err.splitlines()) == 1
    assert main(["replay", "--record", str(rec), "--preset", "quanser_aero2"]) == 0  # agrees


def test_csv_command_and_interp_on_the_command_line(tmp_path, capsys):
    cmd = tmp_path / "cmd.csv"
    cmd.write_text("t,r_v,r_h\n0,0,0\n1,0.2,0.1\n5,0.2,0.1\n")
    out = tmp_path / "a.csv"
    code, err = cli(["simulate", "--explore", "--controller", "oracle", "--command", f"csv:{cmd}",
                     "--duration", "0.2", "--dt", "5e-3", "--output-dt", "0.05",
                     "--out", str(out)], capsys)  # fmt: skip
    assert code == 0, err
    assert "(linear)" in err  # the default for a CSV
    assert not Path(str(out) + ".tmp").exists()
    assert math.isfinite(float(np.loadtxt(out, delimiter=",", skiprows=1)[-1, 1]))


def test_steps_command_end_to_end(tmp_path, capsys):
    out = tmp_path / "a.csv"
    code, err = cli(["simulate", "--controller", "oracle", "--command", "steps:0:0.3,1.0;1:0,-0.5",
                     "--duration", "2", "--dt", "5e-3", "--output-dt", "0.05", "--out", str(out),
                     "--explore"],
                    capsys)  # fmt: skip
    assert code == 0, err
    assert "steps 0 s: [0.3, 1]; 1 s: [0, -0.5] rad" in err
    assert out.exists()
    for bad, needle in [
        ("steps:0:0.3,1.0;5:0,0;2:1,1", "strictly increasing, got [0, 5, 2] s"),
        ("steps:0:0.3 1.0", "switch 1 '0:0.3 1.0' needs two angles RV,RH separated by a comma"),
        ("steps:0:0.3,nan", "angle=nan is not finite"),
        ("steps:0:0,0;1:pi/2,0", "command pitch 90.0 deg at t=1 s reaches the phi_v limit"),
        ("steps:", "no switches"),
        ("steps:2:0,0", "first switch time must be 0 (got 2 s)"),
    ]:
        out.unlink(missing_ok=True)
        code, err = cli(["simulate", "--command", bad, "--duration", "2", "--out", str(out),
                         "--explore"],
                        capsys)  # fmt: skip
        assert code == 2, bad
        assert needle in err, (bad, err)
        assert len(err.splitlines()) == 1
        assert not out.exists()


def test_interp_chooses_how_a_csv_command_is_read(tmp_path, capsys):
    cmd = tmp_path / "cmd.csv"
    cmd.write_text("t,r_v,r_h\n0,0,0\n0.1,0.2,0.4\n1,0.2,0.4\n")
    out = tmp_path / "a.csv"
    base = ["simulate", "--controller", "oracle", "--command", f"csv:{cmd}", "--duration", "0.2",
            "--dt", "5e-3", "--output-dt", "0.05", "--out", str(out), "--explore"]  # fmt: skip
    for interp in ("previous", "linear", "cubic"):
        code, err = cli([*base, "--interp", interp], capsys)
        assert code == 0, err
        assert f"samples from cmd.csv ({interp})" in err
    out.unlink()
    code, err = cli([*base, "--interp", "spline"], capsys)
    assert code == 2
    assert "invalid choice: 'spline'" in err
    assert not out.exists()
    # a recording keeps the interpolation, and reading it rebuilds the command with it
    from drrs.runio import read_run

    rec = tmp_path / "r.csv"
    code, err = cli(["run", "--controller", "oracle", "--rate", "100", "--duration", "0.2",
                     "--command", f"csv:{cmd}", "--interp", "previous", "--record", str(rec),
                     *LOAD_TOLERANT, "--explore"],
                    capsys)  # fmt: skip
    assert code == 0, err
    assert read_recording(rec).meta["interp"] == "previous"
    run = read_run(rec)
    want = np.where(run.t[:, None] < 0.1, 0.0, [0.2, 0.4])  # held samples, no ramp
    np.testing.assert_allclose(run.r, want, atol=1e-12)
    parser = build_parser()
    for cmd_name, extra in (("plot", ["x.csv", "--out", "x.png"]),
                            ("animate", ["x.csv", "--out", "x.gif"])):  # fmt: skip
        assert parser.parse_args([cmd_name, *extra]).interp == "linear"
        assert parser.parse_args([cmd_name, *extra, "--interp", "cubic"]).interp == "cubic"


def test_long_runs_show_an_estimate_and_progress(tmp_path, capsys, monkeypatch):
    import drrs.cli.progress as cli_module

    monkeypatch.setattr(cli_module, "PROGRESS_AFTER", 0.0)
    monkeypatch.setattr(cli_module._Ticker, "period", 0.05)
    out = tmp_path / "a.csv"
    args = ["simulate", "--preset", "quanser_aero2", "--controller", "oracle", "--rate", "500",
            "--command", "step:0.3,1.0", "--duration", "200", "--out", str(out)]  # fmt: skip
    code, err = cli(args, capsys)
    assert code == 0
    lines = err.splitlines()
    assert "steps" in lines[0]
    assert "(estimated)" in lines[0]
    assert any("elapsed of about" in ln for ln in lines[1:-1])
    assert "final error" in lines[-1]
    code, err = cli([*args, "--quiet"], capsys)
    assert len(err.splitlines()) == 1


def test_the_csv_description_holds_what_made_the_run(tmp_path, capsys):
    from drrs.animate import geometry_for
    from drrs.params import preset as preset_params
    from drrs.runio import read_run

    out = tmp_path / "aero2.csv"
    args = ["simulate", "--preset", "quanser_aero2", "--set", "ell=0.2", "--controller", "oracle",
            "--command", "step:0.3,1.0", "--rate", "100", "--duration", "0.5", "--out", str(out),
            "--explore"]  # fmt: skip
    code, err = cli(args, capsys)
    assert code == 0, err
    run = read_run(out)
    assert run.meta["preset"] == "quanser_aero2"
    assert run.meta["sets"] == {"ell": 0.2}
    assert run.meta["params"]["ell"] == 0.2
    assert run.meta["effects"]["encoder_counts"] == 2048
    assert run.meta["rate"] == 100.0
    # the reference comes back from the command the description names
    np.testing.assert_allclose(run.r, np.tile([0.3, 1.0], (run.t.size, 1)))
    # the animation draws the Aero 2 with its override, not the paper's Table 1
    drawn = geometry_for(run, None, {})
    assert drawn.ell == 0.2
    assert drawn.J2 == preset_params("quanser_aero2").J2
