"""A contract every registered controller must meet."""

import math

import numpy as np
import pytest

import drrs
from drrs.control.base import Controller
from drrs.control.designs import OracleController, PaperController


@pytest.mark.parametrize("name", drrs.controller_names())
def test_controller_contract(name):
    p = drrs.preset("paper")
    ctrl = drrs.make_controller(name, p)
    assert isinstance(ctrl, Controller)
    for cmd in (drrs.Step([0.3, -0.2]), drrs.Harmonic()):
        x0 = np.array([0.05, 0.1, 0.0, 0.0])
        z0 = ctrl.init(x0, cmd)
        rates = ctrl.linear_rates()
        assert z0.shape == rates.shape
        assert np.all(rates <= 0)
        om = ctrl.control(0.0, x0, z0, cmd)
        assert om.shape == (2,)
        assert np.all(np.isfinite(om))
        dz = ctrl.derivative(0.0, x0, z0, om, cmd)
        assert dz.shape == z0.shape
        assert np.all(np.isfinite(dz))
        assert ctrl.theta_hat(z0).shape == (6,)
        # pure: the same call twice gives the same answer and leaves z untouched
        z_copy = z0.copy()
        np.testing.assert_array_equal(ctrl.control(0.0, x0, z0, cmd), om)
        np.testing.assert_array_equal(z0, z_copy)


@pytest.mark.parametrize("name", drrs.controller_names())
def test_every_controller_holds_table1_step(name):
    res = drrs.simulate(
        drrs.preset("paper"),
        controller=name,
        command=drrs.Step([math.pi / 4, -math.pi / 3]),
        duration=20.0,
    )
    assert res.ok
    assert np.all(np.abs(res.r[-1] - res.x[-1, :2]) < 0.01)


# --- linear_rates() is the linear part of derivative -----------------------------------


def _trajectory(ctrl, params, plant, command, *, t_end=0.6, dt=2e-4, every=250):
    """Points ``(t, x, z, Omega)`` of the closed loop (explicit Euler, small steps)."""
    x = np.array([0.05, 0.1, 0.0, 0.0])
    z = ctrl.init(x, command)
    points = []
    for k in range(round(t_end / dt) + 1):
        t = k * dt
        om = ctrl.control(t, x, z, command)
        if k % every == 0:
            points.append((t, x.copy(), z.copy(), om.copy()))
        dz = ctrl.derivative(t, x, z, om, command)
        x = x + dt * drrs.dynamics(x, om, params, plant)
        z = z + dt * dz
    return points


def linear_rate_violations(ctrl, t, x, z, om, command):
    """States ``i`` where ``linear_rates()`` breaks its contract at ``(t, x, z, Omega)``.

    Where ``L_i != 0`` the contract (``Controller.linear_rates``) asks for
    ``d(dz_i)/dz_i = L_i`` (``dz_i = L_i z_i + N_i``, ``N_i`` free of ``z_i``),
    unless state ``i`` is at rest (``dz_i = 0``). ``dz_i`` is evaluated at ``z``
    and ``z + h e_i``; a linear dependence gives ``L_i`` up to rounding.
    """
    rates = ctrl.linear_rates()
    d0 = ctrl.derivative(t, x, z, om, command)
    bad = []
    for i in np.flatnonzero(rates):
        h = 1e-6 * max(1.0, abs(z[i]))
        zh = z.copy()
        zh[i] += h
        d1 = ctrl.derivative(t, x, zh, om, command)
        if d0[i] == 0.0 and d1[i] == 0.0:
            continue  # at rest
        slope = (d1[i] - d0[i]) / h
        rounding = 8 * np.finfo(float).eps * (abs(d0[i]) + abs(d1[i])) / h
        if abs(slope - rates[i]) > 1e-6 * abs(rates[i]) + rounding:
            bad.append((int(i), float(slope), float(rates[i])))
    return bad


@pytest.mark.parametrize("plant", ["paper", "gimbal"])
@pytest.mark.parametrize("name", drrs.controller_names())
def test_linear_rates_are_the_linear_part_of_derivative(name, plant):
    p = drrs.preset("paper")
    ctrl = drrs.make_controller(name, p, plant=plant)
    rates = ctrl.linear_rates()
    np.testing.assert_array_equal(ctrl.linear_rates(), rates)  # constant
    assert np.all(rates <= 0)
    checked = 0
    for cmd in (drrs.Step([0.3, -0.2]), drrs.Harmonic()):
        for t, x, z, om in _trajectory(ctrl, p, plant, cmd):
            assert rates.shape == z.shape
            assert linear_rate_violations(ctrl, t, x, z, om, cmd) == [], (name, t)
            dz = ctrl.derivative(t, x, z, om, cmd)
            checked += int(np.count_nonzero(dz[rates != 0]))
    # the states with a linear part were checked while moving, not only at rest
    assert checked > 0 or not np.any(rates)


def test_a_wrong_linear_rate_is_caught():
    p = drrs.preset("paper")
    cmd = drrs.Step([0.3, -0.2])

    class ClaimsAFilter(OracleController):
        # dq = r - y does not depend on q: no linear part
        def linear_rates(self):
            return np.array([-1.0, 0.0])

    class SlowFilters(PaperController):
        def linear_rates(self):
            return 0.5 * super().linear_rates()

    for ctrl in (ClaimsAFilter(p, plant="paper"), SlowFilters()):
        points = _trajectory(ctrl, p, "paper", cmd, t_end=0.1, every=100)
        found = [linear_rate_violations(ctrl, *pt, cmd) for pt in points]
        assert any(found), type(ctrl).__name__
    # the oracle's q: measured slope 0 (dq = r - y), claimed -1
    oracle = ClaimsAFilter(p, plant="paper")
    t, x, z, om = _trajectory(oracle, p, "paper", cmd, t_end=0.0)[0]
    assert linear_rate_violations(oracle, t, x, z, om, cmd) == [(0, 0.0, -1.0)]
