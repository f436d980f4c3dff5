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


@pytest.mark.parametrize("plant", ["gimbal", "paper"])
def test_iol_gives_ddxi_equal_v_on_both_plants(plant):
    """The oracle's law inverts the model it runs on: ddxi = v to 1e-9, at random
    states, commands and plants of the Monte-Carlo distribution."""
    from drrs.control.iol import iol_input
    from drrs.model import accelerations, theta_true
    from drrs.montecarlo import sample_draws

    rng = np.random.default_rng(3)
    for d in sample_draws(40, 5):
        th = theta_true(d.params, plant)
        x = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-3, 3), *rng.normal(0, 2, 2)])
        v = rng.normal(0, 5, 2)
        om = iol_input(x, th, v, plant)
        np.testing.assert_allclose(accelerations(x, om, th, plant), v, rtol=1e-9, atol=1e-9)


def test_iol_law_on_a_diagonal_theta2_worked_by_hand():
    """phi_v = pi/6 (s = 1/2, c = sqrt(3)/2, tan = 1/sqrt(3)), dphi = (2, 1),
    Theta = [1/2, 3, 2, 0, 0, 4], v = (1, 2): Theta2 = diag(2, 4), Omega = w / diag.

    pitch (both): w_v = 1 - (1/2)(1/2)(sqrt(3)/2) 1^2 = 1 - sqrt(3)/8
    gimbal: c^2 + 3 s^2 = 3/2, 2 (3 - 1) s c 2 1 = 2 sqrt(3):
            w_h = (3/2 2 + 2 sqrt(3)) / (sqrt(3)/2) = 2 sqrt(3) + 4
    paper:  w_h = (sqrt(3)/2) (2 - (1 + 3) (1/sqrt(3)) 2 1) = sqrt(3) - 4
    """
    from drrs.control.iol import iol_input

    r3 = math.sqrt(3.0)
    x = np.array([math.pi / 6, 0.7, 2.0, 1.0])
    th = np.array([0.5, 3.0, 2.0, 0.0, 0.0, 4.0])
    v = np.array([1.0, 2.0])
    np.testing.assert_allclose(
        iol_input(x, th, v, "gimbal"), [(1 - r3 / 8) / 2, (2 * r3 + 4) / 4], rtol=1e-14
    )
    np.testing.assert_allclose(
        iol_input(x, th, v, "paper"), [(1 - r3 / 8) / 2, (r3 - 4) / 4], rtol=1e-14
    )
    # at rest the law is Theta2^-1 v: [[1, 1], [0, 2]]^-1 = [[1, -1/2], [0, 1/2]], v = (3, 4)
    th = np.array([0.5, 3.0, 1.0, 1.0, 0.0, 2.0])
    for plant in ("gimbal", "paper"):
        np.testing.assert_allclose(iol_input(np.zeros(4), th, np.array([3.0, 4.0]), plant), [1, 2])


def _lqr_ct(a, b, q, r):
    import control as ct  # python-control: an independent Riccati solver

    k, _, _ = ct.lqr(a, b, q, r)
    return np.asarray(k)


