"""Baseline controllers: PID and LQR on the nominal hover model."""

from __future__ import annotations

import numpy as np
import pytest

import drrs
from drrs.control import designs
from drrs.control.baselines import (
    LQRController,
    PIDController,
    hover_model,
    make_lqr,
    make_pid,
    pid_gains,
)
from drrs.control.outer import servo_gain
from drrs.errors import ConfigError
from drrs.model import theta2, theta_true
from drrs.sampled import simulate_sampled

K6_HAND = np.array([[6.333, 0, 4.761, 0, -3.162, 0], [0, 6.333, 0, 4.761, 0, -3.162]])


def _closed_loop(a, b, k_x, k_q):
    """Loop ``Omega = -Kx x - Kq q``, ``dq = -C x`` (r = 0) around ``dx = A x + B Omega``."""
    c = np.hstack([np.eye(2), np.zeros((2, 2))])
    return np.block([[a - b @ k_x, -b @ k_q], [-c, np.zeros((2, 2))]])


def test_pid_gains_closed_form():
    assert pid_gains(2.0) == (12.0, 8.0, 6.0)
    kp, ki, kd = pid_gains(0.7)
    np.testing.assert_allclose([kp, ki, kd], [3 * 0.49, 0.343, 2.1], rtol=1e-15)
    with pytest.raises(ConfigError):
        pid_gains(0.0)


@pytest.mark.parametrize("preset", ["paper", "quanser_aero2"])
def test_pid_poles_of_the_linearized_loop(preset):
    p = drrs.preset(preset)
    ctrl = PIDController(p, bandwidth=1.5)
    a, b = hover_model(p)
    # PID as state feedback on the hover model (r = 0): v = -Kp phi - Kd dphi + Ki q.
    k_x = ctrl.t2_inv @ np.hstack([ctrl.kp * np.eye(2), ctrl.kd * np.eye(2)])
    k_q = -ctrl.ki * ctrl.t2_inv
    poles = np.linalg.eigvals(_closed_loop(a, b, k_x, k_q))
    # a triple pole per axis: its numerical eigenvalues spread as eps^(1/3)
    np.testing.assert_allclose(poles, -1.5, atol=1e-4)
    assert np.allclose(np.sort_complex(poles).real.mean(), -1.5, atol=1e-9)


def test_pid_law_maps_through_nominal_theta2():
    p = drrs.preset("paper")
    ctrl = PIDController(p)
    cmd = drrs.Step([0.3, 0.5])
    x = np.array([0.1, -0.2, 0.3, 0.4])
    z = np.array([0.05, -0.02])
    om = ctrl.control(0.0, x, z, cmd)
    v = 12.0 * (np.array([0.3, 0.5]) - x[:2]) + 8.0 * z + 6.0 * (-x[2:])
    np.testing.assert_allclose(theta2(p) @ om, v, rtol=1e-12)


def test_lqr_law_is_the_servo_through_nominal_theta2():
    """Omega = Theta2^-1 (-K6 [x - x_d; q] + ddr), K6 from python-control's lqr."""
    import control as ct  # an independent Riccati solver

    from drrs.control.outer import augmented_pair

    p = drrs.preset("quanser_aero2")
    ctrl = LQRController(p)
    a6, b6 = augmented_pair()
    k6, _, _ = ct.lqr(a6, b6, 10.0 * np.eye(6), np.eye(2))
    cmd = drrs.Harmonic()
    t = 0.8
    x = np.array([0.1, -0.2, 0.3, 0.4])
    z = np.array([0.05, -0.02])
    e = np.concatenate([x - np.concatenate([cmd.r(t), cmd.dr(t)]), z])
    om = ctrl.control(t, x, z, cmd)
    np.testing.assert_allclose(theta2(p) @ om, -np.asarray(k6) @ e + cmd.ddr(t), rtol=1e-8)


@pytest.mark.parametrize("preset", ["paper", "quanser_aero2"])
def test_lqr_gain_and_poles(preset):
    p = drrs.preset(preset)
    ctrl = LQRController(p)
    t2 = theta2(p)
    # R = Theta2' Theta2 weighs the accelerations: the gain is Theta2^-1 K6.
    np.testing.assert_allclose(t2 @ ctrl.gain, servo_gain(), rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(t2 @ ctrl.gain, K6_HAND, atol=1e-3)
    # poles of the loop on the plant's linearization at hover = roots of
    # s^3 + 4.761 s^2 + 6.333 s + 3.162 per axis (from the hand-worked K6)
    a, b = hover_model(p)
    m = _closed_loop(a, b, ctrl.gain[:, :4], ctrl.gain[:, 4:])
    k = servo_gain()
    axis = np.array([1.0, k[0, 2], k[0, 0], -k[0, 4]])
    np.testing.assert_allclose(np.poly(m), np.polymul(axis, axis), atol=1e-7)
    hand = np.array([1.0, 4.761, 6.333, 3.162])
    np.testing.assert_allclose(np.poly(m), np.polymul(hand, hand), rtol=5e-4)
    poles = np.linalg.eigvals(m)
    assert np.all(poles.real < 0)


def test_hover_model_is_the_interop_linearization():
    interop = pytest.importorskip("drrs.interop")
    p = drrs.preset("quanser_aero2")
    a, b = hover_model(p)
    ss = interop.linearize(p, np.zeros(4), np.zeros(2))
    np.testing.assert_allclose(ss.A, a, atol=0)
    np.testing.assert_allclose(ss.B, b, rtol=1e-15, atol=0)


@pytest.mark.parametrize("name", ["pid", "lqr"])
def test_contract_step_converges_on_table1(name):
    p = drrs.preset("paper")
    ctrl = make_pid(p) if name == "pid" else make_lqr(p)
    res = drrs.simulate(
        p,
        controller=ctrl,
        command=drrs.Step([0.3, 0.5]),
        duration=10.0,
        engine="reference",
        output_dt=0.05,
    )
    assert res.status == "ok"
    assert np.all(np.abs(res.x[-1, :2] - [0.3, 0.5]) < 2e-3), res.x[-1]
    assert np.all(np.abs(res.x[-1, 2:]) < 1e-2)
    np.testing.assert_array_equal(res.theta_hat[-1], theta_true(p))


def test_registered_by_name():
    assert {"pid", "lqr"} <= set(designs.controller_names())


@pytest.mark.parametrize("name", ["pid", "lqr"])
def test_registered_in_the_sampled_loop(name):
    p = drrs.preset("paper")
    res = simulate_sampled(
        p, controller=name, command=drrs.Step([0.3, 0.5]), duration=8.0, rate=200.0, output_dt=0.5
    )
    assert res.status == "ok"
    assert res.controller == name
    assert np.all(np.abs(res.x[-1, :2] - [0.3, 0.5]) < 1e-2), res.x[-1]


def test_harmonic_tracking_with_feedforward():
    p = drrs.preset("paper")
    for ctrl in (make_pid(p), make_lqr(p)):
        res = drrs.simulate(
            p,
            controller=ctrl,
            command=drrs.Harmonic(),
            duration=10.0,
            engine="reference",
            dt=4e-3,
            output_dt=0.04,
        )
        assert res.status == "ok"
        err = np.abs(res.r - res.x[:, :2])[res.t >= 7.0]
        assert np.max(err) < 0.05, (ctrl.name, np.max(err))


def test_bad_weights_refused():
    p = drrs.preset("paper")
    with pytest.raises(ConfigError):
        LQRController(p, q_weight=-1.0)
