"""Independent physics of the gimbal plant: Lagrange, conservation laws, MuJoCo.

Every known answer here comes from mathematics (a symbolic derivation from the
kinetic energy and the rotor geometry, the conservation laws of a free rigid
body on ideal joints) or from an independent engine (MuJoCo), never from drrs.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import drrs
from drrs import model

TABLE1 = drrs.preset("paper")
#: A thicker arm than Table 1's: J1 comparable to J2 = J3, far from a thin rod.
THICK = dataclasses.replace(TABLE1, J1=0.01)
#: Keys of the symbols in ``derivation()["sym"]``.
SYMBOL_KEYS = ("pv", "ph", "dv", "dh", "av", "ah", "J1", "J2", "J3", "Mv", "Mh")
SYMBOL_KEYS += ("kf", "ktau", "ell", "beta_a", "beta_b", "Oa", "Ob")
PARAM_NAMES = ("J1", "J2", "J3", "kf", "ktau", "ell", "beta_a", "beta_b")


# --------------------------------------------------------------------------- #
# random plants, states and inputs (seeded)
# --------------------------------------------------------------------------- #


def random_plant(rng: np.random.Generator) -> drrs.PlantParams:
    """A valid plant with inertias, coefficients and tilts spread over decades."""
    while True:
        j = np.exp(rng.uniform(math.log(1e-3), math.log(5e-2), 3))
        if any(j[i] > j[(i + 1) % 3] + j[(i + 2) % 3] for i in range(3)):
            continue
        ba, bb = rng.uniform(-math.pi, math.pi, 2)
        if abs(math.sin(ba - bb)) < 0.05:
            continue
        kf = math.exp(rng.uniform(math.log(1e-4), math.log(1e-2)))
        return drrs.PlantParams(
            J1=j[0],
            J2=j[1],
            J3=j[2],
            kf=kf,
            ktau=kf * rng.uniform(0.01, 0.5),
            ell=rng.uniform(0.1, 1.5),
            beta_a=ba,
            beta_b=bb,
        )


def random_state_input(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    x = np.array(
        [
            rng.uniform(-1.4, 1.4),
            rng.uniform(-math.pi, math.pi),
            rng.uniform(-5.0, 5.0),
            rng.uniform(-5.0, 5.0),
        ]
    )
    return x, rng.uniform(-300.0, 300.0, 2)


def plant_values(params: drrs.PlantParams) -> tuple[float, ...]:
    return tuple(getattr(params, name) for name in PARAM_NAMES)


# --------------------------------------------------------------------------- #
# 1. symbolic derivation
# --------------------------------------------------------------------------- #


def simplified(matrix: sp.Matrix) -> sp.Matrix:
    """Cancel common factors in every entry, then tidy the trigonometric functions."""
    return matrix.applyfunc(lambda e: sp.trigsimp(sp.cancel(sp.together(e))))


def is_zero(expr) -> bool:
    """Whether a symbolic expression (or every entry of a matrix) is identically zero."""
    entries = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
    for e in entries:
        if sp.cancel(sp.together(sp.expand_trig(e))) == 0:
            continue
        if sp.simplify(e) != 0:
            return False
    return True


@functools.cache
def derivation() -> dict[str, object]:
    """Derive the gimbal's equations from its geometry, once per session.

    Kinematics: the paper's frame sequence F_A -(phi_h about 3)-> F_B
    -(phi_v about 2)-> F_C, as rotation matrices; the body angular velocity
    comes from ``R^T dR/dt`` and the kinetic energy from it. The generalized
    forces are the virtual power of the rotors' moment, ``Q_j = M . dw/d(dq_j)``.
    """
    t = sp.Symbol("t")
    pv, ph, dv, dh, av, ah = sp.symbols("phi_v phi_h dphi_v dphi_h ddphi_v ddphi_h", real=True)
    j1, j2, j3, kf, kt, ell, ba, bb = sp.symbols("J1 J2 J3 kf ktau ell beta_a beta_b", real=True)
    oa, ob, mv, mh = sp.symbols("Omega_a Omega_b M_v M_h", real=True)
    fv, fh = sp.Function("phi_v")(t), sp.Function("phi_h")(t)

    rz = sp.Matrix([[sp.cos(fh), -sp.sin(fh), 0], [sp.sin(fh), sp.cos(fh), 0], [0, 0, 1]])
    ry = sp.Matrix([[sp.cos(fv), 0, sp.sin(fv)], [0, 1, 0], [-sp.sin(fv), 0, sp.cos(fv)]])
    rot = rz * ry  # columns: i_C, j_C, k_C in F_A
    w_skew = rot.T * rot.diff(t)
    w_c = sp.Matrix([w_skew[2, 1], w_skew[0, 2], w_skew[1, 0]]).applyfunc(sp.trigsimp)  # in F_C
    jm = sp.diag(j1, j2, j3)

    def to_symbols(expr):
        expr = expr.subs({fv.diff(t, 2): av, fh.diff(t, 2): ah})
        expr = expr.subs({fv.diff(t): dv, fh.diff(t): dh})
        return expr.subs({fv: pv, fh: ph})

    # the rotors, in F_C
    e1, e2, e3 = sp.eye(3).col(0), sp.eye(3).col(1), sp.eye(3).col(2)

    def axis(beta):
        return sp.cos(beta) * e3 - sp.sin(beta) * e2

    m_rotor = (
        (-ell * e1).cross(kf * oa * axis(ba))
        + (ell * e1).cross(kf * ob * axis(bb))
        + kt * oa * axis(ba)
        - kt * ob * axis(bb)
    )
    m_rotor = m_rotor.applyfunc(sp.expand)
    m_generic = mv * e2 + mh * e3  # any moment with no i_C part

    # Lagrange
    kinetic = sp.expand((w_c.T * jm * w_c)[0] / 2)
    qs, dqs = (fv, fh), (fv.diff(t), fh.diff(t))
    partial_w = [w_c.diff(dq) for dq in dqs]  # joint axes in F_C: j_C and k_A
    residual = []
    for q, dq, axis_c in zip(qs, dqs, partial_w, strict=True):
        el = kinetic.diff(dq).diff(t) - kinetic.diff(q)
        residual.append(to_symbols(el - (m_generic.T * axis_c)[0]))
    a_mat, b_vec = sp.linear_eq_to_matrix(residual, [av, ah])
    lagrange = simplified(a_mat.LUsolve(b_vec))

    # Newton-Euler about the pivot: J dw/dt + w x J w = M + tau_joint
    euler = (jm * w_c.diff(t) + w_c.cross(jm * w_c)).applyfunc(to_symbols) - m_generic
    k_a = to_symbols(partial_w[1])
    # ideal joint: its torque is normal to both joint axes, so project on them
    ideal = sp.linear_eq_to_matrix([euler[1], (euler.T * k_a)[0]], [av, ah])
    newton_ideal = simplified(ideal[0].LUsolve(ideal[1]))
    # the paper: joint torque along i_C, keep the j_C and k_C rows
    printed = sp.linear_eq_to_matrix([euler[1], euler[2]], [av, ah])
    newton_paper = simplified(printed[0].LUsolve(printed[1]))

    rotor_subs = {mv: m_rotor[1], mh: m_rotor[2]}
    args = (pv, ph, dv, dh, oa, ob, j1, j2, j3, kf, kt, ell, ba, bb)
    return {
        "sym": dict(
            zip(
                SYMBOL_KEYS,
                (pv, ph, dv, dh, av, ah, j1, j2, j3, mv, mh, kf, kt, ell, ba, bb, oa, ob),
                strict=True,
            )
        ),
        "w_c": w_c.applyfunc(to_symbols),
        "k_a": k_a,
        "kinetic": to_symbols(kinetic),
        "m_rotor": m_rotor,
        "lagrange": lagrange,
        "newton_ideal": newton_ideal,
        "newton_paper": newton_paper,
        "f_lagrange": sp.lambdify(args, list(lagrange.subs(rotor_subs)), "math"),
        "f_paper": sp.lambdify(args, list(newton_paper.subs(rotor_subs)), "math"),
        "f_kinetic": sp.lambdify(args, to_symbols(kinetic), "math"),
        "f_yaw_momentum": sp.lambdify(args, to_symbols(kinetic.diff(dqs[1])), "math"),
        "f_moment": sp.lambdify(args, list(m_rotor), "math"),
    }


def test_zero_check_can_fail():
    pv = sp.Symbol("phi_v", real=True)
    assert is_zero(sp.sin(pv) ** 2 + sp.cos(pv) ** 2 - 1)
    assert not is_zero(sp.sin(pv) ** 2 - sp.cos(pv) ** 2)
    assert not is_zero(sp.Matrix([0, sp.sin(2 * pv) - sp.sin(pv) * sp.cos(pv)]))


def test_kinematics_is_the_papers_frame_sequence():
    """omega_C = -s dphi_h i_C + dphi_v j_C + c dphi_h k_C and k_A = -s i_C + c k_C."""
    d = derivation()
    s = d["sym"]
    c, si = sp.cos(s["pv"]), sp.sin(s["pv"])
    expected_w = sp.Matrix([-si * s["dh"], s["dv"], c * s["dh"]])
    assert is_zero(d["w_c"] - expected_w)
    assert is_zero(d["k_a"] - sp.Matrix([-si, 0, c]))
    expected_t = (s["J2"] * s["dv"] ** 2 + (s["J1"] * si**2 + s["J3"] * c**2) * s["dh"] ** 2) / 2
    assert is_zero(d["kinetic"] - expected_t)


def test_rotor_moment_is_the_allocation_matrix():
    """M from the rotor vectors has no i_C part and its (j_C, k_C) parts are C Omega."""
    d = derivation()
    s = d["sym"]
    assert is_zero(d["m_rotor"][0])
    # determinant of the map Omega -> (M_v, M_h), closed form (paper Remark 3)
    jac = d["m_rotor"][1:, :].jacobian([s["Oa"], s["Ob"]])
    det = (s["ell"] ** 2 * s["kf"] ** 2 + s["ktau"] ** 2) * sp.sin(s["beta_a"] - s["beta_b"])
    assert is_zero(sp.expand_trig(jac.det() - det))
    rng = np.random.default_rng(11)
    for _ in range(50):
        params = random_plant(rng)
        x, om = random_state_input(rng)
        moment = np.array(d["f_moment"](*x, *om, *plant_values(params)))
        expected = model.allocation_matrix(params) @ om
        np.testing.assert_allclose(
            moment[1:], expected, rtol=1e-13, atol=1e-13 * np.abs(moment).max()
        )


def test_lagrange_equations_closed_form():
    """The Euler-Lagrange equations are the gimbal's two rows (momentum form of yaw)."""
    d = derivation()
    s = d["sym"]
    si, c = sp.sin(s["pv"]), sp.cos(s["pv"])
    av, ah = d["lagrange"]
    row_v = s["J2"] * av + (s["J3"] - s["J1"]) * si * c * s["dh"] ** 2 - s["Mv"]
    inertia_h = s["J1"] * si**2 + s["J3"] * c**2
    # d/dt[(J1 s^2 + J3 c^2) dphi_h] - c M_h
    row_h = inertia_h * ah + inertia_h.diff(s["pv"]) * s["dv"] * s["dh"] - c * s["Mh"]
    assert is_zero(row_v)
    assert is_zero(row_h)


