"""The supervisor of ``robust``: its identification phase, as compiled kernels.

:func:`excitation` is the rotor input of the identification phase (the
rotating input of growing amplitude, or the pulse across the pitch's row,
:func:`pulse`); :func:`derivative_sc` is the derivative of ``robust``'s
whole state: the estimator's
(:func:`drrs.estimation.least_squares.estimator_derivative`), then the
supervisor's head (the clocks, the log amplitude, the starting state and a
moving start's baseline) and the switch to the closed loop. The rules are
those of :class:`drrs.control.robust.RobustController`, whose methods pack
the state and call these kernels; the closed loop's law is the IOL law.

Joint state ``y`` of the closed loop: plant ``x`` (4), then the controller's
``z`` (:data:`drrs.layout.ROBUST_Y`): servo ``q`` (2), closed-loop clock,
measured clock, log amplitude, the state at the start (4), the
identification's clock, the baseline of a moving start (4), then the
estimator. The gains travel as one float64 array, laid out by
:data:`drrs.layout.ROBUST_GAINS`; the offsets below are derived from
:mod:`drrs.layout`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from drrs.estimation.least_squares import estimator_derivative, solve_row
from drrs.estimation.regression import ANCHOR, ENERGY, THETA, row_data
from drrs.fast.jit import inline_kernel, scalar_kernel
from drrs.layout import ROBUST_GAINS, ROBUST_Y

FloatArray = NDArray[np.float64]

#: During the warm-up (:attr:`~drrs.control.robust.RobustController.t_warm`) the
#: starting state follows the measured one at this many times ``1 / t_warm``
#: [-]: within ``exp(-5)`` of it at the warm-up's end.
WARM_TRACKING = 5.0

# the supervisor's fields of the joint state y (plant x first), drrs.layout.ROBUST_Y
Q = ROBUST_Y.start("q")
RUN = ROBUST_Y.start("run")
MEAS = ROBUST_Y.start("meas")
LOGA = ROBUST_Y.start("loga")
POSE = ROBUST_Y.start("pose")  # the state at the start (4)
AGE = ROBUST_Y.start("age")  # the identification's clock
BASE = ROBUST_Y.start("base")  # the baseline of a moving start (4)

# the supervisor's gains, drrs.layout.ROBUST_GAINS
G_LOG_A_MAX = ROBUST_GAINS.start("log_a_max")
G_RHO = ROBUST_GAINS.start("rho")
G_FREQUENCY = ROBUST_GAINS.start("frequency")
G_RATE_MEASURABLE = ROBUST_GAINS.start("rate_measurable")
G_ANGLE_SAFE = ROBUST_GAINS.start("angle_safe")
G_YAW_SAFE = ROBUST_GAINS.start("yaw_safe")
G_YAW_RATE_SAFE = ROBUST_GAINS.start("yaw_rate_safe")
G_MEASURE_PITCH = ROBUST_GAINS.start("measure_pitch")
G_T_HOLD = ROBUST_GAINS.start("t_hold")
G_SETTLE_TOL = ROBUST_GAINS.start("settle_tol")
G_NOISE_ENERGY = ROBUST_GAINS.start("noise_energy")
G_PULSE_RATIO = ROBUST_GAINS.start("pulse_ratio")
G_PULSE_GAIN = ROBUST_GAINS.start("pulse_gain")
G_PULSE_HOLD = ROBUST_GAINS.start("pulse_hold")
G_T_WARM = ROBUST_GAINS.start("t_warm")
G_MOVING_RATE = ROBUST_GAINS.start("moving_rate")
G_MOVING_BANDWIDTH = ROBUST_GAINS.start("moving_bandwidth")
G_PULSE_QUIET = ROBUST_GAINS.start("pulse_quiet")
N_GAINS = ROBUST_GAINS.size


@scalar_kernel
def excitation(t: float, y: FloatArray, g: FloatArray, om: FloatArray) -> None:  # pragma: no cover
    """Rotor input ``Omega`` of the identification phase at ``t`` into ``om`` (2).

    The rotating input ``a [cos wt, sin wt]``, ``a = exp(min(loga, log a_max))``;
    once the response has been measurable for ``t_hold``, where the pitch's row
    of ``Theta2_hat`` is ``pulse_ratio`` times the yaw's, or before any estimate
    (:func:`pulse`), the pulse across the pitch's row instead::

        Omega = a_p sin(w tau) n,   a_p = min(a ratio pulse_gain, a_max),
        tau = meas - t_hold - pulse_quiet (0 before)

    and, where there is an estimate (its yaw row ``h`` not 0), ``a_p`` at most
    ``yaw_rate_safe w / |h|``: by the estimate, a yaw swing at its rate bound;
    plus, with ``pulse_hold`` ``w_c > 0``, the pitch's hold along its row ``p``
    (:func:`pitch_row`): ``p v_p / |p|^2``, ``v_p = -w_c^2 (phi_v - phi_v0) - 2 w_c dphi_v``.
    """
    a = math.exp(min(y[LOGA], g[G_LOG_A_MAX]))
    if y[MEAS] >= g[G_T_HOLD]:
        on, n0, n1, ratio = pulse(y, g)
        if on:
            q0, q1 = pitch_row(y, g)
            nq = q0 * q0 + q1 * q1
            w = g[G_FREQUENCY]
            ap = min(a * ratio * g[G_PULSE_GAIN], math.exp(g[G_LOG_A_MAX]))
            if y[THETA + 4] != 0.0 or y[THETA + 5] != 0.0:
                # no faster a yaw swing than its rate bound, by the estimate
                ap = min(ap, g[G_YAW_RATE_SAFE] * w * ratio / math.sqrt(nq))
            tau = y[MEAS] - g[G_T_HOLD] - g[G_PULSE_QUIET]
            sn = math.sin(w * tau) if tau > 0.0 else 0.0
            om[0] = n0 * ap * sn
            om[1] = n1 * ap * sn
            wc = g[G_PULSE_HOLD]
            if wc > 0.0:  # the pitch held along its estimated row
                vp = -wc * wc * (y[0] - y[POSE]) - 2.0 * wc * y[2]
                om[0] += q0 * vp / nq
                om[1] += q1 * vp / nq
            return
    wt = g[G_FREQUENCY] * t
    om[0] = a * math.cos(wt)
    om[1] = a * math.sin(wt)


@inline_kernel
def pitch_row(y: FloatArray, g: FloatArray) -> tuple[float, float]:  # pragma: no cover
    """The pitch's row ``p`` of ``Theta2`` the pulse goes across.

    That of ``Theta2_hat``; where there is no estimate yet (its yaw row is
    still 0: the yaw's answer is below the noise, and no solution with an
    invertible ``Theta2`` exists), the pitch row's own least-squares solution
    (:func:`~drrs.estimation.least_squares.solve_row` without the anchor),
    which the pitch's answer alone determines; ``(0, 0)`` where it fails.
    """
    if y[THETA + 4] != 0.0 or y[THETA + 5] != 0.0:
        return y[THETA + 2], y[THETA + 3]
    ok, _, p0, p1 = solve_row(row_data(y, 0, g), 0, g, False, 0.0, 0.0, 0.0)
    if not ok:
        return 0.0, 0.0
    return p0, p1


@inline_kernel
def pulse(y: FloatArray, g: FloatArray) -> tuple[bool, float, float, float]:  # pragma: no cover
    """``(on, n0, n1, ratio)``: the pulse across the pitch's row of ``Theta2_hat``.

    For the pitch's row ``p`` (:func:`pitch_row`) and the yaw's ``h`` of
    ``Theta2_hat``: on where ``h != 0`` and ``|p| >= pulse_ratio |h|``, with
    the direction ``n = [-p1, p0] / |p|`` (normal to ``p``: by the estimate
    it leaves the pitch alone) and the ratio ``|p| / |h|``; and where there is
    no estimate yet (``h = 0``, the yaw below the noise) but a pitch row, with
    a finite ``pulse_ratio``: on, with the ratio ``pulse_ratio``.
    """
    ratio = g[G_PULSE_RATIO]
    if not math.isfinite(ratio):
        return False, 0.0, 0.0, 0.0
    p0, p1 = pitch_row(y, g)
    npn = math.hypot(p0, p1)
    nh = math.hypot(y[THETA + 4], y[THETA + 5])
    if nh == 0.0 and npn > 0.0:
        return True, -p1 / npn, p0 / npn, ratio  # the yaw has not answered yet
    if not (nh > 0.0 and npn >= ratio * nh):
        return False, 0.0, 0.0, 0.0
    return True, -p1 / npn, p0 / npn, npn / nh


@scalar_kernel
def derivative(
    y: FloatArray, om: FloatArray, g: FloatArray, out: FloatArray
) -> None:  # pragma: no cover
    """``dz/dt`` of ``robust``'s state into ``out[4:]`` (:func:`derivative_sc`).

    ``out[4:6]`` must already hold the servo's ``dq`` of the closed loop
    (``r - y`` for a step, 0 otherwise), as :func:`drrs.fast.kernels.nonlinear`
    computes it; it is zeroed here while the loop is open.
    """
    derivative_sc(y, om, g, out, math.sin(y[0]), math.cos(y[0]))


@scalar_kernel
def derivative_sc(
    y: FloatArray, om: FloatArray, g: FloatArray, out: FloatArray, s: float, c: float
) -> None:  # pragma: no cover - compiled
    """:func:`derivative` given ``s, c = sin, cos`` of the pitch ``y[0]`` (the caller has them).

    The estimator's rates (:func:`~drrs.estimation.least_squares.estimator_derivative`)
    on ``y`` and ``om``, then the supervisor's. In closed loop (``run > 0``)
    the clock runs and a row whose energy is below ``noise_energy`` holds its
    entries of ``Theta_hat`` and the anchor (the dead zone). In the
    identification phase the servo is at rest and, after the warm-up
    (``t_warm``, while the starting state follows the measured one), the
    response is measured from the starting state (or from a moving start's
    baseline):

    * ``unsafe`` (an angle past its bound): the log amplitude decays at ``-rho``;
    * not yet measured: it grows at ``rho`` up to ``log a_max``;
    * measured (the rates' change reaches ``rate_measurable``; with
      ``measure_pitch`` the pitch's, a bound, the largest amplitude, the
      yaw's rate bound or a swing's amplitude): the measured clock runs;
    * the loop closes (``run`` starts) once measured for ``t_hold`` (and a
      pulse's quiet start and half turn), where the target is accepted and
      ``|Theta2_hat - Theta2_target| <= settle_tol |Theta2_target|``.
    """
    has_target, sol = estimator_derivative(y, om, g, out, s, c)

    # --- the identification's head ---
    ne = g[G_NOISE_ENERGY]
    out[MEAS] = 0.0
    out[LOGA] = 0.0
    out[AGE] = 0.0
    for i in range(4):
        out[POSE + i] = 0.0
        out[BASE + i] = 0.0
    if y[RUN] > 0.0:
        out[RUN] = 1.0
        if ne > 0.0:
            for k in range(2):  # a quiet row holds its Theta_hat and anchor entries
                if y[ENERGY + k] < ne:
                    for i in (k, 2 + 2 * k, 3 + 2 * k):
                        out[THETA + i] = 0.0
                        out[ANCHOR + i] = 0.0
        return
    out[Q] = 0.0
    out[Q + 1] = 0.0
    out[RUN] = 0.0
    p0 = POSE
    out[AGE] = 1.0
    warm = y[AGE] < g[G_T_WARM]
    moving = False
    if warm:  # the starting state follows the settling rate estimates
        k = WARM_TRACKING / g[G_T_WARM]
        for i in range(4):
            out[POSE + i] = k * (y[i] - y[POSE + i])
            out[BASE + i] = k * (y[i] - y[BASE + i])
    else:
        # a moving start is measured from the baseline of the arm's own motion;
        # with the pitch's test it follows the arm from rest too (for the swings)
        moving = max(abs(y[POSE + 2]), abs(y[POSE + 3])) >= g[G_MOVING_RATE]
        if moving or g[G_MEASURE_PITCH] > 0.0:
            wb = g[G_MOVING_BANDWIDTH]
            for i in range(4):
                out[BASE + i] = wb * (y[i] - y[BASE + i])
        if moving:
            p0 = BASE
    dv = abs(y[2] - y[p0 + 2])
    dh = abs(y[3] - y[p0 + 3])
    unsafe = abs(y[0] - y[p0]) > g[G_ANGLE_SAFE] or abs(y[1] - y[p0 + 1]) > g[G_YAW_SAFE]
    if warm:
        dv = 0.0
        dh = 0.0
        unsafe = False
    if g[G_MEASURE_PITCH] > 0.0:
        answered = dv >= g[G_RATE_MEASURABLE] or unsafe or y[LOGA] >= g[G_LOG_A_MAX]
        answered = answered or dh >= g[G_YAW_RATE_SAFE]
        if not (warm or moving):
            # the swings' amplitudes at the excitation's frequency (``measure``)
            w = g[G_FREQUENCY]
            sv = math.hypot(y[2] - y[BASE + 2], w * (y[0] - y[BASE]))
            sh = math.hypot(y[3] - y[BASE + 3], w * (y[1] - y[BASE + 1]))
            answered = answered or sv >= g[G_RATE_MEASURABLE] or sh >= g[G_YAW_RATE_SAFE]
    else:
        answered = math.hypot(dv, dh) >= g[G_RATE_MEASURABLE]
    measured = y[MEAS] > 0.0 or answered
    if unsafe:
        out[LOGA] = -g[G_RHO]
    elif not measured and y[LOGA] < g[G_LOG_A_MAX]:
        out[LOGA] = g[G_RHO]
    if measured:
        out[MEAS] = 1.0
    ready = y[MEAS] >= g[G_T_HOLD] and has_target
    if ready and y[MEAS] < g[G_T_HOLD] + g[G_PULSE_QUIET] + math.pi / g[G_FREQUENCY]:
        ready = not pulse(y, g)[0]  # a pulse's half turn is not over yet
    if ready:
        err2 = 0.0
        nrm2 = 0.0
        for i in range(2, 6):
            dv = y[THETA + i] - sol[i]
            err2 += dv * dv
            nrm2 += sol[i] * sol[i]
        if math.sqrt(err2) <= g[G_SETTLE_TOL] * math.sqrt(nrm2):
            out[RUN] = 1.0
