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


@functools.lru_cache(maxsize=32)
def _foh_filter(bandwidth: float, damping: float, h: float) -> tuple[FloatArray, ...]:
    """Exact first-order-hold discretization of the differentiator filter.

    Returns ``(Ad, b0, b1)`` with ``s_k = Ad s_{k-1} + b0 y_{k-1} + b1 y_k``.
    """
    w, zeta = bandwidth, damping
    a = np.array([[0.0, 1.0], [-(w**2), -2.0 * zeta * w]])
    b = np.array([0.0, w**2])
    # Augmented state [s, u, du/dt] with u linear over the period.
    m = np.zeros((4, 4))
    m[:2, :2] = a
    m[:2, 2] = b
    m[2, 3] = 1.0
    e = scipy.linalg.expm(m * h)
    ad = e[:2, :2]
    g0 = e[:2, 2]
    g1 = e[:2, 3] / h
    return ad, g0 - g1, g1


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