def test_newton_euler_with_an_ideal_joint_is_lagrange():
    """Projecting Euler's equation on the joint axes j_C and k_A gives Lagrange's."""
    d = derivation()
    assert is_zero(d["newton_ideal"] - d["lagrange"])


def test_gimbal_dynamics_match_the_lagrangian():
    """drrs' gimbal at 400 random states, inputs and random valid plants."""
    d = derivation()
    rng = np.random.default_rng(2025)
    worst = 0.0
    for _ in range(400):
        params = random_plant(rng)
        x, om = random_state_input(rng)
        expected = np.array(d["f_lagrange"](*x, *om, *plant_values(params)))
        got = model.dynamics(x, om, params, plant="gimbal")
        assert got[:2] == pytest.approx(x[2:], abs=0.0)
        scale = np.abs(expected).max()
        worst = max(worst, np.abs(got[2:] - expected).max() / scale)
        # the accelerations through Theta as well
        acc = model.accelerations(x, om, model.theta_true(params, "gimbal"), "gimbal")
        assert np.abs(acc - expected).max() <= 1e-12 * scale
    assert worst <= 1e-12


def test_energy_and_momentum_functions_match_the_lagrangian():
    d = derivation()
    rng = np.random.default_rng(7)
    for _ in range(100):
        params = random_plant(rng)
        x, om = random_state_input(rng)
        values = (*x, *om, *plant_values(params))
        assert model.kinetic_energy(x, params) == pytest.approx(d["f_kinetic"](*values), rel=1e-13)
        assert model.yaw_momentum(x, params) == pytest.approx(
            d["f_yaw_momentum"](*values), rel=1e-12, abs=1e-15
        )


