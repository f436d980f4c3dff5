"""The least-squares estimator and the robust controller.

Known answers: Theta of Table 1 (the paper's, worked by hand in test_params), the closed form of the
reciprocal condition number of the allocation matrix, the exponential rate of
the estimate follower, and the oracle (exact IOL) as the reference response.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import pytest

from drrs import Harmonic, ParameterError, PlantParams, Step, preset, simulate
from drrs.commands import Command
from drrs.control.designs import make_controller
from drrs.control.robust import RobustController, check_geometry
from drrs.errors import ConfigError
from drrs.estimation.least_squares import LeastSquaresEstimator, reciprocal_condition_2x2
from drrs.integrators import ETDRK4Coefficients, etdrk4_step
from drrs.layout import STRUCTURE_CODES
from drrs.metrics import rms_error, settling_time
from drrs.model import accelerations, theta2, theta_true
from drrs.simulation import PlantChange

# Table 1 of the paper in its own parameters, worked by hand in test_params.
THETA_TABLE1 = np.array([-0.96875, 0.96875, 0.114905, -0.167938, 0.167938, 0.114905])
PAPER_STEP = Step([math.pi / 4, -math.pi / 3])


def rel_err2(theta_hat: np.ndarray, theta: np.ndarray) -> float:
    return float(np.linalg.norm(theta_hat[2:] - theta[2:]) / np.linalg.norm(theta[2:]))


# --- estimator --------------------------------------------------------------------------


def run_open_loop(
    params: PlantParams,
    est: LeastSquaresEstimator,
    amplitude: float,
    duration: float,
    second_rotor: float = 1.0,
    torque: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[np.ndarray, list[np.ndarray], list[bool]]:
    """Excite the plant open loop with ``A [cos 7t, b sin 11t]`` and run the estimator.

    ``torque(x)``, if given, is an acceleration (2,) added to the plant's.
    """
    theta = theta_true(params)
    dt = 2e-3
    rates = np.concatenate([np.zeros(4), est.linear_rates()])
    co = ETDRK4Coefficients.build(rates, dt)

    def omega(t: float) -> np.ndarray:
        return amplitude * np.array([math.cos(7.0 * t), second_rotor * math.sin(11.0 * t)])

    def nonlinear(t: float, y: np.ndarray) -> np.ndarray:
        x, z = y[:4], y[4:]
        om = omega(t)
        dd = accelerations(x, om, theta)
        if torque is not None:
            dd = dd + torque(x)
        dz, _ = est.derivative(z, x, om)
        return np.concatenate([[x[2], x[3], dd[0], dd[1]], dz]) - rates * y

    y = np.concatenate([np.zeros(4), est.init(np.zeros(6), np.zeros(2))])
    ts, thetas, informative = [], [], []
    for i in range(round(duration / dt)):
        y, _ = etdrk4_step(nonlinear, i * dt, y, dt, co)
        ts.append((i + 1) * dt)
        thetas.append(est.theta(y[4:]).copy())
        informative.append(est.informative(y[4:]))
    return np.array(ts), thetas, informative


def test_estimator_converges_at_the_follower_rate():
    """Once the data are informative the LS solution is exact and Theta_hat follows it
    at rate kappa (two filter stages: anchor, then estimate), so after t_i + 12/kappa
    the error is below (1 + 12) e^-12 of the initial one plus the LS error."""
    params = preset("paper")
    est = LeastSquaresEstimator()
    t, thetas, informative = run_open_loop(params, est, amplitude=2.0, duration=0.8)
    t_i = t[informative.index(True)]
    assert t_i < 0.5  # two rotating inputs at 7 and 11 rad/s are independent within 0.5 s
    k = int(np.searchsorted(t, t_i + 12.0 / est.kappa))
    assert rel_err2(thetas[k], THETA_TABLE1) < 2e-3  # THETA_TABLE1 is rounded to 6 digits


def test_estimator_never_accepts_collinear_inputs():
    """One rotor alone cannot reveal Theta2: the data never become informative and
    the estimate never leaves its initial value (no singular Theta2_hat is produced)."""
    est = LeastSquaresEstimator()
    _, thetas, informative = run_open_loop(
        preset("paper"), est, amplitude=2.0, duration=0.5, second_rotor=0.0
    )
    assert not any(informative)
    assert all(np.all(th == 0.0) for th in thetas)


def test_estimator_is_scale_invariant():
    """Scaling kf and ktau by 1e-4 and the input by 1e4 gives the same information time
    and the same relative error: least squares on the data matrices does not care."""
    p1 = preset("paper")
    p2 = dataclasses.replace(p1, kf=p1.kf * 1e-4, ktau=p1.ktau * 1e-4)
    est = LeastSquaresEstimator()
    _, th1, inf1 = run_open_loop(p1, est, 2.0, 0.8)
    _, th2, inf2 = run_open_loop(p2, est, 2.0e4, 0.8)
    assert inf1.index(True) == inf2.index(True)
    e1 = rel_err2(th1[-1], theta_true(p1))
    e2 = rel_err2(th2[-1], theta_true(p2))
    assert e1 < 1e-4
    assert e2 == pytest.approx(e1, abs=1e-9)


def test_torque_regression_removes_the_bias_of_a_rigs_torques():
    """Gravity towards a rest pitch, viscous friction and constant torques, left out of
    the regression, bias Theta2 (4 % after 6 s here); as known structure of unknown
    size (torques=True) the noise-free least squares is exact again."""
    params = preset("paper")
    j1, j2, j3 = params.J1, params.J2, params.J3

    def torque(x: np.ndarray) -> np.ndarray:
        s, c = math.sin(x[0]), math.cos(x[0])
        pitch = -3.0 * j2 * math.sin(x[0] - 0.2) - 0.5 * j2 * x[2] + 0.3 * j2
        yaw = -0.4 * j3 * x[3] - 0.2 * j3
        return np.array([pitch / j2, yaw / (j1 * s * s + j3 * c * c)])

    errors = {}
    for torques in (False, True):
        est = LeastSquaresEstimator(torques=torques)
        _, thetas, _ = run_open_loop(params, est, 2.0, 6.0, torque=torque)
        errors[torques] = rel_err2(thetas[-1], theta_true(params))
    assert errors[False] > 0.02
    assert errors[True] < 2e-4  # the pitch row converges last: 9e-4 at 3 s, 6e-5 at 6 s


def test_torque_regression_option_is_validated():
    with pytest.raises(ConfigError, match="torques='yes' must be True or False"):
        LeastSquaresEstimator(torques="yes")  # type: ignore[arg-type]
    est = LeastSquaresEstimator(torques=True)
    assert est.n_states == LeastSquaresEstimator().n_states + 38
    # the compiled path is told (its joint state is 38 longer)
    from drrs.fast.engine import joint_size
    from drrs.layout import ROBUST_GAINS, ROBUST_Y

    for torques in (False, True):
        spec = RobustController(estimator=LeastSquaresEstimator(torques=torques)).kernel()
        assert spec is not None
        assert spec.gains[ROBUST_GAINS.start("torques")] == float(torques)
        assert joint_size(spec) == ROBUST_Y.size + 38 * torques


def _torque_state(e: LeastSquaresEstimator, row: int, phi, nn, out) -> np.ndarray:
    """An estimator state whose row ``row`` holds the data of the samples ``phi`` (n, 3),
    torque regressors ``nn`` (n, m) and output ``out`` (n)."""
    from drrs.layout import LEAST_SQUARES, TORQUE_REGRESSION

    est = e.init(np.zeros(6), np.zeros(2))
    m = nn.shape[1]
    est[LEAST_SQUARES.slice("phibar")].reshape(2, 3, 3)[row] = phi.T @ phi
    est[LEAST_SQUARES.slice("xibar")].reshape(2, 3)[row] = phi.T @ out
    est[LEAST_SQUARES.slice("energy")][row] = out @ out
    sfx = "_v" if row == 0 else "_h"
    t0 = LEAST_SQUARES.size
    for name, value, size in (
        ("pnn", nn.T @ nn, m * m),
        ("pn", nn.T @ phi, 3 * m),
        ("xn", nn.T @ out, m),
    ):
        at = t0 + TORQUE_REGRESSION.start(name + sfx)
        est[at : at + size] = np.ravel(value)
    return est


@pytest.mark.parametrize("left_out", [None, 2])
@pytest.mark.parametrize("row", [0, 1])
def test_partialled_out_data_are_the_schur_complements(row: int, left_out: int | None):
    """The row's data with the torque regressors partialled out against the Schur
    complements of the augmented information ``[[Phibar, P_n^T], [P_n, P_nn]]``,
    computed by numpy (``np.linalg.solve``) with the kernel's relative ridge
    ``TORQUE_RIDGE P_nn,ii`` on the torque block, on random data; a torque regressor
    with no information yet is left out (its rows and columns dropped)."""
    from drrs.estimation.regression import TORQUE_REGRESSORS, TORQUE_RIDGE

    e = LeastSquaresEstimator(torques=True)
    rng = np.random.default_rng(11 + row)
    m = TORQUE_REGRESSORS[row]
    assert m == (3, 2)[row]
    if left_out is not None:
        left_out = min(left_out, m - 1)
    a = rng.normal(size=(50, 3 + m)) * [1.0, 30.0, 0.01, 2.0, 1e-3, 5.0][: 3 + m]
    if left_out is not None:
        a[:, 3 + left_out] = 0.0
    out = a @ rng.normal(size=3 + m) + 0.05 * rng.normal(size=50)
    pb, xb, en = e.data(_torque_state(e, row, a[:, :3], a[:, 3:], out), row)
    # the augmented information and its Schur complement, by numpy
    keep = [i for i in range(m) if i != left_out]
    full = a.T @ a
    pnn = full[3:, 3:][np.ix_(keep, keep)]
    pnn = pnn + TORQUE_RIDGE * np.diag(np.diag(pnn))
    pn = full[3:, :3][keep]
    xn = (a[:, 3:].T @ out)[keep]
    want_pb = full[:3, :3] - pn.T @ np.linalg.solve(pnn, pn)
    want_xb = a[:, :3].T @ out - pn.T @ np.linalg.solve(pnn, xn)
    want_e = out @ out - xn @ np.linalg.solve(pnn, xn)
    np.testing.assert_allclose(pb, want_pb, rtol=1e-9, atol=1e-9 * np.abs(want_pb).max())
    np.testing.assert_allclose(xb, want_xb, rtol=1e-9, atol=1e-9 * np.abs(want_xb).max())
    assert en == pytest.approx(want_e, rel=1e-7)
    np.testing.assert_array_equal(pb, pb.T)  # symmetrized
    # and they are the least squares of the regression on [Phi, N] (the N kept)
    cols = [0, 1, 2, *(3 + i for i in keep)]
    lsq = np.linalg.lstsq(a[:, cols], out, rcond=None)[0]
    np.testing.assert_allclose(np.linalg.solve(pb, xb), lsq[:3], rtol=1e-6)


def test_torque_regression_compiled_equals_the_reference_loop():
    """A continuous run with the torque regression, compiled and on the reference path."""
    c = RobustController(estimator=LeastSquaresEstimator(torques=True))
    p = preset("paper")
    runs = [
        simulate(p, controller=c, command=Step([0.3, 1.0]), duration=3.0, engine=eng)
        for eng in ("fast", "reference")
    ]
    np.testing.assert_allclose(runs[0].x, runs[1].x, atol=1e-9)
    np.testing.assert_allclose(runs[0].theta_hat, runs[1].theta_hat, atol=1e-9)


def test_partial_out_is_the_augmented_least_squares():
    """The Schur complements give the Theta part of the least squares of [Phi, N]."""
    e = LeastSquaresEstimator(torques=True)
    rng = np.random.default_rng(3)
    phi, n = rng.normal(size=(40, 3)), rng.normal(size=(40, 2))
    y = phi @ [1.0, -2.0, 0.5] + n @ [3.0, 0.7] + 0.1 * rng.normal(size=40)
    pb, xb, en = e.data(_torque_state(e, 1, phi, n, y), 1)
    full = np.linalg.lstsq(np.hstack([phi, n]), y, rcond=None)[0]
    np.testing.assert_allclose(np.linalg.solve(pb, xb), full[:3], rtol=1e-7)
    # the energy left is that of the residual of the regression on N alone
    resid = y - n @ np.linalg.lstsq(n, y, rcond=None)[0]
    assert en == pytest.approx(float(resid @ resid), rel=1e-7)
    # no information on the torque regressors yet: the data unchanged
    none = e.data(_torque_state(e, 1, phi, np.zeros((40, 2)), y), 1)
    np.testing.assert_array_equal(none[0], phi.T @ phi)
    assert none[2] == y @ y


def _solve_row(d, row: int, anchor=None, structure: str = "gimbal", **gains):
    """The kernel's solve of one row on the data ``d = (Phibar, xibar, E)``."""
    from drrs.estimation.least_squares import solve_row
    from drrs.layout import ROBUST_GAINS

    values = dict.fromkeys(ROBUST_GAINS.names(), 0.0)
    values.update(gains)
    values["structure"] = float(STRUCTURE_CODES[structure])
    g = ROBUST_GAINS.pack(values)
    pb, xb, e = d
    flat = (*np.ravel(pb).tolist(), *np.ravel(xb).tolist(), float(e))
    a = (0.0, 0.0, 0.0) if anchor is None else tuple(anchor)
    ok, *sol = solve_row(flat, row, g, anchor is not None, *a)
    return np.array(sol) if ok else None


