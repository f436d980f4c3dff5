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
    states, commands and plants of the Monte-Carlo distribution (compiled law too)."""
    from drrs.control.iol import iol_input
    from drrs.fast import kernels
    from drrs.fast.engine import plant_code
    from drrs.model import accelerations, theta_true
    from drrs.montecarlo import sample_draws

    rng = np.random.default_rng(3)
    for d in sample_draws(40, 5):
        th = theta_true(d.params, plant)
        x = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-3, 3), *rng.normal(0, 2, 2)])
        v = rng.normal(0, 5, 2)
        om = iol_input(x, th, v, plant)
        np.testing.assert_allclose(accelerations(x, om, th, plant), v, rtol=1e-9, atol=1e-9)
        om_fast = np.empty(2)
        kernels.iol(x, th, v[0], v[1], om_fast, plant_code(plant), math.sin(x[0]), math.cos(x[0]))
        np.testing.assert_allclose(om_fast, om, rtol=1e-12)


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
