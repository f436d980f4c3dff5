"""numba kernel of one sample of a controller in a sampled loop.

:func:`sampled_step` mirrors :meth:`drrs.sampled.SampledController.step` for
a compiled controller (a kind of :mod:`drrs.fast.kinds` run by the sampled
step: ``robust``, ``paper``, ``oracle``) with a :class:`~drrs.sampled.FilteredDifferentiator`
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
  control laws and derivatives of :mod:`drrs.fast.kernels`, the estimators'
  and the ``robust`` supervisor's (:mod:`drrs.control.supervisor`) apply as is;
* ``est`` (16): the differentiator's state (angle filters, last angles,
  the input's low-pass), then its state on the command's angles (filters,
  last angles; with ``filter_command``, the sampled controller's Command
  rate);
* ``omega`` (2), ``w_model`` (2): as in :class:`~drrs.sampled.SampledState`;
* ``pending`` (``delay``, 2): a ring of the commands not yet acting, the
  oldest at row ``head``;
* ``start`` (12 + ``z.size``): where the last advance started, ``w_start``
  (2), ``w_act`` (2), ``omega_seen`` (2), ``x_from`` (4), ``seen_from`` (2)
  and ``z_start`` (offsets ``S_*``), for a sample that is not on time.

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
from numpy.typing import NDArray

from drrs.control.disturbance import observer_derivative
from drrs.control.iol import iol
from drrs.control.outer import jerk_interval, outer_v
from drrs.effects.dynamics import advance as plant_advance
from drrs.effects.sensor import encoder_angles
from drrs.fast.jit import allocating_kernel, inline_kernel, scalar_kernel
from drrs.fast.kernels import (
    STEP,
    Q,
    control_sc,
    etd_combine,
    etd_stage,
    etd_stage_c,
    reference,
    servo,
)
from drrs.fast.kinds import (
    identifying,
    law_theta,
    observer_start,
    servo_always,
    state_derivative,
)
from drrs.integrators import etd_coefficients
from drrs.layout import PLANT
from drrs.model import plant_accelerations
from drrs.sampled.rates import foh_rate_filter

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Offset of ``z`` in ``xz``.
Z0 = PLANT.size

#: Offsets in ``start``: ``w_start``, ``w_act``, ``omega_seen``, ``x_from``,
#: ``seen_from``, ``z_start``.
S_W = 0
S_WACT = 2
S_SEEN = 4
S_XFROM = 6
S_SEENFROM = 10
S_Z = 12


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
    for the ETDRK4 coefficients of a step other than ``h``; a rig law
    (:class:`~drrs.layout.RigLaw`; the paper's loops where all three are
    off): the lag ``law_lag`` (0: none) and gain ``k8``,
    ``integral_tracking``, and the disturbance observer's bandwidth
    ``observer`` (0: none), whose state follows the controller's own layout
    in ``z``; ``jerk_step``: the half-width of the central difference of the
    command's ``ddr`` (:data:`drrs.control.outer.JERK_STEP`).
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
    law_lag: float
    k8: FloatArray
    integral_tracking: bool
    observer: float
    jerk_step: float
    filter_command: bool


class StepState(NamedTuple):
    """The controller's state arrays of :func:`sampled_step`, updated in place.

    Those of :class:`~drrs.fast.sampled_step.FastState` (see the module's
    notes): ``est`` (16), ``xz`` (4 + ``z.size``), ``omega`` (2),
    ``w_model`` (2), ``start`` (12 + ``z.size``), ``pending`` (``delay``, 2).
    """

    est: FloatArray
    xz: FloatArray
    omega: FloatArray
    w_model: FloatArray
    start: FloatArray
    pending: FloatArray


class Scratch(NamedTuple):
    """The scratch arrays of :func:`sampled_step` (owned by the caller, reused every sample).

    ``work`` (11, ``max(xz.size, 22)``): the joint state and its derivative,
    the ETDRK4 stages, the law's input, ``Theta`` and accelerations; ``refs``
    (4, 3, 2): a command's ``r, dr, ddr`` at ``t`` and ``t +- jerk_step``,
    and at ``t`` with the filtered rate (``filter_command``);
    for a sample that is not on time, ``co`` (6, ``z.size``) and ``tab`` (6,
    distinct rates): the ETDRK4 coefficients, ``rf`` (2, 4): the rate filter,
    ``mats`` (4, 4, 4): its matrix exponential.
    """

    work: FloatArray
    refs: FloatArray
    co: FloatArray
    tab: FloatArray
    rf: FloatArray
    mats: FloatArray


@inline_kernel
def _accelerations(law, x, om, th, out, s, c):  # pragma: no cover - compiled
    """``ddxi`` of the model ``law`` for ``th`` and ``om`` into ``out`` (2).

    The kernel :func:`drrs.model.plant_accelerations`; ``s, c`` are ``sin,
    cos`` of the pitch ``x[0]`` (the caller has them).
    """
    out[0], out[1] = plant_accelerations(law, th, om[0], om[1], s, c, x[2], x[3])


@inline_kernel
def rig_control(t, y, lp, sl, w_model, work, refs, om):  # pragma: no cover - compiled
    """The rig law's rotor input into ``om`` (iol.py ``iol_law``).

    ``y`` is the joint state ``[x_hat, z]``, ``w_model`` the model of the
    lagging rotors' speeds at the sample. With a lag, the acceleration the
    rotors produce, ``a`` (plus the observer's ``d_hat``), closes the loop
    through ``K8``, and the feedforward of a time-varying command is ``ddr +
    lag dddr``, ``dddr`` by the central difference of ``ddr`` of half-width
    ``sl.jerk_step``; the observer's ``d_hat`` (and ``lag dd_hat``) is taken
    off ``v``: the outer loop's :func:`~drrs.control.outer.outer_v`.
    """
    if identifying(t, y, lp, om):
        return
    ref = refs[0]
    th = work[10, 0:6]
    acc = work[10, 18:20]
    law_theta(lp, y, th)
    cmd = lp.cmd
    reference(t, cmd, ref)
    if sl.filter_command:  # the command's rate through the rate filter (sampled_step)
        ref[1, 0] = refs[3, 1, 0]
        ref[1, 1] = refs[3, 1, 1]
    constant = servo(cmd)
    lag = sl.law_lag
    ob = observer_start(lp)
    sp = math.sin(y[0])  # not s, c: inlined where those names are other variables
    cp = math.cos(y[0])
    hi = refs[1]
    lo_ref = refs[2]
    span = 1.0
    if lag > 0.0:
        wm = work[10, 20:22]
        wm[0] = w_model[0] * abs(w_model[0])
        wm[1] = w_model[1] * abs(w_model[1])
        _accelerations(lp.law, y, wm, th, acc, sp, cp)
        if not constant:
            t_hi, lo, span = jerk_interval(t, sl.jerk_step)
            reference(t_hi, cmd, hi)
            reference(lo, cmd, lo_ref)
    v0, v1 = outer_v(
        y,
        y[Q : Q + 2],
        ref,
        constant,
        lp.k6,
        lp.k4,
        False,  # from_zero: v = -K [...]
        lag,
        sl.k8,
        sl.integral_tracking,
        acc,
        hi[2],
        lo_ref[2],
        span,
        sl.observer > 0.0,
        y[ob + 2 : ob + 6],
    )
    iol(y, th, v0, v1, om, lp.law, sp, cp)


@inline_kernel
def _law(t, xz, lp, sl, w_model, work, refs, om):  # pragma: no cover - compiled
    """The controller's rotor input at the sample: its rig law, or the paper's (kernels.py)."""
    if sl.law_lag > 0.0 or sl.integral_tracking or sl.observer > 0.0:  # a rig law
        rig_control(t, xz, lp, sl, w_model, work, refs, om)
    else:
        s0 = math.sin(xz[0])
        c0 = math.cos(xz[0])
        control_sc(t, xz, lp, refs[0], om, s0, c0, sl.filter_command, refs[3, 1])


@inline_kernel
def _nonlinear(
    lp, sl, t, full, om, freeze, lo, hi, work, refs, out, sp, cp, xn, omn, spn, cpn
):  # pragma: no cover - compiled
    """``derivative(x, zz, om) - rates * zz``, servo frozen (sampled.py ``nonlinear``).

    sampled/controller.py's ``sampled_derivative``: ``full`` is the joint
    state ``[x_data, zz]`` of the stage (read only), ``om`` its input
    ``omega_data``, ``sp, cp`` the ``sin, cos`` of its pitch: the replayed
    hold the estimator reads; ``xn``, ``omn`` (``spn, cpn``) the newest
    sample's state and input, held, for the servo and the observer.
    The servo's ``dq``, then the controller's own state
    (:func:`drrs.fast.kinds.state_derivative`); a rig law's
    disturbance observer follows (:func:`~drrs.control.disturbance.observer_derivative`, on the
    model's acceleration at ``omn`` with the law's ``Theta`` of ``zz``).
    ``t`` is the time of the stage (a servo integrating a time-varying command).
    """
    cmd = lp.cmd
    rates = lp.rates
    dfull = work[1]
    ref = refs[0]
    x = xn
    zz = full[Z0:]
    n = zz.size
    # servo dq = r - y for a step (OuterLoop.dq), while tracking with an integral, or
    # under every command for a servo that always integrates (pid, lqr), else 0
    if cmd[0] == STEP or sl.integral_tracking or servo_always(lp):
        reference(t, cmd, ref)
        dfull[Q] = ref[0, 0] - x[0]
        dfull[Q + 1] = ref[0, 1] - x[1]
    else:
        dfull[Q] = 0.0
        dfull[Q + 1] = 0.0
    state_derivative(full, om, lp, dfull, sp, cp)
    lam = sl.observer
    if lam > 0.0:
        th = work[10, 0:6]
        acc = work[10, 18:20]
        law_theta(lp, full, th)
        _accelerations(lp.law, x, omn, th, acc, spn, cpn)
        ob = observer_start(lp)
        observer_derivative(lam, x, acc, full[ob : ob + 6], dfull[ob : ob + 6])
    for i in range(n):
        out[i] = dfull[Z0 + i] - rates[Z0 + i] * zz[i]
    if freeze:
        for i in range(lo, hi):
            out[i] = 0.0


@inline_kernel
def _held(out, frm, to, a):  # pragma: no cover - compiled
    """``out[i] = frm[i] + a (to[i] - frm[i])`` over ``out``'s length: the hold at ``a``."""
    for i in range(out.size):
        out[i] = frm[i] + a * (to[i] - frm[i])


@scalar_kernel
def _advance(
    lp, sl, co, t0, dt, m, xz, x_from, seen_from, seen, omega, w_model, wa0, wa1, freeze, work, refs
):  # pragma: no cover
    """The lag model over ``dt`` and ``z`` over ``m`` ETDRK4 steps ``dt / m``, in place.

    sampled/controller.py ``SampledController._advance``: ``w_model`` and
    ``z = xz[Z0:]`` are advanced from ``t0`` with the command ``(wa0, wa1)``
    held, the state going from ``x_from`` to ``x = xz[:Z0]`` and the state
    update's input from ``seen_from`` to ``seen``, linearly over ``dt``
    (coefficients ``co`` for the step ``dt / m``); ``omega`` receives the mean
    ``Omega`` of the rotors over ``dt``. The stages are joint states too
    (``work[6:9]``, their ``x`` written per stage, as is ``xz``'s, which is
    given back at the end), so the derivative reads them where they are.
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
    size = xz.size
    n = size - Z0
    if n == 0:
        return
    z = xz[Z0:]
    nu = work[2, :n]
    na = work[3, :n]
    nb = work[4, :n]
    nc = work[5, :n]
    fa = work[6, :size]
    fb = work[7, :size]
    fc = work[8, :size]
    x_to = work[9, 8:12]  # the sample's x, given back to xz at the end
    u0 = work[9, 0:2]  # the input at a stage's start, middle and end
    u1 = work[9, 2:4]
    u2 = work[9, 4:6]
    for i in range(Z0):
        x_to[i] = xz[i]
    a = fa[Z0:]
    b = fb[Z0:]
    c = fc[Z0:]
    lo = sl.servo_lo
    hi = sl.servo_hi
    hs = dt / m
    x0 = xz[:Z0]
    sn = math.sin(x_to[0])
    cn = math.cos(x_to[0])
    for j in range(m):
        tj = t0 + j * hs
        # the hold at the step's start, middle and end (sampled/controller.py, Hold)
        a0 = (tj - t0) / dt
        a1 = (tj + hs / 2 - t0) / dt
        a2 = (tj + hs - t0) / dt
        _held(x0, x_from, x_to, a0)
        _held(fa[:Z0], x_from, x_to, a1)
        _held(fb[:Z0], x_from, x_to, a1)
        _held(fc[:Z0], x_from, x_to, a2)
        _held(u0, seen_from, seen, a0)
        _held(u1, seen_from, seen, a1)
        _held(u2, seen_from, seen, a2)
        s0 = math.sin(x0[0])
        c0 = math.cos(x0[0])
        s1 = math.sin(fa[0])
        c1 = math.cos(fa[0])
        s2 = math.sin(fc[0])
        c2 = math.cos(fc[0])
        _nonlinear(lp, sl, tj, xz, u0, freeze, lo, hi, work, refs, nu, s0, c0, x_to, seen, sn, cn)
        etd_stage(co[1], co[2], z, nu, a)
        _nonlinear(
            lp, sl, tj + hs / 2, fa, u1, freeze, lo, hi, work, refs, na, s1, c1, x_to, seen, sn, cn
        )
        etd_stage(co[1], co[2], z, na, b)
        _nonlinear(
            lp, sl, tj + hs / 2, fb, u1, freeze, lo, hi, work, refs, nb, s1, c1, x_to, seen, sn, cn
        )
        etd_stage_c(co[1], co[2], a, nu, nb, c)
        _nonlinear(
            lp, sl, tj + hs, fc, u2, freeze, lo, hi, work, refs, nc, s2, c2, x_to, seen, sn, cn
        )
        etd_combine(co[0], co[3], co[4], co[5], z, nu, na, nb, nc, z)
    for i in range(Z0):
        xz[i] = x_to[i]


@scalar_kernel
def sampled_step(
    lp, sl, t, dt, y, first, held, st, head, w_cmd, scratch
):  # pragma: no cover - compiled
    """One sample (sampled.py ``SampledController.step``); state arrays updated in place.

    ``lp`` is the controller as a :class:`~drrs.fast.bundles.ClosedLoop`
    (its ``plant`` and ``theta_p`` unused; ``rates`` over ``xz``, zero on
    ``x_hat``), ``sl`` the sampling settings as a :class:`SampledLoop`.
    ``dt`` is the interval since the last sample (exactly ``sl.h`` on time;
    unused for the ``first``), ``held`` whether the last command saturated.
    ``w_cmd`` (2) receives the command; ``scratch`` is a :class:`Scratch`.
    Returns ``(finite, saturated, head)``: ``finite`` is False for a
    non-finite ``Omega`` (then ``w_cmd`` is NaN and only ``est``, ``x_hat``,
    ``z``, ``w_model`` and ``start`` changed, as in the reference), ``head``
    the new ring head.
    """
    h = sl.h
    rotor_limit = sl.rotor_limit
    est, xz, omega, w_model, start, pending = st
    work = scratch.work
    refs = scratch.refs
    n = xz.size - Z0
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
            co = scratch.co
            etd_coefficients(sl.rate_values, sl.rate_index, hs, co, scratch.tab)
            for i in range(n):
                z[i] = start[S_Z + i]
            w_model[0] = start[S_W]
            w_model[1] = start[S_W + 1]
            freeze_held = held and sl.anti_windup
            _advance(
                lp,
                sl,
                co,
                t - dt,
                dt,
                m,
                xz,
                start[S_XFROM : S_XFROM + 4],
                start[S_SEENFROM : S_SEENFROM + 2],
                start[S_SEEN : S_SEEN + 2],
                omega,
                w_model,
                start[S_WACT],
                start[S_WACT + 1],
                freeze_held,
                work,
                refs,
            )
            rf = scratch.rf
            foh_rate_filter(sl.bandwidth, sl.damping, dt, rf, scratch.mats)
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
    # the hold of the next advance starts at the last sample's x (this one's at the first)
    if not first:
        for i in range(4):
            start[S_XFROM + i] = xz[i]
    xz[0] = y[0]
    xz[1] = y[1]
    xz[2] = est[1]
    xz[3] = est[3]
    if first:
        for i in range(4):
            start[S_XFROM + i] = xz[i]
    # --- the command's rate through the same filter (controller.py, Command rate) ---
    if sl.filter_command:
        cr = refs[3]
        reference(t, lp.cmd, cr)
        if first:  # at rest, as the arm's rates
            est[10] = cr[0, 0]
            est[11] = 0.0
            est[12] = cr[0, 1]
            est[13] = 0.0
        else:
            ad = rf[:, 0:2]
            b0 = rf[:, 2]
            b1 = rf[:, 3]
            q0 = ad[0, 0] * est[10] + ad[0, 1] * est[11] + b0[0] * est[14] + b1[0] * cr[0, 0]
            q1 = ad[1, 0] * est[10] + ad[1, 1] * est[11] + b0[1] * est[14] + b1[1] * cr[0, 0]
            q2 = ad[0, 0] * est[12] + ad[0, 1] * est[13] + b0[0] * est[15] + b1[0] * cr[0, 1]
            q3 = ad[1, 0] * est[12] + ad[1, 1] * est[13] + b0[1] * est[15] + b1[1] * cr[0, 1]
            est[10] = q0
            est[11] = q1
            est[12] = q2
            est[13] = q3
        est[14] = cr[0, 0]
        est[15] = cr[0, 1]
        cr[1, 0] = est[11]
        cr[1, 1] = est[13]
    # --- the law ---
    om = work[9, 6:8]
    _law(t, xz, lp, sl, w_model, work, refs, om)
    # the state at this sample: where the next advance starts
    start[S_W] = w_model[0]
    start[S_W + 1] = w_model[1]
    for i in range(n):
        start[S_Z + i] = z[i]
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
    start[S_WACT] = wa0
    start[S_WACT + 1] = wa1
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
    # the input's hold starts at the last sample's (this one's at the first)
    start[S_SEENFROM] = f0 if first else start[S_SEEN]
    start[S_SEENFROM + 1] = f2 if first else start[S_SEEN + 1]
    start[S_SEEN] = f0
    start[S_SEEN + 1] = f2
    # --- actuator lag and one ETDRK4 step of z over the period (the prediction) ---
    _advance(
        lp,
        sl,
        sl.co,
        t,
        h,
        1,
        xz,
        start[S_XFROM : S_XFROM + 4],
        start[S_SEENFROM : S_SEENFROM + 2],
        start[S_SEEN : S_SEEN + 2],
        omega,
        w_model,
        wa0,
        wa1,
        saturated and sl.anti_windup,
        work,
        refs,
    )
    return True, saturated, head


# --- the whole sampled loop -------------------------------------------------------

#: Status codes of :func:`sampled_run`.
RUN_OK = 0
RUN_LIMIT = 1
RUN_NONFINITE_COMMAND = 2
RUN_NONFINITE_PLANT = 3


class SampledPlant(NamedTuple):
    """The plant side of :func:`sampled_run` (sampled/loop.py ``simulate_sampled``).

    ``theta``, ``consts``: the plant's ``Theta`` and packed effects
    (:func:`drrs.effects.packed_effects`); ``max_step``: the largest RK4
    substep [s]; ``noise_std`` [rad] and ``resolution`` [rad]: the encoders'
    noise and grid (:func:`drrs.effects.measure`); ``lag``, ``limit``: the
    rotors' time constant [s] and limit [rad/s] (the recorded speeds,
    :func:`drrs.effects.applied_rotor_speed`); ``phi_lim``: the pitch at
    which the run stops [rad].
    """

    theta: FloatArray
    consts: FloatArray
    max_step: float
    noise_std: float
    resolution: float
    lag: float
    limit: float
    phi_lim: float


@scalar_kernel
def _measure(s, plant, noise, out):  # pragma: no cover - compiled
    """Noisy, quantized angles of ``s`` into ``out`` (2): the kernel of the encoders.

    :func:`drrs.effects.sensor.encoder_angles` with ``plant``'s noise and
    grid; ``noise``: the sample's N(0, 1) draws.
    """
    encoder_angles(s[:2], plant.noise_std, plant.resolution, noise, out)


class RunRows(NamedTuple):
    """The rows :func:`sampled_run` records (sampled/loop.py ``rec.add``), one per row.

    ``t``; ``x`` (4): the plant state; ``w`` (2): the rotor speeds acting on
    the arm; ``theta`` (6): the law's ``Theta``; ``y`` (2): the measured
    angles; ``w_cmd`` (2): the command.
    """

    t: FloatArray
    x: FloatArray
    w: FloatArray
    theta: FloatArray
    y: FloatArray
    w_cmd: FloatArray


@scalar_kernel
def _record(rows, row, t, s, w_app, plant, xz, theta_at, lp, y, w_cmd):  # pragma: no cover
    """Row ``row`` of ``rows`` (a :class:`RunRows`): sampled/loop.py ``rec.add``."""
    rows.t[row] = t
    for i in range(4):
        rows.x[row, i] = s[i]
    for i in range(2):
        if plant.lag > 0.0:
            rows.w[row, i] = s[4 + i]
        else:
            rows.w[row, i] = min(max(w_app[i], -plant.limit), plant.limit)
        rows.y[row, i] = y[i]
        rows.w_cmd[row, i] = w_cmd[i]
    for i in range(6):
        rows.theta[row, i] = xz[theta_at + i] if theta_at >= 0 else lp.theta_c[i]


@allocating_kernel
def sampled_run(
    lp,
    sl,
    plant,
    k0,
    k1,
    n,
    times,
    nominal,
    every,
    noise,
    theta_at,
    tol,
    s,
    ring,
    state,
    st,
    y,
    rows,
    scratch,
):  # pragma: no cover - compiled
    """Samples ``k0 .. k1 - 1`` of the sampled loop (sampled/loop.py ``simulate_sampled``).

    At each sample the encoders are read (``noise[k]``: the sample's N(0, 1)
    draws), the controller steps (:func:`sampled_step`; given the sample's
    time, or ``k h`` if ``nominal``), the command computed ``ring.shape[0]``
    samples earlier acts, a row is recorded every ``every`` samples and at
    the last (``n``), and the plant (:func:`drrs.effects.dynamics.advance`)
    is integrated to the next sample (``times``, or ``k h`` if it is empty).
    ``tol`` is the controller's interval tolerance (relative to the period).

    ``s`` (6) is the plant's extended state, ``y`` (2) receives the last
    measured angles, ``rows`` (:class:`RunRows`) the rows, ``scratch`` is
    the step's :class:`Scratch`; ``state`` (float64) carries
    ``[row, head, ring_head, saturated, k, t_prev, status, stop, k_next]``
    between calls. ``st`` is the controller's :class:`StepState`, updated
    in place. The run
    ends at ``k1``, at ``n``, or with a status (``RUN_*``), whose time is
    ``state[7]``.
    """
    h = sl.h
    row = int(state[0])
    head = int(state[1])
    rh = int(state[2])
    held = state[3] > 0.0
    kc = int(state[4])
    t_prev = state[5]
    delay = ring.shape[0]
    w_cmd = np.empty(2)
    w_app = np.empty(2)
    s_new = np.empty(6)
    status = RUN_OK
    stop = 0.0
    k = k0
    while k < k1:
        t = k * h if times.size == 0 else times[k]
        _measure(s, plant, noise[k], y)
        tc = k * h if nominal else t
        first = kc == 0
        dt = h
        if not first:
            dt = tc - t_prev
            if abs(dt - h) <= tol * h:
                dt = h
        finite, saturated, new_head = sampled_step(
            lp,
            sl,
            tc,
            dt,
            y,
            first,
            held,
            st,
            head,
            w_cmd,
            scratch,
        )
        kc += 1
        t_prev = tc
        if finite:
            held = saturated
            head = new_head
        if not (math.isfinite(w_cmd[0]) and math.isfinite(w_cmd[1])):
            status = RUN_NONFINITE_COMMAND
            stop = t
            break
        if delay > 0:
            w_app[0] = ring[rh, 0]
            w_app[1] = ring[rh, 1]
            ring[rh, 0] = w_cmd[0]
            ring[rh, 1] = w_cmd[1]
            rh = (rh + 1) % delay
        else:
            w_app[0] = w_cmd[0]
            w_app[1] = w_cmd[1]
        if k % every == 0 or k == n:
            _record(rows, row, t, s, w_app, plant, st.xz, theta_at, lp, y, w_cmd)
            row += 1
        if k == n:
            k += 1
            break
        dtp = h if times.size == 0 else times[k + 1] - t
        if dtp > 0.0:
            m = max(1, math.ceil(dtp / plant.max_step - 1e-9))
            plant_advance(s, w_app, m, dtp / m, plant.theta, plant.consts, s_new)
        else:
            for i in range(6):
                s_new[i] = s[i]
        ok = True
        for i in range(6):
            if not math.isfinite(s_new[i]):
                ok = False
        if not ok:
            status = RUN_NONFINITE_PLANT
            stop = t
            break
        for i in range(6):
            s[i] = s_new[i]
        if abs(s[0]) >= plant.phi_lim:
            status = RUN_LIMIT
            stop = t + dtp
            _measure(s, plant, noise[k + 1], y)
            _record(rows, row, t + dtp, s, w_app, plant, st.xz, theta_at, lp, y, w_cmd)
            row += 1
            k += 1
            break
        k += 1
    state[0] = row
    state[1] = head
    state[2] = rh
    state[3] = 1.0 if held else 0.0
    state[4] = kc
    state[5] = t_prev
    state[6] = status
    state[7] = stop
    state[8] = k