def test_row_solve_worked_by_hand():
    """``Phibar = [[2, 1, 0], [1, 2, 1], [0, 1, 2]]`` (det 4), no ridge (E = 0, mu = 0).
    xibar = [1, 2, 3]: a = (1 - b)/2, c = (3 - b)/2 in the middle row give b = 0, so
    [0.5, 0, 1.5]. xibar = [5, 2, 3]: [3.5, -2, 2.5], Theta1 beyond 1: projected to 1,
    then 2 b + c = 1, b + 2 c = 3: [1, -1/3, 5/3]. The gimbal's yaw row (rho >= 0) at
    xibar = [-3, 2, 3]: [-2.5, 2, 0.5], projected to 0: 2 b + c = 2, b + 2 c = 3:
    [0, 1/3, 4/3]; on the paper's yaw row (|Theta1| <= 1) it is projected to -1:
    2 b + c = 3, b + 2 c = 3: [-1, 1, 1]."""
    pb = np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 1.0], [0.0, 1.0, 2.0]])
    np.testing.assert_allclose(_solve_row((pb, [1.0, 2.0, 3.0], 0.0), 0), [0.5, 0.0, 1.5])
    np.testing.assert_allclose(
        _solve_row((pb, [5.0, 2.0, 3.0], 0.0), 0), [1.0, -1 / 3, 5 / 3], rtol=1e-14
    )
    np.testing.assert_allclose(
        _solve_row((pb, [-3.0, 2.0, 3.0], 0.0), 1), [0.0, 1 / 3, 4 / 3], rtol=1e-14, atol=1e-15
    )
    np.testing.assert_allclose(
        _solve_row((pb, [-3.0, 2.0, 3.0], 0.0), 1, structure="paper"), [-1.0, 1.0, 1.0]
    )
    # no data: singular
    assert _solve_row((np.zeros((3, 3)), np.zeros(3), 0.0), 0) is None


