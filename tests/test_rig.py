"""Rig runtime: the real-time loop, the safety supervisor, recordings and replay.

The loop runs here on a fake clock (no timing is asserted); real-time figures
are measured by benchmarks/realtime_loop.py.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import drrs
from drrs.commands import Step
from drrs.control.designs import OracleController
from drrs.effects import RigEffects, preset_effects
from drrs.errors import ConfigError
from drrs.rig import (
    RECORD_COLUMNS,
    Measurement,
    Recorder,
    Rig,
    SafetyLimits,
    SimulatedRig,
    Supervisor,
    read_recording,
    replay_controller,
    replay_model,
    run_realtime,
)
from drrs.sampled import SampledController, angle_error_bound, simulate_sampled

AERO = drrs.preset("quanser_aero2")
EFF = preset_effects("quanser_aero2")
CMD = Step([0.3, 1.0])


class FakeClock:
    """A clock that only moves when slept on (or jumped)."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


class ScriptedRig(Rig):
    """A rig whose readings come from a function of the read number."""

    def __init__(self, reading, clock):
        self.reading = reading
        self.clock = clock
        self.n = 0
        self.writes: list[np.ndarray] = []
        self.stops = 0
        self.writes_at_stop: int | None = None

    def read(self):
        self.n += 1
        return self.reading(self.n, self.clock())

    def write(self, w_cmd):
        if self.stops:
            raise AssertionError("write after stop")
        self.writes.append(np.array(w_cmd))
        return None

    def stop_motors(self):
        self.stops += 1
        if self.writes_at_stop is None:
            self.writes_at_stop = len(self.writes)


def _healthy(n, t):
    return Measurement(t=t, angles=np.array([0.01, 0.02]), rotor_speed=np.zeros(2), seq=n)


def _ctrl(rate=100.0, rotor_limit=EFF.rotor_limit, controller=None):
    # told the rig's specs, as `drrs run` and simulate_sampled tell it
    return SampledController(
        OracleController(AERO) if controller is None else controller,
        CMD,
        rate=rate,
        rotor_limit=rotor_limit,
        actuator_lag=EFF.rotor_lag,
        input_delay=EFF.input_delay,
        angle_error=angle_error_bound(EFF),
    )


def _run(rig, clock, ctrl=None, **kw):
    kw.setdefault("duration", 1.0)
    return run_realtime(
        rig, _ctrl() if ctrl is None else ctrl, clock=clock, sleep=clock.sleep, **kw
    )


def test_loop_on_the_simulated_rig_is_the_sampled_data_simulation(tmp_path):
    # with a clock that only moves between samples, the loop holds each command
    # exactly one period: it must reproduce simulate_sampled sample for sample
    clock = FakeClock()
    rig = SimulatedRig(AERO, EFF, seed=4, clock=clock)
    report = _run(rig, clock, duration=3.0, record=tmp_path / "run.csv")
    assert report.status == "completed", report.reason
    assert report.samples == 300
    assert report.misses == 0
    ref = simulate_sampled(
        AERO, controller="oracle", command=CMD, duration=3.0, rate=100.0, effects=EFF, seed=4
    )
    rec = read_recording(tmp_path / "run.csv")
    assert rec.complete
    assert rec.data.shape == (300, len(RECORD_COLUMNS))
    np.testing.assert_allclose(rec.column("t"), np.arange(300) / 100.0, atol=1e-12)
    y = np.column_stack([rec.column("phi_v"), rec.column("phi_h")])
    w = np.column_stack([rec.column("w_cmd_a"), rec.column("w_cmd_b")])
    np.testing.assert_allclose(y, ref.meta["y"][:300], atol=1e-12)
    np.testing.assert_allclose(w, ref.meta["w_cmd"][:300], rtol=1e-9, atol=1e-9)
    assert rig.stopped


