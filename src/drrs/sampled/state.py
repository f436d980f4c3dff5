"""The state of the sampled-data controller between samples: :class:`SampledState`.

Kept apart from :class:`~drrs.sampled.controller.SampledController`, which
steps it, so that the compiled step (:mod:`drrs.fast.sampled_step`) reads and
builds it without importing the controller.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SampledState:
    """State of a :class:`SampledController` between samples.

    Attributes
    ----------
    est : rate-estimator state
    z : continuous controller state, advanced to the next nominal sample
        ``t_prev + h``
    x_hat : (4,) last estimated plant state [rad, rad/s]
    omega : (2,) ``Omega`` [rad^2/s^2] acting over the last period (the
        command after the rotor limit, or its lagged value under
        ``actuator_lag``); the controller's state update over the next period
        is given it through the rate estimate's low-pass
        (:meth:`RateEstimator.filter_input`)
    saturated : whether the last command hit the rotor limit
    k : number of samples taken
    w_model : (2,) rotor speeds [rad/s] of the actuator model at the next
        nominal sample
    pending : commands (2,) [rad/s] computed but not yet acting, oldest first
        (``input_delay`` of them)
    t_prev : time [s] of the last sample (``None`` before the first)
    z_start, w_start : ``z`` and the model's rotor speeds at ``t_prev``, where
        a sample that is not on time restarts the advance from
    w_act : (2,) the command [rad/s] acting from ``t_prev`` on
    omega_seen : (2,) the input [rad^2/s^2] of the period before ``t_prev``
        as the rates see it (through their low-pass)
    x_from, seen_from : (4,), (2,) ``x_hat`` and ``omega_seen`` of the sample
        before ``t_prev``, where the advance from ``t_prev`` starts its hold
        (see :mod:`drrs.sampled.controller`, Hold)
    command_est : the rate estimator's state on the command's angles (see
        :mod:`drrs.sampled.controller`, Command rate; ``None`` where it does not apply)

    """

    est: FloatArray
    z: FloatArray
    x_hat: FloatArray
    omega: FloatArray
    saturated: bool
    k: int
    w_model: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(2))
    pending: tuple[FloatArray, ...] = ()
    t_prev: float | None = None
    z_start: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(0))
    w_start: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(2))
    w_act: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(2))
    omega_seen: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(2))
    x_from: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(4))
    seen_from: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(2))
    command_est: FloatArray | None = None
