"""python-control interoperability: the plant as NonlinearIOSystem and StateSpace."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.integrate

import drrs
from drrs.control.outer import augmented_pair, servo_gain
from drrs.effects import RigEffects, dynamics_with_effects, preset_effects
from drrs.model import dynamics, theta2, theta_true
from drrs.montecarlo import sample_plant

control = pytest.importorskip("control")
interop = pytest.importorskip("drrs.interop")

PLANTS = ["gimbal", "paper"]

K6_HAND = np.array([[6.333, 0, 4.761, 0, -3.162, 0], [0, 6.333, 0, 4.761, 0, -3.162]])


def test_lqr_of_python_control_is_drrs_servo_gain():
    a6, b6 = augmented_pair()
    k, _s, _e = control.lqr(a6, b6, 10 * np.eye(6), np.eye(2))
    k = np.asarray(k)
    np.testing.assert_allclose(k, servo_gain(), rtol=0, atol=1e-9)
    np.testing.assert_allclose(k, K6_HAND, rtol=0, atol=1e-3)


def test_system_signals_are_named():
    p = drrs.preset("paper")
    sys = interop.control_system(p)
    assert isinstance(sys, control.NonlinearIOSystem)
    assert sys.state_labels == ["phi_v", "phi_h", "dphi_v", "dphi_h"]
    assert sys.input_labels == ["Omega_a", "Omega_b"]
    assert sys.output_labels == ["phi_v", "phi_h"]
    lagged = interop.control_system(p, effects=RigEffects(rotor_lag=0.1))
    assert lagged.state_labels[-2:] == ["w_a", "w_b"]
    assert lagged.input_labels == ["w_cmd_a", "w_cmd_b"]
    assert interop.control_system(p, effects=RigEffects()).nstates == 4


def _smooth_input(t):
    return np.vstack([0.8 * np.sin(1.3 * t) + 0.3, -0.6 * np.cos(0.7 * t) + 0.2 * np.sin(2.9 * t)])


def _piecewise_reference(f, t, x0, method="DOP853", rtol=1e-12, atol=1e-13):
    # python-control holds the input linear between the given samples; the
    # reference integrates each of those smooth pieces on its own.
    x = np.asarray(x0, dtype=float)
    out = [x]
    for t0, t1 in itertools.pairwise(t):
        sol = scipy.integrate.solve_ivp(f, (t0, t1), x, method=method, rtol=rtol, atol=atol)
        assert sol.success
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out).T


@pytest.mark.parametrize("plant", PLANTS)
def test_input_output_response_matches_scipy(plant):
    p = drrs.preset("paper")
    t = np.linspace(0.0, 4.0, 201)
    u = _smooth_input(t)
    x0 = np.array([0.1, -0.2, 0.05, 0.3])
    sys = interop.control_system(p, plant=plant)
    resp = control.input_output_response(
        sys,
        t,
        u,
        x0,
        solve_ivp_method="LSODA",
        solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12, "max_step": 1e-3},
    )

    def f(tt, x):
        om = np.array([np.interp(tt, t, u[0]), np.interp(tt, t, u[1])])
        return dynamics(x, om, p, plant)

    ref = _piecewise_reference(f, t, x0)
    err = float(np.max(np.abs(np.asarray(resp.outputs) - ref[:2])))
    assert err < 1e-8, err
    assert np.max(np.abs(resp.outputs[0])) > 0.3  # the arm moved


def test_input_output_response_with_effects():
    p = drrs.preset("quanser_aero2")
    eff = preset_effects("quanser_aero2")
    sys = interop.control_system(p, effects=eff)
    t = np.linspace(0.0, 2.0, 101)
    u = np.vstack([150 + 50 * np.sin(2 * t), 120 * np.cos(1.5 * t)])
    resp = control.input_output_response(
        sys,
        t,
        u,
        np.zeros(6),
        solve_ivp_method="LSODA",
        solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12, "max_step": 1e-3},
    )
    theta = theta_true(p)

    def f(tt, s):
        w = np.array([np.interp(tt, t, u[0]), np.interp(tt, t, u[1])])
        return dynamics_with_effects(s, w, p, eff, theta=theta, plant="gimbal")

    ref = _piecewise_reference(f, t, np.zeros(6), method="LSODA", rtol=1e-11, atol=1e-12)
    err = float(np.max(np.abs(np.asarray(resp.outputs) - ref[:2])))
    assert err < 1e-8, err
    assert np.max(np.abs(resp.outputs[0])) > 0.05


def _fd_jacobian(p, x, om, plant, h=1e-6):
    a = np.zeros((4, 4))
    b = np.zeros((4, 2))
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        a[:, i] = (dynamics(x + e, om, p, plant) - dynamics(x - e, om, p, plant)) / (2 * h)
    for i in range(2):
        e = np.zeros(2)
        e[i] = h * max(1.0, abs(om[i]))
        b[:, i] = (dynamics(x, om + e, p, plant) - dynamics(x, om - e, p, plant)) / (2 * e[i])
    return a, b


@pytest.mark.parametrize("plant", PLANTS)
def test_linearization_matches_finite_differences(plant):
    rng = np.random.default_rng(7)
    for _ in range(25):
        p = sample_plant(rng)
        x = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-3, 3), rng.normal(), rng.normal()])
        om = rng.normal(size=2) / np.max(np.abs(theta2(p)))
        ss = interop.linearize(p, x, om, plant=plant)
        a_fd, b_fd = _fd_jacobian(p, x, om, plant)
        scale_a = max(1.0, np.max(np.abs(a_fd)))
        np.testing.assert_allclose(ss.A, a_fd, rtol=0, atol=1e-6 * scale_a)
        np.testing.assert_allclose(ss.B, b_fd, rtol=1e-6, atol=1e-9 * np.max(np.abs(b_fd)))
        np.testing.assert_array_equal(ss.C, np.hstack([np.eye(2), np.zeros((2, 2))]))
        np.testing.assert_array_equal(ss.D, np.zeros((2, 2)))


@pytest.mark.parametrize("plant", PLANTS)
def test_linearization_at_hover_closed_form(plant):
    # Hand derivation from the equations of drrs.model (x = 0, Omega = 0):
    #   pitch: ddphi_v = theta_v s c dphi_h^2 + Theta2[0] Omega. Every term of
    #     theta_v s c dphi_h^2 carries dphi_h^2, so all its partials vanish at
    #     dphi_h = 0; d/dOmega = Theta2[0].
    #   yaw (gimbal): ddphi_h = (c Theta2[1] Omega - 2 (rho - 1) s c dphi_v dphi_h)
    #     / (c^2 + rho s^2). At phi_v = 0: s = 0, c = 1, denominator 1. The
    #     numerator is 0 at the point (Omega = 0), so d/dphi_v = numerator' =
    #     -s Theta2[1] Omega - 2 (rho - 1) cos(2 phi_v) dphi_v dphi_h = 0; the
    #     rate partials carry s = 0; d/dOmega = c Theta2[1] / 1 = Theta2[1]
    #     (the row scaling c / (c^2 + rho s^2) is 1 at hover).
    #   yaw (paper): ddphi_h = (1 + Theta1_2) tan(phi_v) dphi_v dphi_h + Theta2[1] Omega / c:
    #     partials of the first term carry tan(0) = 0 or dphi_v dphi_h = 0, the
    #     second is Theta2[1] Omega (1 / c = 1) with d/dphi_v = Theta2[1] Omega s / c^2 = 0.
    # So A = [[0, I2], [0, 0]], B = [[0], [Theta2]], C = [I2, 0], D = 0.
    p = drrs.preset("paper")
    ss = interop.linearize(p, np.zeros(4), np.zeros(2), plant=plant)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
    b = np.vstack([np.zeros((2, 2)), theta2(p)])
    np.testing.assert_array_equal(ss.A, a)
    np.testing.assert_allclose(ss.B, b, rtol=1e-15, atol=0)
    # python-control's own numerical linearization of the nonlinear system agrees
    lin = control.linearize(interop.control_system(p, plant=plant), np.zeros(4), np.zeros(2))
    np.testing.assert_allclose(lin.A, a, atol=1e-8)
    np.testing.assert_allclose(lin.B, b, rtol=1e-5, atol=1e-8)


def test_linearization_tilted_point_pitch_row():
    # Away from hover the gimbal's yaw input gain is c / (c^2 + rho s^2).
    p = drrs.preset("quanser_aero2")
    phi = 0.6
    ss = interop.linearize(p, np.array([phi, 0.0, 0.0, 0.0]), np.zeros(2))
    rho = p.J1 / p.J3
    g = math.cos(phi) / (math.cos(phi) ** 2 + rho * math.sin(phi) ** 2)
    np.testing.assert_allclose(ss.B[3], g * theta2(p)[1], rtol=1e-14)
    np.testing.assert_allclose(ss.B[2], theta2(p)[0], rtol=1e-14)