def test_row_solve_is_the_regularized_normal_equations():
    """Against numpy's solve of the same regularized normal equations: without the
    anchor ``D = diag(eps1 E, mu P11, mu P22)``; with it ``D = delta diag(Phibar) +
    diag(eps1 E, 0, 0)`` and the right-hand side ``xibar + D anchor``; on the gimbal's
    yaw row ``eps1`` is ``eps1 rho_ridge``."""
    rng = np.random.default_rng(5)
    a = rng.normal(size=(20, 3)) * [1.0, 10.0, 0.1]
    pb = a.T @ a
    xb = pb @ [0.3, -2.0, 5.0] + rng.normal(size=3)
    e = 7.0
    g = dict(eps1=0.05, mu=0.01, delta=0.2, rho_ridge=1e-2)
    d_free = np.diag([0.05 * e, 0.01 * pb[1, 1], 0.01 * pb[2, 2]])
    want = np.linalg.solve(pb + d_free, xb)
    assert abs(want[0]) < 1.0  # inside the interval: no projection
    np.testing.assert_allclose(_solve_row((pb, xb, e), 0, **g), want, rtol=1e-12)
    anchor = np.array([0.1, -1.0, 4.0])
    d_anchor = 0.2 * np.diag(np.diag(pb)) + np.diag([0.05 * e, 0.0, 0.0])
    want = np.linalg.solve(pb + d_anchor, xb + d_anchor @ anchor)
    np.testing.assert_allclose(_solve_row((pb, xb, e), 0, anchor, **g), want, rtol=1e-12)
    d_rho = 0.2 * np.diag(np.diag(pb)) + np.diag([0.05 * 1e-2 * e, 0.0, 0.0])
    want = np.linalg.solve(pb + d_rho, xb + d_rho @ anchor)
    assert want[0] > 0.0
    np.testing.assert_allclose(_solve_row((pb, xb, e), 1, anchor, **g), want, rtol=1e-12)


def test_reciprocal_condition_closed_form():
    """For J2 = J3 the columns of C are of equal length at angle beta_a - beta_b + pi, so
    sigma_min / sigma_max = |tan((beta_a - beta_b) / 2)| for |beta_a - beta_b| <= pi/2."""
    for delta in (0.01, 0.3, 1.0, math.pi / 2):
        p = dataclasses.replace(preset("paper"), beta_a=0.2 + delta, beta_b=0.2)
        assert reciprocal_condition_2x2(theta2(p)) == pytest.approx(math.tan(delta / 2), rel=1e-9)
    assert reciprocal_condition_2x2(np.zeros((2, 2))) == 0.0


# --- singular geometry ------------------------------------------------------------------


def test_singular_geometry_is_refused():
    with pytest.raises(ParameterError, match="singular rotor geometry"):
        dataclasses.replace(preset("paper"), beta_a=0.4, beta_b=0.4)
    near = dataclasses.replace(preset("paper"), beta_a=0.31, beta_b=0.3)
    with pytest.raises(ConfigError, match="singular geometry for the robust controller"):
        check_geometry(near, rcond_min=0.01)
    # rows 1000x apart and |sin| = 1.5e-3: below the controller's own assumption
    bad = PlantParams(
        J1=1.0, J2=1e-3, J3=1.0, kf=4e-3, ktau=7.5e-4, ell=1.0, beta_a=1.5e-3, beta_b=0.0
    )
    rcond_min = RobustController().estimator.rcond_min
    assert reciprocal_condition_2x2(theta2(bad)) < rcond_min
    with pytest.raises(ConfigError, match="singular geometry"):
        check_geometry(bad, rcond_min=rcond_min)
    # the factory does not judge the true plant: it never reads it
    assert isinstance(make_controller("robust", bad), RobustController)


def test_invalid_configuration_is_refused():
    with pytest.raises(ConfigError):
        RobustController(a_start=-1.0)
    with pytest.raises(ConfigError):
        RobustController(a_start=1e3, a_max=1.0)
    with pytest.raises(ConfigError):
        LeastSquaresEstimator(info_min=2.0)


# --- closed loop --------------------------------------------------------------------------

HARD = [(0.0, math.pi / 2), (-math.pi / 4, math.pi / 4), (3 * math.pi / 4, math.pi / 4)]


def run(params: PlantParams, command: Command, **kw: object):
    return simulate(params, controller="robust", command=command, duration=20.0, dt=5e-3, **kw)


@pytest.mark.parametrize(("beta_a", "beta_b"), HARD)
def test_hard_geometry_step(beta_a: float, beta_b: float):
    p = dataclasses.replace(preset("paper"), beta_a=beta_a, beta_b=beta_b)
    res = run(p, PAPER_STEP)
    assert res.ok
    assert np.all(np.abs(res.r[-1] - res.x[-1, :2]) < 1e-3)
    assert np.max(np.abs(res.x[:, 0])) < math.pi / 4 * 1.05


@pytest.mark.parametrize(("beta_a", "beta_b"), HARD)
def test_hard_geometry_harmonic_learns_theta2(beta_a: float, beta_b: float):
    p = dataclasses.replace(preset("paper"), beta_a=beta_a, beta_b=beta_b)
    res = run(p, Harmonic())
    assert res.ok
    assert np.all(rms_error(res, t_from=10.0) < 1e-3)
    assert rel_err2(res.theta_hat[-1], theta_true(p)) < 0.02


EXTREMES = {
    # weakest input of the Monte-Carlo distribution: smallest kf, ktau, ell, largest J
    "weak": PlantParams(
        J1=1.0, J2=1.0, J3=1.0, kf=4e-6, ktau=4e-7, ell=0.1, beta_a=0.3, beta_b=-1.2
    ),
    # strongest: largest kf, ktau, ell, smallest J
    "strong": PlantParams(
        J1=1e-3, J2=1e-3, J3=1e-3, kf=4e-3, ktau=4e-4, ell=1.0, beta_a=2.5, beta_b=0.9
    ),
    # rows three decades apart (J2 >> J3, a thin plate)
    "skewed": PlantParams(
        J1=0.9995, J2=1.0, J3=1e-3, kf=4e-4, ktau=4e-5, ell=0.5, beta_a=-2.0, beta_b=0.5
    ),
}


@pytest.mark.parametrize("name", sorted(EXTREMES))
def test_scale_extremes(name: str):
    p = EXTREMES[name]
    step = run(p, Step([0.5, -1.0]))
    assert step.ok
    assert np.all(np.abs(step.r[-1] - step.x[-1, :2]) < 0.01)
    harm = run(p, Harmonic())
    assert harm.ok
    assert np.all(rms_error(harm, t_from=10.0) < 0.01)
    assert rel_err2(harm.theta_hat[-1], theta_true(p)) < 0.02


