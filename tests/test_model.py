"""The model against an independent symbolic Newton-Euler derivation."""

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

import drrs
from drrs import model

angles = st.floats(-math.pi, math.pi)
positive = st.floats(1e-3, 10.0)


def _params(beta_a=0.3, beta_b=-1.1, kf=2e-3, ktau=5e-4, ell=0.7, j=(1e-3, 0.02, 0.021)):
    return drrs.PlantParams(
        J1=j[0], J2=j[1], J3=j[2], kf=kf, ktau=ktau, ell=ell, beta_a=beta_a, beta_b=beta_b
    )


@given(angles, angles, positive, positive, positive)
def test_det_c_closed_form(ba, bb, kf, ktau, ell):
    if abs(math.sin(ba - bb)) < 1e-2:
        return
    p = _params(beta_a=ba, beta_b=bb, kf=kf, ktau=ktau, ell=ell)
    c = model.allocation_matrix(p)
    expected = (ell**2 * kf**2 + ktau**2) * math.sin(ba - bb)
    assert np.linalg.det(c) == pytest.approx(expected, rel=1e-9, abs=1e-15)


def _symbolic_newton_euler():
    """Derive ddphi from J dw + w x J w = M, with M from rotor forces and torques."""
    pv, ph, dv, dh, av, ah = sp.symbols("pv ph dv dh av ah", real=True)
    j1, j2, j3, kf, kt, ell, ba, bb, oa, ob = sp.symbols(
        "J1 J2 J3 kf kt ell ba bb Oa Ob", real=True
    )
    t = sp.symbols("t")
    fv, fh = sp.Function("pv")(t), sp.Function("ph")(t)
    # F_A -> F_B: rotation phi_h about k; F_B -> F_C: phi_v about j. Columns of R
    # are the C axes in A coordinates.
    r3 = sp.Matrix([[sp.cos(fh), -sp.sin(fh), 0], [sp.sin(fh), sp.cos(fh), 0], [0, 0, 1]])
    r2 = sp.Matrix([[sp.cos(fv), 0, sp.sin(fv)], [0, 1, 0], [-sp.sin(fv), 0, sp.cos(fv)]])
    r = r3 * r2
    # body angular velocity from the skew matrix R^T dR/dt
    w_skew = sp.simplify(r.T * r.diff(t))
    w = sp.Matrix([w_skew[2, 1], w_skew[0, 2], w_skew[1, 0]])
    jm = sp.diag(j1, j2, j3)
    lhs = jm * w.diff(t) + w.cross(jm * w)
    subs = {
        fv.diff(t, 2): av,
        fh.diff(t, 2): ah,
    }
    lhs = lhs.subs(subs)
    lhs = lhs.subs({fv.diff(t): dv, fh.diff(t): dh}).subs({fv: pv, fh: ph})

    # rotors: a at -ell i_C, b at +ell i_C; axis d(beta) = cos(beta) k_C - sin(beta) j_C
    def axis(b):
        return sp.Matrix([0, -sp.sin(b), sp.cos(b)])

    ra, rb = sp.Matrix([-ell, 0, 0]), sp.Matrix([ell, 0, 0])
    m = ra.cross(kf * oa * axis(ba)) + rb.cross(kf * ob * axis(bb))
    m += kt * oa * axis(ba) - kt * ob * axis(bb)
    sol = sp.solve([lhs[1] - m[1], lhs[2] - m[2]], [av, ah], dict=True)[0]
    syms = (pv, dv, dh, j1, j2, j3, kf, kt, ell, ba, bb, oa, ob)
    return (
        sp.lambdify(syms, sol[av], "math"),
        sp.lambdify(syms, sol[ah], "math"),
        sp.lambdify(
            (j1, j2, j3, kf, kt, ell, ba, bb),
            [[m[1].diff(oa), m[1].diff(ob)], [m[2].diff(oa), m[2].diff(ob)]],
            "math",
        ),
    )


ACC_V, ACC_H, C_SYM = _symbolic_newton_euler()


@given(
    st.floats(-1.3, 1.3),
    st.floats(-5, 5),
    st.floats(-5, 5),
    st.floats(-200, 200),
    st.floats(-200, 200),
    angles,
    angles,
)
def test_accelerations_match_symbolic_newton_euler(pv, dv, dh, oa, ob, ba, bb):
    if abs(math.sin(ba - bb)) < 1e-2:
        return
    p = _params(beta_a=ba, beta_b=bb)
    x = np.array([pv, 0.4, dv, dh])
    om = np.array([oa, ob])
    got = model.dynamics(x, om, p, plant="paper")  # the paper's Newton-Euler rows
    args = (pv, dv, dh, p.J1, p.J2, p.J3, p.kf, p.ktau, p.ell, ba, bb, oa, ob)
    np.testing.assert_allclose(got[:2], [dv, dh])
    np.testing.assert_allclose(got[2:], [ACC_V(*args), ACC_H(*args)], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(
        model.allocation_matrix(p),
        np.array(C_SYM(p.J1, p.J2, p.J3, p.kf, p.ktau, p.ell, ba, bb), dtype=float),
        rtol=1e-12,
        atol=1e-15,
    )


@given(st.floats(-1.3, 1.3), st.floats(-5, 5), st.floats(-5, 5), st.floats(-9, 9), st.floats(-9, 9))
def test_regressor_reproduces_strict_feedback_form(pv, dv, dh, oa, ob):
    p = drrs.preset("paper")
    x = np.array([pv, -0.2, dv, dh])
    om = np.array([oa, ob])
    th = model.theta_true(p, "paper")  # the paper's strict-feedback form
    t1, t2 = model.split_theta(th)
    strict = model.F1(x) + model.F2(x) @ t1 + model.G(x) @ t2 @ om
    np.testing.assert_allclose(model.regressor(x, om) @ th, strict - model.F1(x), atol=1e-10)
    np.testing.assert_allclose(model.dynamics(x, om, p, "paper")[2:], strict, atol=1e-10)


def test_f1_carries_dphi_v():
    # the paper prints F1 = [0, tan(phi_v) dphi_h]; the derivation gives tan(phi_v) dphi_v dphi_h
    x = np.array([0.5, 0.0, 0.0, 2.0])
    assert model.F1(x)[1] == 0.0
    x = np.array([0.5, 0.0, 3.0, 2.0])
    assert model.F1(x)[1] == pytest.approx(math.tan(0.5) * 6.0)


@given(st.floats(-1e4, 1e4))
def test_rotor_speed_inverts_p(w):
    assert float(model.rotor_speed(model.p(w))) == pytest.approx(w, rel=1e-12, abs=1e-12)


def test_remark2_geometry():
    # beta_a = 0, beta_b = pi/2: C = [[kf l, ktau], [ktau, -kf l]] (paper, Remark 2)
    p = _params(beta_a=0.0, beta_b=math.pi / 2)
    kl, kt = p.kf * p.ell, p.ktau
    np.testing.assert_allclose(model.allocation_matrix(p), [[kl, kt], [kt, -kl]], atol=1e-15)
