"""Performance metrics as pure functions of a :class:`~drrs.simulation.Result`.

All angles in rad, times in s. Per-axis metrics return a (2,) array
``[phi_v, phi_h]``; a metric that is undefined (e.g. a settling time of a run
that never settles) is ``nan`` and is written as ``null`` in JSON.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from drrs.simulation import Result

FloatArray = NDArray[np.float64]


def tracking_error(res: Result) -> FloatArray:
    """``r - y`` (n, 2) [rad]."""
    return res.r - res.x[:, :2]


def final_error(res: Result) -> FloatArray:
    """``r - y`` at the last sample [rad]."""
    return tracking_error(res)[-1]


def settling_time(res: Result, *, fraction: float = 0.02) -> FloatArray:
    """Time after which ``|r - y|`` stays within ``fraction`` of the step size.

    For each axis the band is ``fraction * |r - y(0)|`` (the classical 2 %
    settling time when ``fraction = 0.02``). ``nan`` if the run ends outside
    the band or stopped early; ``0`` for an axis with no step.
    """
    e = np.abs(tracking_error(res))
    out = np.full(2, np.nan)
    if not res.ok:
        return out
    for k in range(2):
        size = abs(res.r[0, k] - res.x[0, k])
        if size == 0.0:
            out[k] = 0.0
            continue
        outside = np.nonzero(e[:, k] > fraction * size)[0]
        if outside.size == 0:
            out[k] = res.t[0]
        elif outside[-1] < len(res.t) - 1:
            out[k] = res.t[outside[-1] + 1]
    return out


def overshoot(res: Result) -> FloatArray:
    """Peak overshoot past the commanded value, as a fraction of the step size."""
    out = np.zeros(2)
    for k in range(2):
        size = res.r[-1, k] - res.x[0, k]
        if size == 0.0:
            continue
        excess = (res.x[:, k] - res.r[-1, k]) * np.sign(size)
        out[k] = max(0.0, float(np.max(excess))) / abs(size)
    return out


def rms_error(res: Result, *, t_from: float = 0.0, t_to: float | None = None) -> FloatArray:
    """Root-mean-square of ``r - y`` over samples with ``t_from <= t <= t_to`` [rad]."""
    t_to = res.t[-1] if t_to is None else t_to
    mask = (res.t >= t_from - 1e-12) & (res.t <= t_to + 1e-12)
    if not np.any(mask):
        return np.full(2, np.nan)
    e = tracking_error(res)[mask]
    return np.sqrt(np.mean(e**2, axis=0))


def max_abs_rotor_speed(res: Result) -> FloatArray:
    """``max |w|`` of each rotor [rad/s]."""
    return np.max(np.abs(res.omega), axis=0)


def parameter_error(res: Result) -> float:
    """Relative error ``|Theta_hat(T) - Theta| / |Theta|`` at the last sample."""
    th = res.theta_true
    return float(np.linalg.norm(res.theta_hat[-1] - th) / np.linalg.norm(th))
