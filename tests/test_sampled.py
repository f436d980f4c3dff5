"""Sampled-data loop: rate estimation, exact filter updates, hold, delay, anti-windup."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

import drrs
from drrs.commands import Command, Step
from drrs.control.base import Controller
from drrs.control.designs import OracleController
from drrs.control.robust import RobustController
from drrs.effects import RigEffects, preset_effects
from drrs.errors import ConfigError
from drrs.fast.engine import fast_supported
from drrs.metrics import overshoot, rms_error
from drrs.sampled import (
    FilteredDifferentiator,
    MeasuredRates,
    SampledController,
    SampledState,
    _foh_filter,
    angle_error_bound,
    find_servo_slice,
    simulate_sampled,
    stalled_sample_times,
)
from drrs.simulation import CSV_HEADER, simulate

PAPER = drrs.preset("paper")
AERO = drrs.preset("quanser_aero2")


def _diff_run(fd, ys, h):
    e = fd.init(ys[0], h)
    out = [np.array([ys[0][0], ys[0][1], 0.0, 0.0])]
    for y in ys[1:]:
        x_hat, e = fd.update(e, y, h)
        out.append(x_hat)
    return np.array(out)


@pytest.mark.parametrize("rate", [20.0, 500.0, 5000.0])
def test_differentiator_recovers_a_ramp_slope_exactly(rate):
    # v = s wf^2/(s^2 + 2 zeta wf s + wf^2) y has unit DC gain on dy/dt, and the
    # first-order hold reproduces a ramp exactly: after the transient, v = slope.
    h = 1.0 / rate
    t = np.arange(0, 2.0 + h / 2, h)
    ys = np.column_stack([0.1 + 0.7 * t, -0.3 * t])
    x = _diff_run(FilteredDifferentiator(bandwidth=40.0), ys, h)
    np.testing.assert_allclose(x[-1, 2:], [0.7, -0.3], rtol=1e-9)
    np.testing.assert_array_equal(x[:, :2], ys)


def test_differentiator_matches_its_frequency_response_on_a_sinusoid():
    wf, zeta, w, h = 60.0, 0.9, 3.0, 1e-3
    t = np.arange(0, 4.0 + h / 2, h)
    ys = np.column_stack([np.sin(w * t), np.zeros_like(t)])
    x = _diff_run(FilteredDifferentiator(bandwidth=wf, damping=zeta), ys, h)
    hj = wf**2 / ((1j * w) ** 2 + 2 * zeta * wf * 1j * w + wf**2)
    expected = np.abs(hj) * w * np.cos(w * t + np.angle(hj))
    tail = t > 2.0
    np.testing.assert_allclose(x[tail, 2], expected[tail], atol=1e-5 * w)


@pytest.mark.parametrize("rate", [1.0, 10.0, 100.0, 1e4])
def test_differentiator_update_is_stable_at_any_rate(rate):
    ad, _, _ = _foh_filter(60.0, 0.9, 1.0 / rate)
    assert max(abs(np.linalg.eigvals(ad))) < 1.0


class _LinearFilter(Controller):
    """dz = -g z + phi_v: a stiff linear filter, nothing else."""

    name = "filter"

    def __init__(self, g):
        self.g = g
        self.servo_slice = None

    def init(self, x0, command):
        return np.zeros(1)

    def control(self, t, x, z, command):
        return np.zeros(2)

    def derivative(self, t, x, z, omega_in, command):
        return -self.g * z + x[0]

    def linear_rates(self):
        return np.array([-self.g])

    def theta_hat(self, z):
        return np.zeros(6)


@pytest.mark.parametrize("gh", [0.01, 1.0, 50.0])
def test_controller_filter_is_advanced_exactly(gh):
    # with phi_v held at y: z(h) = e^{-g h} z(0) + (1 - e^{-g h}) y / g, for any g h
    g, rate = 1e3, 1e3 / gh
    sc = SampledController(_LinearFilter(g), Step([0.0, 0.0]), rate=rate, estimator=MeasuredRates())
    st = sc.init(np.array([0.4, 0, 0, 0]))
    st = dataclasses.replace(st, z=np.array([2.0]))
    _, st = sc.step(0.0, np.array([0.4, 0, 0, 0]), st)
    h = 1.0 / rate
    assert st.z[0] == pytest.approx(
        math.exp(-g * h) * 2.0 + (1 - math.exp(-g * h)) * 0.4 / g, rel=1e-12
    )


@pytest.mark.parametrize("controller", ["oracle", "paper"])
def test_sampled_loop_converges_to_the_continuous_one_with_order_one(controller):
    # zero-order hold: the error of the sampled loop is O(h)
    cmd = Step([math.pi / 4, -math.pi / 3])
    ref = simulate(PAPER, controller=controller, command=cmd, duration=2.0, dt=1e-3, output_dt=0.01)
    errs = []
    rates = [200.0, 400.0, 800.0, 1600.0]
    for rate in rates:
        res = simulate_sampled(
            PAPER,
            controller=controller,
            command=cmd,
            duration=2.0,
            rate=rate,
            estimator=MeasuredRates(),
            output_dt=0.01,
            max_substep=2.5e-4,
        )
        assert res.ok
        np.testing.assert_allclose(res.t, ref.t, atol=1e-12)
        errs.append(np.max(np.abs(res.x - ref.x)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[-1] < 1e-2
    assert np.all((orders > 0.85) & (orders < 1.15)), (errs, orders)


def test_input_delay_shifts_the_applied_command_by_k_samples():
    k = 3
    res = simulate_sampled(
        AERO,
        controller="oracle",
        command=Step([0.2, 0.3]),
        duration=0.2,
        rate=100.0,
        effects=RigEffects(input_delay=k),
    )
    w_cmd = res.meta["w_cmd"]
    np.testing.assert_array_equal(res.omega[:k], 0.0)
    np.testing.assert_array_equal(res.omega[k:], w_cmd[:-k])
    assert np.any(w_cmd != 0)


def test_conditional_integration_freezes_the_servo_while_saturated():
    r = np.array([0.3, 1.0])
    h = 1e-2
    for aw, expected in ((True, np.zeros(2)), (False, h * r)):
        sc = SampledController(
            OracleController(AERO), Step(r), rate=1 / h, rotor_limit=1.0, anti_windup=aw
        )
        st = sc.init(np.zeros(2))
        st = dataclasses.replace(st, z=np.zeros(2))
        # away from the reference the command saturates the 1 rad/s limit
        w, st = sc.step(0.0, np.array([-0.5, 0.0]), st)
        assert st.saturated
        assert np.max(np.abs(w)) == pytest.approx(1.0)
        np.testing.assert_allclose(
            st.z, expected + (0 if aw else h * np.array([0.5, 0.0])), rtol=1e-12
        )


def test_servo_slice_hook():
    assert find_servo_slice(OracleController(AERO)) == slice(0, 2)
    assert find_servo_slice(_LinearFilter(1.0)) is None

    class Bad(_LinearFilter):
        def __init__(self):
            super().__init__(1.0)
            self.servo_slice = 3

    with pytest.raises(ConfigError, match="servo_slice"):
        find_servo_slice(Bad())


def test_anti_windup_avoids_the_overshoot_of_a_saturated_servo():
    eff = dataclasses.replace(preset_effects("quanser_aero2"), rotor_limit=100.0)
    cmd = Step([0.3, 1.0])
    with_aw = simulate_sampled(
        AERO,
        controller="oracle",
        command=cmd,
        duration=20.0,
        rate=100.0,
        effects=eff,
        output_dt=0.05,
    )
    without = simulate_sampled(
        AERO,
        controller="oracle",
        command=cmd,
        duration=20.0,
        rate=100.0,
        effects=eff,
        anti_windup=False,
        output_dt=0.05,
    )
    assert np.max(np.abs(with_aw.meta["w_cmd"])) == pytest.approx(100.0)
    assert overshoot(with_aw)[1] < 0.05 < 0.1 < overshoot(without)[1]


@pytest.mark.parametrize("rate", [500.0, 100.0])
def test_oracle_holds_the_aero2_step_with_every_effect_on(rate):
    res = simulate_sampled(
        AERO,
        controller="oracle",
        command=Step([0.3, 1.0]),
        duration=20.0,
        rate=rate,
        effects=preset_effects("quanser_aero2"),
        seed=3,
    )
    assert res.ok, res.message
    assert np.all(rms_error(res, t_from=15.0) < 0.02)
    assert np.all(np.isfinite(res.x))


def test_sampled_run_is_seeded_and_deterministic(tmp_path):
    eff = RigEffects(noise_std=1e-3, encoder_counts=2048)
    kw = dict(controller="oracle", command=Step([0.2, 0.2]), duration=0.5, rate=200.0, effects=eff)
    a = simulate_sampled(AERO, seed=1, **kw)
    b = simulate_sampled(AERO, seed=1, **kw)
    c = simulate_sampled(AERO, seed=2, **kw)
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.meta["y"], c.meta["y"])
    a.to_csv(tmp_path / "a.csv")
    lines = (tmp_path / "a.csv").read_text().splitlines()
    assert lines[0] == CSV_HEADER
    assert len(lines) == len(a.t) + 1


def test_paper_controller_stays_stable_at_a_slow_rate():
    # gamma = 1e3 at 50 Hz is gamma h = 20: only an exact filter update survives it
    res = simulate_sampled(
        PAPER, controller="paper", command=Step(), duration=5.0, rate=50.0, output_dt=0.1
    )
    assert res.ok
    assert np.all(np.abs(res.x[-1, :2] - [math.pi / 4, -math.pi / 3]) < 0.05)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rate": 0.0}, "rate"),
        ({"rate": math.nan}, "rate"),
        ({"duration": -1.0}, "duration"),
        ({"rate": 300.0, "output_dt": 0.0125}, "multiple"),
        ({"x0": [0, 0, 0]}, "x0"),
        ({"rate": 10.0, "duration": 0.01}, "shorter"),
    ],
)
def test_bad_sampled_configuration_is_refused(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        simulate_sampled(AERO, **kwargs)


def test_nonfinite_command_stops_the_run_with_a_reason():
    class Singular(OracleController):
        def control(self, t, x, z, command: Command):
            return np.array([math.inf, 0.0])

    res = simulate_sampled(AERO, controller=Singular(AERO), duration=0.1, rate=100.0)
    assert res.status == "nonfinite"
    assert "finite" in res.message
    assert np.all(np.isfinite(res.x))


def test_cli_simulate_with_rate_writes_the_same_csv(tmp_path, capsys):
    from drrs.cli import main

    out = tmp_path / "aero.csv"
    rc = main(
        [
            "simulate",
            "--preset",
            "quanser_aero2",
            "--rate",
            "100",
            "--controller",
            "oracle",
            "--command",
            "step:0.3,1.0",
            "--duration",
            "1",
            "--out",
            str(out),
            "--explore",
        ]
    )
    assert rc == 0
    lines = out.read_text().splitlines()
    assert lines[0] == CSV_HEADER
    assert len(lines) == 1 + 101
    assert "sampled" in capsys.readouterr().err


def test_cli_simulate_without_rate_is_unchanged(tmp_path):
    from drrs.cli import main

    out = tmp_path / "c.csv"
    assert main(["simulate", "--duration", "1", "--out", str(out), "--explore"]) == 0
    got = np.loadtxt(out, delimiter=",", skiprows=1)
    ref = simulate(PAPER, controller="paper", command=Step(), duration=1.0)
    np.testing.assert_allclose(got, ref.table(), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--effect", "rotor_lag=0.1"], "give --rate"),
        (["--rate", "100", "--effect", "friction=1"], "unknown effect"),
        (["--rate", "100", "--effect", "rotor_lag"], "NAME=VALUE"),
        (["--rate", "100", "--effect", "noise_std=-1"], "negative"),
        (["--rate", "0"], "rate"),
        (["--rate", "300", "--output-dt", "0.0125"], "multiple"),
    ],
)
def test_cli_simulate_bad_sampled_options_fail_in_one_line(tmp_path, capsys, extra, match):
    from drrs.cli import main

    out = tmp_path / "x.csv"
    assert main(["simulate", "--duration", "0.5", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert match in err
    assert not out.exists()


class _OmegaIntegrator(_LinearFilter):
    """Constant command Omega = [w_c^2, 0]; dz = Omega_a as given to the state update."""

    def __init__(self, w_c):
        super().__init__(0.0)
        self.w_c = w_c

    def control(self, t, x, z, command):
        return np.array([self.w_c**2, 0.0])

    def derivative(self, t, x, z, omega_in, command):
        return np.array([omega_in[0]])

    def linear_rates(self):
        return np.zeros(1)


def _low_pass_step(wf, zeta, t):
    """Unit-step response of wf^2 / (s^2 + 2 zeta wf s + wf^2) from rest (zeta < 1)."""
    wd = wf * math.sqrt(1 - zeta**2)
    return 1 - math.exp(-zeta * wf * t) * (
        math.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * math.sin(wd * t)
    )


def test_actuator_model_gives_the_estimator_the_lagged_rotor_input():
    # tau dw = w_c - w from w(0) = 0: w(h) = w_c (1 - e^{-h/tau}) and the mean
    # over the period is w_c (1 - tau/h (1 - e^{-h/tau})); Omega = mean^2
    w_c, tau, h = 100.0, 0.16, 0.01
    sc = SampledController(_OmegaIntegrator(w_c), Step([0.0, 0.0]), rate=1 / h, actuator_lag=tau)
    st = sc.init(np.zeros(2))
    w, st = sc.step(0.0, np.zeros(2), st)
    np.testing.assert_allclose(w, [w_c, 0.0], rtol=1e-12)
    e = math.exp(-h / tau)
    assert st.w_model[0] == pytest.approx(w_c * (1 - e), rel=1e-12)
    mean = w_c * (1 - tau / h * (1 - e))
    assert st.omega[0] == pytest.approx(mean**2, rel=1e-12)
    # the state update sees the last period's input through the rate filter's
    # low-pass: nothing over the first period, then Omega_1 times the filter's
    # step response at h over the second
    assert st.z[0] == 0.0
    est = sc.estimator
    _, st2 = sc.step(h, np.zeros(2), st)
    seen = mean**2 * _low_pass_step(est.bandwidth, est.damping, h)
    assert st2.z[0] == pytest.approx(h * seen, rel=1e-12)
    # without the model the state update sees the command itself (filtered)
    sc0 = SampledController(_OmegaIntegrator(w_c), Step([0.0, 0.0]), rate=1 / h)
    _, st0 = sc0.step(0.0, np.zeros(2), sc0.init(np.zeros(2)))
    assert st0.omega[0] == pytest.approx(w_c**2, rel=1e-12)
    _, st0 = sc0.step(h, np.zeros(2), st0)
    seen0 = w_c**2 * _low_pass_step(est.bandwidth, est.damping, h)
    assert st0.z[0] == pytest.approx(h * seen0, rel=1e-12)
    with pytest.raises(ConfigError, match="actuator_lag"):
        SampledController(_OmegaIntegrator(w_c), Step([0.0, 0.0]), actuator_lag=-1.0)


@pytest.mark.parametrize("name", drrs.controller_names())
def test_every_registered_controller_runs_sampled(name):
    # the wrapper needs nothing but the continuous-time contract
    res = simulate_sampled(
        PAPER,
        controller=name,
        command=Step([0.3, -0.3]),
        duration=1.0,
        rate=200.0,
        effects=RigEffects(encoder_counts=2048, input_delay=1),
    )
    assert res.ok, res.message
    assert res.x.shape == (201, 4)
    assert np.all(np.isfinite(res.omega))
    assert np.all(np.isfinite(res.theta_hat))
    sc = SampledController(drrs.make_controller(name, PAPER), Step([0.3, -0.3]), rate=200.0)
    st = sc.init(np.zeros(2))
    w, st2 = sc.step(0.0, np.zeros(2), st)
    assert w.shape == (2,)
    assert st2.k == 1
    assert st.k == 0  # states are values: stepping does not change the old one


def test_input_delay_gives_the_state_update_the_command_that_acts():
    # with a delay of 2 samples the rotors are at rest over the first two
    # periods, then Omega = w_c^2 acts; the state update integrates that input
    # through the rate filter's low-pass, one period later: nothing over the
    # first three periods, then w_c^2 s(h), then w_c^2 s(2h) (s: its step response)
    w_c, h = 100.0, 0.01
    sc = SampledController(_OmegaIntegrator(w_c), Step([0.0, 0.0]), rate=1 / h, input_delay=2)
    st = sc.init(np.zeros(2))
    zs, acting = [], []
    for k in range(5):
        w, st = sc.step(k * h, np.zeros(2), st)
        np.testing.assert_allclose(w, [w_c, 0.0], rtol=1e-12)  # the command itself
        zs.append(st.z[0])
        acting.append(st.omega[0])
    np.testing.assert_allclose(acting, [0.0, 0.0, w_c**2, w_c**2, w_c**2], rtol=1e-12)
    f = sc.estimator
    s1 = _low_pass_step(f.bandwidth, f.damping, h)
    s2 = _low_pass_step(f.bandwidth, f.damping, 2 * h)
    np.testing.assert_allclose(
        zs, [0.0, 0.0, 0.0, h * w_c**2 * s1, h * w_c**2 * (s1 + s2)], rtol=1e-12
    )
    for bad in (-1, 1.5, True):
        with pytest.raises(ConfigError, match="input_delay"):
            SampledController(_OmegaIntegrator(w_c), Step([0.0, 0.0]), input_delay=bad)


def test_differentiator_noise_gain_and_delay_closed_forms():
    f = FilteredDifferentiator(bandwidth=60.0, damping=0.9)
    # |H(jw)| = wf u / sqrt((1 - u^2)^2 + 4 zeta^2 u^2) peaks at u = 1 with wf / (2 zeta)
    u = np.linspace(1e-3, 50.0, 200001)
    gain = 60.0 * u / np.sqrt((1 - u**2) ** 2 + 4 * 0.81 * u**2)
    assert f.rate_noise(1.0) == pytest.approx(60.0 / 1.8, rel=1e-12)
    assert gain.max() == pytest.approx(f.rate_noise(1.0), rel=1e-6)
    assert MeasuredRates().rate_noise(1.0) == 0.0
    # y = t^2/2: the estimate of dy/dt = t lags by the low-pass group delay 2 zeta / wf
    h = 1e-3
    e = f.init(np.zeros(2), h)
    for k in range(1, 3001):
        t = k * h
        x_hat, e = f.update(e, np.array([t * t / 2, 0.0]), h)
    assert x_hat[2] == pytest.approx(3.0 - f.delay(), abs=1e-9)
    assert f.delay() == pytest.approx(1.8 / 60.0, rel=1e-12)


def test_angle_error_bound_is_half_a_count_plus_three_sigma():
    from drrs.sampled import angle_error_bound

    eff = RigEffects(encoder_counts=2048, noise_std=2e-4)
    assert angle_error_bound(eff) == pytest.approx(math.pi / 2048 + 6e-4, rel=1e-12)
    assert angle_error_bound(RigEffects()) == 0.0


def test_robust_meets_the_aero2_step_target_at_100hz():
    # issue target: RMS < 0.02 rad over the last 5 s of 20 s, every effect on,
    # the controller told nothing about the plant (benchmarks/aero2_targets.py
    # runs the whole grid of rates and +-30 % model errors)
    res = simulate_sampled(
        AERO,
        controller="robust",
        command=Step([0.3, 1.0]),
        duration=20.0,
        rate=100.0,
        effects=preset_effects("quanser_aero2"),
        seed=0,
    )
    assert res.ok, res.message
    rms = rms_error(res, t_from=15.0)
    assert np.all(rms < 0.02), rms


COMMANDS = [Step([0.3, 1.0]), drrs.Harmonic([0.1, 0.3], 1.0, [0.0, 0.0])]


def _z_fields(controller: str, n: int) -> list[slice]:
    """The fields of a controller state ``z`` of size ``n`` (its layout where it has one)."""
    from drrs.layout import PAPER_Z, ROBUST_Z

    layout = {"robust": ROBUST_Z, "paper": PAPER_Z}.get(controller)
    if layout is None or layout.size > n:
        return [slice(0, n)]
    out = [layout.slice(f) for f in layout.names(nested=True) if f != "est"]
    return out + ([slice(layout.size, n)] if n > layout.size else [])


def _engines_side_by_side(
    controller: str,
    preset: str,
    command: Command,
    *,
    rate: float,
    duration: float,
    rotor_limit: float | None = None,
    rig: bool = True,
) -> list[SampledState]:
    """Step both engines on the measurements of one closed-loop run; compare every sample.

    The run uses the preset's rig effects (``rotor_limit`` replaces its rotor
    limit). The controllers are told the rotors' lag and the angles' error
    (``robust`` and the oracle then take their rig law), or, with ``rig``
    False, neither (their paper loops, on the same measurements). Returns
    the reference states, one per sample.
    """
    from drrs.control.designs import make_controller
    from drrs.sampled import angle_error_bound

    params = drrs.preset(preset)
    eff = preset_effects(preset)
    if rotor_limit is not None:
        eff = dataclasses.replace(eff, rotor_limit=rotor_limit)
    res = simulate_sampled(
        params,
        controller=controller,
        command=command,
        duration=duration,
        rate=rate,
        effects=eff,
        seed=0,
        engine="reference",
    )
    assert res.ok, res.message

    # told of neither a lag nor an angle error, robust and the oracle keep
    # their paper loops (the measurements stay the rig's)
    paper_loop = not rig and controller in ("robust", "oracle")

    def make(engine: str) -> SampledController:
        return SampledController(
            make_controller(controller, params),
            command,
            rate=rate,
            rotor_limit=eff.rotor_limit,
            actuator_lag=0.0 if paper_loop else eff.rotor_lag,
            input_delay=eff.input_delay,
            angle_error=0.0 if paper_loop else angle_error_bound(eff),
            engine=engine,
        )

    ref, fast = make("reference"), make("compiled")
    assert (ref.engine, fast.engine) == ("reference", "compiled")
    ys = res.meta["y"]
    assert len(ys) >= 1000
    sr, sf = ref.init(ys[0]), fast.init(ys[0])
    ff = fast.fast_state(fast.init(ys[0]))
    states = []
    fields = _z_fields(controller, sr.z.size)
    bounds = _Bounds()
    for k, y in enumerate(ys):
        t = k / rate
        wr, sr = ref.step(t, y, sr)
        wf, sf = fast.step(t, y, sf)
        w2 = fast.step_fast(t, y, ff)
        np.testing.assert_array_equal(wf, w2)
        # Omega = w |w|, the law's output (w = sign(Omega) sqrt|Omega| amplifies
        # rounding by 1 / (2 sqrt|Omega|) where a command passes through 0). The
        # law's gain (the inverse of a weak row of Theta2_hat) takes the states'
        # rounding to about 1e-9 of the commands' size: 1e-8 of it.
        for w in (wf, w2):
            bounds.check("Omega", w * np.abs(w), wr * np.abs(wr), 1e-8)
        for st in (sf, ff.to_state()):
            for sl in fields:  # each field of z on its own scale
                bounds.check(f"z[{sl.start}:{sl.stop}]", st.z[sl], sr.z[sl])
            bounds.check("rates", st.est[:6], sr.est[:6])
            # the input's low-pass: the engines' difference of Omega through a
            # filter of unit gain, on the scale of the rotor speeds
            bounds.check("input filter", st.est[6:], sr.est[6:], scale=np.abs(sr.omega))
            for name in ("x_hat", "omega"):
                bounds.check(name, getattr(st, name), getattr(sr, name))
            # rotor speeds as Omega = w |w| (w = sign(Omega) sqrt|Omega| amplifies
            # the rounding of Omega where a speed passes through 0)
            for name in ("w_model", "pending"):
                a, b = np.asarray(getattr(st, name)), np.asarray(getattr(sr, name))
                bounds.check(name, a * np.abs(a), b * np.abs(b))
            assert (st.saturated, st.k) == (sr.saturated, sr.k)
        states.append(sr)
    bounds.check("theta_hat", fast.theta_hat(sf), ref.theta_hat(sr))
    _MARGINS[controller, preset, type(command).__name__, rate, rotor_limit, rig] = bounds.worst
    return states


#: The largest ratio of difference to bound of every comparison of
#: :func:`_engines_side_by_side`, by case (for measuring the margins:
#: ``python tests/margins.py``).
_MARGINS: dict[tuple, dict[str, float]] = {}


class _Bounds:
    """``|a - b| <= rel * scale`` for the quantities two engines compute; keeps each one's margin.

    ``scale`` is the largest magnitude the quantity has held in the run so far
    (at least 1; ``scale=`` adds more to it): its rounding comes from the
    terms it is summed from, which are of that size also where the quantity
    itself passes through zero, so its own value is no bound.

    Margins measured with ``python tests/margins.py`` (the largest ratio of
    difference to bound over every check of every case, default and slow):
    0.129 on this project's x86-64 host (numpy 2.4, numba 0.68: a margin of
    7.8); 0.241 with numpy 1.26 and numba 0.60, the oldest the dependency
    ranges allow (4.1); 2.2e-4 with ``NUMBA_CPU_NAME=generic`` and numpy
    without AVX2 or AVX-512 (no fused multiply-add: the engines then agree
    nearly bit for bit). The worst check is robust's data matrix ``Phibar``
    on the step with its paper loop.
    """

    def __init__(self) -> None:
        self.worst: dict[str, float] = {}
        self.scale: dict[str, float] = {}

    def check(self, name: str, a, b, rel: float = 1e-9, *, scale=0.0) -> None:
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert a.shape == b.shape, name
        if a.size == 0:
            return
        s = max(self.scale.get(name, 1.0), float(np.max(np.abs(b))), float(np.max(scale)))
        self.scale[name] = s
        ratio = float(np.max(np.abs(a - b))) / (rel * s)
        self.worst[name] = max(self.worst.get(name, 0.0), ratio)
        assert ratio <= 1.0, (name, ratio)


@pytest.mark.parametrize(
    ("rig", "command"),
    [
        pytest.param(True, COMMANDS[0], id="rig-law-step"),
        pytest.param(True, COMMANDS[1], id="rig-law-harmonic", marks=pytest.mark.slow),
        pytest.param(False, COMMANDS[0], id="paper-loop-step", marks=pytest.mark.slow),
        pytest.param(False, COMMANDS[1], id="paper-loop-harmonic", marks=pytest.mark.slow),
    ],
)
def test_compiled_sampled_step_equals_the_reference(command: Command, rig: bool):
    # the robust controller on the Aero 2 with every effect, stepped side by
    # side by both engines on the measurements of one closed-loop run, through
    # the identification phase into closed loop: with its rig law (rotor lag,
    # integral tracking, disturbance observer; at 100 Hz, where its
    # identification ends at about 10 s) and with the paper's loop
    rate = 100.0 if rig else 500.0
    states = _robust_side_by_side(rig, command)
    closed_at = next((k for k, s in enumerate(states) if RobustController.closed(s.z)), None)
    # the runs go through the loop's identification phase and into closed loop
    assert closed_at is not None
    assert 0 < closed_at < len(states) - 2 * rate
    assert any(s.saturated for s in states)


#: (preset, rate [Hz], duration [s], rotor limit [rad/s] per (controller, step?) or
#: None: the preset's)
SIDE_BY_SIDE = {
    "aero2": ("quanser_aero2", 500.0, 6.0, None),
    # lowered rotor limits: some of the commands saturate, the servo is frozen
    "aero2-saturating": (
        "quanser_aero2",
        500.0,
        6.0,
        {
            ("paper", True): 12.0,
            ("paper", False): 3.5,
            ("oracle", True): 120.0,
            ("oracle", False): 120.0,
        },
    ),
    # no effects; paper's estimator filters at gamma = 1e3 are stiff at 200 Hz
    "paper-200hz": ("paper", 200.0, 15.0, None),
}


def _robust_side_by_side(rig: bool, command: Command) -> list[SampledState]:
    """``robust`` on the Aero 2, with its rig law at 100 Hz or its paper loop at 500 Hz."""
    rate, duration = (100.0, 14.0) if rig else (500.0, 6.0)
    return _engines_side_by_side(
        "robust", "quanser_aero2", command, rate=rate, duration=duration, rig=rig
    )


def _paper_oracle_side_by_side(controller: str, case: str, command: Command) -> list[SampledState]:
    """``paper``, ``oracle`` or ``oracle-paper-loop`` on a case of :data:`SIDE_BY_SIDE`."""
    name = controller.removesuffix("-paper-loop")
    preset, rate, duration, limits = SIDE_BY_SIDE[case]
    return _engines_side_by_side(
        name,
        preset,
        command,
        rate=rate,
        duration=duration,
        rotor_limit=None if limits is None else limits[name, command.constant],
        rig=name == controller,
    )


def _side_by_side_cases():
    # the default suite keeps the saturating cases (both branches of the limit
    # and of the anti-windup) of each controller; the rest run with -m slow
    for controller in ["paper", "oracle", "oracle-paper-loop"]:
        for case in SIDE_BY_SIDE:
            for command, cid in zip(COMMANDS, ["step", "harmonic"], strict=True):
                fast = case == "aero2-saturating" and cid == "step"
                yield pytest.param(
                    controller,
                    case,
                    command,
                    id=f"{controller}-{case}-{cid}",
                    marks=() if fast else pytest.mark.slow,
                )


@pytest.mark.parametrize(("controller", "case", "command"), list(_side_by_side_cases()))
def test_compiled_sampled_step_equals_the_reference_for_paper_and_oracle(
    controller: str, case: str, command: Command
):
    # the oracle with its rig law (told the lag and the angles' error) and with
    # the paper's loop on the same measurements
    states = _paper_oracle_side_by_side(controller, case, command)
    n_saturated = sum(s.saturated for s in states)
    if (
        SIDE_BY_SIDE[case][3] is not None
    ):  # both branches of the limit and of the anti-windup are exercised
        assert 0 < n_saturated < len(states)


@pytest.mark.parametrize("controller", ["robust", "paper", "oracle", "pid", "lqr", "ctc"])
@pytest.mark.parametrize("preset", ["quanser_aero2", "paper"])
def test_simulate_sampled_engines_give_equal_results(controller: str, preset: str):
    eff, lag = preset_effects(preset), None
    runs = {
        engine: simulate_sampled(
            drrs.preset(preset),
            controller=controller,
            command=Step([0.3, 1.0]),
            duration=1.0,
            rate=200.0 if preset == "paper" else 500.0,
            effects=eff,
            actuator_lag=lag,
            seed=3,
            engine=engine,
        )
        for engine in ("reference", "compiled")
    }
    ref, fast = runs["reference"], runs["compiled"]
    assert ref.ok, ref.message
    assert (fast.status, fast.message, fast.controller) == (ref.status, ref.message, ref.controller)
    np.testing.assert_array_equal(fast.t, ref.t)
    for name in ("x", "omega", "theta_hat", "r"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-8, atol=1e-12)
    for name in ("y", "w_cmd"):
        np.testing.assert_allclose(fast.meta[name], ref.meta[name], rtol=1e-8, atol=1e-12)


def test_sampled_engine_selection():
    from drrs.control.designs import make_controller

    robust = make_controller("robust", AERO)
    assert SampledController(robust, Step()).engine == "compiled"
    # told of a lag or an angle error, robust and the oracle take the rig law,
    # which the compiled step covers too (and the continuous compiled loop not:
    # it has no model of the rotors)
    for name in ("robust", "oracle"):
        ctrl = make_controller(name, AERO)
        for told in ({"actuator_lag": 0.16}, {"angle_error": 1e-3}):
            sc = SampledController(ctrl, Step(), **told)
            assert sc.controller.kernel().rig is not None
            assert sc.engine == "compiled"
            assert not fast_supported(sc.controller, Step())
        assert fast_supported(ctrl, Step())
    assert SampledController(robust, Step(), engine="reference").engine == "reference"
    assert SampledController(robust, Step(), estimator=MeasuredRates()).engine == "reference"
    for name in ("paper", "oracle"):
        assert SampledController(make_controller(name, AERO), Step()).engine == "compiled"

    class Oracle(OracleController):
        pass

    oracle = Oracle(AERO)  # a subclass: not covered
    assert SampledController(oracle, Step()).engine == "reference"
    with pytest.raises(ConfigError, match="compiled"):
        SampledController(oracle, Step(), engine="compiled")
    with pytest.raises(ConfigError, match="engine"):
        SampledController(robust, Step(), engine="numba")
    sc = SampledController(oracle, Step())
    fs = sc.fast_state(sc.init(np.zeros(2)))
    with pytest.raises(ConfigError, match="step_fast"):
        sc.step_fast(0.0, np.zeros(2), fs)


@pytest.mark.parametrize("rate", [200.0, 500.0])
def test_robust_sampled_on_the_ideal_table1_plant_tracks_the_harmonic(rate):
    # exact angles and rates from the filter, no lag: the sampled-loop settings
    # leave the identification as in continuous time, and the harmonic is
    # tracked to the Monte-Carlo criterion (RMS < 0.01 rad over [10, 20] s)
    res = simulate_sampled(PAPER, controller="robust", command=drrs.Harmonic(), rate=rate)
    assert res.ok, res.message
    assert np.all(rms_error(res, t_from=10.0) < 0.01)


@pytest.mark.parametrize("controller", ["robust", "paper", "oracle", "pid", "lqr"])
@given(
    index=hst.integers(0, 10_000),
    harmonic=hst.booleans(),
    rate=hst.sampled_from([100.0, 250.0, 500.0]),
)
@settings(max_examples=4, deadline=None)
def test_simulate_sampled_engines_agree_on_random_plants(controller, index, harmonic, rate):
    # plants of the Monte-Carlo distribution, with the Aero 2's rig effects
    from drrs.montecarlo import sample_plant

    params = sample_plant(np.random.default_rng(index))
    command = drrs.Harmonic() if harmonic else Step([0.2, -0.4])
    eff, lag = preset_effects("quanser_aero2"), None
    runs = {
        engine: simulate_sampled(
            params,
            controller=controller,
            command=command,
            duration=1.5,
            rate=rate,
            effects=eff,
            actuator_lag=lag,
            seed=index,
            engine=engine,
        )
        for engine in ("reference", "compiled")
    }
    ref, fast = runs["reference"], runs["compiled"]
    assert (fast.status, fast.message) == (ref.status, ref.message)
    np.testing.assert_array_equal(fast.t, ref.t)
    # a violent run (rates of 10 rad/s and more in 1.5 s) grows the engines'
    # one-rounding differences: the bound is relative to the run's own size
    tol = 1e-9 if np.max(np.abs(ref.x[:, 2:])) < 1.0 else 1e-6
    x_scale = max(1.0, float(np.max(np.abs(ref.x))))
    np.testing.assert_allclose(fast.x, ref.x, rtol=0, atol=tol * x_scale)
    om_scale = max(1.0, float(np.max(np.abs(ref.omega))))
    np.testing.assert_allclose(fast.omega, ref.omega, rtol=0, atol=tol * om_scale)
    th_scale = max(1.0, float(np.max(np.abs(ref.theta_hat))))
    np.testing.assert_allclose(fast.theta_hat, ref.theta_hat, rtol=0, atol=tol * th_scale)


def test_the_sampled_names_are_served_from_their_modules():
    # drrs.sampled keeps every name it has always had; the compiled step's
    # names are imported on first use, so importing drrs.sampled leaves the
    # compiled engines alone (numba's decorators come with the laws' kernels,
    # which live beside their concepts).
    import subprocess
    import sys

    import drrs.effects.plant as plant
    import drrs.fast.sampled_step as fast_step
    import drrs.sampled as sampled
    import drrs.sampled.controller as controller
    import drrs.sampled.loop as loop
    import drrs.sampled.rates as rates
    import drrs.sampled.state as state

    homes = {
        rates: "RateEstimator FilteredDifferentiator MeasuredRates angle_error_bound _foh_filter",
        controller: "SampledState SampledController find_servo_slice DEFAULT_RATE ENGINES "
        "AUTO _Auto",
        state: "SampledState",
        loop: "simulate_sampled",
        plant: "PlantIntegrator advance_plant",
        fast_step: "FastState compiled_step_supported _CompiledStep",
    }
    for module, names in homes.items():
        for name in names.split():
            assert getattr(sampled, name) is getattr(module, name), name
    with pytest.raises(AttributeError):
        _ = sampled.no_such_name
    # the kernels beside the concepts bring numba's decorators (drrs.fast.jit), not
    # the compiled engines
    code = (
        "import sys, drrs.sampled; print(sorted(m for m in sys.modules if m.startswith("
        "('drrs.fast.kernels', 'drrs.fast.sampled', 'drrs.fast.engine', 'drrs.fast.robust'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# --- measured intervals (late and early samples) -----------------------------------------


def _irregular_times(n, h, seed=0):
    """``n`` increasing sample times from 0: on time, late (up to 14 periods) and early."""
    rng = np.random.default_rng(seed)
    dts = h * rng.choice(
        [1.0, 0.4, 1.7, 6.3, 14.0, 0.07], size=n - 1, p=[0.5, 0.1, 0.1, 0.1, 0.1, 0.1]
    )
    dts *= 1.0 + 0.05 * rng.uniform(-1.0, 1.0, size=n - 1)
    return np.concatenate([[0.0], np.cumsum(dts)])


def test_differentiator_recovers_a_ramp_slope_exactly_at_irregular_samples():
    # the first-order hold is exact for a ramp whatever the interval: after the
    # transient the rate estimate is the slope, to rounding; assuming every
    # interval were the period instead gets it wrong
    fd, h = FilteredDifferentiator(bandwidth=40.0), 1e-2
    t = _irregular_times(150, h)
    assert t[-1] > 1.5
    ys = np.column_stack([0.1 + 0.7 * t, -0.3 * t])
    e = fd.init(ys[0], h)
    e_nominal = e
    for k in range(1, len(t)):
        x_hat, e = fd.update(e, ys[k], t[k] - t[k - 1])
        x_nom, e_nominal = fd.update(e_nominal, ys[k], h)
    np.testing.assert_allclose(x_hat[2:], [0.7, -0.3], rtol=1e-9)
    assert abs(x_nom[2] - 0.7) > 0.1


def _filter_by_expm(wf, zeta, h):
    """[Ad, b0, b1] of the first-order hold from scipy's exponential of the block matrix.

    Per angle ds = A s + b u, A = [[0, 1], [-wf^2, -2 zeta wf]], b = [0, wf^2], and
    u linear over h: [s, u, du/dt] follows [[A, b, 0], [0, 0, 1], [0, 0, 0]]. With
    E its exponential over h, s_h = E_ss s_0 + E_su u_0 + E_sd (u_h - u_0) / h.
    """
    import scipy.linalg

    m = np.zeros((4, 4))
    m[0, 1] = 1.0
    m[1, :3] = [-(wf**2), -2 * zeta * wf, wf**2]
    m[2, 3] = 1.0
    e = scipy.linalg.expm(m * h)
    g1 = e[:2, 3] / h
    return np.column_stack([e[:2, :2], e[:2, 2] - g1, g1])


@pytest.mark.parametrize("h", [1e-6, 1.5e-4, 2e-3, 1e-2, 2.9e-2, 0.1, 1.0])
@pytest.mark.parametrize(("wf", "zeta"), [(60.0, 0.9), (40.0, 0.7), (200.0, 1.3)])
def test_rate_filter_is_the_exponential_of_the_augmented_system(wf, zeta, h):
    from drrs.sampled.rates import foh_rate_filter

    want = _filter_by_expm(wf, zeta, h)
    out = np.empty((2, 4))
    foh_rate_filter(wf, zeta, h, out, np.full((4, 4, 4), np.nan))
    # two evaluations of one exponential (Taylor with scaling and squaring, Pade).
    # Each of the s ~ log2(wf h) squarings rounds, so the kernel's error grows about
    # as the norm wf h (measured against 50 digits: 1.2e-14 at wf h = 6, 5.8e-12 at 200)
    scale = np.max(np.abs(want), axis=1, keepdims=True)
    assert np.all(np.abs(out - want) <= 6e-14 * max(1.0, wf * h) * scale)
    ad, b0, b1 = _foh_filter(wf, zeta, h)
    assert np.all(np.abs(np.column_stack([ad, b0, b1]) - want) <= 1e-14 * scale)


def test_rate_filter_by_hand_critically_damped():
    # zeta = 1, wf = 1, h = 1: A = [[0, 1], [-1, -2]] has the double eigenvalue -1 and
    # e^{A t} = e^{-t} [[1 + t, t], [-t, 1 - t]], so Ad = e^{-1} [[2, 1], [-1, 0]].
    # The hold is exact on a ramp u = t, whose steady state is s = [t - 2 zeta/wf, 1]:
    #   [t - 2, 1] = Ad [t - 1 - 2, 1] + b0 (t - 1) + b1 t   for every t, so
    #   t:        [1, 0] = Ad [1, 0] + b0 + b1
    #   constant: [-2, 1] = Ad [-3, 1] - b0
    #   b0 = Ad [-3, 1] - [-2, 1] = e^{-1} [-5, 3] - [-2, 1] = [2 - 5/e, 3/e - 1]
    #   b1 = [1, 0] - e^{-1} [2, -1] - b0 = [3/e - 1, 1 - 2/e]
    from drrs.sampled.rates import foh_rate_filter

    ie = math.exp(-1.0)
    want = np.array(
        [
            [2 * ie, ie, 2 - 5 * ie, 3 * ie - 1],
            [-ie, 0.0, 3 * ie - 1, 1 - 2 * ie],
        ]
    )
    out = np.empty((2, 4))
    foh_rate_filter(1.0, 1.0, 1.0, out, np.empty((4, 4, 4)))
    np.testing.assert_allclose(out, want, rtol=0, atol=1e-15)


def test_lag_model_and_filter_are_advanced_exactly_over_irregular_intervals():
    # w from rest under a constant command: w(t) = w_c (1 - e^{-t/tau}); a filter
    # dz = -g z + y with y held: z(t) = e^{-g t} z0 + (1 - e^{-g t}) y / g; an
    # integrator of the input the state update is given (with measured rates,
    # the last period's Omega = w_c^2 itself, from the second sample on):
    # w_c^2 (t - t_1) -- at every sample, whatever the intervals
    w_c, tau, g, y, z0, h = 100.0, 0.16, 30.0, 0.4, 2.0, 1e-2
    t = _irregular_times(120, h, seed=3)
    lagged = SampledController(
        _OmegaIntegrator(w_c), Step([0.0, 0.0]), rate=1 / h, actuator_lag=tau
    )
    plain = SampledController(
        _OmegaIntegrator(w_c), Step([0.0, 0.0]), rate=1 / h, estimator=MeasuredRates()
    )
    filt = SampledController(
        _LinearFilter(g), Step([0.0, 0.0]), rate=1 / h, estimator=MeasuredRates()
    )
    sl, sp = lagged.init(np.zeros(2)), plain.init(np.zeros(4))
    sf = dataclasses.replace(filt.init(np.array([y, 0, 0, 0])), z=np.array([z0]))
    for k, tk in enumerate(t):
        _, sl = lagged.step(tk, np.zeros(2), sl)
        _, sp = plain.step(tk, np.zeros(4), sp)
        _, sf = filt.step(tk, np.array([y, 0, 0, 0]), sf)
        assert sl.t_prev == tk
        assert sl.w_start[0] == pytest.approx(w_c * (1 - math.exp(-tk / tau)), rel=1e-12, abs=1e-12)
        expected = w_c**2 * (tk - t[1]) if k >= 1 else 0.0
        assert sp.z_start[0] == pytest.approx(expected, rel=1e-12, abs=1e-9)
        e = math.exp(-g * tk)
        assert sf.z_start[0] == pytest.approx(e * z0 + (1 - e) * y / g, rel=1e-12)


def test_on_time_samples_give_the_nominal_run_exactly():
    # samples at k h, given as times, are the nominal run: the same commands and
    # states, bit for bit; times within the tolerance of the period (rounding,
    # a clock's resolution) give the controller the same commands
    eff = preset_effects("quanser_aero2")
    kw = dict(controller="robust", command=Step([0.3, 1.0]), duration=1.5, rate=500.0, effects=eff)
    ref = simulate_sampled(AERO, **kw)
    n = round(1.5 * 500.0)
    res = simulate_sampled(AERO, sample_times=np.arange(n + 1) * (1 / 500.0), **kw)
    np.testing.assert_array_equal(res.meta["w_cmd"], ref.meta["w_cmd"])
    np.testing.assert_array_equal(res.theta_hat, ref.theta_hat)
    np.testing.assert_allclose(res.x, ref.x, rtol=0, atol=1e-12)
    # oracle's law does not depend on t under a step: jittered times give its commands
    jitter = 1e-10 * np.random.default_rng(0).uniform(-1, 1, n + 1)
    for engine in ("reference", "compiled"):
        e, lag = eff, eff.rotor_lag
        run = {**kw, "controller": "oracle", "engine": engine, "effects": e, "actuator_lag": lag}
        ref = simulate_sampled(AERO, **run)
        sc = SampledController(
            OracleController(AERO),
            Step([0.3, 1.0]),
            rate=500.0,
            rotor_limit=e.rotor_limit,
            actuator_lag=lag,
            input_delay=e.input_delay,
            angle_error=angle_error_bound(e),
            engine=engine,
        )
        st = sc.init(ref.meta["y"][0])
        for k, y in enumerate(ref.meta["y"]):
            w, st = sc.step(k / 500.0 + jitter[k], y, st)
            np.testing.assert_array_equal(w, ref.meta["w_cmd"][k])
        np.testing.assert_array_equal(sc.theta_hat(st), ref.theta_hat[-1])


@pytest.mark.parametrize("controller", [pytest.param("robust", marks=pytest.mark.slow), "oracle"])
def test_compiled_step_equals_the_reference_at_irregular_intervals(controller):
    # late (up to 14 periods), early (0.07 periods) and on-time samples, jittered
    # (the Aero 2 with every effect: the controllers' rig laws)
    eff = preset_effects("quanser_aero2")
    lag = eff.rotor_lag
    # robust at 100 Hz, whose rig identification ends within the run's 14 s
    rate = 100.0 if controller == "robust" else 500.0
    times = _irregular_times(500 if controller == "robust" else 300, 1 / rate, seed=1)
    res = simulate_sampled(
        AERO,
        controller=controller,
        command=Step([0.3, 1.0]),
        duration=(len(times) - 1) / rate,
        rate=rate,
        effects=eff,
        actuator_lag=lag,
        sample_times=times,
    )
    assert res.ok, res.message

    def make(engine):
        return SampledController(
            drrs.make_controller(controller, AERO),
            Step([0.3, 1.0]),
            rate=rate,
            rotor_limit=eff.rotor_limit,
            actuator_lag=lag,
            input_delay=eff.input_delay,
            angle_error=angle_error_bound(eff),
            engine=engine,
        )

    # robust's identification decides on thresholds (measurable, settled): the
    # late samples' filter coefficients, computed by SciPy in the reference and
    # in closed form in the kernel (equal to ~1e-11), shift its states by up to
    # ~1e-7 of their size through the input's low-pass; the oracle's stay at 1e-9
    tol = 1e-6 if controller == "robust" else 1e-9
    ref, fast = make("reference"), make("compiled")
    ys = res.meta["y"]
    sr, sf = ref.init(ys[0]), fast.init(ys[0])
    ff = fast.fast_state(fast.init(ys[0]))
    for t, y in zip(times, ys, strict=True):
        wr, sr = ref.step(t, y, sr)
        wf, sf = fast.step(t, y, sf)
        w2 = fast.step_fast(t, y, ff)
        np.testing.assert_array_equal(wf, w2)
        om_r = wr * np.abs(wr)
        assert np.max(np.abs(wf * np.abs(wf) - om_r)) <= tol * max(1.0, float(np.max(np.abs(om_r))))
        for st in (sf, ff.to_state()):
            for name in ("z", "z_start"):
                a, b = getattr(st, name), getattr(sr, name)
                assert np.all(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b))), name
            for name in ("x_hat", "omega", "w_model", "w_start", "w_act", "omega_seen"):
                a, b = getattr(st, name), getattr(sr, name)
                assert np.max(np.abs(a - b)) <= tol * max(1.0, float(np.max(np.abs(b)))), name
            # the rate filter's states, then the input's low-pass (in units of Omega,
            # and of Omega/s: the engines' difference of Omega through unit gain)
            assert np.max(np.abs(st.est[:6] - sr.est[:6])) <= tol * max(
                1.0, float(np.max(np.abs(sr.est[:6])))
            )
            scale = max(1.0, float(np.max(np.abs(sr.est[6:]))), float(np.max(np.abs(sr.omega))))
            assert np.max(np.abs(st.est[6:] - sr.est[6:])) <= 10 * tol * scale
            assert (st.saturated, st.k, st.t_prev) == (sr.saturated, sr.k, sr.t_prev)
    if controller == "robust":
        assert RobustController.closed(sr.z)


@pytest.mark.parametrize("engine", ["reference", "compiled"])
def test_sample_times_that_do_not_increase_or_gap_too_long_are_refused(engine):
    sc = SampledController(OracleController(AERO), Step([0.3, 1.0]), rate=500.0, engine=engine)
    st = sc.init(np.zeros(2))
    _, st = sc.step(0.0, np.zeros(2), st)
    _, st = sc.step(0.002, np.zeros(2), st)
    for bad, match in (
        (0.002, "does not come after"),
        (0.001, "does not come after"),
        (math.nan, "finite"),
        (0.002 + 0.1 + 1e-6, "cannot bridge"),
    ):
        with pytest.raises(ConfigError, match=match):
            sc.step(bad, np.zeros(2), st)
        if engine == "compiled":
            with pytest.raises(ConfigError, match=match):
                sc.step_fast(bad, np.zeros(2), sc.fast_state(st))
    assert sc.max_interval == pytest.approx(0.1)
    _, st = sc.step(0.002 + 0.1, np.zeros(2), st)  # 50 periods: bridged
    assert st.k == 3


def test_simulate_sampled_refuses_bad_sample_times():
    kw = dict(controller="oracle", duration=0.1, rate=100.0)
    good = np.arange(11) / 100.0
    for times, match in (
        (good[:-1], "shape"),
        (good + 0.5, "start at 0"),
        (np.where(np.arange(11) == 5, good[4], good), "must increase"),
        (np.concatenate([good[:5], good[5:] + 1.0]), "periods"),
    ):
        with pytest.raises(ConfigError, match=match):
            simulate_sampled(AERO, sample_times=times, **kw)
    with pytest.raises(ConfigError, match="controller_times"):
        simulate_sampled(AERO, controller_times="wall", **kw)
    for bad in (dict(stall=(0.03, 0.01)), dict(stall=(0.0, 0.06)), dict(compute=0.0)):
        with pytest.raises(ConfigError):
            stalled_sample_times(1.0, 500.0, **bad)


def test_stalled_sample_times_are_the_measured_stall_pattern():
    h = 1 / 500.0
    t = stalled_sample_times(20.0, 500.0, seed=0)
    np.testing.assert_array_equal(t, stalled_sample_times(20.0, 500.0, seed=0))
    assert not np.array_equal(t, stalled_sample_times(20.0, 500.0, seed=1))
    gaps = np.diff(t)
    late = gaps > 1.5 * h
    assert t.shape == (10001,)
    assert t[0] == 0.0
    assert np.all(t >= np.arange(10001) * h - 1e-12)  # never before its due time
    assert 150 < np.sum(late) < 250  # about one stall every 100 ms
    assert gaps.max() <= 0.028 + h + 1e-12
    assert gaps.min() == pytest.approx(1.5e-4)  # the overdue samples, back to back


def test_aero2_step_target_holds_under_host_stalls():
    # 2-28 ms stalls about every 100 ms; the controller integrates over the
    # measured intervals: the Aero 2 step target (RMS < 0.02 rad over the last
    # 5 s of 20 s at 500 Hz) holds for robust and oracle (the full comparison
    # with nominal intervals: benchmarks/late_samples.py)
    eff = preset_effects("quanser_aero2")
    times = stalled_sample_times(20.0, 500.0, seed=0)
    for controller in ("robust", "oracle"):
        res = simulate_sampled(
            AERO,
            controller=controller,
            command=Step([0.3, 1.0]),
            duration=20.0,
            rate=500.0,
            effects=eff,
            sample_times=times,
        )
        assert res.ok, res.message
        np.testing.assert_allclose(res.t, times)
        rms = rms_error(res, t_from=res.t[-1] - 5.0)
        assert np.all(rms < 0.02), (controller, rms)


class _FixedOmega(_OmegaIntegrator):
    """Commands a fixed Omega (2,)."""

    def __init__(self, omega):
        super().__init__(0.0)
        self.omega = np.asarray(omega, dtype=float)

    def control(self, t, x, z, command):
        return self.omega


@pytest.mark.parametrize("engine", ["reference", "compiled"])
def test_a_command_past_the_rotor_limit_is_scaled_keeping_the_moments_direction(engine):
    # w = [300, -150] rad/s (Omega = [9e4, -2.25e4]) at a 270 rad/s limit: both
    # speeds times 270 / 300, so Omega is scaled by 0.81 and keeps its direction
    if engine == "compiled":  # the oracle's first command, about [5.6, 1.7] rad/s, past 2
        ctrl, limit, w_unsat = drrs.make_controller("oracle", PAPER), 2.0, None
    else:
        ctrl, limit = _FixedOmega([9e4, -2.25e4]), 270.0
        w_unsat = np.array([300.0, -150.0])
    sc = SampledController(ctrl, Step([0.3, 1.0]), rate=500.0, rotor_limit=limit, engine=engine)
    st = sc.init(np.array([-0.5, -1.0]))  # far from the step: the oracle saturates too
    w, st = sc.step(0.0, np.array([-0.5, -1.0]), st)
    assert st.saturated
    assert sc.engine == engine
    assert max(abs(w)) == pytest.approx(limit, rel=1e-12)
    if w_unsat is not None:
        np.testing.assert_allclose(w, w_unsat * 270.0 / 300.0, rtol=1e-12)
    else:  # the same law unsaturated, scaled
        free = SampledController(ctrl, Step([0.3, 1.0]), rate=500.0, engine=engine)
        w_free, _ = free.step(0.0, np.array([-0.5, -1.0]), free.init(np.array([-0.5, -1.0])))
        assert max(abs(w_free)) > limit
        np.testing.assert_allclose(w, w_free * limit / max(abs(w_free)), rtol=1e-12)


class _HoldProbe(_LinearFilter):
    """Constant command Omega = [w, 0]; dz = [x, x_data, omega_data] (pitch, pitch, rotor a).

    The three integrals of what the state update is given: the newest sample
    held, the replayed hold of the state, and that of the input.
    """

    def __init__(self, w):
        super().__init__(0.0)
        self.w = w

    def init(self, x0, command):
        return np.zeros(3)

    def control(self, t, x, z, command):
        return np.array([self.w, 0.0])

    def derivative(self, t, x, z, omega_in, command):
        return self.sampled_derivative(t, x, z, omega_in, command, x, omega_in)

    def sampled_derivative(self, t, x, z, omega_in, command, x_data, omega_data):
        return np.array([x[0], x_data[0], omega_data[0]])

    def linear_rates(self):
        return np.zeros(3)


@pytest.mark.parametrize("engine_estimator", ["measured", "filtered"])
def test_the_state_update_gets_the_newest_sample_held_and_its_data_replayed(engine_estimator):
    # Worked by hand: over the period after t_k the held pitch integrates to
    # h y_k; the replayed hold goes from y_(k-1) to y_k linearly, h (y_(k-1) +
    # y_k) / 2 (y_(-1) = y_0: nothing before the first sample). The input the
    # rates saw, u_k, is the last period's Omega held with measured rates (0
    # at the first sample, w after: h w k in all), and a sample of its low-pass
    # with the differentiator: replayed as a ramp, h (u_(k-1) + u_k) / 2. RK4
    # (ETDRK4 at zero rates) is exact for these integrands, linear in time.
    w, h = 900.0, 0.01
    measured = engine_estimator == "measured"
    est = MeasuredRates() if measured else FilteredDifferentiator()
    sc = SampledController(_HoldProbe(w), Step([0.0, 0.0]), rate=1 / h, estimator=est)
    ys = [0.3, -0.1, 0.7, 0.2, 0.25, -0.4]
    meas = [np.array([y, 0.0, 0.0, 0.0]) if measured else np.array([y, 0.0]) for y in ys]
    st = sc.init(meas[0])
    held = replay = inp = 0.0
    u_prev = 0.0
    for k, (y, m) in enumerate(zip(ys, meas, strict=True)):
        _, st = sc.step(k * h, m, st)
        u = float(st.omega_seen[0])
        y_prev = ys[k - 1] if k else y
        held += h * y
        replay += h * (y_prev + y) / 2
        if measured:
            assert u == (w if k else 0.0)
            inp = h * w * k
        else:
            inp += h * ((u_prev if k else u) + u) / 2
        u_prev = u
        np.testing.assert_allclose(st.z, [held, replay, inp], rtol=1e-12, atol=1e-15)
    assert replay != pytest.approx(held)


def test_a_rho_a_hundred_times_the_pitch_inertia_is_learnt_sampled():
    # The eight plants of seed 0 (of 500) with rho = J1/J3 from 84 to 310 whose
    # harmonic failed at 500 Hz when the state update held the newest sample
    # (rho_hat 40-106, at most 14 % of rho on plant 228, yaw RMS 0.010-0.027
    # rad): rho is now learnt within 20 % of the plant's own J1/J3 (2-14 %)
    # and the harmonic meets the study's 0.01 rad.
    from drrs.montecarlo import sample_draws

    draws = sample_draws(455, 0)
    for i in (90, 122, 142, 228, 231, 296, 321, 454):
        p = draws[i].params
        res = simulate_sampled(
            p, controller="robust", command=drrs.Harmonic(), duration=20, rate=500, output_dt=0.02
        )
        rho = p.J1 / p.J3
        assert res.theta_hat[-1][1] == pytest.approx(rho, rel=0.2), i
        assert np.all(rms_error(res, t_from=10, t_to=20) < 0.01), i
