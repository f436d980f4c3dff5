"""The plant: the physical gimbal model and the paper's printed model of the DRRS.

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

Two plants
----------
The equations above are the paper's *as printed* (``plant="paper"``). They
are not those of a mechanism: the paper keeps the ``j_C`` and ``k_C`` rows of
Euler's equation and takes the joint's reaction torque along the arm
``i_C``. The arm turns only about the vertical ``k_A`` (yaw) and about
``j_C`` (pitch), so an ideal joint's reaction torque is perpendicular to both,
along ``i_B = c i_C + s k_C``, and has a ``k_C`` part the paper's yaw row
leaves out. With no input the paper's model neither conserves the kinetic
energy nor the yaw momentum (measured in the tests).

The physical plant (``plant="gimbal"``, the default) follows from Lagrange's
equations with the kinetic energy of the gimbal::

    T = 1/2 [J2 dphi_v^2 + (J1 s^2 + J3 c^2) dphi_h^2]

and the generalized forces of the rotors' moment ``M = M_v j_C + M_h k_C``
(no ``i_C`` part): ``Q_v = M . j_C = M_v`` and ``Q_h = M . k_A = c M_h``::

    J2 ddphi_v + (J3 - J1) s c dphi_h^2 = M_v                  (the paper's row)
    d/dt[(J1 s^2 + J3 c^2) dphi_h]      = c M_h                (yaw momentum)

Its parameter vector, also six numbers, is ``Theta = [theta_v, rho, Theta2]``
with ``theta_v = (J1 - J3)/J2``, ``rho = J1/J3`` and the paper's
``Theta2 = diag(1/J2, 1/J3) C``::

    ddphi_v = theta_v s c dphi_h^2 + Theta2[0] Omega
    ddphi_h = [c Theta2[1] Omega - 2 (rho - 1) s c dphi_v dphi_h] / (c^2 + rho s^2)

The two plants agree at ``phi_v = 0`` and for a thin rod (``J1 -> 0``,
``J2 = J3``); the paper's Table 1 (``J1 << J2 = J3``) is close to the latter.

"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from drrs.checks import check_params, check_vector
from drrs.errors import ConfigError
from drrs.fast.jit import inline_kernel, scalar_kernel
from drrs.layout import STRUCTURE_CODES
from drrs.params import PlantParams

FloatArray = NDArray[np.float64]

#: Names of the plant models: the physical gimbal and the paper's printed equations.
PLANTS = ("gimbal", "paper")
#: The plant every entry point uses unless told otherwise.
DEFAULT_PLANT = "gimbal"
#: The kernels' code of the gimbal's structure (:data:`drrs.layout.STRUCTURE_CODES`).
STRUCTURE_GIMBAL = STRUCTURE_CODES["gimbal"]


def check_plant(plant: object) -> str:
    """Return ``plant`` if it names a plant model, else raise a clear error.

    Raises
    ------
    ConfigError
        If ``plant`` is not one of :data:`PLANTS`.

    """
    if not isinstance(plant, str) or plant not in PLANTS:
        raise ConfigError(
            f"unknown plant {plant!r}; choose 'gimbal' (the physical model) or "
            "'paper' (the paper's printed equations)"
        )
    return plant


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


def theta_gimbal(params: PlantParams) -> FloatArray:
    """Inertia parameters of the gimbal, ``[theta_v, rho] = [(J1 - J3)/J2, J1/J3]`` [-]."""
    return np.array([(params.J1 - params.J3) / params.J2, params.J1 / params.J3])


def theta_true(params: PlantParams, plant: str = DEFAULT_PLANT) -> FloatArray:
    """The parameter vector ``Theta`` (6,) of ``plant`` for these parameters.

    ``plant="gimbal"`` (default): ``[theta_v, rho, Theta2_11, Theta2_12,
    Theta2_21, Theta2_22]``; ``plant="paper"``: the paper's
    ``[Theta1_1, Theta1_2, Theta2_11, ..., Theta2_22]``. The first entry and
    ``Theta2`` are the same in both.
    """
    head = theta1(params) if check_plant(plant) == "paper" else theta_gimbal(params)
    return np.concatenate([head, theta2(params).ravel()])


def split_theta(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Split a (6,) ``Theta`` into ``Theta1`` (2,) and ``Theta2`` (2, 2)."""
    theta = np.asarray(theta, dtype=float)
    return theta[:2], theta[2:].reshape(2, 2)


def F1(x: FloatArray) -> FloatArray:
    """Known drift ``F1 = [0, tan(phi_v) dphi_v dphi_h]`` of the paper's model [rad/s^2]."""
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


def yaw_inertia_ratio(phi_v: float, rho: float) -> float:
    """``(J1 s^2 + J3 c^2) / J3 = c^2 + rho s^2`` of the gimbal [-]."""
    s, c = math.sin(phi_v), math.cos(phi_v)
    return c * c + rho * s * s


@inline_kernel
def pitch_coupling(theta_v: float, s: float, c: float, dh: float) -> float:
    """The pitch's inertial coupling ``theta_v s c dphi_h^2`` [rad/s^2], either model.

    ``theta_v = (J1 - J3)/J2`` (``Theta1[0]`` of the paper), ``s, c = sin, cos(phi_v)``.
    """
    return theta_v * s * c * dh * dh