def test_replay_reproduces_a_recorded_run(tmp_path):
    # noise off: the model driven by the recorded commands lands on the
    # recorded encoder readings exactly; the controller recomputes each command
    eff = RigEffects(**{**EFF.__dict__, "noise_std": 0.0})
    clock = FakeClock()
    rig = SimulatedRig(AERO, eff, clock=clock)
    _run(rig, clock, duration=2.0, record=tmp_path / "run.csv")
    rec = read_recording(tmp_path / "run.csv")
    fit = replay_model(rec, AERO, eff)
    np.testing.assert_array_equal(fit.predicted_encoder, fit.measured)
    assert np.all(fit.residual_max <= eff.resolution / 2 * (1 + 1e-9))
    again = replay_controller(rec, _ctrl())
    assert again.max_difference == 0.0
    # a wrong model does not reproduce it
    wrong = replay_model(rec, AERO, RigEffects(**{**eff.__dict__, "gravity_torque": 0.0}))
    assert np.max(wrong.residual_max) > 10 * eff.resolution


def test_replay_refuses_a_rate_mismatch(tmp_path):
    clock = FakeClock()
    _run(SimulatedRig(AERO, EFF, clock=clock), clock, duration=0.1, record=tmp_path / "r.csv")
    with pytest.raises(ConfigError, match="Hz"):
        replay_controller(read_recording(tmp_path / "r.csv"), _ctrl(rate=500.0))


@pytest.mark.parametrize(
    ("reading", "limits", "match"),
    [
        (
            lambda n, t: Measurement(t, np.array([1.2 if n > 5 else 0.0, 0.0]), None, n),
            SafetyLimits(),
            "pitch limit",
        ),
        (
            lambda n, t: Measurement(t, np.array([0.0, -0.8 if n > 5 else 0.0]), None, n),
            SafetyLimits(yaw_limit=0.7),
            "yaw limit",
        ),
        (
            lambda n, t: Measurement(t, np.array([math.nan if n > 5 else 0.0, 0.0]), None, n),
            SafetyLimits(),
            "non-finite sensor",
        ),
        (
            lambda n, t: Measurement(t, np.zeros(2), None, min(n, 5)),
            SafetyLimits(stale_after=0.05),
            "stale sensors",
        ),
        (
            lambda n, t: Measurement(t, np.zeros(2), np.array([0.0, 500.0 if n > 5 else 0.0]), n),
            SafetyLimits(rotor_limit=270.0),
            "rotor limit: measured",
        ),
        (
            lambda n, t: Measurement(t, np.zeros(2), np.array([math.inf, 0.0]), n),
            SafetyLimits(),
            "non-finite rotor speed",
        ),
    ],
)
def test_supervisor_trips_on_sensor_faults_and_stops_the_motors(reading, limits, match):
    clock = FakeClock()
    rig = ScriptedRig(reading, clock)
    report = _run(rig, clock, supervisor=Supervisor(limits))
    assert report.status == "tripped"
    assert match in report.reason
    assert rig.stops == 1
    assert report.samples == rig.writes_at_stop < 100


def test_supervisor_trips_on_a_rotor_command_beyond_the_limit():
    clock = FakeClock()
    rig = ScriptedRig(lambda n, t: Measurement(t, np.array([-0.3, -1.0]), None, n), clock)
    ctrl = _ctrl(rotor_limit=math.inf)  # the controller does not clip
    report = _run(rig, clock, ctrl, supervisor=Supervisor(SafetyLimits(rotor_limit=5.0)))
    assert report.status == "tripped"
    assert "rotor limit: commanded" in report.reason
    assert rig.stops == 1
    assert all(np.max(np.abs(w)) <= 5.0 for w in rig.writes)


def test_supervisor_trips_on_a_nonfinite_command():
    class Singular(OracleController):
        def control(self, t, x, z, command):
            return np.array([math.nan, 0.0]) if t > 0.05 else np.zeros(2)

    clock = FakeClock()
    rig = ScriptedRig(_healthy, clock)
    report = _run(rig, clock, _ctrl(controller=Singular(AERO)))
    assert report.status == "tripped"
    assert "non-finite rotor command" in report.reason
    assert rig.stops == 1
    assert all(np.all(np.isfinite(w)) for w in rig.writes)


def test_loop_stops_when_it_falls_too_far_behind():
    clock = FakeClock()

    def reading(n, t):
        if n == 10:
            clock.t += 0.5  # the process was stalled for half a second
        return _healthy(n, t)

    rig = ScriptedRig(reading, clock)
    report = _run(rig, clock, max_lateness=0.1)
    assert report.status == "tripped"
    assert "loop overrun" in report.reason
    assert rig.stops == 1


