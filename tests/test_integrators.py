import math

import numpy as np
import pytest

from drrs.integrators import DyadicETDRK4, ETDRK4Coefficients, etdrk4_step


@pytest.mark.parametrize("z", [-1.0, -3.0, -0.5, 0.7])
def test_coefficients_match_closed_forms(z):
    h = 1.0
    co = ETDRK4Coefficients.build(np.array([z]), h)
    e = math.exp(z)
    assert co.f1[0] == pytest.approx((-4 - z + e * (4 - 3 * z + z * z)) / z**3, rel=1e-10)
    assert co.f2[0] == pytest.approx((2 + z + e * (z - 2)) / z**3, rel=1e-10)
    assert co.f3[0] == pytest.approx((-4 - 3 * z - z * z + e * (4 - z)) / z**3, rel=1e-10)
    assert co.q[0] == pytest.approx((math.exp(z / 2) - 1) / z, rel=1e-10)


def test_coefficients_at_zero_are_rk4():
    co = ETDRK4Coefficients.build(np.array([0.0, -1e-9]), 0.1)
    np.testing.assert_allclose(co.f1, 0.1 / 6, rtol=1e-8)
    np.testing.assert_allclose(co.f2, 0.1 / 6, rtol=1e-8)
    np.testing.assert_allclose(co.f3, 0.1 / 6, rtol=1e-8)
    np.testing.assert_allclose(co.q, 0.05, rtol=1e-8)


def _forced_filter_error(h: float, gamma: float = 1e3) -> float:
    # y' = -gamma y + sin(t) + y_slow,  y_slow' = cos(t): y_slow = sin(t); y has a
    # closed form: y = (2 sin t * gamma - 2 cos t) / (gamma^2 + 1) + C e^{-gamma t}.
    rates = np.array([-gamma, 0.0])

    def n(t, y):
        return np.array([math.sin(t) + y[1], math.cos(t)])

    co = ETDRK4Coefficients.build(rates, h)
    c0 = 2.0 / (gamma**2 + 1)
    y = np.array([0.0, 0.0])
    y[0] = 0.0
    t = 0.0
    steps = round(2.0 / h)
    for _ in range(steps):
        y, _err = etdrk4_step(n, t, y, h, co)
        t += h
    exact = (2 * math.sin(t) * gamma - 2 * math.cos(t)) / (gamma**2 + 1) + c0 * math.exp(-gamma * t)
    return abs(y[0] - exact) + abs(y[1] - math.sin(t))


def test_etdrk4_accurate_and_convergent_on_stiff_forced_filter():
    errs = [_forced_filter_error(h) for h in (0.2, 0.1, 0.05, 0.025)]
    # stable and accurate although gamma*h = 200
    assert errs[0] < 1e-5
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
    assert min(orders) > 2.5, (errs, orders)


def test_dyadic_stepper_halves_on_stiff_closed_loop():
    # x' = -k x with k = 2e4: explicit RK4 at h = 1e-3 is unstable (|k h| > 2.79);
    # the stepper must refine and match exp(-k t).
    k = 2e4

    def n(t, y):
        return np.array([-k * y[0]])

    st = DyadicETDRK4(n, np.zeros(1), 1e-3, atol=1e-12, rtol=1e-6)
    y = np.array([1.0])
    for i in range(3):
        y = st.advance(i * 1e-3, y)
    assert st.finest_level >= 4
    assert abs(y[0] - math.exp(-k * 3e-3)) < 1e-10