def test_step_tracking_matches_the_oracle():
    """After the short identification the loop is the oracle's linear loop: the same
    2 % settling time within 6 % and the same final error."""
    p = preset("paper")
    robust = run(p, PAPER_STEP)
    oracle = simulate(p, controller="oracle", command=PAPER_STEP, duration=20.0, dt=5e-3)
    ts_r, ts_o = settling_time(robust), settling_time(oracle)
    assert np.all(np.isfinite(ts_r))
    assert np.all(ts_r <= 1.06 * ts_o)
    assert np.all(np.abs(robust.r[-1] - robust.x[-1, :2]) < 1e-4)


def test_recovers_after_rotor_loss():
    """Rotor a's coefficients halve at t = 10 s: the estimate follows the new Theta2 and
    the tracking error returns below the success threshold."""
    p = dataclasses.replace(preset("paper"), beta_a=0.0, beta_b=math.pi / 2)
    change = PlantChange(10.0, rotor_gain=(0.5, 1.0))
    res = run(p, Harmonic(), plant_change=change)
    assert res.ok
    th_new = res.meta["theta_true_after_change"]
    assert isinstance(th_new, np.ndarray)
    assert th_new[2] == pytest.approx(0.5 * theta_true(p)[2])
    assert rel_err2(res.theta_hat[-1], th_new) < 0.02
    assert rel_err2(res.theta_hat[-1], theta_true(p)) > 0.2  # it did relearn
    assert np.all(rms_error(res, t_from=15.0) < 0.01)


def test_identification_stays_at_safe_angles():
    p = preset("paper")
    res = simulate(p, controller="robust", command=PAPER_STEP, duration=0.3, dt=5e-3)
    assert res.ok
    # in 0.3 s the loop may have just closed; the excursion during learning is tiny
    assert np.max(np.abs(res.x[:, :2])) < RobustController().angle_safe


def test_plant_change_validation():
    with pytest.raises(ConfigError):
        PlantChange(-1.0)
    with pytest.raises(ConfigError):
        PlantChange(1.0, rotor_gain=(0.0, 1.0))


def test_for_sampled_loop_settings_closed_forms():
    from drrs.control.robust import RobustController

    c = RobustController()
    # exact measurements, no lag, no latency: unchanged
    assert c.for_sampled_loop(rate_noise=0.0, actuator_lag=0.0, latency=0.0) is c
    # exact measurements at 100 Hz (latency 0.01 + 2 * 0.9 / 60 s): only the
    # growth, to a doubling within the latency: 0.6931 / 0.04 = 17.33 /s
    e = c.for_sampled_loop(rate_noise=0.0, actuator_lag=0.0, latency=0.04)
    assert e == dataclasses.replace(c, rho=math.log(2.0) / 0.04)
    assert e.rho == pytest.approx(17.3287, rel=1e-5)
    r = c.for_sampled_loop(rate_noise=0.05, actuator_lag=0.16, latency=0.01)
    assert r.frequency == pytest.approx(0.8 / 0.16)
    assert r.rho == pytest.approx(math.log(2.0) / 0.01)
    # measurable at 4 rate_noise; excursions of 8 swings of an angle at that
    # rate and the excitation's 5 rad/s: 8 * 0.2 / 5 = 0.32 rad
    assert r.rate_measurable == pytest.approx(0.2)
    assert r.angle_safe == pytest.approx(0.32)
    assert r.t_hold == pytest.approx(2 * math.pi / 5.0)
    # the dead zone: three times the noise's own energy over the forgetting window 1 / lam
    assert r.noise_energy == pytest.approx(3 * 0.05**2 / c.estimator.lam)
    # on a noisy rig the pitch tells the response, the yaw swinging up to half a turn
    assert (c.measure, c.yaw_safe, c.yaw_bound) == ("combined", None, c.angle_safe)
    assert (r.measure, r.yaw_safe) == ("pitch", pytest.approx(math.pi))
    # the yaw's rate bound: centrifugal s c dphi_h^2 at the pitch's bound 0.32 rad is
    # a fifth of the pitch's measurable acceleration 0.2 rad/s * 5 rad/s
    assert c.yaw_rate_safe == math.inf
    want = math.sqrt(0.2 * 0.2 * 5.0 / (math.sin(0.32) * math.cos(0.32)))
    assert r.yaw_rate_safe == pytest.approx(want)
    # and its estimator takes the rig's torques as known structure
    assert (c.estimator.torques, r.estimator.torques) == (False, True)
    # a yaw much weaker than the pitch answers a pulse before the loop closes
    from drrs.control.robust_rig import RIG_PULSE_RATIO

    assert (c.pulse_ratio, r.pulse_ratio) == (math.inf, RIG_PULSE_RATIO)
    from drrs.control.robust_rig import RIG_PULSE_HOLD

    assert (c.pulse_hold, r.pulse_hold) == (0.0, RIG_PULSE_HOLD)  # the pitch held meanwhile
    # and the rotors coast down for three time constants before it
    assert (c.pulse_quiet, r.pulse_quiet) == (0.0, pytest.approx(3 * 0.16))
    # the regression's filter pole at half the excitation's 5 rad/s, not the default 50
    assert (c.estimator.gamma, r.estimator.gamma) == (50.0, pytest.approx(2.5))
    assert dataclasses.replace(r.estimator, torques=False, gamma=50.0) == c.estimator
    # a warm-up as long as the latency; a start moving faster than the noise is
    # measured from a baseline at half the excitation's 5 rad/s
    assert (c.t_warm, c.moving_rate) == (0.0, math.inf)
    assert (r.t_warm, r.moving_rate, r.moving_bandwidth) == (0.01, 0.05, pytest.approx(2.5))
    # a slow-enough excitation and growth are kept
    r2 = c.for_sampled_loop(rate_noise=0.05, actuator_lag=1e-3, latency=1e-4)
    assert (r2.frequency, r2.rho) == (c.frequency, c.rho)
    # exact measurements and lagging rotors: a rig, whose rules allow for the
    # noise floor 1/30 rad/s (the arm's unmodelled motion, not the sensor):
    # the rules of a noisy rig at that noise, measurable 4/30 rad/s, excursions
    # 8 * (4/30) / 5 = 0.2133 rad, the dead zone 3 (1/30)^2 / lam
    from drrs.control.robust_rig import RIG_RATE_NOISE_FLOOR

    assert pytest.approx(1.0 / 30.0) == RIG_RATE_NOISE_FLOOR
    r3 = c.for_sampled_loop(rate_noise=0.0, actuator_lag=0.16, latency=0.05)
    assert r3.frequency == pytest.approx(5.0)
    assert r3.rho == pytest.approx(math.log(2.0) / 0.05)
    assert r3.rate_measurable == pytest.approx(4.0 / 30.0)
    assert r3.angle_safe == pytest.approx(8.0 * 4.0 / 30.0 / 5.0)
    assert r3.noise_energy == pytest.approx(3.0 / 900.0 / c.estimator.lam)
    assert r3.t_hold == pytest.approx(2 * math.pi / 5.0)
    assert (r3.measure, r3.yaw_safe, r3.estimator.torques) == ("pitch", math.pi, True)
    assert (r3.t_warm, r3.moving_rate) == (0.05, pytest.approx(1.0 / 30.0))
    assert (r3.pulse_hold, r3.pulse_quiet) == (RIG_PULSE_HOLD, pytest.approx(0.48))
    # a better sensor than the floor gets the same rules as one at the floor
    r7 = c.for_sampled_loop(rate_noise=1e-3, actuator_lag=0.16, latency=0.05)
    at_floor = c.for_sampled_loop(rate_noise=1.0 / 30.0, actuator_lag=0.16, latency=0.05)
    assert r3 == r7 == at_floor
    # larger settings of its own are kept
    wide = RobustController(rate_measurable=0.5, angle_safe=0.9, yaw_safe=7.0)
    r5 = wide.for_sampled_loop(rate_noise=0.05, actuator_lag=0.16, latency=0.01)
    assert (r5.rate_measurable, r5.angle_safe, r5.yaw_safe) == (0.5, 0.9, 7.0)
    slow = RobustController(estimator=LeastSquaresEstimator(gamma=2.0))
    assert slow.for_sampled_loop(rate_noise=0.05, actuator_lag=0.16).estimator.gamma == 2.0
    # a low noise is taken at the floor: 8 * 4 / 30 / 5 = 0.2133 rad > 0.1 rad
    r6 = c.for_sampled_loop(rate_noise=0.01, actuator_lag=0.16, latency=0.01)
    assert (r6.rate_measurable, r6.angle_safe) == (
        pytest.approx(4.0 / 30.0),
        pytest.approx(8.0 * 4.0 / 30.0 / 5.0),
    )
    assert (r3.lag, r3.integral_tracking) == (0.16, True)
    from drrs.control.robust_rig import RIG_ROBUST_OBSERVER_BANDWIDTH

    assert c.disturbance_bandwidth == 0.0
    assert r3.disturbance_bandwidth == RIG_ROBUST_OBSERVER_BANDWIDTH
    from drrs.control.designs import RIG_Q_WEIGHT

    assert (c.q_weight, r3.q_weight) == (10.0, RIG_Q_WEIGHT)  # a stiffer rig loop
    # the excitation stays within the rotor limit
    r4 = c.for_sampled_loop(rate_noise=0.05, actuator_lag=0.16, latency=0.01, rotor_limit=270.0)
    assert r4.a_max == pytest.approx(270.0**2)
    assert r.a_max == c.a_max  # no limit given