@scalar_kernel
def yaw_acceleration(
    structure: int, th1: float, s: float, c: float, dv: float, dh: float, u1: float
) -> float:
    """``ddphi_h`` [rad/s^2] of the model ``structure`` for ``u1 = Theta2[1] Omega``.

    ``structure`` is a code of :data:`drrs.layout.STRUCTURE_CODES`, ``th1`` the
    second parameter (the gimbal's ``rho``, the paper's ``Theta1[1]``),
    ``s, c = sin, cos(phi_v)``, ``dv, dh`` the rates::

        gimbal: ddphi_h = [c u1 - 2 (rho - 1) s c dphi_v dphi_h] / (c^2 + rho s^2)
        paper:  ddphi_h = tan(phi_v) dphi_v dphi_h (1 + Theta1[1]) + u1 / c
    """
    if structure == STRUCTURE_GIMBAL:
        return (c * u1 - 2.0 * (th1 - 1.0) * s * c * dv * dh) / (c * c + th1 * s * s)
    tn = s / c
    return tn * dv * dh + th1 * tn * dv * dh + u1 / c


@inline_kernel
def plant_accelerations(
    structure: int,
    theta: FloatArray,
    om0: float,
    om1: float,
    s: float,
    c: float,
    dv: float,
    dh: float,
) -> tuple[float, float]:
    """``(ddphi_v, ddphi_h)`` [rad/s^2] of the model ``structure`` with parameter vector ``theta``.

    The kernel of :func:`accelerations`: ``Omega = [om0, om1]``, ``s, c =
    sin, cos(phi_v)``, ``dv, dh = dphi_v, dphi_h``; with ``u = Theta2 Omega``::

        ddphi_v = theta[0] s c dphi_h^2 + u[0]
        ddphi_h = yaw_acceleration(structure, theta[1], ..., u[1])
    """
    u0 = theta[2] * om0 + theta[3] * om1
    u1 = theta[4] * om0 + theta[5] * om1
    ddv = pitch_coupling(theta[0], s, c, dh) + u0
    return ddv, yaw_acceleration(structure, theta[1], s, c, dv, dh, u1)


def accelerations(
    x: FloatArray, omega_in: FloatArray, theta: FloatArray, plant: str = DEFAULT_PLANT
) -> FloatArray:
    """Angular accelerations ``ddxi`` [rad/s^2] of ``plant`` with parameter vector ``theta``.

    Pure function of the state, the input and ``Theta`` (see the module notes:
    ``theta`` is the gimbal's ``[theta_v, rho, Theta2]`` or the paper's
    ``[Theta1, Theta2]``); the kernel :func:`plant_accelerations` computes them.
    """
    structure = STRUCTURE_CODES[check_plant(plant)]
    th = np.ascontiguousarray(theta, dtype=np.float64)
    ddv, ddh = plant_accelerations(
        structure,
        th,
        float(omega_in[0]),
        float(omega_in[1]),
        math.sin(x[0]),
        math.cos(x[0]),
        float(x[2]),
        float(x[3]),
    )
    return np.array([ddv, ddh])


def dynamics(
    x: FloatArray, omega_in: FloatArray, params: PlantParams, plant: str = DEFAULT_PLANT
) -> FloatArray:
    """State derivative ``dx/dt = f(x, Omega)`` of the ideal plant.

    Parameters
    ----------
    x : array (4,)
        ``[phi_v, phi_h, dphi_v, dphi_h]`` [rad, rad/s].
    omega_in : array (2,)
        ``Omega = [p(w_a), p(w_b)]`` [rad^2/s^2].
    params : PlantParams
        The plant.
    plant : {"gimbal", "paper"}
        The physical gimbal (default) or the paper's printed equations.

    Returns
    -------
    array (4,)
        ``[dphi_v, dphi_h, ddphi_v, ddphi_h]``.

    Raises
    ------
    ConfigError
        For an ``x`` or ``omega_in`` of the wrong shape or not finite, or a
        ``params`` that is not a :class:`~drrs.params.PlantParams` (an
        :class:`~drrs.checks.ArgumentTypeError`, also a ``TypeError``).

    """
    x = check_vector("x", x, 4, "[phi_v, phi_h, dphi_v, dphi_h]")
    omega_in = check_vector("omega_in", omega_in, 2, "[Omega_a, Omega_b]")
    check_params("params", params)
    dd = accelerations(x, omega_in, theta_true(params, plant), plant)
    return np.array([x[2], x[3], dd[0], dd[1]])


def kinetic_energy(x: FloatArray, params: PlantParams) -> float:
    """Kinetic energy ``T = 1/2 [J2 dphi_v^2 + (J1 s^2 + J3 c^2) dphi_h^2]`` of the arm [J]."""
    s, c = math.sin(x[0]), math.cos(x[0])
    return 0.5 * (params.J2 * x[2] ** 2 + (params.J1 * s * s + params.J3 * c * c) * x[3] ** 2)


def yaw_momentum(x: FloatArray, params: PlantParams) -> float:
    """Angular momentum about the vertical yaw axis ``(J1 s^2 + J3 c^2) dphi_h`` [kg m^2/s]."""
    s, c = math.sin(x[0]), math.cos(x[0])
    return (params.J1 * s * s + params.J3 * c * c) * x[3]
