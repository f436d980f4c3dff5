"""Outer loops for the linearized plant ``ddxi = v`` (paper sec. 3.1).

After input-output linearization each angle is a double integrator,
``dx = A_c x + B_c v``, ``y = C_c x``. Two outer loops are used:

* constant commands: the integral servo ``dq = r - y``, ``v = -K6 [x; q]``,
  with ``K6`` the LQR gain of the augmented pair ``(A6, B6)``;
* time-varying commands: ``v = -K4 (x - x_d) + ddr``, ``x_d = [r, dr]``, with
  ``K4`` the LQR gain of ``(A_c, B_c)``. This is the paper's
  ``v = K (x - x_d) + B_c^T dx_d`` with ``K = -K4``; the paper only says
  "same setting", so ``Q = 10 I4, R = I2`` is used by default.

On a rig two things are added (:func:`rig_gain`): the rotors' first-order lag
``tau``, with which the acceleration the rotors produce, ``a``, follows the
commanded one ``v`` as ``tau da = v - a``, so each axis becomes a triple
chain ``[y, dy, a]``; and the integral of the tracking error also under a
time-varying command, which rejects the torques the law does not model
(gravity, friction, disturbances) at low frequency.

The loops' ``v`` is the compiled kernel :func:`outer_v`, which
:meth:`drrs.control.base.OuterLoop.v` calls from Python, as the compiled
closed loops (:mod:`drrs.fast`) do.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from drrs.checks import check_lag, check_weights
from drrs.fast.jit import inline_kernel

FloatArray = NDArray[np.float64]

A_C = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
B_C = np.vstack([np.zeros((2, 2)), np.eye(2)])
C_C = np.hstack([np.eye(2), np.zeros((2, 2))])


def lqr(a: FloatArray, b: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
    """Continuous-time LQR gain ``K = R^-1 B^T S`` (``u = -K x``).

    ``S`` solves ``A^T S + S A - S B R^-1 B^T S + Q = 0`` (SciPy's CARE solver).
    """
    s = scipy.linalg.solve_continuous_are(a, b, q, r)
    return np.asarray(np.linalg.solve(r, b.T @ s), dtype=float)


def augmented_pair() -> tuple[FloatArray, FloatArray]:
    """``(A6, B6)`` of ``[x; q]`` with ``dq = r - C_c x`` (``r`` enters as a disturbance)."""
    a6 = np.block([[A_C, np.zeros((4, 2))], [-C_C, np.zeros((2, 2))]])
    b6 = np.vstack([B_C, np.zeros((2, 2))])
    return a6, b6


@lru_cache(maxsize=64)
def servo_gain(q_weight: float = 10.0, r_weight: float = 1.0) -> FloatArray:
    """``K6`` (2, 6) of the integral servo, LQR with ``Q = q I6``, ``R = r I2``.

    With the paper's ``Q = 10 I6, R = I2`` it is
    ``[[6.333, 0, 4.761, 0, -3.162, 0], [0, 6.333, 0, 4.761, 0, -3.162]]``.
    """
    q_weight, r_weight = check_weights(q_weight, r_weight)
    a6, b6 = augmented_pair()
    return _frozen(lqr(a6, b6, q_weight * np.eye(6), r_weight * np.eye(2)))


@lru_cache(maxsize=64)
def tracking_gain(q_weight: float = 10.0, r_weight: float = 1.0) -> FloatArray:
    """``K4`` (2, 4) of the tracking law, LQR of ``(A_c, B_c)``, ``Q = q I4``, ``R = r I2``.

    Per axis this is the double integrator, whose gain is known in closed form:
    ``[sqrt(q/r), sqrt(q/r + 2 sqrt(q/r))]``.
    """
    q_weight, r_weight = check_weights(q_weight, r_weight)
    return _frozen(lqr(A_C, B_C, q_weight * np.eye(4), r_weight * np.eye(2)))


def lag_augmented_pair(tau: float) -> tuple[FloatArray, FloatArray]:
    """``(A8, B8)`` of ``[x; a; q]`` with ``tau da = v - a`` and ``dq = r - C_c x``.

    ``x = [y, dy]`` (4), ``a`` (2) the acceleration the rotors produce, ``q``
    (2) the integral; ``v`` the commanded acceleration. ``tau > 0``.
    """
    a8 = np.zeros((8, 8))
    a8[0:2, 2:4] = np.eye(2)  # dy
    a8[2:4, 4:6] = np.eye(2)  # ddy = a
    a8[4:6, 4:6] = -np.eye(2) / tau
    a8[6:8, 0:2] = -np.eye(2)
    b8 = np.zeros((8, 2))
    b8[4:6] = np.eye(2) / tau
    return a8, b8


@lru_cache(maxsize=64)
def rig_gain(q_weight: float = 10.0, r_weight: float = 1.0, tau: float = 0.0) -> FloatArray:
    """Gain of the rig's outer loop: ``(2, 6)`` on ``[x; q]``, or ``(2, 8)`` on ``[x; a; q]``.

    ``tau = 0``: the servo gain ``K6`` (:func:`servo_gain`). ``tau > 0``: the
    LQR gain of :func:`lag_augmented_pair` with ``Q = diag(q I4, 0 I2, q I2)``
    (the same weights as ``K6`` on angles, rates and integral; none on
    ``a``), ``R = r I2``. As ``tau -> 0`` it tends to ``[K6_x, 0, K6_q]``.

    Raises
    ------
    ConfigError
        For weights outside :data:`drrs.checks.WEIGHT_RANGE` (or their ratio
        outside :data:`drrs.checks.WEIGHT_RATIO`), or a ``tau`` neither 0 nor
        in :data:`drrs.checks.LAG_RANGE`: there the Riccati equation is not
        well posed.
    """
    q_weight, r_weight = check_weights(q_weight, r_weight)
    if check_lag("lag", tau) == 0.0:
        return servo_gain(q_weight, r_weight)
    a8, b8 = lag_augmented_pair(tau)
    q = q_weight * np.diag([1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0])
    return _frozen(lqr(a8, b8, q, r_weight * np.eye(2)))


def _frozen(a: FloatArray) -> FloatArray:
    # cached results are shared: make them read-only
    a.setflags(write=False)
    return a


# --- the outer loops' v ---------------------------------------------------------------

#: Half-width [s] of the central difference of ``ddr`` giving the command's jerk.
JERK_STEP = 1e-4


@inline_kernel
def jerk_interval(t: float, step: float) -> tuple[float, float, float]:
    """``(hi, lo, span)``: the times of the central difference of ``ddr`` giving the jerk.

    ``hi = t + step``, ``lo = max(t - step, 0)`` (a command starts at 0),
    ``span = hi - lo``; the jerk is ``(ddr(hi) - ddr(lo)) / span``
    (:func:`outer_v`).
    """
    hi = t + step
    lo = max(t - step, 0.0)
    return hi, lo, hi - lo


@inline_kernel
def outer_v(
    x: FloatArray,
    q: FloatArray,
    ref: FloatArray,
    constant: bool,
    k6: FloatArray,
    k4: FloatArray,
    from_zero: bool,
    lag: float,
    k8: FloatArray,
    integral_tracking: bool,
    a: FloatArray,
    ddr_hi: FloatArray,
    ddr_lo: FloatArray,
    span: float,
    observer: bool,
    d: FloatArray,
) -> tuple[float, float]:
    """The outer loop's desired acceleration ``v = (v_v, v_h)`` [rad/s^2].

    ``x`` is the state (4; more entries are ignored), ``q`` the servo
    integrator (2), ``ref`` (3, 2) the command's ``r, dr, ddr`` at the time,
    ``constant`` whether the command is constant. With the tracking error
    ``e = x - [r, dr]`` (``e = x`` for a constant command)::

        constant command:          v = -K6 [e; q]
        tracking:                  v = -K4 e + ddr
        tracking with integral:    v = -K6 [e; q] + ddr
        with a rotor lag:          v = -K8 [e; a_e; q] (+ ddr + lag dddr while tracking)

    ``K6``, ``K4``, ``K8``: :func:`servo_gain`, :func:`tracking_gain`,
    :func:`rig_gain` (``k8`` is read only with ``lag > 0``; ``q`` counts
    as 0 while tracking without ``integral_tracking``). With a lag, ``a``
    (2) is the acceleration the rotors produce now, ``a_e = a + d_hat``
    (``- ddr`` while tracking), and ``dddr = (ddr_hi - ddr_lo) / span`` the
    command's jerk by a central difference (:func:`jerk_interval`;
    ``ddr_hi``, ``ddr_lo``, ``span`` are read only with a lag while
    tracking). With an ``observer``, ``d`` (4) is the estimate ``[d_hat,
    dd_hat]`` of the acceleration the model does not explain
    (:class:`~drrs.control.disturbance.DisturbanceObserver`), and ``d_hat``
    (with a lag, ``d_hat + lag dd_hat``) is taken off ``v``.

    ``from_zero`` chooses how ``-K6 [e; q]`` is negated: ``0 - s`` (the
    paper's loops, compiled as a running subtraction from 0) or ``-s``;
    the two differ only in the sign of an exactly zero ``v`` (``+0`` and
    ``-0``).
    """
    if constant:
        e0, e1, e2, e3 = x[0], x[1], x[2], x[3]
    else:
        e0 = x[0] - ref[0, 0]
        e1 = x[1] - ref[0, 1]
        e2 = x[2] - ref[1, 0]
        e3 = x[3] - ref[1, 1]
    q0 = q[0]
    q1 = q[1]
    if not constant and not integral_tracking:
        q0 = 0.0
        q1 = 0.0
    if lag > 0.0:
        a0 = a[0]
        a1 = a[1]
        if observer:
            a0 += d[0]
            a1 += d[1]
        if not constant:
            a0 -= ref[2, 0]
            a1 -= ref[2, 1]
        v0 = -(
            (k8[0, 0] * e0 + k8[0, 1] * e1 + k8[0, 2] * e2 + k8[0, 3] * e3)
            + (k8[0, 4] * a0 + k8[0, 5] * a1)
            + (k8[0, 6] * q0 + k8[0, 7] * q1)
        )
        v1 = -(
            (k8[1, 0] * e0 + k8[1, 1] * e1 + k8[1, 2] * e2 + k8[1, 3] * e3)
            + (k8[1, 4] * a0 + k8[1, 5] * a1)
            + (k8[1, 6] * q0 + k8[1, 7] * q1)
        )
        if not constant:
            v0 += ref[2, 0] + lag * ((ddr_hi[0] - ddr_lo[0]) / span)
            v1 += ref[2, 1] + lag * ((ddr_hi[1] - ddr_lo[1]) / span)
    elif constant or integral_tracking:
        s0 = (k6[0, 0] * e0 + k6[0, 1] * e1 + k6[0, 2] * e2 + k6[0, 3] * e3) + (
            k6[0, 4] * q0 + k6[0, 5] * q1
        )
        s1 = (k6[1, 0] * e0 + k6[1, 1] * e1 + k6[1, 2] * e2 + k6[1, 3] * e3) + (
            k6[1, 4] * q0 + k6[1, 5] * q1
        )
        if from_zero:
            v0 = 0.0 - s0
            v1 = 0.0 - s1
        else:
            v0 = -s0
            v1 = -s1
        if not constant:
            v0 += ref[2, 0]
            v1 += ref[2, 1]
    else:
        v0 = -(k4[0, 0] * e0 + k4[0, 1] * e1 + k4[0, 2] * e2 + k4[0, 3] * e3) + ref[2, 0]
        v1 = -(k4[1, 0] * e0 + k4[1, 1] * e1 + k4[1, 2] * e2 + k4[1, 3] * e3) + ref[2, 1]
    if observer:
        v0 -= d[0]
        v1 -= d[1]
        if lag > 0.0:
            v0 -= lag * d[2]
            v1 -= lag * d[3]
    return v0, v1