def _head(c: RobustController, x, **fields) -> dict[str, np.ndarray]:
    """``dz`` of the identification's head at ``x`` (rotating input, from rest at 0,
    the named fields of ``z`` set first)."""
    from drrs.layout import ROBUST_Z

    x = np.asarray(x, dtype=float)
    z = c.init(np.zeros(4), Step([0.0, 0.0]))
    for name, value in fields.items():
        z[ROBUST_Z.slice(name)] = value
    om = np.array([1.0, -1.0])
    dz = c.derivative(0.0, x, z, om, Step([0.0, 0.0]))
    return {k: dz[ROBUST_Z.slice(k)] for k in ("meas", "loga", "age", "pose", "base", "run", "q")}


def _identification_head(c: RobustController, x: np.ndarray, loga: float | None = None):
    """``(dmeas, dloga)`` of the identification phase at ``x`` from rest at 0 (:func:`_head`)."""
    h = _head(c, x) if loga is None else _head(c, x, loga=loga)
    return (h["meas"][0], h["loga"][0])


def test_measured_by_the_pitch_or_by_the_combined_rate():
    """Which rate tells that the response is measurable (``measure``), and the yaw's own
    bound: worked by hand for rate_measurable 0.1, angle_safe 0.1, yaw_safe 1."""
    rho = 5.0
    combined = RobustController(rate_measurable=0.1, rho=rho)
    pitch = RobustController(rate_measurable=0.1, rho=rho, yaw_safe=1.0, measure="pitch")
    yaw_moves = np.array([0.0, 0.05, 0.0, 0.2])  # the yaw's rate changed by 0.2, the pitch's not
    assert _identification_head(combined, yaw_moves) == (1.0, 0.0)  # combined 0.2 >= 0.1
    # the pitch has not answered: the excitation grows; 0.5 rad of yaw is within its bound
    assert _identification_head(pitch, yaw_moves) == (0.0, rho)
    assert _identification_head(pitch, np.array([0.0, 0.5, 0.0, 0.2])) == (0.0, rho)
    # hypot(0.08, 0.08) = 0.113 answers combined; the pitch's 0.08 does not
    both = np.array([0.0, 0.0, 0.08, 0.08])
    assert _identification_head(combined, both)[0] == 1.0
    assert _identification_head(pitch, both) == (0.0, rho)
    assert _identification_head(pitch, np.array([0.0, 0.0, -0.1, 0.0])) == (1.0, 0.0)
    # past the yaw's bound: the excitation shrinks, and the response counts as measured
    far = np.array([0.0, 1.2, 0.0, 0.0])
    assert _identification_head(pitch, far) == (1.0, -rho)
    # the combined test has one bound for both angles (0.1): 0.5 rad of yaw is past it
    assert _identification_head(combined, np.array([0.0, 0.5, 0.0, 0.0])) == (0.0, -rho)
    # a bound on the yaw's rate: its change of 0.2 >= 0.15 counts as measured (the
    # excitation stops growing) with the pitch's test; the combined test ignores it
    # (0.06 >= 0.05, but the combined 0.06 < 0.1)
    capped = dataclasses.replace(pitch, yaw_rate_safe=0.15)
    assert _identification_head(capped, yaw_moves) == (1.0, 0.0)
    assert _identification_head(capped, np.array([0.0, 0.0, 0.0, -0.1])) == (0.0, rho)
    assert _identification_head(
        dataclasses.replace(combined, yaw_rate_safe=0.05), np.array([0.0, 0.0, 0.0, 0.06])
    ) == (0.0, rho)
    with pytest.raises(ConfigError, match="yaw_rate_safe"):
        RobustController(yaw_rate_safe=0.0)
    # at the largest amplitude the excitation cannot grow: measured
    top = math.log(pitch.a_max)
    assert _identification_head(pitch, np.zeros(4), loga=top) == (1.0, 0.0)
    assert _identification_head(combined, np.zeros(4), loga=top) == (0.0, 0.0)
    with pytest.raises(ConfigError, match="measure"):
        RobustController(measure="yaw")
    with pytest.raises(ConfigError, match="yaw_safe"):
        RobustController(yaw_safe=-1.0)


