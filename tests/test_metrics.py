import math

import numpy as np
import pytest

from drrs import metrics
from drrs.simulation import Result


def _result(t, y, r, status="ok"):
    n = t.size
    x = np.zeros((n, 4))
    x[:, :2] = y
    return Result(
        t=t,
        x=x,
        omega=np.zeros((n, 2)),
        theta_hat=np.zeros((n, 6)),
        r=r,
        status=status,
        message="",
        theta_true=np.ones(6),
    )


def test_first_order_settling_time():
    tau = 0.7
    t = np.linspace(0, 10, 100001)
    y = np.column_stack([1 - np.exp(-t / tau), -2 * (1 - np.exp(-t / tau))])
    r = np.tile([1.0, -2.0], (t.size, 1))
    ts = metrics.settling_time(_result(t, y, r))
    np.testing.assert_allclose(ts, tau * math.log(50), atol=1e-3)
    np.testing.assert_allclose(metrics.overshoot(_result(t, y, r)), 0.0)


def test_second_order_overshoot():
    zeta, wn = 0.3, 2.0
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.linspace(0, 20, 200001)
    y1 = 1 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    )
    y = np.column_stack([y1, y1])
    r = np.ones((t.size, 2))
    expected = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    np.testing.assert_allclose(metrics.overshoot(_result(t, y, r)), expected, rtol=1e-6)


def test_rms_of_sine_error():
    t = np.linspace(0, 20 * math.pi, 200001)
    r = np.column_stack([0.3 * np.sin(t), np.zeros_like(t)])
    res = _result(t, np.zeros((t.size, 2)), r)
    np.testing.assert_allclose(
        metrics.rms_error(res, t_from=0.0), [0.3 / math.sqrt(2), 0.0], rtol=1e-4
    )


def test_unsettled_or_stopped_runs_have_no_settling_time():
    t = np.linspace(0, 1, 11)
    y = np.zeros((11, 2))
    r = np.ones((11, 2))
    assert np.all(np.isnan(metrics.settling_time(_result(t, y, r))))
    assert np.all(np.isnan(metrics.settling_time(_result(t, r, r, status="phi_v_limit"))))
    assert metrics.parameter_error(_result(t, y, r)) == pytest.approx(1.0)