def test_paper_dynamics_match_its_printed_euler_rows():
    """plant="paper": Euler's j_C and k_C rows (joint torque taken along i_C)."""
    d = derivation()
    rng = np.random.default_rng(3)
    for _ in range(200):
        params = random_plant(rng)
        x, om = random_state_input(rng)
        expected = np.array(d["f_paper"](*x, *om, *plant_values(params)))
        got = model.dynamics(x, om, params, plant="paper")[2:]
        assert np.abs(got - expected).max() <= 1e-12 * np.abs(expected).max()


def test_lagrange_and_paper_agree_at_zero_pitch_and_for_a_thin_rod_only():
    d = derivation()
    s = d["sym"]
    diff = d["lagrange"] - d["newton_paper"]
    # the pitch rows are the same everywhere
    assert is_zero(diff[0])
    # yaw: equal at phi_v = 0 for any plant, and for J1 = 0, J2 = J3 at any state
    assert is_zero(diff[1].subs(s["pv"], 0))
    assert is_zero(diff[1].subs({s["J1"]: 0, s["J2"]: s["J3"]}))
    # elsewhere they differ, by
    #   J3 c^2 (ddphi_h^gimbal - ddphi_h^paper)
    #       = -s [J1 s ddphi_h^gimbal + (J1 + J2 - J3) c dphi_v dphi_h]
    si, c = sp.sin(s["pv"]), sp.cos(s["pv"])
    ah = d["lagrange"][1]
    closed = -si * (s["J1"] * si * ah + (s["J1"] + s["J2"] - s["J3"]) * c * s["dv"] * s["dh"])
    assert is_zero(s["J3"] * c**2 * diff[1] - closed)
    rng = np.random.default_rng(5)
    for _ in range(50):
        params = random_plant(rng)
        x, om = random_state_input(rng)
        x[0] = rng.uniform(0.3, 1.2) * rng.choice([-1.0, 1.0])
        g = model.dynamics(x, om, params, plant="gimbal")[3]
        p = model.dynamics(x, om, params, plant="paper")[3]
        assert abs(g - p) > 1e-6 * max(abs(g), abs(p))


