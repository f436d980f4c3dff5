"""The equation-error regression of a recording: signals, regressors, least squares, intervals.

The angles are differentiated by a Savitzky-Golay filter (a local cubic fit,
zero phase); the rotor speeds acting on the arm are the recorded commands
through the rotors' first-order lag (and the input delay), exactly between
writes. Each joint's equation of motion (:mod:`drrs.model` with the torques
of :mod:`drrs.effects`) is linear in its unknowns once written as below, so
each is a linear least-squares problem. Every column and the acceleration are
smoothed by the same filter, so that the filter's own averaging acts alike on
both sides of the equation.

Pitch (either plant)::

    ddphi_v = theta_v s c dphi_h^2 + T11 Om_a + T12 Om_b
              - (g/J2) sin(phi_v) - (b_v/J2) dphi_v - (c_v/J2) tanh(dphi_v/v_c) + d_v/J2

Yaw, gimbal (the momentum balance times ``c^2 + rho s^2``)::

    c^2 ddphi_h - 2 s c dphi_v dphi_h = -rho (s^2 ddphi_h + 2 s c dphi_v dphi_h)
              + c (T21 Om_a + T22 Om_b) + (-b_h dphi_h - c_h tanh(dphi_h/v_c) + d_h)/J3

Yaw, the paper's model::

    ddphi_h - tan(phi_v) dphi_v dphi_h = Theta1[1] tan(phi_v) dphi_v dphi_h
              + (T21 Om_a + T22 Om_b)/c + (-b_h dphi_h - c_h tanh(dphi_h/v_c) + d_h)/J3
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import oaconvolve

from drrs.fast.jit import scalar_kernel

FloatArray = NDArray[np.float64]

#: Unknowns of the pitch row, in column order (``_j2``: divided by J2).
PITCH_NAMES = ("theta_v", "T11", "T12", "gravity_j2", "viscous_j2", "coulomb_j2", "disturbance_j2")
#: Unknowns of the yaw row (``_j3``: divided by J3); the first is ``rho`` or ``Theta1[1]``.
YAW_NAMES = ("theta_h", "T21", "T22", "viscous_j3", "coulomb_j3", "disturbance_j3")
#: Quantile of the normal distribution for two-sided 95 % intervals.
Z95 = 1.959963984540054


@dataclass(frozen=True)
class Kernel:
    """The smoothing kernel ``K(tau) = (1 - (tau/T)^2)^3`` on ``|tau| <= T``, unit area, sampled.

    ``K`` and ``K'`` vanish at the ends, so the smoothed second derivative
    of a signal is the signal convolved with ``K''`` (integration by parts):
    the acceleration of the smoothed angles is the smoothed acceleration,
    with no derivative taken of the noisy samples.
    """

    h: float
    half: int  # samples on each side
    k0: FloatArray
    k1: FloatArray
    k2: FloatArray

    @classmethod
    def make(cls, h: float, seconds: float) -> Kernel:
        """The kernel of support about ``seconds`` at sample period ``h`` (at least 7 samples)."""
        m = max(3, round(seconds / (2 * h)))
        tt = m * h
        u = np.arange(-m, m + 1) * h / tt
        k0 = (1 - u * u) ** 3
        k1 = -6 * u * (1 - u * u) ** 2 / tt
        k2 = 6 * (1 - u * u) * (5 * u * u - 1) / tt**2
        area = float(k0.sum() * h)
        return cls(h=h, half=m, k0=k0 * h / area, k1=k1 * h / area, k2=k2 * h / area)

    @property
    def seconds(self) -> float:
        """The kernel's support ``2 T`` [s]."""
        return 2 * self.half * self.h

    def apply(self, x: FloatArray, which: int = 0) -> FloatArray:
        """``K * x`` (``which`` 0), ``K' * x`` (1) or ``K'' * x`` (2) per column, valid part."""
        k = (self.k0, self.k1, self.k2)[which]
        x2 = x.reshape(len(x), -1)
        out = oaconvolve(x2, k[:, None], mode="valid", axes=0)
        return out.reshape((out.shape[0], *x.shape[1:]))


@dataclass(frozen=True)
class Signals:
    """A recording's angles with pointwise rates, from a short :class:`Kernel`.

    ``angles`` and ``rates`` cover the samples ``short.half`` to
    ``n - short.half - 1``; they are the states the nonlinear terms are
    formed from, before the long kernel smooths the equation.
    """

    short: Kernel
    angles: FloatArray  # (m, 2) the recorded angles on those samples
    smooth_angles: FloatArray  # (m, 2)
    rates: FloatArray  # (m, 2)


