"""Drawn calls of the public API: their arguments as JSON, their answers as JSON.

A call is ``{"func": NAME, "args": {...}}``; an argument is a JSON value
(NaN and infinities included) or one of these markers, built in the child
that makes the call (so that a constructor refusing it is part of the call):

* ``{"$params": PRESET, "set": {NAME: VALUE}}``: ``with_overrides(preset(PRESET), set)``;
* ``{"$step": [RV, RH]}``, ``{"$harmonic": [A, W]}``: a command;
* ``{"$effects": {NAME: VALUE}}``: ``RigEffects(**...)``;
* ``{"$array": [...]}``: a NumPy array.

:func:`call` makes the call and answers ``{"outcome": "returned", "finite": ...}``
or ``{"outcome": "raised", "type": ..., "drrs_error": ..., "message": ...}``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

import drrs
from drrs.effects import RigEffects
from drrs.errors import DrrsError
from drrs.params import preset, with_overrides
from drrs.sampled import simulate_sampled

FUNCS = {
    "simulate": drrs.simulate,
    "simulate_sampled": simulate_sampled,
    "dynamics": drrs.dynamics,
    "RigEffects": RigEffects,
}


def build(value: Any) -> Any:
    """The Python value a JSON argument stands for."""
    if isinstance(value, dict):
        if "$params" in value:
            return with_overrides(preset(value["$params"]), value.get("set", {}))
        if "$step" in value:
            return drrs.Step(value["$step"])
        if "$harmonic" in value:
            a, w = value["$harmonic"]
            return drrs.Harmonic(amplitude=[a, a], frequency=w)
        if "$effects" in value:
            return RigEffects(**value["$effects"])
        if "$array" in value:
            return np.array(value["$array"], dtype=float)
        return {k: build(v) for k, v in value.items()}
    if isinstance(value, list):
        return [build(v) for v in value]
    return value


def _finite(value: Any) -> bool:
    if isinstance(value, np.ndarray):
        return bool(value.dtype.kind != "f" or np.all(np.isfinite(value)))
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, RigEffects):
        return True
    if hasattr(value, "status") and hasattr(value, "x"):  # a drrs.Result
        if value.status != "ok":  # stopped, and says so: not silent
            return True
        return all(_finite(getattr(value, k)) for k in ("t", "x", "omega", "theta_hat", "r"))
    return True


def call(spec: dict[str, Any]) -> dict[str, Any]:
    """Make the call ``spec`` describes; its answer."""
    func = FUNCS[spec["func"]]
    try:
        args = build(spec.get("args", {}))
        pos = build(spec.get("pos", []))
        value = func(*pos, **args)
    except Exception as exc:  # the answer reports the type; the caller judges it
        return {
            "outcome": "raised",
            "type": f"{type(exc).__module__}.{type(exc).__qualname__}",
            "drrs_error": isinstance(exc, DrrsError),
            "message": str(exc),
        }
    return {
        "outcome": "returned",
        "finite": _finite(value),
        "status": getattr(value, "status", None),
    }