def test_a_swing_answers_from_rest():
    """With ``measure="pitch"`` from a start at rest an angle also answers when its swing
    at the excitation's frequency, ``hypot(dphi - dphi_b, w (phi - phi_b))`` about the
    baseline ``phi_b``, reaches its rate: worked by hand for w = 5 rad/s, measurable
    0.1 rad/s, the yaw's rate bound 0.15 rad/s, the baseline at 2 rad/s."""
    rho = 5.0
    kw = dict(rate_measurable=0.1, rho=rho, frequency=5.0, moving_bandwidth=2.0)
    pitch = RobustController(**kw, yaw_safe=1.0, measure="pitch", yaw_rate_safe=0.15)
    combined = RobustController(**kw)
    # the pitch's rate 0.05 alone is below 0.1; its swing hypot(0.05, 5 * 0.015) = 0.090 too
    assert _identification_head(pitch, np.array([0.015, 0.0, 0.05, 0.0])) == (0.0, rho)
    # hypot(0.06, 5 * 0.018) = 0.108 answers, though the rate is 0.06
    swing = np.array([0.018, 0.0, 0.06, 0.0])
    assert _identification_head(pitch, swing) == (1.0, 0.0)
    assert _identification_head(combined, swing) == (0.0, rho)  # combined: the rates only
    # the yaw's swing against its rate bound: hypot(0.1, 5 * 0.02) = 0.141 < 0.15, and
    # hypot(0.1, 5 * 0.025) = 0.160
    assert _identification_head(pitch, np.array([0.0, 0.02, 0.0, 0.1])) == (0.0, rho)
    assert _identification_head(pitch, np.array([0.0, 0.025, 0.0, 0.1])) == (1.0, 0.0)
    # the baseline follows the arm at 2 rad/s (only with the pitch's test) ...
    np.testing.assert_allclose(_head(pitch, swing)["base"], 2.0 * swing)
    np.testing.assert_array_equal(_head(combined, swing)["base"], np.zeros(4))
    # ... and the swing is measured about it: hypot(0.06 - 0.02, 5 (0.018 - 0.01)) = 0.057
    moved = _head(pitch, swing, base=[0.01, 0.0, 0.02, 0.0])
    assert (moved["meas"][0], moved["loga"][0]) == (0.0, rho)
    # during the warm-up nothing answers
    warm = dataclasses.replace(pitch, t_warm=0.2)
    assert (_head(warm, swing)["meas"][0], _head(warm, swing)["loga"][0]) == (0.0, rho)


def _pulse_state(c: RobustController, theta, meas: float, loga: float):
    from drrs.layout import ROBUST_Z

    z = c.init(np.zeros(4), Step([0.0, 0.0]))
    z[ROBUST_Z.slice("est.theta")] = theta
    z[ROBUST_Z.start("meas")] = meas
    z[ROBUST_Z.start("loga")] = loga
    return z


def _excitation(
    c: RobustController, t: float, z: np.ndarray, x: np.ndarray | None = None
) -> np.ndarray:
    """The excitation at plant state ``x`` (at rest at 0 if None)."""
    return c.excitation(t, z, x)


def test_pulse_across_the_pitch_row_worked_by_hand():
    """Pitch row [0.3, 0.4] (norm 0.5), yaw row [0.01, 0.02] (norm sqrt(5e-4)): ratio
    10 sqrt(5) = 22.36 >= 7, normal n = [-0.4, 0.3] / 0.5 = [-0.8, 0.6]; with a = 2 and
    gain 16 the pulse's amplitude is 2 * 16 * 10 sqrt(5) = 320 sqrt(5), at 0.1 s past
    t_hold its phase 5 * 0.1 = 0.5 rad."""
    c = RobustController(pulse_ratio=7.0, pulse_gain=16.0, t_hold=0.5, frequency=5.0)
    theta = [0.0, 0.0, 0.3, 0.4, 0.01, 0.02]
    z = _pulse_state(c, theta, meas=0.6, loga=math.log(2.0))
    om = _excitation(c, 1.234, z)
    expected = 320.0 * math.sqrt(5.0) * math.sin(0.5) * np.array([-0.8, 0.6])
    np.testing.assert_allclose(om, expected, rtol=1e-12)
    assert abs(0.3 * om[0] + 0.4 * om[1]) < 1e-12  # by the estimate it leaves the pitch alone
    rotating = 2.0 * np.array([math.cos(5.0 * 1.234), math.sin(5.0 * 1.234)])
    # before t_hold, below the ratio, where the pitch is the weak angle, or with no
    # pulse set: the rotating input
    for cc, th, meas in (
        (c, theta, 0.4),
        (c, [0.0, 0.0, 0.3, 0.4, 0.1, 0.1], 0.6),  # ratio 0.5 / 0.141 = 3.5
        (c, [0.0, 0.0, 0.01, 0.02, 0.3, 0.4], 0.6),
        (RobustController(t_hold=0.5, frequency=5.0), theta, 0.6),
    ):
        np.testing.assert_allclose(
            _excitation(cc, 1.234, _pulse_state(cc, th, meas, math.log(2.0))),
            rotating,
            rtol=1e-12,
        )
    # the rotor limit caps the pulse
    low = RobustController(pulse_ratio=7.0, t_hold=0.5, frequency=5.0, a_max=100.0)
    om = _excitation(low, 1.234, _pulse_state(low, theta, 0.6, math.log(2.0)))
    np.testing.assert_allclose(om, 100.0 * math.sin(0.5) * np.array([-0.8, 0.6]), rtol=1e-12)
    # the pitch's hold (w_c = 2): at pitch 0.1 rad from the start, pitch rate -0.3
    # rad/s, v_p = -4 * 0.1 - 2 * 2 * (-0.3) = 0.8, along the pitch row [0.3, 0.4]:
    # [0.3, 0.4] * 0.8 / 0.25 = [0.96, 1.28] added to the pulse
    held = dataclasses.replace(c, pulse_hold=2.0)
    x = np.array([0.1, 0.7, -0.3, 0.2])
    om = _excitation(held, 1.234, _pulse_state(held, theta, 0.6, math.log(2.0)), x)
    np.testing.assert_allclose(om, expected + np.array([0.96, 1.28]), rtol=1e-12)
    np.testing.assert_allclose(0.3 * om[0] + 0.4 * om[1], 0.8, rtol=1e-12)  # v_p on the pitch
    # at rest at the start: nothing added; no pulse: the rotating input, unheld
    om = _excitation(held, 1.234, _pulse_state(held, theta, 0.6, math.log(2.0)))
    np.testing.assert_allclose(om, expected, rtol=1e-12)
    z = _pulse_state(held, theta, 0.4, math.log(2.0))
    np.testing.assert_allclose(_excitation(held, 1.234, z, x), rotating, rtol=1e-12)
    for bad in (1.0, 0.5, math.nan):
        with pytest.raises(ConfigError, match="pulse_ratio"):
            RobustController(pulse_ratio=bad)
    with pytest.raises(ConfigError, match="pulse_gain"):
        RobustController(pulse_gain=0.0)
    with pytest.raises(ConfigError, match="pulse_hold"):
        RobustController(pulse_hold=-1.0)
    # a quiet start of 0.3 s: at 0.1 s past t_hold only the hold acts; at 0.45 s the
    # pulse's phase is 5 * (0.45 - 0.3) = 0.75 rad
    quiet = dataclasses.replace(held, pulse_quiet=0.3)
    om = _excitation(quiet, 1.234, _pulse_state(quiet, theta, 0.6, math.log(2.0)), x)
    np.testing.assert_allclose(om, [0.96, 1.28], rtol=1e-12)
    om = _excitation(quiet, 1.234, _pulse_state(quiet, theta, 0.95, math.log(2.0)), x)
    late = 320.0 * math.sqrt(5.0) * math.sin(0.75) * np.array([-0.8, 0.6])
    np.testing.assert_allclose(om, late + np.array([0.96, 1.28]), rtol=1e-12)
    with pytest.raises(ConfigError, match="pulse_quiet"):
        RobustController(pulse_quiet=math.inf)


