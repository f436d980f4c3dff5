"""Reference commands ``r(t)`` for the two angles, with their derivatives.

Each command gives ``r(t)``, ``dr(t)`` and ``ddr(t)`` as (2,) arrays [rad,
rad/s, rad/s^2]. A command with ``constant = True`` is followed by the integral
LQR servo; any other by the tracking law (paper sec. 3.1).

The commands live in three modules, whose names are all importable from here:
:mod:`drrs.commands.shapes` (:class:`Command`, :class:`Step`,
:class:`Harmonic`, :class:`Steps`, :class:`FunctionCommand`),
:mod:`drrs.commands.sampled` (:class:`SampledCommand`, from samples or a CSV
file) and :mod:`drrs.commands.parse` (:func:`parse_command`, the command
line's forms).
"""

from __future__ import annotations

from drrs.commands.parse import STEPS_EXAMPLE as STEPS_EXAMPLE
from drrs.commands.parse import parse_command as parse_command
from drrs.commands.sampled import INTERPOLATIONS as INTERPOLATIONS
from drrs.commands.sampled import MAX_COMMAND_BYTES as MAX_COMMAND_BYTES
from drrs.commands.sampled import MAX_COMMAND_ROWS as MAX_COMMAND_ROWS
from drrs.commands.sampled import SampledCommand as SampledCommand
from drrs.commands.shapes import Command as Command
from drrs.commands.shapes import FunctionCommand as FunctionCommand
from drrs.commands.shapes import Harmonic as Harmonic
from drrs.commands.shapes import Step as Step
from drrs.commands.shapes import Steps as Steps
