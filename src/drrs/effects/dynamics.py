"""The kernels of the extended plant: its right-hand side and its RK4 between samples.

The equations are those of :mod:`drrs.effects` (the module notes): the
plant's accelerations of :mod:`drrs.model` plus the effect torques over the
joints' inertias, and the first-order lag of the rotor speeds. The effects
travel as one float64 array laid out by :data:`EFFECTS`
(:func:`drrs.effects.packed_effects` makes it).

:func:`extended_rates` is the right-hand side, :func:`advance` classical
RK4 over an interval with the command held. The Python functions
(:func:`drrs.effects.dynamics_with_effects`,
:class:`drrs.effects.plant.PlantIntegrator`) and the compiled sampled loop
(:mod:`drrs.fast.sampled_kernels`) call these kernels.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from drrs.fast.jit import inline_kernel, scalar_kernel
from drrs.layout import Layout
from drrs.model import STRUCTURE_GIMBAL, pitch_coupling, yaw_acceleration

FloatArray = NDArray[np.float64]

#: The effects as the plant kernels' float64 vector (:func:`drrs.effects.packed_effects`).
EFFECTS = Layout(
    *(
        (name, 1)
        for name in (
            "gravity",
            "rest_pitch",
            "viscous_v",
            "viscous_h",
            "coulomb_v",
            "coulomb_h",
            "disturbance_v",
            "disturbance_h",
            "inv_coulomb_velocity",
            "lag",
            "limit",
            "inv_j2",
            "inv_j3",
            "plant",  # plant model code (drrs.layout.STRUCTURE_CODES)
        )
    )
)

# offsets in the effects array
E_GRAVITY = EFFECTS.start("gravity")
E_REST_PITCH = EFFECTS.start("rest_pitch")
E_VISCOUS_V = EFFECTS.start("viscous_v")
E_VISCOUS_H = EFFECTS.start("viscous_h")
E_COULOMB_V = EFFECTS.start("coulomb_v")
E_COULOMB_H = EFFECTS.start("coulomb_h")
E_DISTURBANCE_V = EFFECTS.start("disturbance_v")
E_DISTURBANCE_H = EFFECTS.start("disturbance_h")
E_INV_COULOMB_VELOCITY = EFFECTS.start("inv_coulomb_velocity")
E_LAG = EFFECTS.start("lag")
E_LIMIT = EFFECTS.start("limit")
E_INV_J2 = EFFECTS.start("inv_j2")
E_INV_J3 = EFFECTS.start("inv_j3")
E_PLANT = EFFECTS.start("plant")
N_EFFECTS = EFFECTS.size


@inline_kernel
def saturated(w: float, limit: float) -> float:
    """The rotor speed command after the amplifier limit, ``clip(w, -limit, limit)``."""
    return min(max(w, -limit), limit)


@scalar_kernel
def extended_rates(
    pv: float,
    dv: float,
    dh: float,
    wa: float,
    wb: float,
    wa_c: float,
    wb_c: float,
    th: FloatArray,
    e: FloatArray,
) -> tuple[float, float, float, float]:
    """``(ddphi_v, ddphi_h, dw_a, dw_b)`` of the extended plant.

    ``pv, dv, dh``: the pitch and the two rates; ``wa, wb``: the rotor
    speeds in the state; ``wa_c, wb_c``: the command, already saturated;
    ``th``: the plant's ``Theta``; ``e``: the effects (:data:`EFFECTS`).
    Without a lag the rotors turn at the command. With ``Omega = w|w|``::

        tau_v = -g sin(phi_v - phi_r) - b_v dphi_v - c_v tanh(dphi_v / v_c) + d_v
        tau_h = -b_h dphi_h - c_h tanh(dphi_h / v_c) + d_h
        ddphi_v = theta_v s c dphi_h^2 + Theta2[0] Omega + tau_v / J2
        ddphi_h = yaw_acceleration(..., Theta2[1] Omega) + tau_h / (J3 (c^2 + rho s^2))
                  (the paper's model: + tau_h / J3)
        dw = (w_cmd - w) / lag
    """
    lag = e[E_LAG]
    if lag <= 0:
        wa = wa_c
        wb = wb_c
    oa = wa * abs(wa)
    ob = wb * abs(wb)
    sv = math.sin(pv)
    c = math.cos(pv)
    # the effect torques [N m]
    tv = -e[E_GRAVITY] * math.sin(pv - e[E_REST_PITCH]) - e[E_VISCOUS_V] * dv + e[E_DISTURBANCE_V]
    tq = -e[E_VISCOUS_H] * dh + e[E_DISTURBANCE_H]
    if e[E_COULOMB_V] != 0.0:
        tv -= e[E_COULOMB_V] * math.tanh(dv * e[E_INV_COULOMB_VELOCITY])
    if e[E_COULOMB_H] != 0.0:
        tq -= e[E_COULOMB_H] * math.tanh(dh * e[E_INV_COULOMB_VELOCITY])
    # the input's two terms are added to the coupling one at a time, then the torque
    ddv = pitch_coupling(th[0], sv, c, dh) + th[2] * oa + th[3] * ob + tv * e[E_INV_J2]
    plant = e[E_PLANT]
    ddh = yaw_acceleration(plant, th[1], sv, c, dv, dh, th[4] * oa + th[5] * ob)
    if plant == STRUCTURE_GIMBAL:
        # a yaw torque acts through the yaw inertia J1 s^2 + J3 c^2 = J3 (c^2 + rho s^2)
        ddh += tq * e[E_INV_J3] / (c * c + th[1] * sv * sv)
    else:
        ddh += tq * e[E_INV_J3]
    if lag > 0:
        return ddv, ddh, (wa_c - wa) / lag, (wb_c - wb) / lag
    return ddv, ddh, 0.0, 0.0


@scalar_kernel
def advance(
    s: FloatArray,
    w_cmd: FloatArray,
    n: int,
    dt: float,
    th: FloatArray,
    e: FloatArray,
    out: FloatArray,
) -> None:
    """``n`` classical RK4 substeps of ``dt``, the command ``w_cmd`` held, from ``s`` into ``out``.

    ``s`` and ``out`` are extended states ``[phi_v, phi_h, dphi_v, dphi_h,
    w_a, w_b]``; the command is saturated once (``e``'s limit). Each substep
    of ``ds/dt = f(s)`` (:func:`extended_rates`)::

        k1 = f(s), k2 = f(s + dt/2 k1), k3 = f(s + dt/2 k2), k4 = f(s + dt k3)
        s += dt/6 (k1 + 2 k2 + 2 k3 + k4)

    The angles' rates of the stages are the stages' rates (``v0b`` is
    ``dphi_v`` at the second stage, and so on).
    """
    lim = e[E_LIMIT]
    wa_c = saturated(w_cmd[0], lim)
    wb_c = saturated(w_cmd[1], lim)
    p0 = s[0]
    p1 = s[1]
    v0 = s[2]
    v1 = s[3]
    wa = s[4]
    wb = s[5]
    h2 = 0.5 * dt
    h6 = dt / 6.0
    for _ in range(n):
        a1, b1, c1, d1 = extended_rates(p0, v0, v1, wa, wb, wa_c, wb_c, th, e)
        a2, b2, c2, d2 = extended_rates(
            p0 + h2 * v0, v0 + h2 * a1, v1 + h2 * b1, wa + h2 * c1, wb + h2 * d1, wa_c, wb_c, th, e
        )
        v0b = v0 + h2 * a1
        v1b = v1 + h2 * b1
        a3, b3, c3, d3 = extended_rates(
            p0 + h2 * v0b, v0 + h2 * a2, v1 + h2 * b2, wa + h2 * c2, wb + h2 * d2, wa_c, wb_c, th, e
        )
        v0c = v0 + h2 * a2
        v1c = v1 + h2 * b2
        v0d = v0 + dt * a3
        v1d = v1 + dt * b3
        a4, b4, c4, d4 = extended_rates(
            p0 + dt * v0c, v0d, v1d, wa + dt * c3, wb + dt * d3, wa_c, wb_c, th, e
        )
        p0 += h6 * (v0 + 2.0 * v0b + 2.0 * v0c + v0d)
        p1 += h6 * (v1 + 2.0 * v1b + 2.0 * v1c + v1d)
        v0 += h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        v1 += h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        wa += h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
        wb += h6 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
    out[0] = p0
    out[1] = p1
    out[2] = v0
    out[3] = v1
    out[4] = wa
    out[5] = wb
