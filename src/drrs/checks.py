"""Checks of single values, shared by every public door of the package.

The sampled loop, the rig plant, the environment, the model's functions and
:mod:`drrs.validate` use them, so that one kind of bad value gets one answer
wherever it is given: a :class:`~drrs.errors.DrrsError` of one line naming
the argument, what it must be and what it got.

This module imports only :mod:`drrs.errors` and :mod:`drrs.params`, so that
the model's own modules can use it.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from drrs.errors import ConfigError
from drrs.params import PlantParams

#: Range of the LQR weights ``q_weight`` and ``r_weight`` (``Q = q I``,
#: ``R = r I``). Inside it, and with ``q / r`` inside :data:`WEIGHT_RATIO`,
#: the Riccati equations of :mod:`drrs.control.outer` are well posed in
#: double precision (gains up to about 1e4 on the unit double integrator).
WEIGHT_RANGE = (1e-6, 1e6)
#: Range of the ratio ``q_weight / r_weight``.
WEIGHT_RATIO = (1e-8, 1e8)
#: Range of a plant's rotor time constant [s] (``rotor_lag`` of a rig's
#: effects), 0 meaning no lag. A lag below 1 ms is refused, not read as no
#: lag: the plant is integrated by RK4 on substeps of up to 1 ms, on which a
#: much shorter lag is not integrated stably (and near 1e-15 s the lag law's
#: Riccati equation fails). Give 0 for rotors that follow their command at once.
LAG_RANGE = (1e-3, 1e3)
#: Range of the rotor time constant a controller's law is designed for [s]
#: (``actuator_lag``, :func:`drrs.control.outer.rig_gain`), 0 meaning no lag:
#: down to 1 us the lag law's Riccati equation is solved to the servo's gain
#: within 1e-4 (it fails near 1e-15 s). The plant's own lag is bounded by
#: :data:`LAG_RANGE`.
DESIGN_LAG_RANGE = (1e-6, 1e3)


class ArgumentTypeError(ConfigError, TypeError):
    """An argument of a public function has the wrong type.

    Both a :class:`~drrs.errors.DrrsError` (a ``ValueError``) and a ``TypeError``,
    so either ``except`` clause catches it.
    """


def shown(value: object) -> str:
    """``value``'s type and a short ``repr``, for a message."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


def check_positive(name: str, value: float, unit: str) -> float:
    """``value`` as a float if it is a positive, finite number, else a :class:`ConfigError`.

    ``name`` and ``unit`` (e.g. ``"rate"``, ``"Hz"``) make the message.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} is not a number; give it in {unit}") from None
    except OverflowError:
        raise ConfigError(f"{name}={shown(value)} is too large; give it in {unit}") from None
    if not (math.isfinite(v) and v > 0):
        raise ConfigError(f"{name}={value!r} must be a positive, finite number of {unit}")
    return v


def check_real(name: str, value: object) -> float:
    """A real number (not a bool, not a string) that a float holds; returned as ``float``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArgumentTypeError(f"{name} must be a real number, got {shown(value)}")
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(
            f"{name}={shown(value)} is too large for a float (at most about 1.8e308)"
        ) from None


def check_int(name: str, value: object) -> int:
    """An integer (not a bool); returned as ``int``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ArgumentTypeError(f"{name} must be an integer, got {shown(value)}")
    return int(value)


def check_params(name: str, value: object) -> PlantParams:
    """A :class:`~drrs.params.PlantParams`."""
    if not isinstance(value, PlantParams):
        example = value if isinstance(value, str) else "paper"
        raise ArgumentTypeError(
            f"{name} must be a drrs.PlantParams (e.g. drrs.preset({example!r})), got {shown(value)}"
        )
    return value


def check_vector(name: str, value: object, size: int, what: str) -> np.ndarray:
    """``size`` finite numbers (``what`` names them), as a float array of shape ``(size,)``."""
    if isinstance(value, (str, bytes)):
        raise ArgumentTypeError(f"{name} must be {size} numbers {what}, got {shown(value)}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ArgumentTypeError(
            f"{name} must be {size} numbers {what}, got {shown(value)}"
        ) from None
    if arr.shape != (size,):
        raise ConfigError(
            f"{name} must be {size} numbers {what}, got shape {arr.shape}: {shown(value)}"
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be {size} finite numbers {what}, got {shown(value)}")
    return arr


def check_lag(name: str, value: object, bounds: tuple[float, float] = DESIGN_LAG_RANGE) -> float:
    """A rotor time constant [s]: 0 (no lag) or within ``bounds`` [s]."""
    v = check_real(name, value)
    low, high = bounds
    if v != 0.0 and not (low <= v <= high):
        raise ConfigError(
            f"{name}={value!r} s is outside the allowed range: give 0 (no lag) or a time "
            f"constant from {low:g} to {high:g} s"
        )
    return v


def check_weights(q_weight: object, r_weight: object) -> tuple[float, float]:
    """LQR weights within :data:`WEIGHT_RANGE`, their ratio within :data:`WEIGHT_RATIO`."""
    low, high = WEIGHT_RANGE
    out = []
    for name, value in (("q_weight", q_weight), ("r_weight", r_weight)):
        v = check_real(name, value)
        if not (low <= v <= high):
            raise ConfigError(
                f"{name}={value!r} is outside the allowed range {low:g} to {high:g} of an LQR "
                "weight (outside it the Riccati equation is not well posed)"
            )
        out.append(v)
    q, r = out
    lo, hi = WEIGHT_RATIO
    if not (lo <= q / r <= hi):
        raise ConfigError(
            f"q_weight/r_weight = {q / r:g} is outside the allowed range {lo:g} to {hi:g} "
            "(outside it the Riccati equation is not well posed)"
        )
    return q, r
