"""A disturbance observer: the part of each angle's acceleration the model does not explain.

On a rig the arm feels torques the IOL model leaves out: gravity on a centre of
mass below the pivot, friction, cable drag, a model error. Each makes the
measured acceleration differ from the model's by ``d``. The observer
estimates ``d`` and its rate ``dd`` per angle without differentiating a
rate, from the model's acceleration ``a`` at the acting rotor input, as an
extended state observer of ``ddxi = a + d``, ``d'' = 0``::

    e = dxi - w
    dw = a + d_hat + 3 lam e,    d(d_hat) = dd_hat + 3 lam^2 e,    d(dd_hat) = lam^3 e

whose error dynamics have the triple pole ``-lam``. The law then asks for
``v - d_hat - tau dd_hat`` (``tau`` the rotors' lag, so that the rotors'
answer to a changing ``d`` comes on time), and feeds ``a + d_hat``, the
acceleration the arm really has, to an outer loop with a rotor lag. It
rejects ``d`` up to about ``lam``.

The classical disturbance observer: K. Ohnishi, M. Shibata and T. Murakami,
"Motion control for advanced mechatronics", IEEE/ASME Trans. Mechatronics
1(1), 1996, 56-67; the extended state observer: J. Han, "From PID to active
disturbance rejection control", IEEE Trans. Industrial Electronics 56(3),
2009, 900-906, and its linear form with one bandwidth parameter: Z. Gao,
"Scaling and bandwidth-parameterization based controller tuning", Proc.
American Control Conference, 2003, 4989-4996.

The observer's derivative is the compiled kernel :func:`observer_derivative`;
:meth:`DisturbanceObserver.derivative` calls it from Python, as the compiled
sampled loop (:mod:`drrs.fast`) does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from drrs.errors import ConfigError
from drrs.fast.jit import inline_kernel

FloatArray = NDArray[np.float64]


@inline_kernel
def observer_derivative(
    lam: float, x: FloatArray, a: FloatArray, s: FloatArray, ds: FloatArray
) -> None:
    """``ds`` (6) of the observer of bandwidth ``lam`` in state ``s = [w, d_hat, dd_hat]`` (6).

    ``x`` is the plant state (its rates ``x[2:4]`` are read), ``a`` (2) the
    model's acceleration at the acting rotor input. Per angle ``i``, with
    ``e = dxi - w``::

        dw = a + d_hat + 3 lam e,   d(d_hat) = dd_hat + 3 lam^2 e,   d(dd_hat) = lam^3 e
    """
    e0 = x[2] - s[0]
    e1 = x[3] - s[1]
    ds[0] = a[0] + s[2] + 3.0 * lam * e0
    ds[1] = a[1] + s[3] + 3.0 * lam * e1
    ds[2] = s[4] + 3.0 * lam**2 * e0
    ds[3] = s[5] + 3.0 * lam**2 * e1
    ds[4] = lam**3 * e0
    ds[5] = lam**3 * e1


@dataclass(frozen=True)
class DisturbanceObserver:
    """Per-angle estimate of the unmodelled acceleration ``d`` [rad/s^2] and its rate.

    Parameters
    ----------
    bandwidth : float
        ``lam`` [rad/s]: the observer's error dynamics have the triple pole
        ``-lam``.

    Notes
    -----
    Its state (6,) is ``[w (2) [rad/s], d_hat (2) [rad/s^2], dd_hat (2)
    [rad/s^3]]``, started at the initial rates and no disturbance. Only
    ``dw`` has a linear part in its own state (``-3 lam``, exact), as the
    exponential integrator needs (:meth:`linear_rates`).
    """

    bandwidth: float

    #: Size of the observer's state.
    size = 6

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bandwidth) and self.bandwidth > 0):
            raise ConfigError(
                f"disturbance observer bandwidth={self.bandwidth!r} must be positive (rad/s)"
            )

    @staticmethod
    def init(x0: FloatArray) -> FloatArray:
        """The state at the start: ``w`` the initial rates, no disturbance."""
        return np.concatenate([np.asarray(x0[2:4], dtype=float), np.zeros(4)])

    @staticmethod
    def estimate(s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(d_hat, dd_hat)`` (2,) each, from the observer's state ``s``."""
        return np.asarray(s[2:4], dtype=float), np.asarray(s[4:6], dtype=float)

    def derivative(self, x: FloatArray, s: FloatArray, a: FloatArray) -> FloatArray:
        """``ds`` given the state ``x`` and ``a``, the model's acceleration at the acting input.

        The kernel :func:`observer_derivative`.
        """
        ds = np.empty(6)
        observer_derivative(
            float(self.bandwidth),
            np.asarray(x, dtype=float),
            np.asarray(a, dtype=float),
            np.asarray(s, dtype=float),
            ds,
        )
        return ds

    def linear_rates(self) -> FloatArray:
        """``-3 lam`` on ``w``, none on ``d_hat`` and ``dd_hat``."""
        return np.concatenate([np.full(2, -3.0 * float(self.bandwidth)), np.zeros(4)])
