"""Identification of a rig from its recordings (drrs.identify, drrs identify, preset files).

The recordings are of simulated rigs whose plant is known: open-loop rotor
commands (sums of sines, fast to simulate) and one closed-loop run of the
real-time loop (oracle on the Aero 2, harmonic command), each 60 s with
every effect of the Aero 2 (gravity, friction, disturbance, rotor lag and
limit, encoder quantization, noise, one sample of delay). The truth is
``theta_true(params)`` and each torque over its joint's inertia.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import drrs
from drrs.cli import main
from drrs.commands import Harmonic
from drrs.control.designs import make_controller
from drrs.effects import RigEffects, measure, preset_effects, scaled_to
from drrs.effects.plant import PlantIntegrator
from drrs.errors import ConfigError
from drrs.identify import identify, identify_file, physical
from drrs.identify.regression import Kernel, rotor_speeds
from drrs.model import theta_true
from drrs.montecarlo.rig import ScaledEffects, plant_effects
from drrs.presetfile import preset_text, read_preset_file
from drrs.rig import Recorder, SimulatedRig, read_recording, run_realtime
from drrs.sampled import SampledController, angle_error_bound
from drrs.scenario import load_scenario

AERO = drrs.preset("quanser_aero2")
EFF = preset_effects("quanser_aero2")
#: Another plant and other effects: heavier arm, the back rotor at 60 deg, a
#: stronger thrust, twice the gravity, other friction and disturbances.
VARIANT = dataclasses.replace(AERO, J1=8e-3, J2=0.028, kf=5e-6, beta_b=math.pi / 3)
VARIANT_EFF = dataclasses.replace(
    EFF, gravity_torque=0.05, viscous_h=0.008, coulomb_h=0.0015, disturbance_v=-0.003,
    disturbance_h=0.001,
)  # fmt: skip


#: The Aero 2 without disturbances and without pitch Coulomb friction.
CALM_EFF = dataclasses.replace(EFF, disturbance_v=0.0, disturbance_h=0.0, coulomb_v=0.0)


def _meta(params, effects, plant="gimbal"):
    eff = {
        k: (None if isinstance(v, float) and math.isinf(v) else v)
        for k, v in dataclasses.asdict(effects).items()
    }
    return {"plant": plant, "params": dataclasses.asdict(params), "effects": eff}


def record_open_loop(path, params, effects, *, duration=60.0, rate=500.0, seed=0, plant="gimbal"):
    """A recording of the rig under open-loop rotor commands (five sines per rotor)."""
    rng = np.random.default_rng(seed)
    h = 1.0 / rate
    integ = PlantIntegrator(params, effects, plant=plant)
    s = np.zeros(6)
    pending = [np.zeros(2) for _ in range(effects.input_delay)]
    freqs = np.array([0.07, 0.13, 0.23, 0.37, 0.61])
    phases = rng.uniform(0, 2 * np.pi, (2, len(freqs)))
    with Recorder(path, _meta(params, effects, plant)) as rec:
        for k in range(round(duration * rate)):
            t = k * h
            y = measure(s, effects, rng)
            a = np.sin(2 * np.pi * freqs[None, :] * t + phases).mean(axis=1)
            w = 0.8 * effects.rotor_limit * np.clip(1.6 * a, -1, 1)
            rec.append([k, t, t, y[0], y[1], 0.0, 0.0, w[0], w[1], 0.0, 0.0])
            pending.append(w)
            s = integ.advance(s, pending.pop(0), h)
        rec.close("completed")
    return path


class FakeClock:
    """A clock that only moves when slept on."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


