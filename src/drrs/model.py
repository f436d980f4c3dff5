"""The Newton-Euler model of the DRRS in strict-feedback form.

State ``x = [phi_v, phi_h, dphi_v, dphi_h]`` [rad, rad, rad/s, rad/s]; input
``Omega = [p(w_a), p(w_b)]`` with ``p(w) = w|w|`` [rad^2/s^2].

Notes
-----
Euler's equations about ``j_C`` and ``k_C`` (frame C principal), paper sec. 2::

    J2 ddphi_v + (J3 - J1) s c dphi_h^2 = M_v
    J3 (c ddphi_h - s dphi_v dphi_h) + (J1 - J2) s dphi_v dphi_h = M_h

with ``s = sin(phi_v)``, ``c = cos(phi_v)`` and ``[M_v, M_h] = C Omega``.
Dividing through gives ``ddxi = F1 + F2 Theta1 + G Theta2 Omega`` with::

    F1 = [0, tan(phi_v) dphi_v dphi_h]
    F2 = diag(s c dphi_h^2, tan(phi_v) dphi_v dphi_h)
    G  = diag(1, 1/c)

The paper prints ``F1`` without ``dphi_v`` (a typo: the term comes from
``J3 s dphi_v dphi_h``), and drops ``dphi_v`` in the same place in its
angular acceleration; both are corrected here and checked symbolically in the
tests.

"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from drrs.params import PlantParams

FloatArray = NDArray[np.float64]


def p(w: FloatArray | float) -> FloatArray:
    """Signed square of a rotor speed, ``p(w) = w|w|`` [rad^2/s^2]."""
    w = np.asarray(w, dtype=float)
    return w * np.abs(w)


def rotor_speed(omega_in: FloatArray | float) -> FloatArray:
    """Invert :func:`p`: ``w = sign(Omega) sqrt(|Omega|)`` [rad/s]."""
    o = np.asarray(omega_in, dtype=float)
    return np.sign(o) * np.sqrt(np.abs(o))


def allocation_matrix(params: PlantParams) -> FloatArray:
    """Control allocation matrix ``C`` with ``[M_v, M_h] = C Omega`` [N m s^2/rad^2].

    Notes
    -----
    Paper sec. 2: rotor ``a`` sits at ``-ell i_C``, rotor ``b`` at ``+ell i_C``,
    each thrusting along its axis ``cos(beta) k_C - sin(beta) j_C``; the
    reaction torques are ``+ktau p(w_a)`` and ``-ktau p(w_b)`` along the axes.
    ``det C = (ell^2 kf^2 + ktau^2) sin(beta_a - beta_b)`` (Remark 3).

    """
    kl = params.kf * params.ell
    kt = params.ktau
    ca, sa = math.cos(params.beta_a), math.sin(params.beta_a)
    cb, sb = math.cos(params.beta_b), math.sin(params.beta_b)
    return np.array(
        [
            [kl * ca - kt * sa, -kl * cb + kt * sb],
            [kl * sa + kt * ca, -kl * sb - kt * cb],
        ]
    )


def theta1(params: PlantParams) -> FloatArray:
    """Inertia ratios ``Theta1 = [(J1 - J3)/J2, (J2 - J1)/J3]`` [-]."""
    return np.array([(params.J1 - params.J3) / params.J2, (params.J2 - params.J1) / params.J3])


def theta2(params: PlantParams) -> FloatArray:
    """Input matrix ``Theta2 = diag(1/J2, 1/J3) C`` [s^-2 per rad^2/s^2]."""
    return allocation_matrix(params) / np.array([[params.J2], [params.J3]])


def theta_true(params: PlantParams) -> FloatArray:
    """The paper's parameter vector ``Theta`` (6,) for these parameters.

    ``Theta = [Theta1_1, Theta1_2, Theta2_11, Theta2_12, Theta2_21, Theta2_22]``.
    """
    return np.concatenate([theta1(params), theta2(params).ravel()])


def split_theta(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Split a (6,) ``Theta`` into ``Theta1`` (2,) and ``Theta2`` (2, 2)."""
    theta = np.asarray(theta, dtype=float)
    return theta[:2], theta[2:].reshape(2, 2)


def F1(x: FloatArray) -> FloatArray:
    """Known drift ``F1 = [0, tan(phi_v) dphi_v dphi_h]`` [rad/s^2]."""
    return np.array([0.0, math.tan(x[0]) * x[2] * x[3]])


def F2(x: FloatArray) -> FloatArray:
    """Regressor of ``Theta1``: ``diag(s c dphi_h^2, tan(phi_v) dphi_v dphi_h)``."""
    s, c = math.sin(x[0]), math.cos(x[0])
    return np.diag([s * c * x[3] ** 2, s / c * x[2] * x[3]])


def G(x: FloatArray) -> FloatArray:
    """Input gain ``G = diag(1, 1/cos(phi_v))``."""
    return np.diag([1.0, 1.0 / math.cos(x[0])])


def regressor(x: FloatArray, omega_in: FloatArray) -> FloatArray:
    """Regressor ``Phi`` (2, 6) with ``ddxi - F1 = Phi Theta`` (paper eq. regressor)."""
    s, c = math.sin(x[0]), math.cos(x[0])
    sec = 1.0 / c
    return np.array(
        [
            [s * c * x[3] ** 2, 0.0, omega_in[0], omega_in[1], 0.0, 0.0],
            [0.0, s * sec * x[2] * x[3], 0.0, 0.0, omega_in[0] * sec, omega_in[1] * sec],
        ]
    )


def accelerations(x: FloatArray, omega_in: FloatArray, theta: FloatArray) -> FloatArray:
    """Angular accelerations ``ddxi = F1 + F2 Theta1 + G Theta2 Omega`` [rad/s^2].

    Pure function of the state, the input and the parameter vector ``Theta``.
    """
    s, c = math.sin(x[0]), math.cos(x[0])
    t = s / c
    dv, dh = x[2], x[3]
    th = theta
    u0 = th[2] * omega_in[0] + th[3] * omega_in[1]
    u1 = th[4] * omega_in[0] + th[5] * omega_in[1]
    return np.array(
        [
            th[0] * s * c * dh * dh + u0,
            t * dv * dh + th[1] * t * dv * dh + u1 / c,
        ]
    )


def dynamics(x: FloatArray, omega_in: FloatArray, params: PlantParams) -> FloatArray:
    """State derivative ``dx/dt = f(x, Omega)`` of the ideal plant.

    Parameters
    ----------
    x : array (4,)
        ``[phi_v, phi_h, dphi_v, dphi_h]`` [rad, rad/s].
    omega_in : array (2,)
        ``Omega = [p(w_a), p(w_b)]`` [rad^2/s^2].
    params : PlantParams
        The plant.

    Returns
    -------
    array (4,)
        ``[dphi_v, dphi_h, ddphi_v, ddphi_h]``.

    """
    dd = accelerations(x, omega_in, theta_true(params))
    return np.array([x[2], x[3], dd[0], dd[1]])
