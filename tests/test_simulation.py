import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

import drrs
import independent
from drrs.control.outer import A_C, B_C, augmented_pair, servo_gain, tracking_gain
from drrs.errors import CommandError, ConfigError

PAPER_STEP = drrs.Step([math.pi / 4, -math.pi / 3])


def test_oracle_servo_equals_linear_loop():
    # With the true Theta the IOL loop is exactly d[x;q] = (A6 - B6 K6)[x;q] + [0; r].
    x0 = np.array([0.1, -0.2, 0.3, -0.1])
    r = np.array([0.5, 0.8])
    res = drrs.simulate(
        drrs.preset("paper"), controller="oracle", command=drrs.Step(r), duration=6.0, x0=x0
    )
    a6, b6 = augmented_pair()
    acl = a6 - b6 @ servo_gain()
    # augment with the constant input: z = [x; q; r], dz = [[Acl, E], [0, 0]] z
    big = np.zeros((8, 8))
    big[:6, :6] = acl
    big[4:6, 6:8] = np.eye(2)
    z0 = np.concatenate([x0, np.zeros(2), r])
    for k in (50, 200, 600):
        zt = scipy.linalg.expm(big * res.t[k]) @ z0
        np.testing.assert_allclose(res.x[k], zt[:4], atol=1e-9)


def test_oracle_tracking_error_decays_as_linear_loop():
    # e = x - x_d obeys de = (A_c - B_c K4) e exactly.
    cmd = drrs.Harmonic()
    res = drrs.simulate(drrs.preset("paper"), controller="oracle", command=cmd, duration=5.0)
    e0 = -np.concatenate([cmd.r(0.0), cmd.dr(0.0)])
    acl = A_C - B_C @ tracking_gain()
    for k in (100, 300, 500):
        t = res.t[k]
        e = res.x[k] - np.concatenate([cmd.r(t), cmd.dr(t)])
        np.testing.assert_allclose(e, scipy.linalg.expm(acl * t) @ e0, atol=1e-9)


PLANTS = {
    "table1": drrs.preset("paper"),
    "beta_pi8": dataclasses.replace(drrs.preset("paper"), beta_a=math.pi / 8, beta_b=-math.pi / 8),
    "motor_x10_inertia_x0.5": dataclasses.replace(
        drrs.preset("paper"), kf=4e-2, ktau=7.5e-3, J1=3.125e-4, J2=0.01, J3=0.01
    ),
}


def _astuple(p):
    return (p.J1, p.J2, p.J3, p.kf, p.ktau, p.ell, p.beta_a, p.beta_b)


@pytest.mark.parametrize("model", ["paper", "gimbal"])
@pytest.mark.parametrize("plant", list(PLANTS))
@pytest.mark.parametrize("controller", ["paper", "oracle"])
@pytest.mark.parametrize("harmonic", [False, True])
def test_agrees_with_independent_implementation(model, plant, controller, harmonic):
    p = PLANTS[plant]
    duration = 8.0
    cmd = drrs.Harmonic() if harmonic else PAPER_STEP
    res = drrs.simulate(p, controller=controller, command=cmd, duration=duration, plant=model)
    assert res.ok
    assert res.plant == model
    _t, x, th = independent.simulate(
        _astuple(p),
        adaptive=controller == "paper",
        step=PAPER_STEP.value,
        harmonic=harmonic,
        duration=duration,
        t_eval=res.t,
        model=model,
    )
    assert np.max(np.abs(res.x[:, :2] - x[:, :2])) < 1e-3
    assert np.max(np.abs(res.x[:, :2] - x[:, :2])) < 1e-5  # in fact far tighter
    np.testing.assert_allclose(res.theta_hat, th, atol=1e-5)


def test_diverging_run_stops_cleanly():
    # docs/model.md: the literal design diverges for beta_a = -pi/4, beta_b = pi/4.
    p = dataclasses.replace(drrs.preset("paper"), beta_a=-math.pi / 4, beta_b=math.pi / 4)
    res = drrs.simulate(p, controller="paper", command=PAPER_STEP, duration=10.0)
    assert res.status in ("phi_v_limit", "nonfinite")
    assert res.t[-1] < 10.0
    for arr in (res.t, res.x, res.omega, res.theta_hat):
        assert np.all(np.isfinite(arr))
    assert "limit" in res.message or "finite" in res.message


@pytest.mark.parametrize("loop", ["fast", "reference", "sampled"])
def test_limit_is_configurable(loop):
    # The oracle's servo from phi_v = 0.4 rad rising at 3 rad/s overshoots past 30 deg
    # (its linear loop peaks near 0.6 rad) and comes back well below 80 deg, so a
    # limit of 25 or 30 deg ends the run and the default limit does not.
    from drrs.sampled import simulate_sampled

    kw = {
        "controller": "oracle",
        "command": drrs.Step([0.2, 0.0]),
        "duration": 5.0,
        "x0": np.array([0.4, 0.0, 3.0, 0.0]),
    }
    if loop == "sampled":
        step = 1.0 / 500.0  # the plant is checked at each sample

        def run(**more):
            return simulate_sampled(drrs.preset("paper"), rate=500.0, **kw, **more)
    else:
        step = drrs.simulation.DEFAULT_DT  # the pitch is checked after every base step dt

        def run(**more):
            return drrs.simulate(drrs.preset("paper"), engine=loop, **kw, **more)

    stops = []
    for degrees in (25.0, 30.0):
        limit = math.radians(degrees)
        res = run(phi_v_limit=limit)
        assert res.status == "phi_v_limit", (loop, res.message)
        assert not res.ok
        # The run ends at the first check past the limit: the last row is at or
        # beyond it by at most what the pitch rate covers in one check interval.
        stop_angle = abs(res.x[-1, 0])
        assert limit <= stop_angle <= limit + 1.5 * abs(res.x[-1, 2]) * step
        assert np.all(np.abs(res.x[:-1, 0]) < limit)
        assert f"{degrees:.1f} deg" in res.message
        assert f"t={res.t[-1]:.3f} s" in res.message
        stops.append(res.t[-1])
    assert stops[0] < stops[1]  # the lower limit is reached first
    free = run()
    assert free.status == "ok"
    assert math.radians(30) < np.max(np.abs(free.x[:, 0])) < math.radians(80)