def test_gimbal_parameter_vector_from_the_lagrangian():
    """theta_true(gimbal) = [theta_v, rho, Theta2] read off the derived equations."""
    d = derivation()
    s = d["sym"]
    si, c = sp.sin(s["pv"]), sp.cos(s["pv"])
    av = d["lagrange"][0]
    theta_v = sp.simplify(av.subs(s["Mv"], 0) / (si * c * s["dh"] ** 2))
    jac = d["m_rotor"][1:, :].jacobian([s["Oa"], s["Ob"]])
    theta2 = sp.diag(1 / s["J2"], 1 / s["J3"]) * jac
    f = sp.lambdify([s[k] for k in PARAM_NAMES], [theta_v, *list(theta2)], "math")
    rng = np.random.default_rng(13)
    for _ in range(50):
        params = random_plant(rng)
        values = f(*plant_values(params))
        expected = np.array([values[0], params.J1 / params.J3, *values[1:]])
        np.testing.assert_allclose(
            model.theta_true(params, "gimbal"), expected, rtol=1e-13, atol=1e-16
        )


def test_iol_law_linearizes_the_gimbal():
    """The IOL law on the gimbal gives ddxi = v exactly.

    Theta2 Omega = [v_v - theta_v s c dphi_h^2,
                    ((c^2 + rho s^2) v_h + 2 (rho - 1) s c dphi_v dphi_h) / c]
    """
    d = derivation()
    s = d["sym"]
    si, c = sp.sin(s["pv"]), sp.cos(s["pv"])
    vv, vh = sp.symbols("v_v v_h", real=True)
    theta_v = (s["J1"] - s["J3"]) / s["J2"]
    rho = s["J1"] / s["J3"]
    u0 = vv - theta_v * si * c * s["dh"] ** 2
    u1 = ((c**2 + rho * si**2) * vh + 2 * (rho - 1) * si * c * s["dv"] * s["dh"]) / c
    # Theta2 Omega = diag(1/J2, 1/J3) [M_v, M_h]
    closed = d["lagrange"].subs({s["Mv"]: s["J2"] * u0, s["Mh"]: s["J3"] * u1})
    assert is_zero(closed - sp.Matrix([vv, vh]))


