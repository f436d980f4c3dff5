"""numba kernel of the plant with rig effects between two samples.

:func:`advance` mirrors the scalar RK4 of :func:`drrs.sampled.advance_plant`
operation for operation (the readable reference is
:func:`drrs.sampled.advance_plant_reference` on
:func:`drrs.effects.dynamics_with_effects`).

The effects travel as one float64 array laid out by :data:`drrs.effects.EFFECTS`.
"""

from __future__ import annotations

import math

from drrs.effects import EFFECTS
from drrs.fast.jit import scalar_kernel
from drrs.fast.kernels import PLANT_GIMBAL, yaw_acceleration

# layout of the effects array, drrs.effects.EFFECTS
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


@scalar_kernel
def _f(pv, dv, dh, wa, wb, wa_c, wb_c, th, e):  # pragma: no cover - compiled
    """Accelerations and rotor-speed rates of the extended plant (effects.py)."""
    lag = e[E_LAG]
    if lag <= 0:
        wa = wa_c
        wb = wb_c
    oa = wa * abs(wa)
    ob = wb * abs(wb)
    sv = math.sin(pv)
    c = math.cos(pv)
    tv = -e[E_GRAVITY] * math.sin(pv - e[E_REST_PITCH]) - e[E_VISCOUS_V] * dv + e[E_DISTURBANCE_V]
    tq = -e[E_VISCOUS_H] * dh + e[E_DISTURBANCE_H]
    if e[E_COULOMB_V] != 0.0:
        tv -= e[E_COULOMB_V] * math.tanh(dv * e[E_INV_COULOMB_VELOCITY])
    if e[E_COULOMB_H] != 0.0:
        tq -= e[E_COULOMB_H] * math.tanh(dh * e[E_INV_COULOMB_VELOCITY])
    ddv = th[0] * sv * c * dh * dh + th[2] * oa + th[3] * ob + tv * e[E_INV_J2]
    plant = e[E_PLANT]
    ddh = yaw_acceleration(plant, th[1], sv, c, dv, dh, th[4] * oa + th[5] * ob)
    if plant == PLANT_GIMBAL:
        # a yaw torque acts through the yaw inertia J1 s^2 + J3 c^2 = J3 (c^2 + rho s^2)
        ddh += tq * e[E_INV_J3] / (c * c + th[1] * sv * sv)
    else:
        ddh += tq * e[E_INV_J3]
    if lag > 0:
        return ddv, ddh, (wa_c - wa) / lag, (wb_c - wb) / lag
    return ddv, ddh, 0.0, 0.0


@scalar_kernel
def advance(s, w_cmd, n, dt, th, e, out):  # pragma: no cover - compiled
    """``n`` RK4 substeps of ``dt`` with the command ``w_cmd`` held, from ``s`` into ``out``."""
    lim = e[E_LIMIT]
    wa_c = min(max(w_cmd[0], -lim), lim)
    wb_c = min(max(w_cmd[1], -lim), lim)
    p0 = s[0]
    p1 = s[1]
    v0 = s[2]
    v1 = s[3]
    wa = s[4]
    wb = s[5]
    h2 = 0.5 * dt
    h6 = dt / 6.0
    for _ in range(n):
        a1, b1, c1, d1 = _f(p0, v0, v1, wa, wb, wa_c, wb_c, th, e)
        a2, b2, c2, d2 = _f(
            p0 + h2 * v0, v0 + h2 * a1, v1 + h2 * b1, wa + h2 * c1, wb + h2 * d1, wa_c, wb_c, th, e
        )
        v0b = v0 + h2 * a1
        v1b = v1 + h2 * b1
        a3, b3, c3, d3 = _f(
            p0 + h2 * v0b, v0 + h2 * a2, v1 + h2 * b2, wa + h2 * c2, wb + h2 * d2, wa_c, wb_c, th, e
        )
        v0c = v0 + h2 * a2
        v1c = v1 + h2 * b2
        v0d = v0 + dt * a3
        v1d = v1 + dt * b3
        a4, b4, c4, d4 = _f(p0 + dt * v0c, v0d, v1d, wa + dt * c3, wb + dt * d3, wa_c, wb_c, th, e)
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