def differentiate(y: FloatArray, short: Kernel) -> Signals:
    """Pointwise rates of the angles ``y`` (n, 2): ``K_s' * y`` (zero phase)."""
    m = short.half
    return Signals(
        short=short,
        angles=y[m : len(y) - m],
        smooth_angles=short.apply(y, 0),
        rates=short.apply(y, 1),
    )


@scalar_kernel
def _lagged(
    u: FloatArray, t_write: FloatArray, times: FloatArray, lag: float, out: FloatArray
) -> None:
    """The first-order lag's speed at ``times``, the command ``u[k]`` held from ``t_write[k]``.

    Both time arrays increase; the speed is 0 until the first write.
    """
    n = u.shape[0]
    k = -1  # the last write at or before the time
    w0 = 0.0  # the speed at that write
    w1 = 0.0
    h0 = 0.0  # the command held since it
    h1 = 0.0
    tk = times[0]
    for i in range(times.shape[0]):
        ti = times[i]
        while k + 1 < n and t_write[k + 1] <= ti:
            k += 1
            if lag > 0:
                a = math.exp(-(t_write[k] - tk) / lag)
                w0 = h0 + (w0 - h0) * a
                w1 = h1 + (w1 - h1) * a
            tk = t_write[k]
            h0 = u[k, 0]
            h1 = u[k, 1]
        if lag > 0:
            a = math.exp(-(ti - tk) / lag)
            out[i, 0] = h0 + (w0 - h0) * a
            out[i, 1] = h1 + (w1 - h1) * a
        else:
            out[i, 0] = h0
            out[i, 1] = h1


def rotor_speeds(
    times: FloatArray,
    t_write: FloatArray,
    w_cmd: FloatArray,
    *,
    lag: float,
    delay: int,
    limit: float,
) -> FloatArray:
    """The rotor speeds (m, 2) at ``times`` under the recorded commands.

    Command ``k`` reaches the rotors ``delay`` writes later, clipped to
    ``limit``, and is held from that write's time ``t_write`` to the next;
    the speed follows it with the first-order lag ``lag`` (0: at once),
    exactly between the times (the rotors start at rest). A write at a time
    counts as done at that time.
    """
    n = len(w_cmd)
    u = np.zeros_like(w_cmd)
    if delay < n:
        u[delay:] = w_cmd[: n - delay]
    if math.isfinite(limit):
        u = np.clip(u, -limit, limit)
    out = np.empty((len(times), 2))
    _lagged(
        np.ascontiguousarray(u),
        np.ascontiguousarray(t_write, dtype=float),
        np.ascontiguousarray(times, dtype=float),
        float(lag),
        out,
    )
    return out


def regressors(
    sig: Signals, om: FloatArray, kernel: Kernel, *, plant: str, coulomb_velocity: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(X_v, y_v, X_h, y_h)``: the two rows smoothed by ``kernel``.

    ``om`` (n, 2) is ``Omega`` at every recorded sample. Each side of each
    equation is ``K * (term)``, ``K`` the long kernel: a term linear in the
    angles as the angles through ``K'`` or ``K''`` (no noisy derivative), a
    term with rates formed pointwise from :class:`Signals` first. The gimbal's
    yaw row is its momentum balance, both rate terms exact derivatives::

        d/dt(c^2 dphi_h) + rho d/dt(s^2 dphi_h) = c Theta2[1] Omega + tau_h / J3
    """
    m = sig.short.half
    n = len(om)
    y = sig.angles
    pv = sig.smooth_angles[:, 0]
    dv, dh = sig.rates[:, 0], sig.rates[:, 1]
    s, c = np.sin(pv), np.cos(pv)
    om = om[m : n - m]
    kk = kernel.apply
    one = np.ones(len(pv) - 2 * kernel.half)
    xv = np.column_stack(
        [
            kk(s * c * dh**2),
            kk(om[:, 0]),
            kk(om[:, 1]),
            -kk(np.sin(y[:, 0])),
            -kk(y[:, 0], 1),
            -kk(np.tanh(dv / coulomb_velocity)),
            one,
        ]
    )
    yv = kk(y[:, 0], 2)
    fric_h = [-kk(y[:, 1], 1), -kk(np.tanh(dh / coulomb_velocity)), one]
    if plant == "gimbal":
        xh = np.column_stack([-kk(s * s * dh, 1), kk(c * om[:, 0]), kk(c * om[:, 1]), *fric_h])
        yh = kk(c * c * dh, 1)
    else:
        tn = s / c
        xh = np.column_stack([kk(tn * dv * dh), kk(om[:, 0] / c), kk(om[:, 1] / c), *fric_h])
        yh = kk(y[:, 1], 2) - kk(tn * dv * dh)
    return xv, yv, xh, yh
