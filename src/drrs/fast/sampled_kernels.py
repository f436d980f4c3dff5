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
  oldest at row ``head``;
* ``start`` (6 + ``z.size``): where the last advance started, ``w_start``
  (2), ``w_act`` (2), ``omega_seen`` (2) and ``z_start``, for a sample that
  is not on time.

The interval ``dt`` since the last sample is given (the Python side measures
and checks it); when it is not the period ``h`` the last advance is redone
over ``dt`` and the rate filter discretized for ``dt`` here
(:func:`etd_coefficients`, :func:`foh_rate_filter`), as the reference does
(sampled/controller.py, Measured intervals).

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
IntArray = NDArray[np.int64]

#: Offset of ``z`` in ``xz``.
Z0 = PLANT.size


class SampledLoop(NamedTuple):
    """The sampling settings of :func:`sampled_step`.

    ``h``: the sampling period; ``rate_filter`` (2, 4): the rate filter's
    discretization ``[ad (2, 2), b0, b1]`` (sampled.py ``_foh_filter``);
    ``co`` (6, ``z.size``): the ETDRK4 coefficients ``e, e2, q, f1, f2, f3`` of
    ``z`` over one period, by row; ``rotor_limit``;
    ``anti_windup``: freeze the servo ``servo_lo:servo_hi`` of ``z`` while
    saturated; ``lag``: the actuator-lag model's time constant (0: none);
    ``bandwidth``, ``damping``: the rate filter's, to discretize it for an
    interval other than ``h``; ``rate_values``, ``rate_index``: the distinct
    linear rates of ``z`` and each component's (``rates = values[index]``),
    for the ETDRK4 coefficients of a step other than ``h``.
    """

    h: float
    rate_filter: FloatArray
    co: FloatArray
    rotor_limit: float
    anti_windup: bool
    servo_lo: int
    servo_hi: int
    lag: float
    bandwidth: float
    damping: float
    rate_values: FloatArray
    rate_index: IntArray


@njit(cache=True)
def _phi123(x):  # pragma: no cover - compiled
    """``phi_1, phi_2, phi_3`` of a real ``x``: ``phi_k(x) = sum_j x^j / (j + k)!``.

    Their series below ``|x| = 1`` (the closed forms cancel near 0), the closed
    forms ``(e^x - 1)/x``, ``(e^x - 1 - x)/x^2``, ``(e^x - 1 - x - x^2/2)/x^3`` above.
    """
    if abs(x) < 1.0:
        p1 = 0.0
        p2 = 0.0
        p3 = 0.0
        term = 1.0  # x^j / j!
        for j in range(24):
            # x^j / (j + k)! = term * j! / (j + k)!
            p1 += term / (j + 1)
            p2 += term / ((j + 1) * (j + 2))
            p3 += term / ((j + 1) * (j + 2) * (j + 3))
            term *= x / (j + 1)
        return p1, p2, p3
    e = math.exp(x)
    return (e - 1.0) / x, (e - 1.0 - x) / (x * x), (e - 1.0 - x - 0.5 * x * x) / (x * x * x)


@njit(cache=True)
def etd_coefficients(values, index, h, co):  # pragma: no cover - compiled
    """ETDRK4 coefficients ``e, e2, q, f1, f2, f3`` (rows of ``co``) for a step ``h``.

    ``values`` are the distinct rates, ``index`` gives each component's
    (``rates = values[index]``); integrators.py ``direct_coefficients``.
    """
    nv = values.size
    tab = np.empty((6, nv))
    for v in range(nv):
        z = values[v] * h
        p1, p2, p3 = _phi123(z)
        q1, _, _ = _phi123(0.5 * z)
        tab[0, v] = math.exp(z)
        tab[1, v] = math.exp(0.5 * z)
        tab[2, v] = 0.5 * h * q1
        tab[3, v] = h * (p1 - 3.0 * p2 + 4.0 * p3)
        tab[4, v] = h * (p2 - 2.0 * p3)
        tab[5, v] = h * (4.0 * p3 - p2)
    for i in range(index.size):
        for r in range(6):
            co[r, i] = tab[r, index[i]]


