"""The types of a public function's arguments, checked by argument name."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np

from drrs.checks import ArgumentTypeError as ArgumentTypeError
from drrs.checks import check_int as check_int
from drrs.checks import check_lag as check_lag
from drrs.checks import check_params as check_params
from drrs.checks import check_real as check_real
from drrs.checks import shown
from drrs.commands import Command
from drrs.control.base import Controller
from drrs.effects import RigEffects
from drrs.errors import ConfigError
from drrs.parsing import MAX_MAGNITUDE as MAX_MAGNITUDE
from drrs.parsing import MAX_NUMBER_TEXT as MAX_NUMBER_TEXT
from drrs.parsing import parse_number as parse_number
from drrs.parsing import parse_vector as parse_vector

# --- argument types --------------------------------------------------------------

# The checks of one value live in drrs.checks (the model's modules use them too);
# they are re-exported here.
_shown = shown


def check_command_type(name: str, value: object) -> object:
    """A :class:`~drrs.commands.Command` (``None`` allowed: the default)."""
    if value is not None and not isinstance(value, Command):
        hint = ""
        if isinstance(value, (list, tuple, np.ndarray)):
            hint = " (e.g. drrs.Step([0.3, 1.0]) for a constant command)"
        elif isinstance(value, str):
            hint = " (e.g. drrs.commands.parse_command('step:0.3,1.0'))"
        raise ArgumentTypeError(
            f"{name} must be a drrs.Command such as drrs.Step or drrs.Harmonic{hint}, "
            f"got {_shown(value)}"
        )
    return value


def check_controller_type(name: str, value: object) -> object:
    """A controller name (``str``) or a :class:`~drrs.control.base.Controller`."""
    if not isinstance(value, (str, Controller)):
        raise ArgumentTypeError(
            f"{name} must be a controller name such as 'paper' or a Controller, got {_shown(value)}"
        )
    return value


def check_effects(name: str, value: object) -> object:
    """A :class:`~drrs.effects.RigEffects` (``None`` allowed: no effects)."""
    if value is not None and not isinstance(value, RigEffects):
        raise ArgumentTypeError(
            f"{name} must be a drrs.effects.RigEffects (e.g. preset_effects('quanser_aero2')) "
            f"or None, got {_shown(value)}"
        )
    return value


def check_state(name: str, value: object) -> object:
    """Four finite numbers ``[phi_v, phi_h, dphi_v, dphi_h]`` (``None`` allowed)."""
    if value is None:
        return None
    if isinstance(value, (str, bytes)):
        raise ArgumentTypeError(f"{name} must be four numbers, got {_shown(value)}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentTypeError(
            f"{name} must be four numbers [phi_v, phi_h, dphi_v, dphi_h], got {_shown(value)}"
        ) from None
    if arr.shape != (4,) or not np.all(np.isfinite(arr)):
        raise ConfigError(
            f"{name} must be four finite numbers [phi_v, phi_h, dphi_v, dphi_h], got "
            f"{_shown(value)}"
        )
    return arr


def check_plant_name(name: str, value: object) -> object:
    """``"gimbal"`` or ``"paper"``."""
    if value not in PLANTS:
        raise ConfigError(f"{name}={value!r}: choose one of {', '.join(PLANTS)}")
    return value


def check_optional_real(name: str, value: object) -> object:
    """``None`` or a real number."""
    return None if value is None else check_real(name, value)


def check_str(name: str, value: object) -> object:
    """A string."""
    if not isinstance(value, str):
        raise ArgumentTypeError(f"{name} must be a string, got {_shown(value)}")
    return value


def check_optional_str(name: str, value: object) -> object:
    """``None`` or a string."""
    return None if value is None else check_str(name, value)


def check_path_like(name: str, value: object) -> object:
    """``None``, a string or a :class:`os.PathLike`."""
    if value is not None and not isinstance(value, (str, os.PathLike)):
        raise ArgumentTypeError(f"{name} must be a file path (str or Path), got {_shown(value)}")
    return value


def check_seed(name: str, value: object) -> object:
    """A seed of NumPy's generator: a non-negative integer, or a ``numpy.random.Generator``."""
    if isinstance(value, np.random.Generator):
        return value
    if check_int(name, value) < 0:
        raise ConfigError(f"{name}={value} must be a non-negative integer (a seed), e.g. 0")
    return value


def check_bool(name: str, value: object) -> object:
    """A ``bool``."""
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentTypeError(f"{name} must be True or False, got {_shown(value)}")
    return value


#: The plant models of ``plant=``: the physical gimbal, the paper's printed equations.
PLANTS = ("gimbal", "paper")

#: The checker of each argument name :func:`check_arguments` knows.
CHECKS: dict[str, Callable[[str, object], object]] = {
    "params": check_params,
    "controller_params": lambda n, v: None if v is None else check_params(n, v),
    "controller": check_controller_type,
    "command": check_command_type,
    "effects": check_effects,
    "x0": check_state,
    "plant": check_plant_name,
    "duration": check_real,
    "dt": check_optional_real,  # None: drrs.simulate's default step
    "output_dt": check_optional_real,
    "phi_v_limit": check_real,
    "rate": check_real,
    "max_substep": check_real,
    "max_step": check_real,
    "atol": check_real,
    "rtol": check_real,
    "actuator_lag": lambda n, v: None if v is None else check_lag(n, v),
    "max_lateness": check_real,
    "n": check_int,
    "seed": check_seed,
    "jobs": check_int,
    "fsync_every": check_int,
    "engine": check_str,
    "initial": check_str,
    "scheduler": check_optional_str,
    "store": lambda n, v: v,  # a path or a ResultStore: checked where it is opened
    "record": check_path_like,
    "progress": check_bool,
    "anti_windup": check_bool,
    "overwrite": check_bool,
    "stop_unresolved": check_bool,
}


def check_arguments(**arguments: Any) -> None:
    """Check the types of a public function's arguments, by name.

    Call it first thing, with the function's own argument names, e.g.
    ``check_arguments(params=params, controller=controller, command=command,
    duration=duration, x0=x0)``. Each name must be a key of :data:`CHECKS`.

    Raises
    ------
    ArgumentTypeError
        For the first argument of the wrong type: one line naming it, what it
        must be, and the type and value it got.
    ConfigError
        For a value of the right type that no run can take (``x0`` of the
        wrong length, an unknown ``plant``).
    KeyError
        For a name this module does not know (a programming error).
    """
    for name, value in arguments.items():
        CHECKS[name](name, value)


# --- output files -----------------------------------------------------------------