def test_outer_loop_v_worked_by_hand_with_python_controls_gains():
    """v of the servo, of tracking (with and without the integral) and with a rotor
    lag, an observer's d_hat and the jerk feedforward, against gains from
    python-control's ``lqr`` and the command's own r, dr, ddr."""
    from drrs.control.base import OuterLoop
    from drrs.control.outer import A_C, B_C, augmented_pair, lag_augmented_pair

    a6, b6 = augmented_pair()
    k6 = _lqr_ct(a6, b6, 10.0 * np.eye(6), np.eye(2))
    k4 = _lqr_ct(A_C, B_C, 10.0 * np.eye(4), np.eye(2))
    x = np.array([0.1, -0.2, 0.3, 0.4])
    q = np.array([0.05, -0.02])
    # constant command: v = -K6 [x; q]; per axis the gain is [k_p, k_d, k_q] on (phi, dphi, q)
    v = OuterLoop().v(0.0, x, q, drrs.Step([0.3, 0.5]))
    expected = [
        -(k6[0, 0] * 0.1 + k6[0, 2] * 0.3 + k6[0, 4] * 0.05),
        -(k6[1, 1] * -0.2 + k6[1, 3] * 0.4 + k6[1, 5] * -0.02),
    ]
    np.testing.assert_allclose(v, expected, rtol=1e-9)
    # with the printed K6 (servo_gain's docstring): -(6.333 0.1 + 4.761 0.3 - 3.162 0.05) = -1.9035
    np.testing.assert_allclose(
        v, [-1.9035, -(6.333 * -0.2 + 4.761 * 0.4 + 3.162 * 0.02)], atol=1e-3
    )
    # tracking a harmonic: v = -K4 (x - [r, dr]) + ddr (q unused)
    cmd = drrs.Harmonic()
    t = 1.3
    xd = np.concatenate([cmd.r(t), cmd.dr(t)])
    v = OuterLoop().v(t, x, q, cmd)
    np.testing.assert_allclose(v, -k4 @ (x - xd) + cmd.ddr(t), rtol=1e-9)
    v = OuterLoop(integral_tracking=True).v(t, x, q, cmd)
    np.testing.assert_allclose(v, -k6 @ np.concatenate([x - xd, q]) + cmd.ddr(t), rtol=1e-9)
    # a rotor lag: K8 on [e; a_e; q], a_e = a + d_hat - ddr, then - d_hat - lag dd_hat
    lag = 0.16
    a8, b8 = lag_augmented_pair(lag)
    k8 = _lqr_ct(a8, b8, 10.0 * np.diag([1, 1, 1, 1, 0, 0, 1, 1]), np.eye(2))
    outer = OuterLoop(lag=lag, integral_tracking=True)
    acc = np.array([0.7, -0.4])
    d_hat, dd_hat = np.array([0.2, -0.1]), np.array([0.05, 0.3])
    v = outer.v(0.0, x, q, drrs.Step([0.3, 0.5]), acc, d_hat, dd_hat)
    expected = -k8 @ np.concatenate([x, acc + d_hat, q]) - d_hat - lag * dd_hat
    np.testing.assert_allclose(v, expected, rtol=1e-8)
    # tracking with a lag: + ddr + lag dddr, r = A sin(w t + p): dddr = -A w^3 cos(w t + p)
    w = cmd.frequency
    dddr = -np.array(cmd.amplitude) * w**3 * np.cos(w * t + np.array(cmd.phase))
    v = outer.v(t, x, q, cmd, acc)
    e = np.concatenate([x - xd, acc - cmd.ddr(t), q])
    np.testing.assert_allclose(v, -k8 @ e + cmd.ddr(t) + lag * dddr, rtol=1e-8)


def test_oracle_on_the_gimbal_is_exactly_linear():
    """ddxi = v on the gimbal makes the servo loop the linear (A6 - B6 K6) system."""
    import scipy.linalg

    from drrs.control.outer import augmented_pair, servo_gain

    p = drrs.preset("quanser_aero2")
    x0 = np.array([0.2, -0.4, 0.3, -0.2])
    r = np.array([0.5, 1.0])
    res = drrs.simulate(p, controller="oracle", command=drrs.Step(r), duration=4.0, x0=x0)
    assert res.plant == "gimbal"
    a6, b6 = augmented_pair()
    acl = a6 - b6 @ servo_gain()
    # equilibrium [r, 0, q*] with K6 [r, 0, q*] = 0; error dynamics e' = acl e
    k6 = servo_gain()
    q_star = np.linalg.solve(k6[:, 4:], -k6[:, :2] @ r)
    z_star = np.concatenate([r, [0.0, 0.0], q_star])
    e0 = np.concatenate([x0, [0.0, 0.0]]) - z_star
    for k in (100, 250, 400):
        z_pred = z_star + scipy.linalg.expm(acl * res.t[k]) @ e0
        np.testing.assert_allclose(res.x[k], z_pred[:4], atol=1e-7)


# --- the controller contract's optional hooks and immutability ----------------------


@pytest.mark.parametrize("name", ["paper", "oracle", "robust", "pid", "lqr"])
def test_builtins_are_immutable_and_declare_their_servo_integrator(name):
    import dataclasses

    ctrl = drrs.make_controller(name, drrs.preset("paper"))
    assert dataclasses.is_dataclass(ctrl)
    field = dataclasses.fields(ctrl)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(ctrl, field, None)
    # every built-in keeps its servo integral q = int (r - y) in z[0:2]
    assert ctrl.servo_slice == slice(0, 2)
    cmd = drrs.Step([0.3, -0.2])
    x = np.array([0.0, 0.0, 0.0, 0.0])
    z = ctrl.init(x, cmd)
    if name == "robust":
        z[2] = 1.0  # the loop is closed: the servo integrates
    np.testing.assert_allclose(ctrl.derivative(0.0, x, z, np.zeros(2), cmd)[:2], [0.3, -0.2])


