"""drrs: adaptive control of dual-rotor rotational systems.

The public surface::

    p = drrs.preset("paper")
    res = drrs.simulate(p, controller="paper", command=drrs.Step([0.785, -1.047]),
                        duration=20.0)
"""

from drrs.commands import Command, FunctionCommand, Harmonic, SampledCommand, Step
from drrs.control.registry import controller_names, make_controller
from drrs.errors import CommandError, ConfigError, DrrsError, ParameterError
from drrs.model import allocation_matrix, dynamics, regressor, theta_true
from drrs.params import PlantParams, preset
from drrs.simulation import Result, simulate
from drrs.version import __version__ as __version__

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
    "regressor",
    "simulate",
    "theta_true",
]
