"""An independent implementation of the paper's closed loop, for cross-checks.

Written from the paper's equations (with their typo corrections) and, for the
physical plant, from the gimbal's Lagrangian, without using drrs' model,
controller or integrator; integrated with SciPy's LSODA at tight tolerances.
The LQR gains come from SciPy's CARE solver here as well, since the gain
values are checked on their own.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp


def lqr(a, b, q, r):
    s = scipy.linalg.solve_continuous_are(a, b, q, r)
    return np.linalg.solve(r, b.T @ s)


AC = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]], dtype=float)
BC = np.array([[0, 0], [0, 0], [1, 0], [0, 1]], dtype=float)
CC = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], dtype=float)
A6 = np.block([[AC, np.zeros((4, 2))], [-CC, np.zeros((2, 2))]])
B6 = np.vstack([BC, np.zeros((2, 2))])
K6 = lqr(A6, B6, 10 * np.eye(6), np.eye(2))
K4 = lqr(AC, BC, 10 * np.eye(4), np.eye(2))


def plant_theta(J1, J2, J3, kf, ktau, ell, ba, bb):
    c11 = kf * ell * math.cos(ba) - ktau * math.sin(ba)
    c12 = -kf * ell * math.cos(bb) + ktau * math.sin(bb)
    c21 = kf * ell * math.sin(ba) + ktau * math.cos(ba)
    c22 = -kf * ell * math.sin(bb) - ktau * math.cos(bb)
    return np.array([(J1 - J3) / J2, (J2 - J1) / J3, c11 / J2, c12 / J2, c21 / J3, c22 / J3])


def euler_accel(x, om, J1, J2, J3, kf, ktau, ell, ba, bb):
    """Solve Euler's equations (paper eq. thetaddot, phiddot, corrected) for ddphi."""
    pv, _, dv, dh = x
    s, c = math.sin(pv), math.cos(pv)
    mv = ell * (kf * om[0] * math.cos(ba) - kf * om[1] * math.cos(bb)) + (
        -ktau * om[0] * math.sin(ba) + ktau * om[1] * math.sin(bb)
    )
    mh = ell * (kf * om[0] * math.sin(ba) - kf * om[1] * math.sin(bb)) + (
        ktau * om[0] * math.cos(ba) - ktau * om[1] * math.cos(bb)
    )
    ddv = (mv - (J3 - J1) * s * c * dh * dh) / J2
    ddh = (mh - (J1 - J2) * s * dv * dh + J3 * s * dv * dh) / (J3 * c)
    return ddv, ddh


def gimbal_accel(x, om, J1, J2, J3, kf, ktau, ell, ba, bb):
    """The gimbal's Lagrange equations solved for ddphi.

    T = 1/2 [J2 dv^2 + (J1 s^2 + J3 c^2) dh^2]; generalized forces M_v and c M_h:
    J2 ddv - (J1 - J3) s c dh^2 = M_v and
    (J1 s^2 + J3 c^2) ddh + 2 (J1 - J3) s c dv dh = c M_h.
    """
    pv, _, dv, dh = x
    s, c = math.sin(pv), math.cos(pv)
    mv = ell * (kf * om[0] * math.cos(ba) - kf * om[1] * math.cos(bb)) + (
        -ktau * om[0] * math.sin(ba) + ktau * om[1] * math.sin(bb)
    )
    mh = ell * (kf * om[0] * math.sin(ba) - kf * om[1] * math.sin(bb)) + (
        ktau * om[0] * math.cos(ba) - ktau * om[1] * math.cos(bb)
    )
    ddv = (mv + (J1 - J3) * s * c * dh * dh) / J2
    ddh = (c * mh - 2.0 * (J1 - J3) * s * c * dv * dh) / (J1 * s * s + J3 * c * c)
    return ddv, ddh


def gimbal_control(x, plant, vdes):
    """Rotor input with ddphi = vdes on the gimbal: solve its equations for Omega."""
    J1, J2, J3 = plant[:3]
    pv, _, dv, dh = x
    s, c = math.sin(pv), math.cos(pv)
    # moments needed: M_v = J2 vdes_v - (J1 - J3) s c dh^2,
    # c M_h = (J1 s^2 + J3 c^2) vdes_h + 2 (J1 - J3) s c dv dh
    mv = J2 * vdes[0] - (J1 - J3) * s * c * dh * dh
    mh = ((J1 * s * s + J3 * c * c) * vdes[1] + 2.0 * (J1 - J3) * s * c * dv * dh) / c
    # [M_v, M_h] is linear in Omega: columns from unit inputs
    cols = [
        np.array(gimbal_accel([0.0, 0.0, 0.0, 0.0], e, *plant)) * np.array([J2, J3])
        for e in ([1.0, 0.0], [0.0, 1.0])
    ]
    return np.linalg.solve(np.column_stack(cols), np.array([mv, mh]))


