"""The input-output linearizing (IOL) law (paper sec. 3.1, eq. IOL_control_law).

The law is written for either plant model of :mod:`drrs.model`: the paper's
structure (``Theta = [Theta1, Theta2]``) or the physical gimbal's
(``Theta = [theta_v, rho, Theta2]``), whose yaw row is a momentum balance::

    paper:  Theta2 Omega = [v_v - Theta1_1 s c dphi_h^2,
                            c (v_h - (1 + Theta1_2) tan(phi_v) dphi_v dphi_h)]
    gimbal: Theta2 Omega = [v_v - theta_v s c dphi_h^2,
                            ((c^2 + rho s^2) v_h + 2 (rho - 1) s c dphi_v dphi_h) / c]

Both give ``ddxi = v`` exactly on their plant with its true ``Theta``.

Convention: ``v`` is the *desired* angular acceleration. The law

    Omega = (G Theta2)^-1 (v - F1 - F2 Theta1)

gives ``ddxi = v`` exactly when ``Theta`` is the true parameter vector. The
paper prints ``-(G Theta2_hat)^-1 (F1 + F2 Theta1_hat + v)``; that is the same
law with its ``v`` standing for MATLAB's ``K z`` where ``u = -K z``, i.e. the
negative of the ``v`` used here.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from drrs.model import accelerations

if TYPE_CHECKING:
    from drrs.commands import Command
    from drrs.control.base import OuterLoop

FloatArray = NDArray[np.float64]


def iol_input(
    x: FloatArray, theta: FloatArray, v: FloatArray, structure: str = "gimbal"
) -> FloatArray:
    """Rotor input ``Omega`` (2,) that makes ``ddxi = v`` for parameters ``theta``.

    Parameters
    ----------
    x : array (4,)
        State [rad, rad/s].
    theta : array (6,)
        Parameter vector (true or estimated).
    v : array (2,)
        Desired angular accelerations [rad/s^2].
    structure : {"gimbal", "paper"}
        The plant model the law inverts (and the meaning of ``theta[1]``).

    Returns
    -------
    (2,) ``Omega`` [rad^2/s^2]; ``inf``/``nan`` if ``Theta2`` is singular (the
    simulator stops on it with a clear status).

    """
    s, c = math.sin(x[0]), math.cos(x[0])
    w0 = v[0] - theta[0] * s * c * x[3] * x[3]
    if structure == "paper":
        # w = G^-1 (v - F1 - F2 Theta1), G^-1 = diag(1, cos(phi_v))
        tan_dvdh = s / c * x[2] * x[3]
        w1 = c * (v[1] - tan_dvdh - theta[1] * tan_dvdh)
    else:
        rho = theta[1]
        w1 = ((c * c + rho * s * s) * v[1] + 2.0 * (rho - 1.0) * s * c * x[2] * x[3]) / c
    a, b, cc, d = theta[2], theta[3], theta[4], theta[5]
    det = a * d - b * cc
    if det == 0.0:
        return np.array([math.inf, math.inf])
    return np.array([(d * w0 - b * w1) / det, (a * w1 - cc * w0) / det])


def iol_law(
    outer: OuterLoop,
    t: float,
    x: FloatArray,
    q: FloatArray,
    command: Command,
    theta: FloatArray,
    structure: str = "gimbal",
    d_hat: FloatArray | None = None,
    dd_hat: FloatArray | None = None,
) -> FloatArray:
    """The IOL input for the outer loop's ``v``: :func:`iol_input` of ``outer.v``.

    With a rotor lag (``outer.lag > 0``) ``x`` is (6,): the state followed by
    the rotors' present ``Omega``, and the acceleration those rotors produce,
    ``a = accelerations(x, Omega, theta)`` of the model, is fed to the outer
    loop (see :class:`~drrs.control.base.OuterLoop`). ``d_hat`` (2,), the
    estimate of the acceleration the model does not explain
    (:class:`~drrs.control.disturbance.DisturbanceObserver`), is taken off
    ``v`` (and added to ``a``); with a lag, so is ``lag dd_hat`` (the
    rotors' answer to a changing disturbance comes ``lag`` late).
    """
    xs = x[:4]
    if outer.lag > 0.0:
        a = accelerations(xs, x[4:6], theta, structure)
        if d_hat is not None:
            a = a + d_hat
        v = outer.v(t, xs, q, command, a)
    else:
        v = outer.v(t, xs, q, command)
    if d_hat is not None:
        v = v - d_hat
        if dd_hat is not None and outer.lag > 0.0:
            v = v - outer.lag * dd_hat
    return iol_input(xs, theta, v, structure)