def test_interrupt_and_errors_stop_the_motors(tmp_path):
    clock = FakeClock()

    def interrupted(n, t):
        if n == 7:
            raise KeyboardInterrupt
        return _healthy(n, t)

    rig = ScriptedRig(interrupted, clock)
    report = _run(rig, clock, record=tmp_path / "i.csv")
    assert report.status == "interrupted"
    assert rig.stops == 1
    rec = read_recording(tmp_path / "i.csv")
    assert rec.data.shape[0] == 6
    assert rec.end is not None
    assert rec.end.startswith("interrupted")

    def broken(n, t):
        if n == 3:
            raise OSError("encoder board unplugged")
        return _healthy(n, t)

    rig = ScriptedRig(broken, clock)
    with pytest.raises(OSError, match="unplugged"):
        _run(rig, clock)
    assert rig.stops == 1


def test_deadline_misses_are_counted():
    clock = FakeClock()

    class Slow(ScriptedRig):
        def write(self, w_cmd):
            if self.n % 4 == 0:
                clock.t += 0.015  # this sample's work overruns its 10 ms period
            return super().write(w_cmd)

    report = _run(Slow(_healthy, clock), clock, duration=1.0)
    assert report.status == "completed"
    assert report.misses == 25
    assert report.miss_rate == pytest.approx(0.25)
    assert report.lateness_max == pytest.approx(0.005, abs=1e-9)


def test_simulated_rig_stop_cuts_the_rotors():
    clock = FakeClock()
    eff = RigEffects(rotor_lag=0.16)
    rig = SimulatedRig(AERO, eff, clock=clock)
    rig.read()
    rig.write(np.array([200.0, 200.0]))
    clock.t = 0.5
    rig.read()
    w_before = rig.state[4:]
    rig.stop_motors()
    rig.write(np.array([200.0, 200.0]))  # ignored once stopped
    clock.t = 0.5 + 0.16
    m = rig.read()
    np.testing.assert_allclose(m.rotor_speed, w_before * math.exp(-1.0), rtol=1e-6)


def test_recording_tolerates_a_cut_last_line_and_refuses_corruption(tmp_path):
    path = tmp_path / "r.csv"
    rec = Recorder(path, {"rate": 100.0})
    for k in range(5):
        rec.append([k] + [0.5] * (len(RECORD_COLUMNS) - 1))
    rec._fh.write("5,0.05,0.0")  # a kill in the middle of a line
    rec.close()  # no end mark
    out = read_recording(path)
    assert out.data.shape == (5, len(RECORD_COLUMNS))
    assert out.truncated
    assert not out.complete
    text = path.read_text().splitlines()
    text.insert(4, "garbage")
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(ConfigError, match="malformed"):
        read_recording(path)
    path.write_text("hello\n")
    with pytest.raises(ConfigError, match="not a drrs recording"):
        read_recording(path)
    with pytest.raises(ConfigError, match="does not exist"):
        read_recording(tmp_path / "missing.csv")


def test_bad_limits_are_refused():
    with pytest.raises(ConfigError, match="pitch_limit"):
        SafetyLimits(pitch_limit=-1.0)
    with pytest.raises(ConfigError, match="duration"):
        run_realtime(ScriptedRig(_healthy, FakeClock()), _ctrl(), duration=0.0)


def test_a_recording_survives_a_kill(tmp_path):
    path = tmp_path / "killed.csv"
    env = dict(os.environ, PYTHONPATH=str(Path(drrs.__file__).parents[1]))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "drrs.cli",
            "run",
            "--rig",
            "simulated",
            "--rate",
            "200",
            "--duration",
            "120",
            "--max-lateness",
            "10",  # a loaded test machine may stall; this test is about the recording
            "--record",
            str(path),
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        # a time-out, not a measure: a loaded machine whose kernels are not yet
        # cached may spend minutes compiling before the first sample
        deadline = time.monotonic() + 300.0
        while time.monotonic() < deadline:
            if path.exists() and path.read_text().count("\n") >= 2 + 100:
                break
            if proc.poll() is not None:
                pytest.fail(f"the run ended (exit {proc.returncode}) before 100 samples")
            time.sleep(0.05)
        else:
            pytest.fail("the run wrote fewer than 100 samples in 300 s")
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    rec = read_recording(path)
    assert not rec.complete
    n = rec.data.shape[0]
    assert n >= 100
    np.testing.assert_array_equal(rec.column("k"), np.arange(n))
    assert np.all(np.isfinite(rec.column("phi_v")))
    assert rec.meta["rate"] == 200.0


