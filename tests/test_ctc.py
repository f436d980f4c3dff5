"""``ctc`` (computed-torque control) against its closed forms; its two loops against each other."""

import math

import numpy as np
import pytest

import drrs
from drrs.control.ctc import CTCController
from drrs.errors import ConfigError

W = 2.0


@pytest.mark.parametrize("plant", ["gimbal", "paper"])
def test_a_held_step_follows_the_triple_pole(plant):
    """With the exact model, e''' + 3w e'' + 3w^2 e' + w^3 e = 0 from rest at e(0) = e0:
    e(0) = e0, e'(0) = 0, e''(0) = v(0) = -3 w^2 e0, hence (worked in the module's notes)
    e(t) = e0 (1 + w t - w^2 t^2) exp(-w t)."""
    r = np.array([0.3, -0.5])
    res = drrs.simulate(
        drrs.preset("paper"), controller="ctc", command=drrs.Step(r), duration=8.0, plant=plant
    )
    assert res.ok
    t = res.t
    e0 = -r  # phi(0) = 0
    shape = (1 + W * t - (W * t) ** 2) * np.exp(-W * t)
    expected = np.outer(shape, e0)
    np.testing.assert_allclose(res.x[:, :2] - r, expected, atol=2e-5)


def test_a_moving_command_follows_the_double_loop():
    """Under a moving command the servo holds, and e'' + 3w e' + 3w^2 e = 0:
    e = exp(-a t) (A cos b t + B sin b t), a = 3w/2, b = (sqrt 3 / 2) w,
    A = e(0), B = (e'(0) + a A) / b, with e(0) = -r(0), e'(0) = -dr(0) from rest."""
    cmd = drrs.Harmonic()
    res = drrs.simulate(drrs.preset("paper"), controller="ctc", command=cmd, duration=8.0)
    assert res.ok
    a, b = 1.5 * W, math.sqrt(3) / 2 * W
    t = res.t
    for k in range(2):
        e0 = -cmd.r(0.0)[k]
        de0 = -cmd.dr(0.0)[k]
        big_a, big_b = e0, (de0 + a * e0) / b
        e = np.exp(-a * t) * (big_a * np.cos(b * t) + big_b * np.sin(b * t))
        np.testing.assert_allclose(res.x[:, k] - res.r[:, k], e, atol=2e-5)


def test_the_compiled_and_python_loops_agree():
    p = drrs.preset("quanser_aero2")
    kw = {"controller": "ctc", "command": drrs.Step([0.3, 1.0]), "duration": 6.0}
    fast = drrs.simulate(p, engine="fast", **kw)
    ref = drrs.simulate(p, engine="reference", **kw)
    np.testing.assert_allclose(fast.x, ref.x, atol=1e-6)


def test_the_compiled_sampled_step_agrees_with_the_python_one():
    from drrs.sampled import simulate_sampled

    p = drrs.preset("quanser_aero2")
    kw = {"controller": "ctc", "command": drrs.Step([0.3, 1.0]), "duration": 3.0, "rate": 500.0}
    fast = simulate_sampled(p, **kw)
    ref = simulate_sampled(p, engine="reference", **kw)
    np.testing.assert_allclose(fast.x, ref.x, atol=1e-9)


def test_the_registry_finds_it_and_bad_poles_are_refused():
    assert "ctc" in drrs.controller_names()
    assert isinstance(drrs.make_controller("ctc", drrs.preset("paper")), CTCController)
    for w in (0.0, -1.0, math.inf, math.nan, True):
        with pytest.raises(ConfigError, match="bandwidth"):
            CTCController(drrs.preset("paper"), bandwidth=w)
