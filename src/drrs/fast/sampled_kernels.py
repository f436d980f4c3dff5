"""numba kernel of one sample of a controller in a sampled loop.

:func:`sampled_step` mirrors :meth:`drrs.sampled.SampledController.step` for
a :class:`~drrs.control.robust.RobustController`,
:class:`~drrs.control.designs.PaperController` or
:class:`~drrs.control.designs.OracleController` (``kind`` of
:mod:`drrs.fast.kernels`) with a :class:`~drrs.sampled.FilteredDifferentiator`
under a :class:`~drrs.commands.Step` or :class:`~drrs.commands.Harmonic`
command: rate estimation, the control law, rotor speed and limit, input
delay, actuator-lag model, anti-windup and one ETDRK4 step of ``z``,
operation for operation. The controller's derivative is given the ``Omega``
that acted over the last period (not the law's output) seen through the
rate estimate's low-pass, as in the reference.

State arrays (all float64, updated in place):

* ``xz`` (the joint layouts of :mod:`drrs.layout`): the estimated plant
  state ``x_hat`` (4) followed by
  the controller state ``z``, the layout of the compiled closed loop, so the
  control laws and derivatives of :mod:`drrs.fast.kernels` and
  :mod:`drrs.fast.robust_kernels` apply as is;
* ``est`` (10): the differentiator's state (angle filters, last angles,
  the input's low-pass);
* ``omega`` (2), ``w_model`` (2): as in :class:`~drrs.sampled.SampledState`;
* ``pending`` (``delay``, 2): a ring of the commands not yet acting, the
  oldest at row ``head``.

"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from drrs.fast.kernels import (
    PAPER,
    ROBUST,
    STEP,
    Q,
    control,
    etd_combine,
    etd_stage,
    etd_stage_c,
    paper_derivative,
    reference,
)
from drrs.fast.robust_kernels import derivative as robust_derivative
from drrs.layout import PLANT

FloatArray = NDArray[np.float64]

#: Offset of ``z`` in ``xz``.
Z0 = PLANT.size


class SampledLoop(NamedTuple):
    """The sampling settings of :func:`sampled_step`.

    ``h``: the sampling period; ``rate_filter`` (2, 4): the rate filter's
    discretization ``[ad (2, 2), b0, b1]`` (sampled.py ``_foh_filter``);
    ``co`` (6, ``z.size``): the ETDRK4 coefficients ``e, e2, q, f1, f2, f3`` of
    ``z`` over one period, by row; ``rotor_limit``;
    ``anti_windup``: freeze the servo ``servo_lo:servo_hi`` of ``z`` while
    saturated; ``lag``: the actuator-lag model's time constant (0: none).
    """

    h: float
    rate_filter: FloatArray
    co: FloatArray
    rotor_limit: float
    anti_windup: bool
    servo_lo: int
    servo_hi: int
    lag: float


@njit(cache=True)
def _nonlinear(lp, x, zz, om, freeze, lo, hi, full, dfull, ref, out):  # pragma: no cover
    """``derivative(x, zz, om) - rates * zz``, servo frozen (sampled.py ``nonlinear``).

    ``lp.kind`` selects the derivative: the servo's ``dq`` alone (``oracle``),
    followed by the estimator's (``paper``, ``robust``).
    """
    kind = lp.kind
    g = lp.gains
    cmd = lp.cmd
    rates = lp.rates
    n = zz.size
    for i in range(4):
        full[i] = x[i]
    for i in range(n):
        full[Z0 + i] = zz[i]
    # servo dq = r - y for a step (OuterLoop.dq), 0 otherwise; the reference is constant
    if cmd[0] == STEP:
        reference(0.0, cmd, ref)
        dfull[Q] = ref[0, 0] - x[0]
        dfull[Q + 1] = ref[0, 1] - x[1]
    else:
        dfull[Q] = 0.0
        dfull[Q + 1] = 0.0
    if kind == ROBUST:
        robust_derivative(full, om, g, dfull)
    elif kind == PAPER:
        paper_derivative(full, om, g, dfull)
    for i in range(n):
        out[i] = dfull[Z0 + i] - rates[Z0 + i] * zz[i]
    if freeze:
        for i in range(lo, hi):
            out[i] = 0.0


@njit(cache=True)
def sampled_step(
    lp, sl, t, y, first, est, xz, omega, w_model, pending, head, w_cmd, work
):  # pragma: no cover - compiled
    """One sample (sampled.py ``SampledController.step``); state arrays updated in place.

    ``lp`` is the controller as a :class:`~drrs.fast.bundles.ClosedLoop`
    (its ``plant`` and ``theta_p`` unused; ``rates`` over ``xz``, zero on
    ``x_hat``), ``sl`` the sampling settings as a :class:`SampledLoop`.
    ``w_cmd`` (2) receives the command. ``work`` is scratch of shape
    ``(10, max(xz.size, 10))``. Returns ``(finite, saturated, head)``: ``finite`` is
    False for a non-finite ``Omega`` (then ``w_cmd`` is NaN and only ``est``
    and ``x_hat`` changed, as in the reference), ``head`` the new ring head.
    """
    h = sl.h
    ad = sl.rate_filter[:, 0:2]
    b0 = sl.rate_filter[:, 2]
    b1 = sl.rate_filter[:, 3]
    rotor_limit = sl.rotor_limit
    lag = sl.lag
    # --- rate estimation (FilteredDifferentiator.init / update) ---
    if first:
        est[0] = y[0]
        est[1] = 0.0
        est[2] = y[1]
        est[3] = 0.0
        est[4] = y[0]
        est[5] = y[1]
        for i in range(6, 10):
            est[i] = 0.0
    else:
        s0 = ad[0, 0] * est[0] + ad[0, 1] * est[1] + b0[0] * est[4] + b1[0] * y[0]
        s1 = ad[1, 0] * est[0] + ad[1, 1] * est[1] + b0[1] * est[4] + b1[1] * y[0]
        s2 = ad[0, 0] * est[2] + ad[0, 1] * est[3] + b0[0] * est[5] + b1[0] * y[1]
        s3 = ad[1, 0] * est[2] + ad[1, 1] * est[3] + b0[1] * est[5] + b1[1] * y[1]
        est[0] = s0
        est[1] = s1
        est[2] = s2
        est[3] = s3
        est[4] = y[0]
        est[5] = y[1]
    xz[0] = y[0]
    xz[1] = y[1]
    xz[2] = est[1]
    xz[3] = est[3]
    # --- the law ---
    ref = work[9, :6].reshape((3, 2))
    om = work[9, 6:8]
    control(t, xz, lp, ref, om)
    if not (math.isfinite(om[0]) and math.isfinite(om[1])):
        w_cmd[0] = math.nan
        w_cmd[1] = math.nan
        return False, False, head
    # --- rotor speed, limit ---
    saturated = False
    for i in range(2):
        o = om[i]
        if o > 0.0:
            w = math.sqrt(o)
        elif o < 0.0:
            w = -math.sqrt(-o)
        else:
            w = 0.0
        w_cmd[i] = w
        if abs(w) > rotor_limit:
            saturated = True
    if saturated:
        for i in range(2):
            w_cmd[i] = min(max(w_cmd[i], -rotor_limit), rotor_limit)
    # --- input delay ---
    delay = pending.shape[0]
    wa0 = w_cmd[0]
    wa1 = w_cmd[1]
    if delay > 0:
        wa0 = pending[head, 0]
        wa1 = pending[head, 1]
        pending[head, 0] = w_cmd[0]
        pending[head, 1] = w_cmd[1]
        head = (head + 1) % delay
    # --- actuator lag ---
    if lag > 0.0:
        decay = math.exp(-h / lag)
        g0 = w_model[0] - wa0
        g1 = w_model[1] - wa1
        w_model[0] = wa0 + g0 * decay
        w_model[1] = wa1 + g1 * decay
        m0 = wa0 + g0 * (lag / h) * (1.0 - decay)
        m1 = wa1 + g1 * (lag / h) * (1.0 - decay)
    else:
        w_model[0] = wa0
        w_model[1] = wa1
        m0 = wa0
        m1 = wa1
    # --- the last period's input through the rates' low-pass (FilteredDifferentiator.filter_input)
    bz0 = b0[0] + b1[0]
    bz1 = b0[1] + b1[1]
    u0 = omega[0]
    u1 = omega[1]
    f0 = ad[0, 0] * est[6] + ad[0, 1] * est[7] + bz0 * u0
    f1 = ad[1, 0] * est[6] + ad[1, 1] * est[7] + bz1 * u0
    f2 = ad[0, 0] * est[8] + ad[0, 1] * est[9] + bz0 * u1
    f3 = ad[1, 0] * est[8] + ad[1, 1] * est[9] + bz1 * u1
    est[6] = f0
    est[7] = f1
    est[8] = f2
    est[9] = f3
    seen = work[9, 8:10]
    seen[0] = f0
    seen[1] = f2
    omega[0] = m0 * abs(m0)
    omega[1] = m1 * abs(m1)
    freeze = saturated and sl.anti_windup
    # --- one ETDRK4 step of z (integrators.py etdrk4_step) ---
    n = xz.size - Z0
    if n == 0:
        return True, saturated, head
    x = xz[:Z0]
    z = xz[Z0:]
    co = sl.co
    full = work[0]
    dfull = work[1]
    nu = work[2, :n]
    na = work[3, :n]
    nb = work[4, :n]
    nc = work[5, :n]
    a = work[6, :n]
    b = work[7, :n]
    c = work[8, :n]
    _nonlinear(lp, x, z, seen, freeze, sl.servo_lo, sl.servo_hi, full, dfull, ref, nu)
    etd_stage(co[1], co[2], z, nu, a)
    _nonlinear(lp, x, a, seen, freeze, sl.servo_lo, sl.servo_hi, full, dfull, ref, na)
    etd_stage(co[1], co[2], z, na, b)
    _nonlinear(lp, x, b, seen, freeze, sl.servo_lo, sl.servo_hi, full, dfull, ref, nb)
    etd_stage_c(co[1], co[2], a, nu, nb, c)
    _nonlinear(lp, x, c, seen, freeze, sl.servo_lo, sl.servo_hi, full, dfull, ref, nc)
    etd_combine(co[0], co[3], co[4], co[5], z, nu, na, nb, nc, z)
    return True, saturated, head