def test_pulse_delays_the_close_by_half_a_turn():
    """Data whose least-squares solution is the estimate itself (identity information,
    xibar = the rows): the loop may close at t_hold without a pulse, and with one no
    earlier than pi / frequency after it (and after its quiet start)."""
    from drrs.layout import ROBUST_Z

    f = ROBUST_Z.slice
    theta = np.array([0.0, 0.0, 0.3, 0.4, 0.01, 0.02])
    half = math.pi / 5.0
    x = np.zeros(4)
    om = np.array([1.0, -1.0])
    for ratio, tau, quiet, closes in (
        (math.inf, 0.5 * half, 0.0, True),
        (7.0, 0.5 * half, 0.0, False),
        (7.0, 1.01 * half, 0.0, True),
        (7.0, 1.01 * half, 0.2, False),
        (7.0, 0.2 + 1.01 * half, 0.2, True),
    ):
        c = RobustController(pulse_ratio=ratio, t_hold=0.5, frequency=5.0, pulse_quiet=quiet)
        z = _pulse_state(c, theta, meas=0.5 + tau, loga=math.log(2.0))
        z[f("est.anchor")] = theta
        z[f("est.phibar")] = np.tile(np.eye(3).ravel(), 2)
        z[f("est.xibar")] = theta[[0, 2, 3, 1, 4, 5]]  # rows [Theta1_k, Theta2[k, :]]
        z[f("est.energy")] = 1.0
        dz = c.derivative(0.0, x, z, om, Step([0.0, 0.0]))
        assert dz[ROBUST_Z.start("run")] == (1.0 if closes else 0.0), (ratio, tau, quiet)


def test_dead_zone_holds_the_estimate_below_the_noise_energy():
    from drrs.layout import ROBUST_Z

    f = ROBUST_Z.slice
    c = RobustController(noise_energy=1.0)
    x = np.array([0.1, 0.2, 0.3, -0.4])
    z = c.init(np.zeros(4), Step([0.0, 0.0]))
    z[f("run")] = 1.0
    z[f("est.theta")] = [0.1, 0.2, 1.0, 0.3, -0.2, 0.9]
    z[f("est.anchor")] = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0]
    z[f("est.phibar")] = np.tile(np.eye(3).ravel(), 2)  # informative data
    om = np.array([1.0, -1.0])
    for energy, moving in ((0.5, False), (2.0, True)):
        z[f("est.energy")] = energy
        dz = c.derivative(0.0, x, z, om, Step([0.0, 0.0]))
        est_rates = dz[f("est.theta").start : f("est.anchor").stop]
        assert bool(np.any(est_rates != 0.0)) is moving
    with pytest.raises(ConfigError, match="noise_energy"):
        RobustController(noise_energy=-1.0)


def _start_head(c: RobustController, x, age: float, pose, base):
    """:func:`_head` with the identification's clock, starting state and baseline set."""
    return _head(c, x, age=age, pose=pose, base=base)


