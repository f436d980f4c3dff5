import math

import numpy as np
import pytest

import drrs
from drrs.control.base import Controller
from drrs.control.iol import iol_input
from drrs.errors import ConfigError
from drrs.estimation.finite_time import FiniteTimeEstimator

THETA0 = np.array([1.0, -1.0, 0.1, 0.0, 0.0, 0.1])


def _update(est: FiniteTimeEstimator, theta) -> np.ndarray:
    """``dTheta_hat`` at rest (no regressor, no filtered output) with ``Phibar = I`` and
    ``xibar = 0``: the finite-time update of the residual ``Xi = theta``."""
    from drrs.layout import FINITE_TIME

    z = est.init(np.asarray(theta, dtype=float), np.zeros(2))
    z[FINITE_TIME.slice("phibar")] = np.eye(6).ravel()
    return est.derivative(z, np.zeros(4), np.zeros(2))[FINITE_TIME.slice("theta")]


def test_update_worked_by_hand():
    """``Xi = [3, 4, 0, 0, 0, 0]``, ``|Xi| = 5``: ``Xi |Xi|^(a - 1)`` is ``Xi / sqrt(5)``
    for ``a = 0.5`` and ``Xi sqrt(5)`` for ``a = 1.5``; at ``Xi = 0`` the update is 0."""
    xi = np.array([3.0, 4.0, 0, 0, 0, 0])
    est = FiniteTimeEstimator(c1=0.1, c2=0.3, a1=0.5, a2=0.5)
    np.testing.assert_allclose(_update(est, xi), -0.4 * xi / math.sqrt(5.0), rtol=1e-14)
    est = FiniteTimeEstimator(c1=0.1, c2=0.3, a1=0.5, a2=1.5)
    want = -0.1 * xi / math.sqrt(5.0) - 0.3 * xi * math.sqrt(5.0)
    np.testing.assert_allclose(_update(est, xi), want, rtol=1e-14)
    np.testing.assert_array_equal(_update(FiniteTimeEstimator(), np.zeros(6)), np.zeros(6))


def test_filters_and_data_worked_by_hand():
    """At pitch 0 (s = 0, c = 1), rates [0.5, -2], Omega = [3, 7], z1 = [0.1, 0.2],
    gamma = 10, lam = 0.8, the rest 0: xi_f = rates - gamma z1 = [-0.5, -4], the
    regressor Phi = [[0, 0, 3, 7, 0, 0], [0, 0, 0, 0, 3, 7]] (s = 0: no Coriolis terms),
    so dz1 = -gamma z1 + rates = [-0.5, -4], dz2 = 0, dPhi_f = Phi, and with
    Phi_f = 0 the data's rates are 0."""
    from drrs.layout import FINITE_TIME

    f = FINITE_TIME.slice
    est = FiniteTimeEstimator(gamma=10.0, lam=0.8)
    z = np.zeros(FINITE_TIME.size)
    z[f("z1")] = [0.1, 0.2]
    dz = est.derivative(z, np.array([0.0, 0.3, 0.5, -2.0]), np.array([3.0, 7.0]))
    np.testing.assert_allclose(dz[f("z1")], [-0.5, -4.0], rtol=1e-15)
    np.testing.assert_array_equal(dz[f("z2")], 0.0)
    phi = np.zeros((2, 6))
    phi[0, 2:4] = phi[1, 4:6] = [3.0, 7.0]
    np.testing.assert_array_equal(dz[f("phif")], phi.ravel())
    np.testing.assert_array_equal(dz[f("xibar")], 0.0)
    np.testing.assert_array_equal(dz[f("phibar")], 0.0)
    # with Phi_f = Phi: dxibar = Phi_f^T xi_f, dPhibar = Phi_f^T Phi_f
    z[f("phif")] = phi.ravel()
    dz = est.derivative(z, np.array([0.0, 0.3, 0.5, -2.0]), np.array([3.0, 7.0]))
    np.testing.assert_allclose(dz[f("xibar")], phi.T @ [-0.5, -4.0], rtol=1e-15)
    np.testing.assert_allclose(dz[f("phibar")], (phi.T @ phi).ravel(), rtol=1e-15)


