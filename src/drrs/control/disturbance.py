"""A disturbance observer: the part of each angle's acceleration the model does not explain.

On a rig the arm feels torques the IOL model leaves out: gravity on a centre of
mass below the pivot, friction, cable drag, a model error. Each makes the
measured acceleration differ from the model's by ``d``. The observer
estimates ``d`` per angle without differentiating a rate, from the model's
acceleration ``a`` at the acting rotor input::

    dw = a + d_hat,    d_hat = lam (dxi - w)

so that ``d/dt (dxi - w) = d - d_hat`` and ``d_hat`` follows ``d`` through
``lam / (s + lam)``. The law then asks for ``v - d_hat`` (and feeds ``a +
d_hat``, the acceleration the arm really has, to an outer loop with a rotor
lag), which rejects ``d`` up to about ``lam``.

The classical form of the disturbance observer: K. Ohnishi, M. Shibata and
T. Murakami, "Motion control for advanced mechatronics", IEEE/ASME Trans.
Mechatronics 1(1), 1996, 56-67; its use with input-output linearization:
W.-H. Chen, "Disturbance observer based control for nonlinear systems",
IEEE/ASME Trans. Mechatronics 9(4), 2004, 706-710.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from drrs.errors import ConfigError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DisturbanceObserver:
    """Per-angle estimate of the unmodelled acceleration ``d`` [rad/s^2].

    Parameters
    ----------
    bandwidth : float
        ``lam`` [rad/s]: ``d_hat`` follows ``d`` through ``lam / (s + lam)``.

    Notes
    -----
    Its state is ``w`` (2,) [rad/s], started at the initial rates (so
    ``d_hat(0) = 0``). ``dw = a + lam (dxi - w)`` is linear in ``w`` with the
    rate ``-lam``, exactly, as the exponential integrator needs
    (:meth:`linear_rates`).
    """

    bandwidth: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bandwidth) and self.bandwidth > 0):
            raise ConfigError(
                f"disturbance observer bandwidth={self.bandwidth!r} must be positive (rad/s)"
            )

    @staticmethod
    def init(x0: FloatArray) -> FloatArray:
        """``w(0)``: the initial rates."""
        return np.array(x0[2:4], dtype=float)

    def estimate(self, x: FloatArray, w: FloatArray) -> FloatArray:
        """``d_hat = lam (dxi - w)`` (2,) [rad/s^2]."""
        return self.bandwidth * (np.asarray(x[2:4], dtype=float) - w)

    def derivative(self, x: FloatArray, w: FloatArray, a: FloatArray) -> FloatArray:
        """``dw = a + d_hat``, ``a`` the model's acceleration at the acting input."""
        return np.asarray(a, dtype=float) + self.estimate(x, w)

    def linear_rates(self) -> FloatArray:
        """``-lam`` on both states."""
        return np.full(2, -float(self.bandwidth))