def test_json_report_is_written_whole_with_its_nans(tmp_path):
    import json

    from drrs.runio import write_json_atomic

    out = tmp_path / "sub" / "report.json"
    write_json_atomic(out, {"a": [1.0, float("nan")], "b": "x"})
    text = out.read_text()
    assert text.splitlines()[1].startswith(' "a"')  # indent of one space
    data = json.loads(text)
    assert data["b"] == "x"
    assert data["a"][0] == 1.0
    assert math.isnan(data["a"][1])
    assert [p.name for p in out.parent.iterdir()] == ["report.json"]  # no temporary left


def test_seeded_runs_are_deterministic():
    a = drrs.simulate(
        drrs.preset("paper"), controller="paper", command=drrs.Harmonic(), duration=2.0
    )
    b = drrs.simulate(
        drrs.preset("paper"), controller="paper", command=drrs.Harmonic(), duration=2.0
    )
    np.testing.assert_array_equal(a.table(), b.table())


@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"command": drrs.Step([1.5, 0.0])}, CommandError, "phi_v limit"),
        (
            {"command": drrs.Harmonic(amplitude=(1.45, 0.2), phase=(1.5, 0))},
            CommandError,
            "phi_v limit",
        ),
        ({"duration": 0.0}, ConfigError, "duration"),
        ({"duration": -3.0}, ConfigError, "duration"),
        ({"duration": float("nan")}, ConfigError, "duration"),
        ({"controller": "nonsense"}, ConfigError, "unknown controller"),
        ({"phi_v_limit": 2.0}, ConfigError, "phi_v_limit"),
        ({"x0": [0.0, 0.0, np.nan, 0.0]}, ConfigError, "x0"),
    ],
)
def test_bad_input_is_refused(kwargs, err, match):
    with pytest.raises(err, match=match):
        drrs.simulate(drrs.preset("paper"), **{"duration": 1.0, **kwargs})


def test_csv_has_documented_header(tmp_path):
    res = drrs.simulate(drrs.preset("paper"), controller="oracle", command=PAPER_STEP, duration=0.5)
    out = tmp_path / "run.csv"
    res.to_csv(out)
    lines = out.read_text().splitlines()
    assert lines[0] == (
        "t,phi_v,phi_h,dphi_v,dphi_h,omega_a,omega_b,"
        "theta_hat_1,theta_hat_2,theta_hat_3,theta_hat_4,theta_hat_5,theta_hat_6"
    )
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (51, 13)
    np.testing.assert_allclose(data[:, 0], np.arange(51) * 0.01, atol=1e-12)


@pytest.mark.parametrize("model", ["gimbal", "paper"])
def test_csv_metadata_records_the_plant_model(tmp_path, model):
    import json

    p = drrs.preset("paper")
    res = drrs.simulate(p, controller="oracle", command=PAPER_STEP, duration=0.2, plant=model)
    out = tmp_path / "run.csv"
    res.to_csv(out)
    meta = json.loads((tmp_path / "run.csv.json").read_text())
    assert meta["plant"] == model == res.plant
    assert meta["controller"] == "oracle"
    assert meta["status"] == "ok"
    np.testing.assert_allclose(meta["theta_true"], drrs.theta_true(p, model))
    assert meta["columns"][0] == "t"


def test_default_plant_is_the_gimbal():
    res = drrs.simulate(drrs.preset("paper"), controller="oracle", command=PAPER_STEP, duration=0.1)
    assert res.plant == "gimbal"
    with pytest.raises(drrs.ConfigError, match="gimbal, paper"):
        drrs.simulate(drrs.preset("paper"), duration=0.1, plant="lagrange")


def test_nonfinite_input_at_start_gives_empty_clean_result():
    from drrs.control.designs import OracleController

    class Broken(OracleController):
        def control(self, t, x, z, command):
            return np.array([np.inf, 0.0])

    res = drrs.simulate(
        drrs.preset("paper"),
        controller=Broken(drrs.preset("paper")),
        command=PAPER_STEP,
        duration=1.0,
    )
    assert res.status == "nonfinite"
    assert "t=0" in res.message
    assert res.x.shape == (0, 4)
    assert res.theta_hat.shape == (0, 6)


def test_a_diverging_reference_run_stops_cleanly():
    # the paper's law diverges on this plant; the Python path once raised
    # "math domain error" from sin(inf) inside a halved step instead of stopping
    p = drrs.PlantParams(
        J1=0.015625, J2=0.03125, J3=0.03125, kf=0.006042963902381328, ktau=1e-4,
        ell=0.34375, beta_a=-1.75, beta_b=0.0,
    )  # fmt: skip
    kw = {
        "controller": "paper",
        "command": drrs.Step([0.4, -0.6]),
        "duration": 3.0,
        "plant": "paper",
    }
    for engine in ("reference", "fast"):
        res = drrs.simulate(p, engine=engine, **kw)
        assert res.status == "nonfinite", (engine, res.status)
        assert np.all(np.isfinite(res.x))
        assert np.all(np.isfinite(res.omega))
        assert res.t[-1] < 3.0
