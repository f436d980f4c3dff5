"""A contract every registered controller must meet."""

import math

import numpy as np
import pytest

import drrs
from drrs.control.base import Controller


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
