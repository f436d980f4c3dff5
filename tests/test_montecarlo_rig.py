"""The Monte-Carlo study on a rig: effects scaled per plant, initial states, infeasible plants."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from drrs.cli import main
from drrs.effects import (
    PITCH_TORQUE_EFFECTS,
    SCALING_RULE,
    YAW_TORQUE_EFFECTS,
    RigEffects,
    preset_effects,
    scaled_to,
    torque_authority,
)
from drrs.errors import ConfigError, ParameterError
from drrs.montecarlo import build_report, run_study, sample_draws, study_config
from drrs.montecarlo.rig import INITIAL_RANGES, initial_state, plant_substep
from drrs.params import preset
from drrs.store import ResultStore

AERO2 = preset("quanser_aero2")
AERO2_FX = preset_effects("quanser_aero2")
#: The shortest runs the study takes (the RMS window starts at 10 s), at a cheap rate.
SHORT = {"duration": 10.5, "rate": 100.0}


def _torques(e: RigEffects) -> dict[str, float]:
    return {k: getattr(e, k) for k in (*PITCH_TORQUE_EFFECTS, *YAW_TORQUE_EFFECTS)}


def test_the_reference_plant_keeps_the_preset_and_the_rest_is_unchanged():
    assert scaled_to(AERO2_FX, AERO2, reference=AERO2) == AERO2_FX
    # the Aero 2 at 270 rad/s: |C| rows are kf ell + ktau = 1.0384e-6 each
    a = torque_authority(AERO2, 270.0)
    assert a == pytest.approx([1.0384e-6 * 270.0**2] * 2, rel=1e-12)
    bigger = dataclasses.replace(AERO2, J1=2e-3, J2=0.0464, J3=0.0476)
    e = scaled_to(AERO2_FX, bigger, reference=AERO2)
    for name in ("rest_pitch", "coulomb_velocity", "rotor_lag", "encoder_counts", "noise_std"):
        assert getattr(e, name) == getattr(AERO2_FX, name), name
    assert e.input_delay == AERO2_FX.input_delay
    # the ideal plant has nothing to scale
    assert scaled_to(RigEffects(), bigger, reference=AERO2) == RigEffects()
    with pytest.raises(ParameterError, match="no rotor_limit"):
        scaled_to(dataclasses.replace(AERO2_FX, rotor_limit=math.inf), bigger, reference=AERO2)
    assert SCALING_RULE == "authority-v2"


def test_doubled_inertia_doubles_the_torques_and_raises_the_limit_by_sqrt2():
    # same acceleration authority on twice the inertia: twice the torque authority
    bigger = dataclasses.replace(AERO2, J1=2e-3, J2=0.0464, J3=0.0476)
    e = scaled_to(AERO2_FX, bigger, reference=AERO2)
    assert e.rotor_limit == pytest.approx(270.0 * math.sqrt(2), rel=1e-12)
    for name, value in _torques(AERO2_FX).items():
        assert getattr(e, name) == pytest.approx(2 * value, rel=1e-12), name
    assert e.gravity_torque == pytest.approx(2 * 1.07 * 9.80665 * 0.0024, rel=1e-12)


def test_doubled_rotor_coefficients_keep_the_torques_at_a_lower_limit():
    # kf and ktau doubled: C doubles, the same torques at 270 / sqrt(2) rad/s
    strong = dataclasses.replace(AERO2, kf=7.6e-6, ktau=8e-7)
    e = scaled_to(AERO2_FX, strong, reference=AERO2)
    assert e.rotor_limit == pytest.approx(270.0 / math.sqrt(2), rel=1e-12)
    for name, value in _torques(AERO2_FX).items():
        assert getattr(e, name) == pytest.approx(value, rel=1e-12), name
    # kf alone doubled: rows kf ell + ktau go from 1.0384e-6 to 1.6768e-6
    e = scaled_to(AERO2_FX, dataclasses.replace(AERO2, kf=7.6e-6), reference=AERO2)
    assert e.rotor_limit == pytest.approx(270.0 * math.sqrt(1.0384 / 1.6768), rel=1e-9)
    assert e.gravity_torque == pytest.approx(AERO2_FX.gravity_torque, rel=1e-9)


def test_the_weaker_joint_keeps_the_reference_authority_and_every_effect_its_acceleration():
    # beta_b = pi/6 instead of pi/2; kl = kf ell = 6.384e-7, kt = 4e-7:
    #   pitch row |kl| + |-kl cos(pi/6) + kt sin(pi/6)| = 9.9126e-7   (weaker)
    #   yaw row   |kt| + |-kl sin(pi/6) - kt cos(pi/6)| = 1.065610e-6
    # w^2 = 270^2 * 1.0384 / 0.99126 (pitch matches); the inertias are the
    # Aero 2's, so every torque effect stays (same accelerations)
    tilted = dataclasses.replace(AERO2, beta_b=math.pi / 6)
    e = scaled_to(AERO2_FX, tilted, reference=AERO2)
    kl, kt = 3.8e-6 * 0.168, 4e-7
    row_v = kl + abs(-kl * math.cos(math.pi / 6) + kt * 0.5)
    row_h = kt + abs(-kl * 0.5 - kt * math.cos(math.pi / 6))
    assert row_v == pytest.approx(9.9126e-7, rel=1e-4)
    assert row_h == pytest.approx(1.06561e-6, rel=1e-4)
    assert e.rotor_limit == pytest.approx(270.0 * math.sqrt((kl + kt) / row_v), rel=1e-12)
    for name in (*PITCH_TORQUE_EFFECTS, *YAW_TORQUE_EFFECTS):
        assert getattr(e, name) == pytest.approx(getattr(AERO2_FX, name), rel=1e-12), name
    # a light arm in pitch (J2 a tenth, J1 raised to keep a rigid body): its
    # pitch effects a tenth, yaw's unchanged
    light = dataclasses.replace(AERO2, J1=0.0216, J2=AERO2.J2 / 10)
    e = scaled_to(AERO2_FX, light, reference=AERO2)
    for name in PITCH_TORQUE_EFFECTS:
        assert getattr(e, name) == pytest.approx(getattr(AERO2_FX, name) / 10, rel=1e-12), name
    for name in YAW_TORQUE_EFFECTS:
        assert getattr(e, name) == pytest.approx(getattr(AERO2_FX, name), rel=1e-12), name
    # on random plants the weaker joint has exactly the reference acceleration authority
    ref = torque_authority(AERO2, 270.0) / [AERO2.J2, AERO2.J3]
    for d in sample_draws(50, seed=3):
        ed = scaled_to(AERO2_FX, d.params, reference=AERO2)
        alpha = torque_authority(d.params, ed.rotor_limit) / [d.params.J2, d.params.J3]
        assert min(alpha / ref) == pytest.approx(1.0, rel=1e-9)
        assert 1e-6 <= plant_substep(d.params, ed) <= 1e-3


def test_random_initial_states_are_deterministic_per_seed_and_plant():
    a = [initial_state(4, i, "random") for i in range(20)]
    assert a == [initial_state(4, i, "random") for i in range(20)]
    assert a != [initial_state(5, i, "random") for i in range(20)]
    assert len(set(a)) == 20
    for x in a:
        for v, (lo, hi) in zip(x, INITIAL_RANGES.values(), strict=True):
            assert lo <= v <= hi
    assert initial_state(4, 3, "rest") == (0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match="choose one of rest, random"):
        initial_state(4, 3, "moving")


def test_the_store_key_holds_rate_effects_and_initial_state():
    base = {"controller": "robust", "n": 2, "seed": 1, "dt": 5e-3}
    keys = [
        study_config(**base),
        study_config(**base, rate=500.0),
        study_config(**base, rate=100.0),
        study_config(**base, effects="quanser_aero2"),
        study_config(**base, rate=100.0, effects="quanser_aero2"),
        study_config(**base, initial="random"),
        study_config(**base, rate=100.0, effects=RigEffects(rotor_limit=300.0)),
    ]
    texts = [json.dumps(k, sort_keys=True, allow_nan=False) for k in keys]
    assert len(set(texts)) == len(texts)
    # effects alone run at 500 Hz: the same study as rate=500 with them
    assert keys[3] == study_config(**base, rate=500.0, effects="quanser_aero2")
    assert keys[3]["effects"]["scaling"] == SCALING_RULE
    assert keys[3]["effects"]["reference_plant"]["kf"] == AERO2.kf
    assert keys[5]["initial"]["ranges"]["phi_h"] == [-math.pi, math.pi]
    assert keys[0]["rate"] is None
    assert keys[0]["effects"] is None


def _record(index, kind, success, infeasible=False, status="ok"):
    return {
        "index": index,
        "command": kind,
        "success": success,
        "status": status,
        "infeasible": infeasible,
        "infeasible_reason": "oracle: nonfinite (diverged)" if infeasible else None,
        "oracle": {"status": "nonfinite"} if infeasible else None,
    }


def test_the_report_counts_infeasible_plants_apart():
    # plant 0 succeeds, 1 fails a feasible run, 2 and 3 are infeasible (one run each)
    records = [
        _record(0, "step", True),
        _record(0, "harmonic", True),
        _record(1, "step", False),
        _record(1, "harmonic", True),
        _record(2, "step", False, infeasible=True),
        _record(2, "harmonic", False),
        _record(3, "step", True),
        _record(3, "harmonic", False, infeasible=True),
    ]
    r = build_report(records, controller="robust", n=4, seed=0, dt=5e-3)
    assert (r["successes"], r["infeasible"], r["feasible"]) == (1, 2, 2)
    assert r["success_rate"] == 0.25
    assert r["success_rate_feasible"] == 0.5
    from drrs.montecarlo import wilson_interval

    assert r["ci95"] == list(wilson_interval(1, 4))
    assert r["ci95_feasible"] == list(wilson_interval(1, 2))
    assert r["plant_infeasible"] == [False, False, True, True]
    assert r["infeasible_by_status"] == {"nonfinite": 2}
    assert [(x["index"], x["command"]) for x in r["infeasible_runs"]] == [
        (2, "step"),
        (3, "harmonic"),
    ]
    assert r["per_command"]["step"]["infeasible"] == 1
    assert r["per_command"]["step"]["success_rate_feasible"] == pytest.approx(2 / 3)
    assert r["rate"] is None
    assert r["initial"] == {"mode": "rest"}
    # no feasible plant: no rate over feasible plants
    none = build_report(records[4:6], controller="robust", n=1, seed=0, dt=5e-3)
    assert none["success_rate_feasible"] is None
    assert none["ci95_feasible"] is None


def test_a_plant_no_controller_can_hold_is_infeasible(tmp_path):
    # 5 rad/s of rotor speed lifts none of these arms: the oracle fails too
    weak = RigEffects(rotor_limit=5.0)
    r = run_study(controller="pid", n=1, seed=2, jobs=1, effects=weak, **SHORT)
    assert r["successes"] == 0
    assert r["infeasible"] == 1
    assert r["feasible"] == 0
    assert r["success_rate_feasible"] is None
    for rec in r["runs"]:
        assert rec["infeasible"]
        assert rec["oracle"]["success"] is False
        assert rec["infeasible_reason"].startswith("oracle: ")
        assert rec["effects"]["rotor_limit"] == 5.0
        assert rec["rate"] == 100.0
    # studying the oracle: its failures are the infeasible runs, with no second run
    o = run_study(controller="oracle", n=1, seed=2, jobs=1, effects=weak, **SHORT)
    assert o["infeasible"] == 1
    assert all(rec["oracle"] is None and rec["infeasible"] for rec in o["runs"])
    assert [x["reason"] for x in o["infeasible_runs"]] == [
        x["reason"] for x in r["infeasible_runs"]
    ]
    json.dumps(r, allow_nan=False)


def test_sampled_study_with_scaled_effects_is_deterministic_and_resumes(tmp_path):
    kwargs = {
        "controller": "oracle",
        "n": 2,
        "seed": 5,
        "effects": "quanser_aero2",
        "initial": "random",
        **SHORT,
    }
    store = tmp_path / "mc.sqlite"
    a = run_study(**kwargs, jobs=1, store=store)
    assert run_study(**kwargs, jobs=1, store=store) == a
    assert run_study(**kwargs, jobs=1) == a
    x0 = [rec["x0"] for rec in a["runs"]]
    assert x0[0] == x0[1] == list(initial_state(5, 0, "random"))
    assert x0[2] == list(initial_state(5, 1, "random"))
    assert a["runs"][0]["noise_entropy"] == [5, 0, 1]
    assert a["runs"][1]["noise_entropy"] == [5, 0, 2]
    for i, d in enumerate(sample_draws(2, seed=5)):
        want = scaled_to(AERO2_FX, d.params, reference=AERO2)
        assert a["runs"][2 * i]["effects"] == dataclasses.asdict(want)
    assert a["rate"] == 100.0
    assert a["effects"]["preset"] == "quanser_aero2"
    assert a["initial"]["mode"] == "random"
    with pytest.raises(ConfigError, match="differs in: initial"):
        run_study(**{**kwargs, "initial": "rest"}, jobs=1, store=store)
    with pytest.raises(ConfigError, match="differs in: rate"):
        run_study(**{**kwargs, "rate": 200.0}, jobs=1, store=store)
    from drrs.montecarlo import DEFAULT_DT

    with ResultStore(store, study_config(**dict(kwargs), dt=DEFAULT_DT)) as st:
        assert len(st) == 2


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--rate", "0"], "--rate 0 must be a sample rate from 1 to 10000 Hz"),
        (["--rate", "-3"], "--rate -3 must be a sample rate"),
        (["--rate", "inf"], "--rate inf must be a sample rate"),
        (["--rate", "nan"], "--rate nan must be a sample rate"),
        (["--rate", "1e9"], "--rate 1e+09 must be a sample rate"),
        (["--effects", "nope"], "invalid choice: 'nope' (choose from 'paper', 'quanser_aero2')"),
        (["--rate", "500", "--dt", "0.01"], "drop --dt"),
        (["--initial", "moving"], "invalid choice: 'moving'"),
        (["--rate", "10000", "--n", "1000000"], "allowed; lower --n or --rate"),
    ],
)
def test_cli_refuses_bad_rig_options_in_one_line(tmp_path, capsys, extra, message):
    out = tmp_path / "mc.json"
    assert main(["montecarlo", "--controller", "oracle", *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert message in err
    assert not list(tmp_path.iterdir())


def test_cli_rig_study_writes_report_and_map(tmp_path, capsys):
    out = tmp_path / "mc.json"
    argv = ["montecarlo", "--controller", "oracle", "--n", "1", "--seed", "3", "--jobs", "1"]
    argv += ["--rate", "100", "--effects", "quanser_aero2", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert data["rate"] == 100.0
    assert data["effects"]["preset"] == "quanser_aero2"
    assert {"infeasible", "success_rate_feasible", "ci95_feasible"} <= set(data)
    assert out.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
    err = capsys.readouterr().err
    assert "sampled at 100 Hz, effects quanser_aero2, scaled per plant" in err
    assert "infeasible" in err
    assert np.isfinite(data["runs"][0]["max_substep"])


def test_a_montecarlo_scenario_scales_a_preset_and_keeps_overrides_as_given(tmp_path):
    from drrs.scenario import load_scenario

    path = tmp_path / "mc.toml"
    path.write_text('kind = "montecarlo"\nrate = 100.0\n[effects]\npreset = "quanser_aero2"\n')
    assert load_scenario(path).settings["extra"] == {"rate": 100.0, "effects": "quanser_aero2"}
    path.write_text('kind = "montecarlo"\n[effects]\npreset = "quanser_aero2"\nrotor_lag = 0.1\n')
    extra = load_scenario(path).settings["extra"]
    assert extra["effects"] == dataclasses.replace(AERO2_FX, rotor_lag=0.1)
    path.write_text('kind = "montecarlo"\nrate = 1e9\n')
    with pytest.raises(ConfigError, match=r":2: rate: rate 1e\+09 Hz is outside"):
        load_scenario(path)
