"""The plant with its rig effects, integrated between samples under zero-order hold.

A sampled loop holds the rotor speed command over each period; between
samples the extended plant (:func:`drrs.effects.dynamics_with_effects`:
rigid body, rotor lag and saturation, gravity, friction, disturbance) is
integrated by classical RK4 (the kernel :func:`drrs.effects.dynamics.advance`).
:class:`PlantIntegrator` is what a loop keeps for many intervals (the
simulated rig, the environment, the sampled simulation);
:func:`advance_plant` is one interval of it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from drrs.checks import check_positive
from drrs.effects import RigEffects, packed_effects
from drrs.effects.dynamics import advance
from drrs.errors import ConfigError
from drrs.model import DEFAULT_PLANT, check_plant, theta_true
from drrs.params import PlantParams
from drrs.validate import check_arguments

FloatArray = NDArray[np.float64]


class PlantIntegrator:
    """The extended plant with its rig effects, packed once for many intervals.

    :meth:`advance` integrates over one interval with a command held (ZOH):
    classical RK4 with ``ceil(duration / max_step)`` equal substeps; the right-
    hand side is smooth between samples (Coulomb friction is smoothed), so the
    error is ``O(max_step^4)``.

    Parameters
    ----------
    params, effects
        The plant.
    theta : array (6,), optional
        ``theta_true(params, plant)`` (default), or another ``Theta`` to integrate with.
    plant : {"gimbal", "paper"}
        The plant model (:mod:`drrs.model`); default the physical gimbal.
    max_step : float
        Largest substep [s].

    Notes
    -----
    The steps are the kernel :func:`drrs.effects.dynamics.advance` (a
    real-time rig simulation calls it at every sample), on the right-hand
    side of :func:`drrs.effects.dynamics_with_effects`.

    """

    def __init__(
        self,
        params: PlantParams,
        effects: RigEffects,
        *,
        theta: FloatArray | None = None,
        plant: str = DEFAULT_PLANT,
        max_step: float = 1e-3,
    ) -> None:
        check_arguments(params=params, effects=effects, max_step=max_step)
        self.plant = check_plant(plant)
        self.max_step = check_positive("max_step", max_step, "seconds")
        self._consts = packed_effects(effects, params, plant)
        th = theta_true(params, plant) if theta is None else theta
        self._theta = np.array(th, dtype=float)
        if self._theta.shape != (6,) or not np.all(np.isfinite(self._theta)):
            raise ConfigError("theta must be six finite numbers (the plant's Theta)")

    @property
    def theta(self) -> FloatArray:
        """The ``Theta`` (6,) integrated with (a copy)."""
        return self._theta.copy()

    @property
    def consts(self) -> FloatArray:
        """The packed effects of the compiled plant (a copy; see ``packed_effects``)."""
        return np.array(self._consts, dtype=float)

    def advance(self, s: FloatArray, w_cmd: FloatArray, duration: float) -> FloatArray:
        """The extended state (6,) after ``duration`` [s] from ``s`` with ``w_cmd`` held."""
        if duration <= 0:
            return np.array(s, dtype=float)
        n = max(1, math.ceil(duration / self.max_step - 1e-9))
        out = np.empty(6)
        advance(
            np.ascontiguousarray(s, dtype=float),
            np.ascontiguousarray(w_cmd, dtype=float),
            n,
            duration / n,
            self._theta,
            self._consts,
            out,
        )
        return out


def advance_plant(
    s: FloatArray,
    w_cmd: FloatArray,
    duration: float,
    params: PlantParams,
    effects: RigEffects,
    *,
    theta: FloatArray | None = None,
    plant: str = DEFAULT_PLANT,
    max_step: float = 1e-3,
) -> FloatArray:
    """Integrate the extended plant over ``duration`` with ``w_cmd`` held (ZOH).

    One interval of :class:`PlantIntegrator` (which loops over many intervals
    should hold instead of packing the plant at every call).

    Parameters
    ----------
    s : array (6,)
        Extended state (:func:`drrs.effects.dynamics_with_effects`).
    w_cmd : array (2,)
        Rotor speed command [rad/s], held.
    duration : float
        Interval [s], >= 0.
    params, effects
        The plant.
    theta : array (6,), optional
        ``theta_true(params, plant)``, precomputed.
    plant : {"gimbal", "paper"}
        The plant model; default the physical gimbal.
    max_step : float
        Largest substep [s].

    """
    integrator = PlantIntegrator(params, effects, theta=theta, plant=plant, max_step=max_step)
    return integrator.advance(s, w_cmd, duration)