def record_closed_loop(path, *, rate=500.0, duration=60.0):
    """``drrs run --rig simulated --controller oracle --command harmonic --record``, in Python."""
    clock = FakeClock()
    rig = SimulatedRig(AERO, EFF, seed=3, clock=clock)
    ctrl = SampledController(
        make_controller("oracle", AERO), Harmonic(), rate=rate, rotor_limit=EFF.rotor_limit,
        actuator_lag=EFF.rotor_lag, input_delay=EFF.input_delay, angle_error=angle_error_bound(EFF),
    )  # fmt: skip
    meta = {**_meta(AERO, EFF), "preset": "quanser_aero2"}
    run_realtime(rig, ctrl, duration=duration, record=path, meta=meta, clock=clock,
                 sleep=clock.sleep)  # fmt: skip
    return path


def torques_over_inertia(params, effects):
    """The truth of the fitted torques: each over its joint's inertia (``J2``, ``J3``)."""
    j2, j3 = params.J2, params.J3
    return {
        "gravity_j2": effects.gravity_torque / j2,
        "viscous_j2": effects.viscous_v / j2,
        "coulomb_j2": effects.coulomb_v / j2,
        "disturbance_j2": effects.disturbance_v / j2,
        "viscous_j3": effects.viscous_h / j3,
        "coulomb_j3": effects.coulomb_h / j3,
        "disturbance_j3": effects.disturbance_h / j3,
    }


@pytest.fixture(scope="module")
def open_loop(tmp_path_factory):
    """Three open-loop recordings and their fits: (params, effects, recording, identification)."""
    d = tmp_path_factory.mktemp("identify")
    cases = [(AERO, EFF, 0), (AERO, CALM_EFF, 1), (VARIANT, VARIANT_EFF, 2)]
    out = []
    for i, (p, e, seed) in enumerate(cases):
        rec = record_open_loop(d / f"open{i}.csv", p, e, seed=seed)
        out.append((p, e, rec, identify(read_recording(rec))))
    return out


@pytest.fixture(scope="module")
def closed_loop(tmp_path_factory):
    rec = record_closed_loop(tmp_path_factory.mktemp("identify_cl") / "run.csv")
    return rec, identify(read_recording(rec))


# --- the pieces, against closed forms ------------------------------------------------


def test_kernel_derivatives_are_those_of_the_smoothed_signal():
    # y = sin(w t): K * y = A sin(w t) for a symmetric K, so K' * y = A w cos(w t)
    # and K'' * y = -w^2 A sin(w t); A is the kernel's transform at w
    h, w = 0.002, 3.0
    k = Kernel.make(h, 0.8)
    t = np.arange(4000) * h
    y = np.sin(w * t)
    tc = t[k.half : len(t) - k.half]
    tau = np.arange(-k.half, k.half + 1) * h
    amp = float(np.sum(k.k0 * np.cos(w * tau)))
    # (the sums are the rectangle rule of the convolutions: 1e-4 of the amplitude)
    assert np.allclose(k.apply(y, 0), amp * np.sin(w * tc), atol=1e-9)
    assert np.allclose(k.apply(y, 1), amp * w * np.cos(w * tc), atol=1e-4 * w)
    assert np.allclose(k.apply(y, 2), -(w**2) * amp * np.sin(w * tc), atol=1e-4 * w**2)


def test_rotor_speeds_follow_the_first_order_lag_in_closed_form():
    # a constant command from rest: w(t) = u (1 - exp(-(t - t1) / tau)) after the
    # write t1 that applies it (delay 1: the first write applies the zero before it)
    t = np.arange(200) * 0.01
    w = np.tile([100.0, -50.0], (200, 1))
    got = rotor_speeds(t, t, w, lag=0.16, delay=1, limit=math.inf)
    want = np.outer(np.clip(1 - np.exp(-(t - 0.01) / 0.16), 0, None), [100.0, -50.0])
    assert np.allclose(got, want, rtol=0, atol=1e-9)
    # the limit clips the command before the lag
    got = rotor_speeds(t, t, w, lag=0.16, delay=0, limit=60.0)
    assert np.allclose(
        got[-1], [60.0 * (1 - math.exp(-1.99 / 0.16)), -50 * (1 - math.exp(-1.99 / 0.16))]
    )


# --- the fit on known plants ---------------------------------------------------------


