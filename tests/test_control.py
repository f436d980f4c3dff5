import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import drrs
from drrs import model
from drrs.control.iol import iol_input
from drrs.control.outer import augmented_pair, servo_gain, tracking_gain


def test_servo_gain_known_value():
    expected = np.array([[6.333, 0, 4.761, 0, -3.162, 0], [0, 6.333, 0, 4.761, 0, -3.162]])
    np.testing.assert_allclose(servo_gain(10.0, 1.0), expected, atol=5e-4)


def test_servo_gain_integral_entry_closed_form():
    # At the LQR optimum of x' = Ax + Bu with an integrator, the integral gain
    # is -sqrt(q_q / r) per axis (from the (q,q) entry of the Riccati equation:
    # k_q^2 = q_q / r).
    for q, r in ((10.0, 1.0), (3.0, 2.0)):
        k = servo_gain(q, r)
        assert k[0, 4] == pytest.approx(-math.sqrt(q / r), rel=1e-9)


@pytest.mark.parametrize(("q", "r"), [(10.0, 1.0), (1.0, 1.0), (4.0, 0.5)])
def test_tracking_gain_double_integrator_closed_form(q, r):
    k1 = math.sqrt(q / r)
    k2 = math.sqrt(q / r + 2 * k1)
    np.testing.assert_allclose(tracking_gain(q, r), [[k1, 0, k2, 0], [0, k1, 0, k2]], rtol=1e-9)


def test_servo_closed_loop_is_hurwitz():
    a6, b6 = augmented_pair()
    eig = np.linalg.eigvals(a6 - b6 @ servo_gain())
    assert np.all(eig.real < 0)


state = st.tuples(st.floats(-1.4, 1.4), st.floats(-3, 3), st.floats(-10, 10), st.floats(-10, 10))


@given(
    state,
    st.floats(-50, 50),
    st.floats(-50, 50),
    st.floats(-math.pi, math.pi),
    st.floats(-math.pi, math.pi),
)
def test_iol_gives_ddxi_equal_v(x, v0, v1, ba, bb):
    if abs(math.sin(ba - bb)) < 0.05:
        return
    p = drrs.PlantParams(
        J1=6e-3, J2=0.02, J3=0.015, kf=3e-3, ktau=4e-4, ell=0.5, beta_a=ba, beta_b=bb
    )
    x = np.array(x)
    v = np.array([v0, v1])
    om = iol_input(x, model.theta_true(p), v)
    np.testing.assert_allclose(model.dynamics(x, om, p)[2:], v, rtol=1e-8, atol=1e-8)


def test_iol_singular_estimate_is_flagged_not_divided():
    om = iol_input(np.zeros(4), np.array([1.0, -1.0, 1.0, 2.0, 0.5, 1.0]), np.ones(2))
    assert np.all(np.isinf(om))
