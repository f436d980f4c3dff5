"""Exceptions raised by drrs for bad input.

Every error a user can trigger derives from :class:`DrrsError`, so the command
line can turn it into one line on standard error and exit code 2.
"""

from __future__ import annotations


class DrrsError(ValueError):
    """Base class of every input error drrs raises on purpose."""


class ParameterError(DrrsError):
    """A plant parameter is non-physical or leaves the plant uncontrollable."""


class CommandError(DrrsError):
    """A reference command is malformed or unsafe."""


class ConfigError(DrrsError):
    """A run configuration (controller name, duration, option) is invalid."""