def phi_matrix(x, om):
    pv, _, dv, dh = x
    s, c = math.sin(pv), math.cos(pv)
    return np.array(
        [
            [s * c * dh * dh, 0, om[0], om[1], 0, 0],
            [0, math.tan(pv) * dv * dh, 0, 0, om[0] / c, om[1] / c],
        ]
    )


def control(x, theta, vdes):
    pv, _, dv, dh = x
    s, c = math.sin(pv), math.cos(pv)
    f1 = np.array([0.0, math.tan(pv) * dv * dh])
    f2 = np.diag([s * c * dh * dh, math.tan(pv) * dv * dh])
    g = np.diag([1.0, 1.0 / c])
    t2 = theta[2:].reshape(2, 2)
    return np.linalg.solve(g @ t2, vdes - f1 - f2 @ theta[:2])


def simulate(
    plant,
    *,
    adaptive,
    step=None,
    harmonic=False,
    duration=10.0,
    t_eval=None,
    gamma=1e3,
    lam=0.8,
    c1=0.1,
    c2=0.1,
    a1=0.5,
    a2=0.5,
    theta0=(1.0, -1.0, 0.1, 0.0, 0.0, 0.1),
    model="paper",
):
    """Return (t, x (n,4), theta_hat (n,6)) of the paper's loop on ``model``.

    ``model="paper"``: the paper's Euler rows; ``"gimbal"``: the physical
    gimbal. The adaptive law is the paper's on either; the true-Theta law
    (``adaptive=False``) inverts the plant it runs on.
    """
    th_true = plant_theta(*plant)
    accel = gimbal_accel if model == "gimbal" else euler_accel

    def ref(t):
        if harmonic:
            a = math.pi / 4
            r = np.array([a * math.sin(t / 2), a * math.cos(t / 2)])
            dr = np.array([a / 2 * math.cos(t / 2), -a / 2 * math.sin(t / 2)])
            ddr = -r / 4
            return r, dr, ddr
        return np.asarray(step, dtype=float), np.zeros(2), np.zeros(2)

    def omega_of(t, y):
        x, q = y[:4], y[4:6]
        theta = y[64:70] if adaptive else th_true
        r, dr, ddr = ref(t)
        v = -K4 @ (x - np.concatenate([r, dr])) + ddr if harmonic else -K6 @ np.concatenate([x, q])
        if model == "gimbal" and not adaptive:
            return gimbal_control(x, plant, v)
        return control(x, theta, v)

    def rhs(t, y):
        x = y[:4]
        om = omega_of(t, y)
        ddv, ddh = accel(x, om, *plant)
        r, _, _ = ref(t)
        d = np.zeros_like(y)
        d[:4] = [x[2], x[3], ddv, ddh]
        d[4:6] = 0.0 if harmonic else r - x[:2]
        if adaptive:
            xi2 = x[2:4]
            f1 = np.array([0.0, math.tan(x[0]) * x[2] * x[3]])
            w1, w2 = y[6:8], y[8:10]  # 1/(s+g) xi2, 1/(s+g) F1
            phif = y[10:22].reshape(2, 6)
            xibar, phibar = y[22:28], y[28:64].reshape(6, 6)
            theta = y[64:70]
            xif = xi2 - gamma * w1 - w2
            d[6:8] = -gamma * w1 + xi2
            d[8:10] = -gamma * w2 + f1
            d[10:22] = (-gamma * phif + phi_matrix(x, om)).ravel()
            d[22:28] = -lam * xibar + phif.T @ xif
            d[28:64] = (-lam * phibar + phif.T @ phif).ravel()
            xi = phibar @ theta - xibar
            n = np.linalg.norm(xi)
            d[64:70] = 0.0 if n == 0 else -c1 * xi * n ** (a1 - 1) - c2 * xi * n ** (a2 - 1)
        return d

    y0 = np.zeros(70)
    y0[64:70] = theta0
    sol = solve_ivp(rhs, (0.0, duration), y0, method="LSODA", rtol=1e-10, atol=1e-12, t_eval=t_eval)
    assert sol.success, sol.message
    if adaptive:
        th = sol.y[64:70].T
    elif model == "gimbal":
        J1, J2, J3 = plant[:3]
        th_g = np.concatenate([[(J1 - J3) / J2, J1 / J3], th_true[2:]])
        th = np.tile(th_g, (sol.t.size, 1))
    else:
        th = np.tile(th_true, (sol.t.size, 1))
    return sol.t, sol.y[:4].T, th
