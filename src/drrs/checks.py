"""Checks of a positive setting, shared by the sampled loop, the rig plant and the environment."""

from __future__ import annotations

import math

from drrs.errors import ConfigError


def check_positive(name: str, value: float, unit: str) -> float:
    """``value`` as a float if it is a positive, finite number, else a :class:`ConfigError`.

    ``name`` and ``unit`` (e.g. ``"rate"``, ``"Hz"``) make the message.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} is not a number; give it in {unit}") from None
    if not (math.isfinite(v) and v > 0):
        raise ConfigError(f"{name}={value!r} must be a positive, finite number of {unit}")
    return v