@njit(cache=True)
def _matmul4(a, b, out):  # pragma: no cover - compiled
    """``out = a @ b`` for 4 x 4 matrices (``out`` distinct from both)."""
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(4):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc


@njit(cache=True)
def _expm4(a, out, w1, w2):  # pragma: no cover - compiled
    """``out = exp(a)`` of a 4 x 4 matrix: scaling and squaring of its Taylor series.

    ``w1``, ``w2``: 4 x 4 scratch.
    """
    norm = 0.0
    for i in range(4):
        row = 0.0
        for j in range(4):
            row += abs(a[i, j])
        norm = max(norm, row)
    s = 0
    while norm > 0.5:
        norm *= 0.5
        s += 1
    scale = 0.5**s
    # Horner: exp(x) ~ I + x (I + x/2 (I + x/3 (... (I + x/18)))), remainder < 0.5^19 / 19!
    for i in range(4):
        for j in range(4):
            out[i, j] = 1.0 if i == j else 0.0
    for k in range(18, 0, -1):
        c = scale / k
        for i in range(4):
            for j in range(4):
                acc = 0.0
                for m in range(4):
                    acc += a[i, m] * out[m, j]
                w1[i, j] = c * acc
        for i in range(4):
            for j in range(4):
                out[i, j] = w1[i, j] + (1.0 if i == j else 0.0)
    for _ in range(s):
        _matmul4(out, out, w2)
        for i in range(4):
            for j in range(4):
                out[i, j] = w2[i, j]


@njit(cache=True)
def foh_rate_filter(bandwidth, damping, h, out):  # pragma: no cover - compiled
    """The rate filter's discretization ``[ad (2, 2), b0, b1]`` for an interval ``h`` into ``out``.

    rates.py ``_foh_filter``: the exponential of the system augmented with
    the sample ``u`` and its slope, ``y`` linear over the interval.
    """
    m = np.zeros((4, 4))
    m[0, 1] = h
    m[1, 0] = -(bandwidth**2) * h
    m[1, 1] = -2.0 * damping * bandwidth * h
    m[1, 2] = bandwidth**2 * h
    m[2, 3] = h
    e = np.empty((4, 4))
    _expm4(m, e, np.empty((4, 4)), np.empty((4, 4)))
    for i in range(2):
        g1 = e[i, 3] / h
        out[i, 0] = e[i, 0]
        out[i, 1] = e[i, 1]
        out[i, 2] = e[i, 2] - g1
        out[i, 3] = g1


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
def _advance(
    lp, sl, co, dt, m, x, z, seen, omega, w_model, wa0, wa1, freeze, work
):  # pragma: no cover
    """The lag model over ``dt`` and ``z`` over ``m`` ETDRK4 steps ``dt / m``, in place.

    sampled/controller.py ``SampledController._advance``: ``w_model`` and
    ``z`` are advanced with ``x``, the command ``(wa0, wa1)`` and the state
    update's input ``seen`` held (coefficients ``co`` for the step
    ``dt / m``); ``omega`` receives the mean ``Omega`` of the rotors over ``dt``.
    """
    lag = sl.lag
    if lag > 0.0:
        decay = math.exp(-dt / lag)
        g0 = w_model[0] - wa0
        g1 = w_model[1] - wa1
        w_model[0] = wa0 + g0 * decay
        w_model[1] = wa1 + g1 * decay
        m0 = wa0 + g0 * (lag / dt) * (1.0 - decay)
        m1 = wa1 + g1 * (lag / dt) * (1.0 - decay)
    else:
        w_model[0] = wa0
        w_model[1] = wa1
        m0 = wa0
        m1 = wa1
    omega[0] = m0 * abs(m0)
    omega[1] = m1 * abs(m1)
    n = z.size
    if n == 0:
        return
    ref = work[9, :6].reshape((3, 2))
    full = work[0]
    dfull = work[1]
    nu = work[2, :n]
    na = work[3, :n]
    nb = work[4, :n]
    nc = work[5, :n]
    a = work[6, :n]
    b = work[7, :n]
    c = work[8, :n]
    lo = sl.servo_lo
    hi = sl.servo_hi
    for _ in range(m):
        _nonlinear(lp, x, z, seen, freeze, lo, hi, full, dfull, ref, nu)
        etd_stage(co[1], co[2], z, nu, a)
        _nonlinear(lp, x, a, seen, freeze, lo, hi, full, dfull, ref, na)
        etd_stage(co[1], co[2], z, na, b)
        _nonlinear(lp, x, b, seen, freeze, lo, hi, full, dfull, ref, nb)
        etd_stage_c(co[1], co[2], a, nu, nb, c)
        _nonlinear(lp, x, c, seen, freeze, lo, hi, full, dfull, ref, nc)
        etd_combine(co[0], co[3], co[4], co[5], z, nu, na, nb, nc, z)


