"""Sampled-data control: the loop a lab runs on a rig.

A :class:`SampledController` wraps any continuous-time
:class:`~drrs.control.base.Controller` and runs it at a fixed rate from what a
rig measures, the encoder angles:

1. the rates are estimated from the angles by a :class:`RateEstimator`
   (default :class:`FilteredDifferentiator`, discretized exactly);
2. ``Omega`` is computed from the estimated state and turned into a rotor
   speed command ``w = sign(Omega) sqrt(|Omega|)``, clipped to the rotor limit;
3. the controller state ``z`` is advanced over one period with the estimated
   state and the command held, by one ETDRK4 step that integrates the stiff
   linear part ``linear_rates()`` exactly (filters and forgetting integrals
   stay stable at any rate); a sample that is not on time is integrated over
   the interval measured since the previous one (:mod:`drrs.sampled.controller`,
   Measured intervals).

:func:`simulate_sampled` closes the loop around the continuous plant with rig
effects (:mod:`drrs.effects`), integrated between samples under zero-order
hold, and returns the same :class:`~drrs.simulation.Result` as
:func:`drrs.simulate`.

Where each part lives
---------------------
* :mod:`drrs.sampled.rates`: the rate estimators and :func:`angle_error_bound`;
* :mod:`drrs.sampled.controller`: :class:`SampledController`,
  :func:`find_servo_slice`;
* :mod:`drrs.sampled.state`: the controller's state between samples,
  :class:`SampledState`;
* :mod:`drrs.sampled.loop`: :func:`simulate_sampled`, :func:`stalled_sample_times`;
* :mod:`drrs.effects.plant`: the plant between samples,
  :class:`PlantIntegrator`, :func:`advance_plant`;
* :mod:`drrs.fast.sampled_step`: the compiled step's packing,
  :class:`FastState` and :func:`compiled_step_supported`.

Every name is importable from :mod:`drrs.sampled` itself.

Anti-windup
-----------
When a command saturates, the servo integrator is frozen for that period
(conditional integration). The wrapper finds the integrator through a hook:
a controller may declare ``servo_slice``, a :class:`slice` of ``z`` holding
the integrator (``None``: it has none). Controllers that have no such
attribute but carry an :class:`~drrs.control.base.OuterLoop` as ``outer``
(``paper``, ``oracle``) keep the integrator ``q`` in ``z[0:2]``, which is
used. ``servo_slice=`` on :class:`SampledController` overrides both.

"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from drrs.checks import check_positive as _check_positive  # noqa: F401  (its former home)
from drrs.effects.plant import PlantIntegrator, advance_plant
from drrs.sampled.controller import (
    AUTO,
    DEFAULT_RATE,
    ENGINES,
    SampledController,
    find_servo_slice,
)
from drrs.sampled.controller import _Auto as _Auto
from drrs.sampled.loop import simulate_sampled, stalled_sample_times
from drrs.sampled.rates import (
    FilteredDifferentiator,
    MeasuredRates,
    RateEstimator,
    angle_error_bound,
)
from drrs.sampled.rates import _foh_filter as _foh_filter
from drrs.sampled.state import SampledState

if TYPE_CHECKING:
    from drrs.fast.sampled_step import FastState, compiled_step_supported

#: Names served from :mod:`drrs.fast.sampled_step`, imported on first use (that
#: package checks its compiled cache when imported).
_FAST_NAMES = ("FastState", "_CompiledStep", "compiled_step_supported")


def __getattr__(name: str) -> Any:
    if name in _FAST_NAMES:
        from drrs.fast import sampled_step

        return getattr(sampled_step, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "AUTO",
    "DEFAULT_RATE",
    "ENGINES",
    "FastState",
    "FilteredDifferentiator",
    "MeasuredRates",
    "PlantIntegrator",
    "RateEstimator",
    "SampledController",
    "SampledState",
    "advance_plant",
    "angle_error_bound",
    "compiled_step_supported",
    "find_servo_slice",
    "simulate_sampled",
    "stalled_sample_times",
]