def test_warm_up_and_moving_start_worked_by_hand():
    """The warm-up lets the starting state follow the settling rate estimates (no
    response or bound counts); after it a start whose rates exceed moving_rate is
    measured from a baseline that follows the arm (first order at moving_bandwidth).
    rate_measurable 0.1, angle_safe 0.1, t_warm 0.2 (tracking at 5 / 0.2 = 25 /s),
    moving_rate 0.05, bandwidth 2."""
    rho = 5.0
    c = RobustController(
        rate_measurable=0.1,
        rho=rho,
        measure="pitch",
        yaw_safe=1.0,
        t_warm=0.2,
        moving_rate=0.05,
        moving_bandwidth=2.0,
    )
    x = np.array([0.5, 0.2, 0.4, -0.3])  # far beyond both bounds of a start at 0
    zero = np.zeros(4)
    # in the warm-up: nothing counts, the excitation grows, both references follow x
    h = _start_head(c, x, 0.1, zero, zero)
    assert (h["meas"][0], h["loga"][0], h["age"][0]) == (0.0, rho, 1.0)
    np.testing.assert_allclose(h["pose"], 25.0 * x, rtol=1e-15)
    np.testing.assert_allclose(h["base"], 25.0 * x, rtol=1e-15)
    # after it, a start at rest (pose rates 0.01, 0.02 < 0.05): the pose holds, and
    # the pitch's rate 0.4 - 0.01 >= 0.1 answers
    rest = np.array([0.0, 0.0, 0.01, 0.02])
    h = _start_head(c, x, 0.3, rest, rest)
    assert (h["meas"][0], h["loga"][0]) == (1.0, -rho)  # measured; 0.5 rad: unsafe
    assert not np.any(h["pose"])
    # the baseline follows the arm, for the swings' test (test_a_swing_answers_from_rest)
    np.testing.assert_allclose(h["base"], 2.0 * (x - rest), rtol=1e-15)
    # a moving start (pose's yaw rate -0.06): measured from the baseline, which follows
    moving = np.array([0.0, 0.0, 0.01, -0.06])
    near = x - np.array([0.05, 0.5, 0.05, 0.0])  # within 0.1 rad, 1 rad and 0.1 rad/s
    h = _start_head(c, x, 0.3, moving, near)
    assert (h["meas"][0], h["loga"][0]) == (0.0, rho)  # not answered: grows
    np.testing.assert_allclose(h["base"], 2.0 * (x - near), rtol=1e-15)
    assert not np.any(h["pose"])
    # ... and the baseline's own rate change answers as the pose's would
    h = _start_head(c, x, 0.3, moving, near - np.array([0.0, 0.0, 0.1, 0.0]))
    assert (h["meas"][0], h["loga"][0]) == (1.0, 0.0)
    # no warm-up and no moving start by default: the start at 0 itself (unsafe here)
    d = RobustController(rate_measurable=0.1, rho=rho, measure="pitch", yaw_safe=1.0)
    h = _start_head(d, x, 0.0, zero, near)
    assert (h["meas"][0], h["loga"][0], h["age"][0]) == (1.0, -rho, 1.0)
    np.testing.assert_allclose(h["base"], 2.5 * (x - near), rtol=1e-15)  # the default 2.5
    for bad in ({"t_warm": -1.0}, {"moving_rate": 0.0}, {"moving_bandwidth": math.nan}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            RobustController(**bad)
    with pytest.raises(ConfigError, match="moving_bandwidth must be positive"):
        RobustController(moving_rate=0.1, moving_bandwidth=0.0)


def test_rig_identification_from_a_moving_start():
    """The Aero 2 with every effect at 500 Hz, started swinging (the rig cases'
    moving start): the response used to count at once (the pitch's own 0.3 rad/s), the
    excitation stayed tiny and the loop closed on a wrong estimate (RMS 2.1 rad); with
    the warm-up and the moving start's baseline the step is held."""
    from drrs.effects import preset_effects
    from drrs.metrics import rms_error
    from drrs.sampled import simulate_sampled

    p = preset("quanser_aero2")
    res = simulate_sampled(
        p,
        controller="robust",
        command=Step([0.3, 1.0]),
        duration=20.0,
        rate=500.0,
        effects=preset_effects("quanser_aero2"),
        x0=np.array([0.1, -0.5, 0.3, -0.3]),
        seed=0,
    )
    assert res.ok
    assert max(rms_error(res, t_from=15.0)) < 0.02


@pytest.mark.parametrize("x0", [[0.0, 0.5, 0.0, 0.0], [0.0, 2.0, 0.0, 0.0], [-0.5, 3.0, 0.0, 0.0]])
def test_identification_about_any_starting_pose(x0):
    """At rest away from the origin the identification stays within angle_safe of the
    starting angles (it used to shrink its excitation forever outside 0.1 rad of 0),
    then the loop closes and holds the step, continuous and sampled."""
    from drrs.sampled import simulate_sampled

    p = preset("paper")
    x0 = np.array(x0)
    ctrl = RobustController()
    res = simulate(p, controller=ctrl, command=Step([0.3, 1.0]), x0=x0, duration=20.0)
    assert res.ok
    assert np.all(np.abs(res.r[-1] - res.x[-1, :2]) < 1e-4)
    # while learning (the first 0.1 s), within angle_safe (plus one step's motion) of x0
    early = res.t <= 0.1
    assert np.max(np.abs(res.x[early, :2] - x0[:2])) < ctrl.angle_safe + 1e-3
    s = simulate_sampled(p, controller="robust", command=Step([0.3, 1.0]), x0=x0, rate=500)
    assert s.ok
    assert np.all(np.abs(s.r[-1] - s.x[-1, :2]) < 1e-4)


@pytest.mark.parametrize("x0", [[0.0, 0.0, 0.0, 0.2], [0.2, 0.0, 0.0, 0.2], [0.1, 0.3, 0.1, -0.3]])
def test_identification_from_a_moving_start(x0):
    """Already moving at the start: the response is the change of the rates from their
    starting values, so the measurable test does not trip at once (it did, and the loop
    closed on an estimate 1e5 times too large); Theta2 is learnt and the step held."""
    p = preset("paper")
    res = simulate(p, controller="robust", command=Step([0.3, 1.0]), x0=np.array(x0))
    assert res.ok
    assert np.all(np.abs(res.r[-1] - res.x[-1, :2]) < 1e-4)
    assert rel_err2(res.theta_hat[-1], theta_true(p)) < 0.02


def _closed_state(c: RobustController, theta, anchor, energy) -> np.ndarray:
    """A closed-loop state with identity information in both rows (informative data)."""
    from drrs.layout import ROBUST_Z

    f = ROBUST_Z.slice
    z = c.init(np.zeros(4), Step([0.0, 0.0]))
    z[f("run")] = 1.0
    z[f("est.theta")] = theta
    z[f("est.anchor")] = anchor
    z[f("est.phibar")] = np.tile(np.eye(3).ravel(), 2)
    z[f("est.energy")] = energy
    return z


def test_a_quiet_row_holds_its_own_estimates_only():
    """In closed loop with the dead zone (noise_energy 1) and the yaw's energy 0.5 below
    it, the pitch's 2 above: the yaw's entries of Theta_hat and the anchor (Theta[1],
    Theta2[1, :] = Theta[4:6]) are held, the pitch's move, the data keep being filtered."""
    from drrs.layout import ROBUST_Z

    c = RobustController(noise_energy=1.0)
    th, an = ROBUST_Z.slice("est.theta"), ROBUST_Z.slice("est.anchor")
    theta = [0.1, 0.2, 1.0, 0.3, -0.2, 0.9]
    z = _closed_state(c, theta, [0.0, 0.0, 1.0, 0.0, 0.0, 1.0], [2.0, 0.5])
    # the data's solution differs from both the estimate and the anchor: both follow it
    z[ROBUST_Z.slice("est.xibar")] = np.array([0.05, 0.1, 1.1, 0.2, -0.1, 1.2])[[0, 2, 3, 1, 4, 5]]
    x = np.array([0.1, 0.2, 0.3, -0.4])
    dz = c.derivative(0.0, x, z, np.array([1.0, -1.0]), Step([0.0, 0.0]))
    for sl in (th, an):
        np.testing.assert_array_equal(dz[sl][[1, 4, 5]], 0.0)
        assert np.all(dz[sl][[0, 2, 3]] != 0.0)
    assert np.all(dz[ROBUST_Z.slice("est.phif")] != 0.0)
    assert np.any(dz[ROBUST_Z.slice("est.phibar")] != 0.0)
    # both rows quiet: every entry held
    z = _closed_state(c, theta, [0.0, 0.0, 1.0, 0.0, 0.0, 1.0], [0.5, 0.5])
    dz = c.derivative(0.0, x, z, np.array([1.0, -1.0]), Step([0.0, 0.0]))
    np.testing.assert_array_equal(dz[th.start : an.stop], 0.0)


def test_the_closed_loop_head_worked_by_hand():
    """Once closed: the clock runs (d run/dt = 1), the servo integrates ``r - phi``
    (here [0.3 - 0.1, -0.2 - 0.2] = [0.2, -0.4]), the identification's fields rest."""
    c = RobustController()
    z = _closed_state(c, [0.0, 0.0, 1.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0, 0.0, 1.0], [1, 1])
    from drrs.layout import ROBUST_Z

    f = ROBUST_Z.slice
    dz = c.derivative(0.0, np.array([0.1, 0.2, 0.3, -0.4]), z, np.zeros(2), Step([0.3, -0.2]))
    np.testing.assert_allclose(dz[f("q")], [0.2, -0.4], rtol=1e-15)
    assert dz[f("run")][0] == 1.0
    for name in ("meas", "loga", "pose", "age", "base"):
        np.testing.assert_array_equal(dz[f(name)], 0.0)


def test_the_loop_closes_once_the_estimate_has_settled():
    """Data whose solution is ``Theta = [0, 0, 1, 0, 0, 1]`` (identity information,
    xibar = the rows, the anchor there too) and the response measured for longer than
    t_hold = 0.02: the loop closes where ``|Theta2_hat - Theta2| <= settle_tol |Theta2|``
    (0.01 sqrt(2) = 0.0141): an error of 0.01 closes it, 0.02 does not; before
    t_hold it does not close. Open, the servo rests and the measured clock runs."""
    from drrs.layout import ROBUST_Z

    f = ROBUST_Z.slice
    c = RobustController()
    target = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 1.0])
    for err, meas, closes in ((0.01, 0.03, True), (0.02, 0.03, False), (0.0, 0.01, False)):
        z = _closed_state(c, target + np.array([0, 0, err, 0, 0, 0]), target, [1.0, 1.0])
        z[f("run")] = 0.0
        z[f("meas")] = meas
        z[f("est.xibar")] = target[[0, 2, 3, 1, 4, 5]]
        dz = c.derivative(0.0, np.zeros(4), z, np.zeros(2), Step([0.3, -0.2]))
        assert dz[f("run")][0] == (1.0 if closes else 0.0), (err, meas)
        assert dz[f("meas")][0] == 1.0  # measured once: the clock keeps running
        np.testing.assert_array_equal(dz[f("q")], 0.0)  # no windup before the switch


def test_the_amplitude_grows_and_decays_worked_by_hand():
    """From rest at 0 (rho = 5, angle_safe 0.1): not measured, the log amplitude grows
    at rho up to log a_max; an angle past its bound (0.15 > 0.1) makes it decay at
    -rho; at log a_max it stays."""
    c = RobustController(rho=5.0)
    assert _identification_head(c, np.zeros(4)) == (0.0, 5.0)
    assert _identification_head(c, np.array([0.15, 0.0, 0.0, 0.0])) == (0.0, -5.0)
    assert _identification_head(c, np.zeros(4), loga=math.log(c.a_max)) == (0.0, 0.0)
    assert _head(c, np.zeros(4))["age"][0] == 1.0  # the identification's clock runs
