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

The law is the compiled kernel :func:`iol`; :func:`iol_input` calls it from
Python, as the compiled closed loops (:mod:`drrs.fast`) do.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from drrs.fast.jit import scalar_kernel
from drrs.layout import STRUCTURE_CODES
from drrs.model import accelerations

if TYPE_CHECKING:
    from drrs.commands import Command
    from drrs.control.base import OuterLoop

FloatArray = NDArray[np.float64]

#: The kernels' code of the paper's structure (:data:`drrs.layout.STRUCTURE_CODES`).
PAPER_STRUCTURE = STRUCTURE_CODES["paper"]
#: The kernels' code of the gimbal's structure.
GIMBAL_STRUCTURE = STRUCTURE_CODES["gimbal"]


@scalar_kernel
def iol(
    x: FloatArray,
    th: FloatArray,
    v0: float,
    v1: float,
    om: FloatArray,
    law: int,
    s: float,
    c: float,
) -> None:
    """The IOL law: the rotor input ``Omega`` making ``ddxi = v`` into ``om`` (2).

    ``x`` is the state ``[phi_v, phi_h, dphi_v, dphi_h, ...]`` (its first four
    entries are read), ``th`` the ``Theta`` (6) the law uses, ``v = [v0,
    v1]`` the desired accelerations [rad/s^2], ``law`` the structure it
    inverts (:data:`PAPER_STRUCTURE`, else the gimbal's), ``s, c`` the
    ``sin, cos`` of the pitch ``x[0]`` (the caller has them). With ``s, c``
    and ``Theta2 = [[a, b], [cc, d]]`` (``th[2:6]``) the law solves
    ``Theta2 Omega = w`` for::

        w_v = v_v - Theta_0 s c dphi_h^2
        paper:  w_h = c (v_h - tan(phi_v) dphi_v dphi_h - Theta_1 tan(phi_v) dphi_v dphi_h)
        gimbal: w_h = ((c^2 + rho s^2) v_h + 2 (rho - 1) s c dphi_v dphi_h) / c,  rho = Theta_1

    by Cramer's rule, ``Omega = [d w_v - b w_h, a w_h - cc w_v] / (a d - b cc)``;
    ``Omega = [inf, inf]`` where ``Theta2`` is singular (``a d - b cc = 0``),
    on which the simulators stop with a clear status.
    """
    w0 = v0 - th[0] * s * c * x[3] * x[3]
    if law == PAPER_STRUCTURE:
        # w = G^-1 (v - F1 - F2 Theta1), G^-1 = diag(1, cos(phi_v))
        tan_dvdh = s / c * x[2] * x[3]
        w1 = c * (v1 - tan_dvdh - th[1] * tan_dvdh)
    else:
        rho = th[1]
        w1 = ((c * c + rho * s * s) * v1 + 2.0 * (rho - 1.0) * s * c * x[2] * x[3]) / c
    det = th[2] * th[5] - th[3] * th[4]
    if det == 0.0:
        om[0] = math.inf
        om[1] = math.inf
    else:
        om[0] = (th[5] * w0 - th[3] * w1) / det
        om[1] = (th[2] * w1 - th[4] * w0) / det


def iol_input(
    x: FloatArray, theta: FloatArray, v: FloatArray, structure: str = "gimbal"
) -> FloatArray:
    """Rotor input ``Omega`` (2,) that makes ``ddxi = v`` for parameters ``theta``: :func:`iol`.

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
    (2,) ``Omega`` [rad^2/s^2]; ``inf`` if ``Theta2`` is singular (the
    simulator stops on it with a clear status).

    """
    xs = np.asarray(x, dtype=float)
    om = np.empty(2)
    law = PAPER_STRUCTURE if structure == "paper" else GIMBAL_STRUCTURE
    phi = float(xs[0])
    iol(
        xs,
        np.asarray(theta, dtype=float),
        float(v[0]),
        float(v[1]),
        om,
        law,
        math.sin(phi),
        math.cos(phi),
    )
    return om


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
    a = accelerations(xs, x[4:6], theta, structure) if outer.lag > 0.0 else None
    v = outer.v(t, xs, q, command, a, d_hat, dd_hat)
    return iol_input(xs, theta, v, structure)