def test_gains_are_validated():
    with pytest.raises(ConfigError, match="gamma"):
        FiniteTimeEstimator(gamma=-1.0)


class ExcitedLoop(Controller):
    """A stabilizing law with rich excitation, feeding an estimator it does not use."""

    name = "excited"

    def __init__(self, est, params, amp=3.0):
        self.est = est
        self.theta = drrs.theta_true(params, "paper")
        self.amp = amp

    def init(self, x0, command):
        return self.est.init(THETA0, x0[2:4])

    def control(self, t, x, z, command):
        a = self.amp
        dither = a * np.array(
            [
                math.sin(1.1 * t) + 0.5 * math.sin(2.7 * t),
                math.cos(1.7 * t) + 0.5 * math.sin(0.6 * t + 1),
            ]
        )
        return iol_input(x, self.theta, -4 * x[:2] - 3 * x[2:] + dither, "paper")

    def derivative(self, t, x, z, om, command):
        return self.est.derivative(z, x, om)

    def linear_rates(self):
        return self.est.linear_rates()

    def theta_hat(self, z):
        return self.est.theta(z)


def _run(est, duration, dt=None):
    # the paper's estimator regresses the paper's model, so it runs on that plant
    p = drrs.preset("paper")
    return drrs.simulate(
        p,
        controller=ExcitedLoop(est, p),
        command=drrs.Step([0, 0]),
        duration=duration,
        plant="paper",
        dt=dt,
    )


def test_converges_to_theta_true_under_excitation():
    # Scaled gains: a slower filter (gamma = 10) raises the data matrices by
    # (1e3/10)^2 against the paper's; a2 > 1 as the paper's text asks.
    #
    # Near Xi = 0 the term Xi / |Xi|^(1 - a1) is not Lipschitz: an explicit step
    # of size h overshoots it and the estimate chatters about Theta in a band
    # that shrinks as h^2 (measured: 2.7e-4 at h = 2.5 ms, 1.7e-4 at 2 ms, the
    # largest relative error over the last 2 s). Where in that band the run
    # ends is decided by rounding (a start of 1e-14 rad moves the final error
    # from 3e-4 to 4e-3 at h = 10 ms), so the test bounds the whole band over
    # the last 2 s, at h = 2 ms. Its largest value over nine starts perturbed
    # by up to 1e-10 rad: 1.74e-4 with numpy 2.4 on this project's x86-64
    # host, 1.73e-4 with numpy 1.26 and numba 0.60 (the oldest the ranges
    # allow): 5.7 times below the bound.
    est = FiniteTimeEstimator(gamma=10.0, lam=0.5, c1=20.0, c2=20.0, a1=0.5, a2=1.5)
    res = _run(est, 20.0, dt=2e-3)
    assert res.ok
    tt = res.theta_true
    err = np.linalg.norm(res.theta_hat - tt, axis=1) / np.linalg.norm(tt)
    assert np.max(err[res.t >= 18.0]) < 1e-3
    start = np.linalg.norm(THETA0 - tt) / np.linalg.norm(tt)
    assert start > 1.5  # it really had to travel


def test_paper_gains_hardly_learn():
    # docs/model.md: the DC gain of 1/(s + 1e3) is 1e-3, so Phibar ~ 1e-6 |Phi|^2 / lambda
    # and dTheta_hat ~ c sqrt(|Xi|) stays tiny: the estimate moves by well under 1 %.
    res = _run(FiniteTimeEstimator(), 10.0)
    moved = np.linalg.norm(res.theta_hat[-1] - THETA0) / np.linalg.norm(THETA0)
    assert moved < 0.01
