"""The compiled fast path equals the readable reference path."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import drrs
from drrs.errors import ConfigError


@st.composite
def plants(draw):
    j2 = draw(st.floats(0.005, 0.05))
    j3 = j2 * draw(st.floats(0.8, 1.25))
    j1 = draw(st.floats(abs(j3 - j2) + 1e-4, 0.5 * min(j2, j3) + abs(j3 - j2) + 2e-4))
    ba = draw(st.floats(-math.pi, math.pi))
    bb = draw(st.floats(-math.pi, math.pi).filter(lambda b: abs(math.sin(ba - b)) > 0.2))
    return drrs.PlantParams(
        J1=j1,
        J2=j2,
        J3=j3,
        kf=10 ** draw(st.floats(-3.5, -1.5)),
        ktau=10 ** draw(st.floats(-4.5, -2.5)),
        ell=draw(st.floats(0.2, 1.5)),
        beta_a=ba,
        beta_b=bb,
    )


def _assert_same(a, b):
    assert a.status == b.status
    assert a.t.shape == b.t.shape
    np.testing.assert_allclose(a.t, b.t, atol=1e-12)
    np.testing.assert_allclose(a.x[:, :2], b.x[:, :2], atol=1e-9)
    np.testing.assert_allclose(a.theta_hat, b.theta_hat, atol=1e-9)


@settings(max_examples=6, deadline=None)
@given(plants(), st.sampled_from(["paper", "oracle"]), st.booleans())
def test_fast_equals_reference_on_random_plants(p, controller, harmonic):
    cmd = drrs.Harmonic() if harmonic else drrs.Step([0.4, -0.6])
    kw = {"controller": controller, "command": cmd, "duration": 3.0}
    a = drrs.simulate(p, engine="fast", **kw)
    b = drrs.simulate(p, engine="reference", **kw)
    _assert_same(a, b)
    if a.ok:
        np.testing.assert_allclose(a.x, b.x, atol=1e-9)
        np.testing.assert_allclose(a.omega, b.omega, atol=1e-7)


@pytest.mark.parametrize("controller", ["paper", "oracle"])
def test_fast_equals_reference_on_table1_full_run(controller):
    kw = {
        "controller": controller,
        "command": drrs.Step([math.pi / 4, -math.pi / 3]),
        "duration": 20.0,
    }
    a = drrs.simulate(drrs.preset("paper"), engine="fast", **kw)
    b = drrs.simulate(drrs.preset("paper"), engine="reference", **kw)
    _assert_same(a, b)
    np.testing.assert_allclose(a.table(), b.table(), atol=1e-9)


def test_default_engine_is_fast_where_covered():
    res = drrs.simulate(drrs.preset("paper"), controller="oracle", duration=0.1)
    assert res.meta["engine"] == "fast"
    f = drrs.FunctionCommand(lambda t: [0.1, 0.0])
    res = drrs.simulate(drrs.preset("paper"), controller="oracle", command=f, duration=0.1)
    assert res.meta["engine"] == "reference"
    with pytest.raises(ConfigError, match="fast path does not cover"):
        drrs.simulate(
            drrs.preset("paper"), controller="oracle", command=f, duration=0.1, engine="fast"
        )
    with pytest.raises(ConfigError, match="engine"):
        drrs.simulate(drrs.preset("paper"), duration=0.1, engine="gpu")