def test_theta_within_5_percent_of_the_truth(open_loop, closed_loop):
    fits = [(p, ident) for p, _, _, ident in open_loop] + [(AERO, closed_loop[1])]
    for p, ident in fits:
        truth = theta_true(p)
        rel = np.abs(ident.theta - truth) / np.abs(truth)
        assert np.all(rel < 0.05), rel


def test_intervals_cover_the_truth_on_most_runs(open_loop):
    covered = np.array(
        [
            (ident.theta_low <= theta_true(p)) & (theta_true(p) <= ident.theta_high)
            for p, _, _, ident in open_loop
        ]
    )
    # each entry of Theta on at least two of the three runs, and most overall
    assert np.all(covered.sum(axis=0) >= 2), covered
    assert covered.mean() >= 0.75, covered


def test_gravity_friction_and_disturbance_are_recovered(open_loop):
    for p, e, _, ident in open_loop:
        truth = torques_over_inertia(p, e)
        got = {**ident.pitch, **ident.yaw}
        inside = 0
        for name, want in truth.items():
            # the pitch's Coulomb friction, a tenth of the yaw's, is the smallest
            # torque (0.0003 N m): within 15 %; every other within 5 %
            # an absent torque fits within 0.005 1/s^2 of 0 (6 % of the Aero 2's
            # pitch disturbance over J2)
            rel = 0.15 if name == "coulomb_j2" else 0.05
            close = pytest.approx(want, rel=rel) if want else pytest.approx(0.0, abs=0.005)
            assert got[name].value == close, name
            inside += got[name].low <= want <= got[name].high
        assert inside >= len(truth) - 2, (inside, len(truth))


def test_rotor_lag_and_delay(open_loop, closed_loop):
    for _, e, _, ident in open_loop:
        assert ident.rotor_lag.value == pytest.approx(e.rotor_lag, rel=0.01)
        assert ident.input_delay == e.input_delay  # the recording's metadata states it
    assert closed_loop[1].rotor_lag.value == pytest.approx(EFF.rotor_lag, rel=0.05)


def test_the_delay_is_searched_when_the_recording_states_none(open_loop):
    _, e, rec, _ = open_loop[0]
    ident = identify(read_recording(rec))  # identify() itself searches unless told
    assert ident.input_delay == e.input_delay


def test_the_papers_plant_model(tmp_path):
    # a rig that follows the paper's printed equations, fitted with them (the
    # recording says which model); its Theta1 is the paper's
    rec = record_open_loop(tmp_path / "paper.csv", AERO, EFF, seed=4, plant="paper")
    ident = identify(read_recording(rec), input_delay=1, rotor_lag=EFF.rotor_lag)
    assert ident.plant == "paper"
    truth = theta_true(AERO, "paper")
    assert np.all(np.abs(ident.theta - truth) < 0.05 * np.abs(truth))


def test_canonical_params_reproduce_theta_and_the_torques(open_loop):
    for p, e, rec, ident in open_loop:
        phys = physical(ident, read_recording(rec).meta)
        # the convention: J2, ell and ktau/(kf ell) are the recording's
        assert phys.params.J2 == p.J2
        assert phys.params.ell == p.ell
        assert phys.params.ktau / phys.params.kf == pytest.approx(p.ktau / p.kf, rel=1e-9)
        assert np.allclose(theta_true(phys.params), theta_true(p), rtol=0.02)
        for name in ("gravity_torque", "viscous_v", "viscous_h", "coulomb_h", "disturbance_h"):
            # [N m]; an absent torque within 1e-4 N m of 0 (5 % of the Aero 2's disturbance)
            want = getattr(e, name)
            assert getattr(phys.effects, name) == pytest.approx(want, rel=0.05, abs=1e-4), name
        assert phys.effects.rotor_limit == e.rotor_limit


# --- the preset file and the command line --------------------------------------------