def test_yaw_regression_without_accelerations():
    """d/dt(c^2 dphi_h) = -rho d/dt(s^2 dphi_h) + c Theta2[1] Omega along the gimbal's motion."""
    d = derivation()
    s = d["sym"]
    si, c = sp.sin(s["pv"]), sp.cos(s["pv"])
    ah = d["lagrange"][1]
    rho = s["J1"] / s["J3"]

    def ddt(f):  # total time derivative of f(phi_v) dphi_h
        return f.diff(s["pv"]) * s["dv"] * s["dh"] + f * ah

    identity = ddt(c**2) + rho * ddt(si**2) - c * s["Mh"] / s["J3"]
    assert is_zero(identity)


# --------------------------------------------------------------------------- #
# 2. conservation with no input
# --------------------------------------------------------------------------- #

X0_FREE = np.array([0.6, 0.0, 0.5, 2.0])
T_FREE = 3.0


def free_drift(params: drrs.PlantParams, plant: str) -> tuple[float, float]:
    """Max relative drift of T and of the yaw momentum L over a free 3 s motion.

    DOP853 at rtol = atol = 1e-12, both quantities sampled on a 601-point grid
    of the dense output as well as at the steps.
    """
    zero = np.zeros(2)
    sol = solve_ivp(
        lambda _t, x: model.dynamics(x, zero, params, plant),
        (0.0, T_FREE),
        X0_FREE,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        dense_output=True,
    )
    assert sol.status == 0
    states = np.hstack([sol.y, sol.sol(np.linspace(0.0, T_FREE, 601))]).T
    energy = np.array([model.kinetic_energy(x, params) for x in states])
    momentum = np.array([model.yaw_momentum(x, params) for x in states])
    e0 = model.kinetic_energy(X0_FREE, params)
    l0 = model.yaw_momentum(X0_FREE, params)
    return float(np.abs(energy / e0 - 1).max()), float(np.abs(momentum / l0 - 1).max())


@pytest.mark.parametrize("params", [TABLE1, THICK], ids=["table1", "J1=0.01"])
def test_gimbal_conserves_energy_and_yaw_momentum(params):
    """Measured: T drifts 2.2e-12 (Table 1) and 2.9e-12 (J1 = 0.01), L 4.2e-12 and 4.1e-12."""
    energy, momentum = free_drift(params, "gimbal")
    assert energy < 1e-9
    assert momentum < 1e-9


@pytest.mark.parametrize(
    ("params", "energy_margin", "momentum_margin"),
    [(TABLE1, 0.01, 0.005), (THICK, 0.10, 0.05)],
    ids=["table1", "J1=0.01"],
)
def test_paper_model_does_not_conserve_energy(params, energy_margin, momentum_margin):
    """The paper's printed model fails the same test: it is not a mechanism.

    Measured from x0 = [0.6, 0, 0.5, 2] over 3 s with no input (DOP853,
    rtol = atol = 1e-12), max relative drift:

    * Table 1 (J1 = 6.25e-4, J2 = J3 = 0.02): T 1.32 %, L 0.85 %;
    * J1 = 0.01, J2 = J3 = 0.02: T 17.7 %, L 10.8 %.

    The asserted margins are 1 % / 0.5 % and 10 % / 5 %.
    """
    energy, momentum = free_drift(params, "paper")
    assert energy > energy_margin
    assert momentum > momentum_margin