def test_cli_run_and_replay(tmp_path, capsys):
    from drrs.cli import main

    path = tmp_path / "run.csv"
    rc = main(
        [
            "run",
            "--explore",
            "--rig",
            "simulated",
            "--rate",
            "100",
            "--duration",
            "0.3",
            "--record",
            str(path),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "completed" in err
    rec = read_recording(path)
    assert rec.complete
    assert rec.data.shape[0] == 30
    assert rec.meta["preset"] == "paper"  # the defaults of drrs simulate
    assert main(["replay", "--record", str(path)]) == 0
    assert "30 samples" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--pitch-limit", "0"], "pitch_limit"),
        (["--rig", "quanser"], "unknown rig"),
        (["--rate", "-5"], "rate"),
    ],
)
def test_cli_run_bad_options_fail_in_one_line(tmp_path, capsys, extra, match):
    from drrs.cli import main

    path = tmp_path / "run.csv"
    assert main(["run", "--duration", "0.1", "--record", str(path), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert match in err
    assert not path.exists()


def test_an_existing_recording_is_not_overwritten(tmp_path, capsys):
    from drrs.cli import main

    path = tmp_path / "keep.csv"
    path.write_text("precious\n")
    clock = FakeClock()
    with pytest.raises(ConfigError, match="already exists"):
        _run(SimulatedRig(AERO, EFF, clock=clock), clock, duration=0.1, record=path)
    assert path.read_text() == "precious\n"
    assert main(["run", "--duration", "0.05", "--record", str(path)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert path.read_text() == "precious\n"
    report = _run(
        SimulatedRig(AERO, EFF, clock=clock), clock, duration=0.1, record=path, overwrite=True
    )
    assert report.status == "completed"
    assert read_recording(path).data.shape[0] == 10


class StallingClock(FakeClock):
    """A fake clock whose sleeps now and then overrun: the host stalled the process."""

    def __init__(self, stalls: dict[int, float]) -> None:
        super().__init__()
        self.stalls = stalls
        self.n = 0

    def sleep(self, dt: float) -> None:
        self.n += 1
        self.t += dt + self.stalls.get(self.n, 0.0)


def test_the_loop_gives_the_controller_the_measured_time_of_late_samples(tmp_path):
    # stalls of 25-35 ms: the late samples run at once with the reading's time;
    # the run is the sampled-data simulation at those sample times, and the
    # replay recomputes its commands from the recorded times
    clock = StallingClock({10: 0.025, 40: 0.035, 41: 0.004, 120: 0.03})

    class Busy(SimulatedRig):
        def read(self):
            clock.t += 1e-4  # the loop's own time per sample, before the reading
            return super().read()

    rig = Busy(AERO, EFF, seed=4, clock=clock)
    report = _run(rig, clock, duration=2.0, record=tmp_path / "run.csv")
    assert report.status == "completed", report.reason
    rec = read_recording(tmp_path / "run.csv")
    t = rec.column("t")
    gaps = np.diff(t)
    assert gaps.max() > 0.03
    assert gaps.min() == pytest.approx(1e-4)  # the overdue samples, back to back
    assert np.sum(gaps > 0.015) == 3
    times = np.concatenate([t - t[0], [t[-1] - t[0] + 0.01]])
    ref = simulate_sampled(
        AERO,
        controller="oracle",
        command=CMD,
        duration=2.0,
        rate=100.0,
        effects=EFF,
        seed=4,
        sample_times=times,
    )
    w = np.column_stack([rec.column("w_cmd_a"), rec.column("w_cmd_b")])
    np.testing.assert_allclose(w, ref.meta["w_cmd"][:-1], rtol=1e-9, atol=1e-9)
    assert rec.meta["sample_times"] == "measured"
    assert replay_controller(rec, _ctrl()).max_difference == 0.0


def test_the_loop_trips_on_a_reading_time_that_does_not_advance():
    clock = FakeClock()
    rig = ScriptedRig(lambda n, t: _healthy(n, min(t, 0.05)), clock)
    report = _run(rig, clock)
    assert report.status == "tripped"
    assert "bad sample time" in report.reason
    assert "does not come after" in report.reason
    assert rig.stops == 1
