"""Rate estimation: the state of the arm from its sampled encoder angles.

A rig measures the two angles only; a :class:`RateEstimator` turns the
samples into the state ``[phi_v, phi_h, dphi_v, dphi_h]`` the controller
needs. :class:`FilteredDifferentiator` (the default) differentiates each
angle through a second-order filter, discretized exactly;
:class:`MeasuredRates` takes the rates as measured (analysis only).
:func:`angle_error_bound` is the size of the angle error a rig's encoders
make, which an estimator turns into rate noise (:meth:`RateEstimator.rate_noise`).
"""

from __future__ import annotations

import dataclasses
import functools
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from drrs.checks import check_positive
from drrs.effects import RigEffects
from drrs.errors import ConfigError
from drrs.fast.jit import scalar_kernel

FloatArray = NDArray[np.float64]


class RateEstimator(ABC):
    """Estimates the state ``[phi_v, phi_h, dphi_v, dphi_h]`` from sampled measurements.

    The estimator's state is an explicit vector: ``init(y0, h) -> e0`` and
    ``update(e, y, h) -> (x_hat, e)``, ``h`` being the sample period [s].
    """

    #: True if the estimator needs the rates in the measurement (analysis only).
    measures_rates: bool = False

    #: True if :meth:`filter_input` returns samples of a continuous signal (a
    #: low-pass of the input), False if the input held over the last period.
    smooth_input: ClassVar[bool] = False

    @abstractmethod
    def init(self, y0: FloatArray, h: float) -> FloatArray:
        """Initial estimator state from the first measurement (plant assumed at rest)."""

    def rate_noise(self, angle_error: float) -> float:
        """Size of the rate error [rad/s] caused by an angle error of ``angle_error`` [rad].

        An estimator that does not know it returns 0 (no noise floor).
        """
        return 0.0

    def delay(self) -> float:
        """Delay [s] of the rate estimate behind the true rate at low frequency (0: none)."""
        return 0.0

    @abstractmethod
    def update(self, e: FloatArray, y: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
        """Take the measurement ``y`` taken one period after the last; return ``(x_hat, e)``."""

    def filter_input(self, e: FloatArray, u: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
        """The input ``u`` (2,), held over the last period, seen through the rates' low-pass.

        Returns ``(u_f, e)``: ``u_f`` is ``u`` filtered by the low-pass part of
        the rate estimate (the rate estimate is that low-pass of the true
        rate), so that a regression of the estimated rates on ``u_f`` has input
        and response with the same phase. The default (no low-pass) is ``u``.
        """
        return np.asarray(u, dtype=float).copy(), e


@scalar_kernel
def foh_block(bandwidth: float, damping: float, h: float, m: FloatArray) -> None:
    """The differentiator's system augmented with the sample and its slope, times ``h``, into ``m``.

    Per angle the filter's state ``s = [p, v]`` follows ``ds = A s + b u``
    with ``A = [[0, 1], [-wf^2, -2 zeta wf]]``, ``b = [0, wf^2]``; under a
    first-order hold ``u`` is linear over the interval, ``du/dt`` constant,
    so ``[s, u, du/dt]`` follows the 4 x 4 system::

        M = [[A, b, 0],
             [0, 0, 1],
             [0, 0, 0]]

    ``m`` (4, 4) receives ``M h``; its exponential is the interval's map.
    """
    for i in range(4):
        for j in range(4):
            m[i, j] = 0.0
    m[0, 1] = h
    m[1, 0] = -(bandwidth**2) * h
    m[1, 1] = -2.0 * damping * bandwidth * h
    m[1, 2] = bandwidth**2 * h
    m[2, 3] = h


@scalar_kernel
def foh_from_exponential(e: FloatArray, h: float, out: FloatArray) -> None:
    """``[Ad (2, 2), b0, b1]`` into ``out`` (2, 4) from ``e = exp(M h)`` (:func:`foh_block`).

    With ``u`` from ``u_{k-1}`` to ``u_k`` over ``h``, ``u(0) = u_{k-1}`` and
    ``du/dt = (u_k - u_{k-1}) / h``, so ``s_k = Ad s_{k-1} + g0 u_{k-1} +
    g1 (u_k - u_{k-1})`` with ``Ad = e[:2, :2]``, ``g0 = e[:2, 2]``, ``g1 =
    e[:2, 3] / h``: ``b0 = g0 - g1``, ``b1 = g1``.
    """
    for i in range(2):
        g1 = e[i, 3] / h
        out[i, 0] = e[i, 0]
        out[i, 1] = e[i, 1]
        out[i, 2] = e[i, 2] - g1
        out[i, 3] = g1


@scalar_kernel
def _matmul4(a: FloatArray, b: FloatArray, out: FloatArray) -> None:
    """``out = a @ b`` for 4 x 4 matrices (``out`` distinct from both)."""
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(4):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc


@scalar_kernel
def expm4(a: FloatArray, out: FloatArray, w1: FloatArray, w2: FloatArray) -> None:
    """``out = exp(a)`` of a 4 x 4 matrix: scaling and squaring of its Taylor series.

    ``a`` is halved ``s`` times until its infinity norm is at most 1/2, the
    Taylor series of degree 18 is summed by Horner's rule, and the result
    squared ``s`` times. ``w1``, ``w2``: 4 x 4 scratch.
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


@scalar_kernel
def foh_rate_filter(
    bandwidth: float, damping: float, h: float, out: FloatArray, mats: FloatArray
) -> None:
    """The rate filter's discretization ``[Ad (2, 2), b0, b1]`` for an interval ``h`` into ``out``.

    :func:`foh_block`, its exponential by :func:`expm4`, then
    :func:`foh_from_exponential`. ``mats`` is scratch of shape ``(4, 4, 4)``.
    """
    m = mats[0]
    foh_block(bandwidth, damping, h, m)
    e = mats[1]
    expm4(m, e, mats[2], mats[3])
    foh_from_exponential(e, h, out)


@functools.lru_cache(maxsize=32)
def _foh_filter(bandwidth: float, damping: float, h: float) -> tuple[FloatArray, ...]:
    """Exact first-order-hold discretization of the differentiator filter.

    Returns ``(Ad, b0, b1)`` with ``s_k = Ad s_{k-1} + b0 y_{k-1} + b1 y_k``:
    the kernels :func:`foh_block` and :func:`foh_from_exponential` around
    scipy's matrix exponential (Pade, to about 1e-15; the compiled loop's
    intervals off the period take :func:`expm4` instead, within 3e-14).
    """
    m = np.empty((4, 4))
    foh_block(bandwidth, damping, h, m)
    out = np.empty((2, 4))
    foh_from_exponential(np.ascontiguousarray(scipy.linalg.expm(m)), h, out)
    return out[:, :2], out[:, 2], out[:, 3]


@dataclass(frozen=True)
class FilteredDifferentiator(RateEstimator):
    """Second-order filtered differentiation of each encoder angle.

    Parameters
    ----------
    bandwidth : float
        Natural frequency ``wf`` of the filter [rad/s].
    damping : float
        Damping ratio ``zeta`` of the filter [-].

    Notes
    -----
    Per angle, the continuous filter ``dp = v``, ``dv = wf^2 (y - p) - 2 zeta wf v``
    gives ``v = s wf^2 / (s^2 + 2 zeta wf s + wf^2) y``: the derivative of ``y``
    low-passed at ``wf``, unit gain at DC, so a ramp's slope is recovered
    exactly once the transient has decayed. It is discretized exactly under a
    first-order hold of the samples (``y`` linear between samples), via the
    matrix exponential of the augmented system, so it is stable at any sample
    rate and ``v_k`` already uses ``y_k``. The position fed to the controller
    is the measured angle itself (no filter lag on position).

    """

    bandwidth: float = 60.0
    damping: float = 0.9
    smooth_input: ClassVar[bool] = True

    def __post_init__(self) -> None:
        check_positive("differentiator bandwidth", self.bandwidth, "rad/s")
        check_positive("differentiator damping", self.damping, "(dimensionless)")

    def init(self, y0: FloatArray, h: float) -> FloatArray:  # noqa: D102
        y0 = np.asarray(y0, dtype=float)
        # angle filters (p, v) x 2, last angles (2), input low-pass (p, v) x 2 at rest
        return np.array([y0[0], 0.0, y0[1], 0.0, y0[0], y0[1], 0.0, 0.0, 0.0, 0.0])

    def rate_noise(self, angle_error: float) -> float:
        """Peak gain ``wf / (2 zeta)`` of the filter times the angle error [rad/s].

        ``|H(j w)| = wf u / sqrt((1 - u^2)^2 + 4 zeta^2 u^2)`` with ``u = w / wf``
        is largest at ``u = 1``, where it is ``wf / (2 zeta)``: the most an
        angle error oscillating at any one frequency is amplified into the
        rate estimate.
        """
        return float(self.bandwidth) / (2.0 * float(self.damping)) * float(angle_error)

    def delay(self) -> float:
        """Group delay ``2 zeta / wf`` [s] of the filter's low-pass part at low frequency."""
        return 2.0 * float(self.damping) / float(self.bandwidth)

    def update(self, e: FloatArray, y: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:  # noqa: D102
        ad, b0, b1 = _foh_filter(float(self.bandwidth), float(self.damping), float(h))
        y = np.asarray(y, dtype=float)
        out = np.array(e, dtype=float)
        out[0:2] = ad @ e[0:2] + b0 * e[4] + b1 * y[0]
        out[2:4] = ad @ e[2:4] + b0 * e[5] + b1 * y[1]
        out[4:6] = y[:2]
        return np.array([y[0], y[1], out[1], out[3]]), out

    def filter_input(self, e: FloatArray, u: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
        """``u`` through ``wf^2 / (s^2 + 2 zeta wf s + wf^2)``, the rate estimate's low-pass.

        The rate estimate is ``s wf^2 / (s^2 + 2 zeta wf s + wf^2)`` of the
        angle: this low-pass of the true rate. ``u`` is held over the period
        (the exact discretization, the first-order hold with equal ends).
        """
        ad, b0, b1 = _foh_filter(float(self.bandwidth), float(self.damping), float(h))
        u = np.asarray(u, dtype=float)
        out = np.array(e, dtype=float)
        out[6:8] = ad @ e[6:8] + (b0 + b1) * u[0]
        out[8:10] = ad @ e[8:10] + (b0 + b1) * u[1]
        return np.array([out[6], out[8]]), out


@dataclass(frozen=True)
class MeasuredRates(RateEstimator):
    """The rates are measured: ``y`` is the full state (4,). For analysis only.

    A rig measures only the angles; this estimator isolates the effect of
    sampling and hold from that of rate estimation (e.g. in convergence tests).
    """

    measures_rates: bool = dataclasses.field(default=True, init=False)

    def init(self, y0: FloatArray, h: float) -> FloatArray:  # noqa: D102
        return np.zeros(0)

    def rate_noise(self, angle_error: float) -> float:  # noqa: D102
        return 0.0

    def update(self, e: FloatArray, y: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:  # noqa: D102
        y = np.asarray(y, dtype=float)
        if y.shape != (4,):
            raise ConfigError("MeasuredRates needs the full state (4,) as measurement")
        return y.copy(), e


def angle_error_bound(effects: RigEffects) -> float:
    """Size of the error of the measured angles [rad] under ``effects``.

    Half an encoder count (the rounding error of :func:`drrs.effects.quantize`)
    plus three standard deviations of the noise.
    """
    return 0.5 * effects.resolution + 3.0 * effects.noise_std