@njit(cache=True)
def sampled_step(
    lp, sl, t, dt, y, first, held, est, xz, omega, w_model, start, pending, head, w_cmd, work
):  # pragma: no cover - compiled
    """One sample (sampled.py ``SampledController.step``); state arrays updated in place.

    ``lp`` is the controller as a :class:`~drrs.fast.bundles.ClosedLoop`
    (its ``plant`` and ``theta_p`` unused; ``rates`` over ``xz``, zero on
    ``x_hat``), ``sl`` the sampling settings as a :class:`SampledLoop`.
    ``dt`` is the interval since the last sample (exactly ``sl.h`` on time;
    unused for the ``first``), ``held`` whether the last command saturated.
    ``w_cmd`` (2) receives the command. ``work`` is scratch of shape
    ``(10, max(xz.size, 10))``. Returns ``(finite, saturated, head)``: ``finite`` is
    False for a non-finite ``Omega`` (then ``w_cmd`` is NaN and only ``est``,
    ``x_hat``, ``z``, ``w_model`` and ``start`` changed, as in the reference),
    ``head`` the new ring head.
    """
    h = sl.h
    rotor_limit = sl.rotor_limit
    n = xz.size - Z0
    x = xz[:Z0]
    z = xz[Z0:]
    # --- rate estimation (FilteredDifferentiator.init / update) ---
    rf = sl.rate_filter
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
        if dt != h:
            # not on time: redo the last advance over dt, from where it started
            m = max(1, int(np.rint(dt / h)))
            hs = dt / m
            co = np.empty((6, n))
            etd_coefficients(sl.rate_values, sl.rate_index, hs, co)
            for i in range(n):
                z[i] = start[6 + i]
            w_model[0] = start[0]
            w_model[1] = start[1]
            freeze_held = held and sl.anti_windup
            _advance(
                lp,
                sl,
                co,
                dt,
                m,
                x,
                z,
                start[4:6],
                omega,
                w_model,
                start[2],
                start[3],
                freeze_held,
                work,
            )
            rf = np.empty((2, 4))
            foh_rate_filter(sl.bandwidth, sl.damping, dt, rf)
        ad = rf[:, 0:2]
        b0 = rf[:, 2]
        b1 = rf[:, 3]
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
    # the state at this sample: where the next advance starts
    start[0] = w_model[0]
    start[1] = w_model[1]
    for i in range(n):
        start[6 + i] = z[i]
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
    if saturated:  # scaled as a whole: Omega keeps its direction (SampledController)
        peak = max(abs(w_cmd[0]), abs(w_cmd[1]))
        for i in range(2):
            w_cmd[i] = w_cmd[i] * (rotor_limit / peak)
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
    start[2] = wa0
    start[3] = wa1
    # --- the last period's input through the rates' low-pass (FilteredDifferentiator.filter_input)
    ad = rf[:, 0:2]
    bz0 = rf[0, 2] + rf[0, 3]
    bz1 = rf[1, 2] + rf[1, 3]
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
    start[4] = f0
    start[5] = f2
    # --- actuator lag and one ETDRK4 step of z over the period (the prediction) ---
    _advance(
        lp,
        sl,
        sl.co,
        h,
        1,
        x,
        z,
        start[4:6],
        omega,
        w_model,
        wa0,
        wa1,
        saturated and sl.anti_windup,
        work,
    )
    return True, saturated, head