# --------------------------------------------------------------------------- #
# 3. MuJoCo: the same gimbal built from the rig's description
# --------------------------------------------------------------------------- #


@pytest.fixture(scope="module")
def mj():
    """The MuJoCo gimbal helper; the MuJoCo tests skip where MuJoCo is not installed."""
    pytest.importorskip("mujoco")
    import mujoco_gimbal

    return mujoco_gimbal


def test_mujoco_model_is_the_described_rig(mj):
    """Inertia at the pivot on the principal axes, and the sign convention.

    phi_v = q_pitch and phi_h = q_yaw with no sign change: positive pitch lowers
    rotor b (+i_C) and raises rotor a; positive yaw turns i_C from i_A towards
    j_A. A thrust of rotor a with beta_a = 0 raises rotor a (M_v > 0).
    """
    g = mj.Gimbal(TABLE1)
    m, d = g.model, g.data
    body = m.body("arm")
    np.testing.assert_allclose(body.inertia, [TABLE1.J1, TABLE1.J2, TABLE1.J3], rtol=1e-15)
    np.testing.assert_allclose(body.ipos, 0.0, atol=0.0)
    np.testing.assert_allclose(body.iquat, [1.0, 0.0, 0.0, 0.0], atol=0.0)
    assert m.opt.gravity.tolist() == [0.0, 0.0, 0.0]
    assert np.all(m.dof_damping == 0.0)
    assert np.all(m.dof_armature == 0.0)
    assert np.all(m.dof_frictionloss == 0.0)

    g.accelerations(np.array([0.3, 0.0, 0.0, 0.0]), np.zeros(2))
    assert d.site("rotor_b").xpos[2] < 0.0 < d.site("rotor_a").xpos[2]
    np.testing.assert_allclose(
        d.site("rotor_b").xpos,
        TABLE1.ell * np.array([math.cos(0.3), 0.0, -math.sin(0.3)]),
        atol=1e-15,
    )
    g.accelerations(np.array([0.0, 0.3, 0.0, 0.0]), np.zeros(2))
    np.testing.assert_allclose(
        d.site("rotor_b").xpos,
        TABLE1.ell * np.array([math.cos(0.3), math.sin(0.3), 0.0]),
        atol=1e-15,
    )

    upright = mj.Gimbal(dataclasses.replace(TABLE1, beta_a=0.0, beta_b=math.pi / 2))
    acc = upright.accelerations(np.zeros(4), np.array([10.0, 0.0]))
    assert acc[0] == pytest.approx(TABLE1.ell * TABLE1.kf * 10.0 / TABLE1.J2, rel=1e-12)
    assert acc[0] > 0.0


def test_mujoco_generalized_forces_are_the_projected_rotor_moment(mj):
    """qfrc_actuator = point forces through mj_applyFT = [M_v, c M_h] with M = C Omega."""
    rng = np.random.default_rng(17)
    for _ in range(30):
        params = random_plant(rng)
        g = mj.Gimbal(params)
        for _ in range(5):
            x, om = random_state_input(rng)
            q_act = g.generalized_force(x, om)
            q_ft = g.point_force_generalized_force(x, om)
            moment = model.allocation_matrix(params) @ om
            expected = np.array([moment[0], math.cos(x[0]) * moment[1]])
            scale = np.abs(moment).max()
            assert np.abs(q_act - expected).max() <= 1e-13 * scale
            assert np.abs(q_ft - expected).max() <= 1e-13 * scale


def test_mujoco_accelerations_match_the_gimbal(mj):
    """qacc from mj_forward against drrs' gimbal at 400 random states, inputs, plants.

    Measured worst relative difference: 6.8e-15 (round-off); asserted 1e-11.
    """
    rng = np.random.default_rng(19)
    worst = 0.0
    for _ in range(40):
        params = random_plant(rng)
        g = mj.Gimbal(params)
        for _ in range(10):
            x, om = random_state_input(rng)
            ref = model.dynamics(x, om, params, plant="gimbal")[2:]
            got = g.accelerations(x, om)
            worst = max(worst, np.abs(got - ref).max() / np.abs(ref).max())
    assert worst <= 1e-11


