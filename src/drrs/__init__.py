"""drrs: adaptive control of dual-rotor rotational systems.

The public surface::

    p = drrs.preset("paper")
    res = drrs.simulate(p, controller="paper", command=drrs.Step([0.785, -1.047]),
                        duration=20.0)

The names are imported on first use (PEP 562), so that ``import drrs`` is
cheap and the command line can install its signal handlers before numpy,
SciPy and numba are loaded (:mod:`drrs._entry`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from drrs.version import __version__ as __version__

if TYPE_CHECKING:
    from drrs.commands import Command, FunctionCommand, Harmonic, SampledCommand, Step
    from drrs.control.registry import controller_names, make_controller
    from drrs.errors import CommandError, ConfigError, DrrsError, ParameterError
    from drrs.model import allocation_matrix, dynamics, regressor, theta_true
    from drrs.params import PlantParams, preset
    from drrs.presetfile import preset_from_file, read_preset_file
    from drrs.simulation import Result, simulate

#: Where each public name lives.
_HOMES = {
    "Command": "drrs.commands",
    "FunctionCommand": "drrs.commands",
    "Harmonic": "drrs.commands",
    "SampledCommand": "drrs.commands",
    "Step": "drrs.commands",
    "controller_names": "drrs.control.registry",
    "make_controller": "drrs.control.registry",
    "CommandError": "drrs.errors",
    "ConfigError": "drrs.errors",
    "DrrsError": "drrs.errors",
    "ParameterError": "drrs.errors",
    "allocation_matrix": "drrs.model",
    "dynamics": "drrs.model",
    "regressor": "drrs.model",
    "theta_true": "drrs.model",
    "PlantParams": "drrs.params",
    "preset": "drrs.params",
    "preset_from_file": "drrs.presetfile",
    "read_preset_file": "drrs.presetfile",
    "Result": "drrs.simulation",
    "simulate": "drrs.simulation",
}

__all__ = [
    "Command",
    "CommandError",
    "ConfigError",
    "DrrsError",
    "FunctionCommand",
    "Harmonic",
    "ParameterError",
    "PlantParams",
    "Result",
    "SampledCommand",
    "Step",
    "allocation_matrix",
    "controller_names",
    "dynamics",
    "make_controller",
    "preset",
    "preset_from_file",
    "read_preset_file",
    "regressor",
    "simulate",
    "theta_true",
]


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'drrs' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value  # later lookups find it directly
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOMES))