def test_identify_writes_a_preset_that_simulate_reads(open_loop, tmp_path, capsys):
    _, _, rec, _ = open_loop[0]
    out = tmp_path / "rig.toml"
    assert main(["identify", str(rec), "--out", str(out)]) == 0
    pf = read_preset_file(out)
    assert pf.plant == "gimbal"
    assert np.allclose(theta_true(pf.params), theta_true(AERO), rtol=0.02)
    assert drrs.preset_from_file(out) == pf.params
    # refused without --overwrite, with one line
    capsys.readouterr()
    assert main(["identify", str(rec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "already exists" in err
    assert "--overwrite" in err
    assert "\n" not in err
    assert main(["identify", str(rec), "--out", str(out), "--overwrite", "--quiet"]) == 0
    # the round trip: the identified rig simulated
    csv = tmp_path / "sim.csv"
    code = main(
        ["simulate", "--preset-file", str(out), "--controller", "oracle", "--command",
         "step:0.2,0.5", "--rate", "500", "--duration", "3", "--explore", "--quiet",
         "--out", str(csv)]
    )  # fmt: skip
    assert code == 0
    assert csv.exists()
    # and the recording replayed through it: within a few encoder counts over 60 s
    capsys.readouterr()
    assert main(["replay", "--record", str(rec), "--preset-file", str(out)]) == 0
    line = capsys.readouterr().out
    rms = [float(v) for v in line.split("RMS [")[1].split("]")[0].split(",")]
    assert max(rms) < 0.01, line


def test_preset_file_and_preset_are_exclusive(open_loop, tmp_path, capsys):
    _, _, rec, _ = open_loop[0]
    out = tmp_path / "rig.toml"
    identify_file(rec, out)
    code = main(["simulate", "--preset-file", str(out), "--preset", "quanser_aero2",
                 "--out", str(tmp_path / "x.csv")])  # fmt: skip
    assert code == 2
    assert "keep one" in capsys.readouterr().err


def test_montecarlo_scales_a_preset_files_effects_from_its_plant():
    # on its own plant the effects are the file's; on a plant with every
    # inertia doubled, scaled_to's rule with the file's plant as reference
    se = ScaledEffects(EFF, AERO, "file:rig.toml")
    assert plant_effects(se, AERO) == EFF
    big = dataclasses.replace(AERO, J1=2 * AERO.J1, J2=2 * AERO.J2, J3=2 * AERO.J3)
    got = plant_effects(se, big)
    assert got == scaled_to(EFF, big, reference=AERO)
    assert got.gravity_torque == pytest.approx(2 * EFF.gravity_torque)


# --- recordings that cannot be identified --------------------------------------------


def _rewrite(src, dst, change):
    rec = read_recording(src)
    data = change(rec.data.copy())
    with Recorder(dst, rec.meta) as out:
        for row in data:
            out.append(row)
        out.close("completed")
    return dst


def test_a_short_recording_is_refused(open_loop, tmp_path):
    _, _, rec, _ = open_loop[0]
    short = _rewrite(rec, tmp_path / "short.csv", lambda d: d[:2500])
    with pytest.raises(ConfigError, match="too short: 5 s"):
        identify(read_recording(short))


def test_a_recording_without_yaw_motion_is_refused(open_loop, tmp_path, capsys):
    _, _, rec, _ = open_loop[0]

    def still_yaw(d):
        d[:, 4] = 0.0  # phi_h
        return d

    f = _rewrite(rec, tmp_path / "still.csv", still_yaw)
    with pytest.raises(ConfigError, match="does not excite the yaw axis"):
        identify(read_recording(f))
    assert main(["identify", str(f), "--out", str(tmp_path / "r.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "does not excite the yaw axis" in err
    assert not (tmp_path / "r.toml").exists()


def test_late_samples_are_moved_to_their_due_times(open_loop, tmp_path):
    # every 7th reading stamped 0.5 ms late (a quarter period, as a loop on a
    # busy computer): the angles are interpolated onto the even grid
    p, _, rec, _ = open_loop[0]

    def jitter(d):
        d[::7, 1] += 0.0005
        d[::7, 2] += 0.0005
        return d

    ident = identify(read_recording(_rewrite(rec, tmp_path / "j.csv", jitter)))
    truth = theta_true(p)
    assert np.all(np.abs(ident.theta - truth) < 0.05 * np.abs(truth))


def test_gaps_and_nonfinite_recordings_are_refused(open_loop, tmp_path):
    _, _, rec, _ = open_loop[0]

    def hole(d):
        d[100, 3] = math.nan
        return d

    with pytest.raises(ConfigError, match=r"gap of 0\.1 s at t = 10 s"):
        identify(
            read_recording(
                _rewrite(rec, tmp_path / "g.csv", lambda d: np.delete(d, range(5001, 5050), axis=0))
            )
        )
    with pytest.raises(ConfigError, match="not all finite"):
        identify(read_recording(_rewrite(rec, tmp_path / "n.csv", hole)))


def test_preset_file_errors_name_the_file_and_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("format = 1\n[params]\nJ1 = 1e-3\n")
    with pytest.raises(ConfigError, match=r"\[params\] missing J2"):
        read_preset_file(f)
    f.write_text("format = 2\n")
    with pytest.raises(ConfigError, match="format = 2"):
        read_preset_file(f)
    good = "\n".join(f"{k} = {getattr(AERO, k)!r}" for k in dataclasses.asdict(AERO))
    f.write_text(f"format = 1\n[params]\n{good}\n[effects]\nrotor_lagg = 0.1\n")
    with pytest.raises(ConfigError, match="unknown 'rotor_lagg'"):
        read_preset_file(f)
    f.write_text(f"format = 1\n[params]\n{good}\n")
    pf = read_preset_file(f)
    assert pf.params == AERO
    assert pf.effects == RigEffects()


def test_scenarios_read_a_preset_file(tmp_path):
    f = tmp_path / "rig.toml"
    eff = dataclasses.replace(EFF, rotor_lag=0.12)
    f.write_text(preset_text(VARIANT, eff, header="test"))
    run = tmp_path / "run.toml"
    run.write_text('rate = 500.0\n[plant]\npreset_file = "rig.toml"\n[effects]\nnoise_std = 0.0\n')
    s = load_scenario(run).settings
    assert s["params"] == VARIANT
    assert s["effects"] == dataclasses.replace(eff, noise_std=0.0)  # the file's, overridden
    assert s["model"] == "gimbal"
    study = tmp_path / "mc.toml"
    study.write_text('kind = "montecarlo"\nn = 2\n[effects]\npreset_file = "rig.toml"\n')
    got = load_scenario(study).settings["extra"]["effects"]
    assert got == ScaledEffects(eff, VARIANT, f"file:{tmp_path / 'rig.toml'}")
    (tmp_path / "sub").mkdir()
    outside = tmp_path / "sub" / "run.toml"
    outside.write_text('[plant]\npreset_file = "../rig.toml"\n')
    with pytest.raises(ConfigError, match="relative to the scenario's folder"):
        load_scenario(outside)


def test_montecarlo_with_a_preset_file(tmp_path, capsys):
    f = tmp_path / "rig.toml"
    f.write_text(preset_text(AERO, EFF))
    out = tmp_path / "mc.json"
    code = main(["montecarlo", "--controller", "oracle", "--preset-file", str(f), "--n", "1",
                 "--jobs", "1", "--quiet", "--out", str(out)])  # fmt: skip
    assert code == 0
    assert f"effects file:{f}, scaled per plant" in capsys.readouterr().err
    code = main(["montecarlo", "--preset-file", str(f), "--effects", "quanser_aero2",
                 "--out", str(out)])  # fmt: skip
    assert code == 2


def test_the_recording_is_not_written_over(open_loop, tmp_path, capsys):
    _, _, rec, _ = open_loop[0]
    before = rec.read_bytes()
    assert main(["identify", str(rec), "--out", str(rec), "--overwrite"]) == 2
    assert "is the recording" in capsys.readouterr().err
    assert rec.read_bytes() == before