X0_DRIVEN = np.array([0.3, 0.1, 0.2, 0.5])
T_DRIVEN = 3.0
MJ_STEP = 1e-4
SAMPLE = 0.05  # compare every 50 ms


def driven_input(t: float) -> np.ndarray:
    """A smooth open-loop input Omega(t) [rad^2/s^2]."""
    return np.array([12.0 * math.sin(2.0 * t) + 3.0, 10.0 * math.sin(3.0 * t + 0.4) - 2.0])


@functools.cache
def mujoco_run(mj, name: str) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's trajectory under driven_input (shared by two tests)."""
    params = {"table1": TABLE1, "thick": THICK}[name]
    g = mj.Gimbal(params, timestep=MJ_STEP)
    return g.simulate(X0_DRIVEN, driven_input, T_DRIVEN, round(SAMPLE / MJ_STEP))


def scipy_run(name: str, plant: str, times: np.ndarray) -> np.ndarray:
    params = {"table1": TABLE1, "thick": THICK}[name]
    sol = solve_ivp(
        lambda t, x: model.dynamics(x, driven_input(t), params, plant),
        (0.0, times[-1]),
        X0_DRIVEN,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=times,
    )
    assert sol.status == 0
    return sol.y.T


@pytest.mark.parametrize("name", ["table1", "thick"])
def test_mujoco_trajectory_matches_the_gimbal(mj, name):
    """3 s open loop under driven_input: MuJoCo RK4 (h = 1e-4) against SciPy DOP853.

    The input is set at every Runge-Kutta stage (a control callback), so both
    integrate the same smooth input. Measured max state difference over the
    61 samples: 1.6e-11 (Table 1) and 8.8e-12 (J1 = 0.01) [rad, rad/s], the
    reference's own tolerance; asserted 1e-10.
    """
    times, states = mujoco_run(mj, name)
    ref = scipy_run(name, "gimbal", times)
    err = np.abs(states - ref).max()
    assert err <= 1e-10


def test_mujoco_accelerations_differ_from_the_paper_model(mj):
    """The paper's yaw row is measurably not MuJoCo's rigid body.

    At 200 random states (|phi_v| in [0.3, 1.2], random plants and inputs)
    the relative difference of ddphi_h (to the larger of the two) has median
    0.59 and minimum 0.010 (asserted 0.1 and 1e-3); the pitch rows agree.
    """
    rng = np.random.default_rng(23)
    rel = []
    for _ in range(20):
        params = random_plant(rng)
        g = mj.Gimbal(params)
        for _ in range(10):
            x, om = random_state_input(rng)
            x[0] = rng.uniform(0.3, 1.2) * rng.choice([-1.0, 1.0])
            got = g.accelerations(x, om)
            paper = model.dynamics(x, om, params, plant="paper")[2:]
            assert got[0] == pytest.approx(paper[0], rel=1e-11, abs=1e-11 * abs(got).max())
            rel.append(abs(got[1] - paper[1]) / max(abs(got[1]), abs(paper[1])))
    assert np.median(rel) > 0.1
    assert np.min(rel) > 1e-3


@pytest.mark.parametrize(("name", "margin"), [("table1", (1e-3, 5e-3)), ("thick", (0.05, 0.2))])
def test_mujoco_trajectory_differs_from_the_paper_model(mj, name, margin):
    """The same 3 s open loop integrated with the paper's model drifts away from MuJoCo.

    Measured max |difference| of (phi_v, phi_h) over the 3 s: (0.0058, 0.021) rad
    on Table 1 and (0.19, 0.70) rad with J1 = 0.01, against 1e-11 for the
    gimbal; asserted above (1e-3, 5e-3) and (0.05, 0.2).
    """
    times, states = mujoco_run(mj, name)
    paper = scipy_run(name, "paper", times)
    diff = np.abs(states - paper).max(axis=0)
    assert diff[0] > margin[0]
    assert diff[1] > margin[1]