def test_hook_defaults_of_the_base():
    from drrs.control.base import Controller, OuterLoop

    class Bare(Controller):
        def init(self, x0, command):
            return np.zeros(0)

        def control(self, t, x, z, command):
            return np.zeros(2)

        def derivative(self, t, x, z, omega_in, command):
            return np.zeros(0)

        def linear_rates(self):
            return np.zeros(0)

        def theta_hat(self, z):
            return np.zeros(6)

    bare = Bare()
    assert bare.servo_slice is None
    assert bare.for_sampled_loop(rate_noise=0.1, actuator_lag=0.2, latency=0.01) is bare
    assert bare.kernel() is None

    class WithOuterLoop(Bare):
        def __init__(self):
            self.outer = OuterLoop()

    assert WithOuterLoop().servo_slice == slice(0, 2)  # the outer loop's q, by convention
    declared = WithOuterLoop()
    declared.servo_slice = None  # an instance attribute overrides the default
    assert declared.servo_slice is None
    for name in ("paper", "pid", "lqr"):
        ctrl = drrs.make_controller(name, drrs.preset("paper"))
        assert ctrl.for_sampled_loop(rate_noise=0.1, actuator_lag=0.2, latency=0.01) is ctrl


def test_oracle_on_a_rig_has_the_lag_in_its_law_and_an_observer():
    from drrs.control.designs import RIG_OBSERVER_BANDWIDTH, RIG_Q_WEIGHT, OracleController
    from drrs.control.outer import rig_gain

    ctrl = drrs.make_controller("oracle", drrs.preset("paper"))
    assert ctrl.for_sampled_loop(rate_noise=0.0, actuator_lag=0.0, latency=0.01) is ctrl
    rig = ctrl.for_sampled_loop(rate_noise=0.1, actuator_lag=0.2, latency=0.01)
    assert (rig.lag, rig.integral_tracking) == (0.2, True)
    assert rig.disturbance_bandwidth == RIG_OBSERVER_BANDWIDTH
    # the rig's outer loop is stiffer than the paper's q = 10, and its gain is that LQR's
    assert (ctrl.q_weight, rig.q_weight) == (10.0, RIG_Q_WEIGHT)
    np.testing.assert_array_equal(rig.outer.k8, rig_gain(RIG_Q_WEIGHT, 1.0, 0.2))
    stiffer = OracleController(drrs.preset("paper"), q_weight=4 * RIG_Q_WEIGHT)
    assert stiffer.for_sampled_loop(rate_noise=0.1, actuator_lag=0.2).q_weight == 4 * RIG_Q_WEIGHT
    assert rig.uses_rotor_state
    assert not ctrl.uses_rotor_state
    assert rig.outer.k8 is not None
    assert rig.outer.k8.shape == (2, 8)
    # the compiled sampled step runs the rig law (its lag, gain, integral and
    # observer as described); the continuous compiled loop, without a model of
    # the rotors, does not
    spec = rig.kernel()
    assert spec is not None
    assert spec.rig is not None
    assert (spec.rig.lag, spec.rig.integral_tracking, spec.rig.observer) == (
        0.2,
        True,
        RIG_OBSERVER_BANDWIDTH,
    )
    np.testing.assert_array_equal(spec.rig.k8, rig.outer.k8)
    assert ctrl.kernel().rig is None
    from drrs.fast.engine import fast_supported

    assert fast_supported(ctrl, drrs.Step())
    assert not fast_supported(rig, drrs.Step())
    z0 = rig.init(np.array([0.1, 0.2, 0.3, -0.4]), drrs.Step([0.0, 0.0]))
    np.testing.assert_array_equal(z0, [0.0, 0.0, 0.3, -0.4, 0, 0, 0, 0])  # d_hat(0) = 0
    np.testing.assert_array_equal(rig.linear_rates(), [0, 0, -30.0, -30.0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="acceleration"):
        rig.outer.v(0.0, np.zeros(4), np.zeros(2), drrs.Step([0.0, 0.0]))


def test_rig_gain_is_the_lqr_of_the_lag_augmented_chain():
    import control as ct

    from drrs.control.outer import lag_augmented_pair, rig_gain, servo_gain

    tau = 0.16
    a8, b8 = lag_augmented_pair(tau)
    # hand-built per axis: y' = dy, dy' = a, tau a' = v - a, q' = -y
    assert a8[0, 2] == a8[2, 4] == 1.0
    assert a8[4, 4] == -1 / tau
    assert a8[6, 0] == -1.0
    assert b8[4, 0] == 1 / tau
    assert b8[5, 1] == 1 / tau
    q = 10.0 * np.diag([1, 1, 1, 1, 0, 0, 1, 1])
    k_ct, _, _ = ct.lqr(a8, b8, q, np.eye(2))  # python-control, an independent solver
    np.testing.assert_allclose(rig_gain(10.0, 1.0, tau), k_ct, rtol=1e-8, atol=1e-10)
    assert np.all(np.linalg.eigvals(a8 - b8 @ rig_gain(10.0, 1.0, tau)).real < 0)
    # a fast rotor recovers the servo's K6 on [x; q], with nothing on a
    k = rig_gain(10.0, 1.0, 1e-5)
    k6 = servo_gain(10.0, 1.0)
    np.testing.assert_allclose(k[:, :4], k6[:, :4], atol=1e-3)
    np.testing.assert_allclose(k[:, 6:], k6[:, 4:], atol=1e-3)
    assert rig_gain(10.0, 1.0, 0.0) is k6


def test_disturbance_observer_follows_a_ramp_disturbance_with_its_triple_pole():
    from drrs.control.disturbance import DisturbanceObserver
    from drrs.errors import ConfigError

    # ddxi = a + d with a = 0 and a ramp d = d0 + d1 t: dxi = d0 t + d1 t^2 / 2.
    # The estimation errors obey a linear system with the triple pole -lam;
    # the observer's model (d'' = 0) holds, so the errors vanish like
    # t^2 exp(-lam t): d_hat -> d and dd_hat -> d1 exactly.
    lam = 4.0
    d0, d1 = np.array([0.7, -1.3]), np.array([0.2, 0.5])
    obs = DisturbanceObserver(lam)
    s = obs.init(np.zeros(4))

    def x_at(t):
        return np.array([0.0, 0.0, *(d0 * t + d1 * t * t / 2)])

    def f(t, ss):
        return obs.derivative(x_at(t), ss, np.zeros(2))

    h, n = 1e-3, 8000  # RK4 to t = 8 s, lam t = 32
    for k in range(n):
        t = k * h
        k1 = f(t, s)
        k2 = f(t + h / 2, s + h / 2 * k1)
        k3 = f(t + h / 2, s + h / 2 * k2)
        k4 = f(t + h, s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    d_hat, dd_hat = obs.estimate(s)
    np.testing.assert_allclose(d_hat, d0 + d1 * n * h, rtol=1e-9)
    np.testing.assert_allclose(dd_hat, d1, rtol=1e-9)
    # the error system's matrix (per axis, on [e_w, e_d, e_dd]) has the triple pole -lam
    m = np.array([[-3 * lam, 1.0, 0.0], [-3 * lam**2, 0.0, 1.0], [-(lam**3), 0.0, 0.0]])
    np.testing.assert_allclose(np.poly(m), np.poly([-lam] * 3), rtol=1e-12)
    np.testing.assert_array_equal(obs.linear_rates(), [-12.0, -12.0, 0, 0, 0, 0])
    for bad in (0.0, -1.0, math.inf):
        with pytest.raises(ConfigError, match="bandwidth"):
            DisturbanceObserver(bad)


def test_disturbance_observer_derivative_worked_by_hand():
    from drrs.control.disturbance import DisturbanceObserver

    # lam = 2, rates (1, 2), s = [w, d_hat, dd_hat] = [0.5, 1 | 0.1, 0.2 | 0.3, 0.4], a = (1, -1):
    # e = (0.5, 1); dw = a + d_hat + 6 e = (4.1, 5.2); dd = dd_hat + 12 e = (6.3, 12.4);
    # ddd = 8 e = (4, 8)
    s = np.array([0.5, 1.0, 0.1, 0.2, 0.3, 0.4])
    ds = DisturbanceObserver(2.0).derivative(np.array([0.0, 0.0, 1.0, 2.0]), s, np.array([1, -1]))
    np.testing.assert_allclose(ds, [4.1, 5.2, 6.3, 12.4, 4.0, 8.0], rtol=1e-14)
