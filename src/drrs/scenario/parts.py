"""The parts of a scenario (plant, effects, controller, command, outputs), key by key."""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from drrs.commands import Command, Harmonic, Step, Steps
from drrs.control.registry import controller_names, make_controller
from drrs.effects import (
    EFFECT_NAMES,
    RigEffects,
    effects_preset_names,
    effects_with_overrides,
    preset_effects,
)
from drrs.errors import CommandError, DrrsError
from drrs.model import DEFAULT_PLANT, PLANTS
from drrs.params import PARAMETER_NAMES, preset, preset_names, with_overrides
from drrs.presetfile import PresetFile, read_preset_file
from drrs.scenario.values import (
    _Context,
    _int,
    _number,
    _only,
    _positive,
    _relative_name,
    _str,
    _table,
    _vector,
)

RUN_KEYS = (
    "kind", "name", "description", "duration", "rate", "seed", "dt", "output_dt",
    "phi_v_limit_deg", "actuator_lag", "plant", "effects", "controller", "command", "output",
)  # fmt: skip
MONTECARLO_KEYS = (
    "plant",
    "kind", "name", "description", "n", "seed", "dt", "duration", "jobs",
    "store", "rate", "effects", "controller", "output",
)  # fmt: skip


def _no_endpoint(ctx: _Context, data: Mapping[str, Any]) -> None:
    """Refuse a ``scheduler`` key: a file never chooses where drrs connects."""
    if "scheduler" in data:
        raise ctx.fail(
            ["scheduler"],
            "a scenario file does not choose the Dask scheduler; remove the key and give it "
            "on the command line: drrs run-scenario FILE --scheduler tcp://HOST:8786 (or local)",
        )


def _preset_file(ctx: _Context, key: list[str], raw: Any) -> PresetFile:
    """A preset file named in a scenario, relative to the scenario's folder."""
    name = _str(ctx, key, raw)
    rel = Path(name)
    if rel.is_absolute() or ".." in rel.parts:
        raise ctx.fail(
            key, f"{name!r} must be a path relative to the scenario's folder, without '..'"
        )
    path = Path(ctx.source).parent / rel
    try:
        return read_preset_file(path)
    except DrrsError as exc:
        raise ctx.fail(key, str(exc)) from None


def _plant(ctx: _Context, raw: Any) -> tuple[Any, str | None, PresetFile | None]:
    t = _table(ctx, ["plant"], raw)
    _only(ctx, ["plant"], t, ("preset", "preset_file", "model", *PARAMETER_NAMES))
    pf = None
    if "preset_file" in t:
        if "preset" in t:
            raise ctx.fail(["plant", "preset_file"], "give preset or preset_file, not both")
        pf = _preset_file(ctx, ["plant", "preset_file"], t["preset_file"])
    name = _str(ctx, ["plant", "preset"], t.get("preset", "paper"), preset_names())
    model = None
    if "model" in t:
        model = _str(ctx, ["plant", "model"], t["model"], tuple(PLANTS))
        if pf is not None and model != pf.plant:
            raise ctx.fail(
                ["plant", "model"], f"the preset file holds for the {pf.plant} model, not {model}"
            )
    elif pf is not None:
        model = pf.plant
    overrides = {
        k: _number(ctx, ["plant", k], v, allow_pi=True)
        for k, v in t.items()
        if k in PARAMETER_NAMES
    }
    try:
        params = with_overrides(preset(name) if pf is None else pf.params, overrides)
    except DrrsError as exc:
        key = ["plant", next(iter(overrides))] if len(overrides) == 1 else ["plant"]
        raise ctx.fail(key, str(exc)) from None
    return params, model, pf


def _effects(
    ctx: _Context, raw: Any, plant_preset: str, file_effects: RigEffects | None = None
) -> Any:
    """The effects table; without a ``preset`` key its base is the plant's preset file's, if any."""
    t = _table(ctx, ["effects"], raw)
    _only(ctx, ["effects"], t, ("preset", *EFFECT_NAMES))
    name = _str(
        ctx, ["effects", "preset"], t.get("preset", plant_preset), (*effects_preset_names(), "none")
    )
    base = RigEffects() if name == "none" else preset_effects(name)
    if file_effects is not None and "preset" not in t:
        base = file_effects
    overrides = {}
    for k, v in t.items():
        if k == "preset":
            continue
        x = _number(ctx, ["effects", k], v)
        if k in ("encoder_counts", "input_delay"):
            x = _int(ctx, ["effects", k], v)
        overrides[k] = x
    try:
        return effects_with_overrides(base, overrides)
    except DrrsError as exc:
        key = ["effects", next(iter(overrides))] if len(overrides) == 1 else ["effects"]
        raise ctx.fail(key, str(exc)) from None


def _is_float(annotation: Any) -> bool:
    return annotation in ("float", float)


def _float_fields(cls: type) -> tuple[str, ...]:
    """The float settings of a dataclass (an estimator), by its fields."""
    return tuple(
        f.name
        for f in dataclasses.fields(cls)
        if f.init and f.name not in ("estimator", "name") and _is_float(f.type)
    )


#: Constructor arguments a scenario never sets: the plant is the scenario's own.
_NOT_SETTINGS = ("params", "plant", "name", "estimator", "theta0")


def _settings_of(base: Any) -> tuple[tuple[str, ...], tuple[str, ...], bool]:
    """What a scenario may set on the controller ``base``, read from its own constructor.

    Its float keyword arguments; the float fields of its ``estimator`` (a
    dataclass), if it takes one; and whether it takes ``theta0``. A
    controller added to the registry is configurable in the same way, with
    nothing to declare here.
    """
    try:
        sig = inspect.signature(type(base))
    except (TypeError, ValueError):
        return (), (), False
    names = sig.parameters
    scalars = tuple(
        k for k, p in names.items() if k not in _NOT_SETTINGS and _is_float(p.annotation)
    )
    est = getattr(base, "estimator", None)
    est_fields = (
        _float_fields(type(est)) if "estimator" in names and dataclasses.is_dataclass(est) else ()
    )
    return scalars, est_fields, "theta0" in names


def _controller(ctx: _Context, raw: Any, params: Any, plant: str | None) -> tuple[str, Any]:
    """The controller's name and what to pass as ``controller=`` (the name or an instance)."""
    t = _table(ctx, ["controller"], raw)
    name = _str(ctx, ["controller", "name"], t.get("name", "paper"), controller_names())
    if set(t) <= {"name"}:
        return name, name
    try:
        base = make_controller(name, params, plant=DEFAULT_PLANT if plant is None else plant)
    except DrrsError as exc:
        raise ctx.fail(["controller", "name"], str(exc)) from None
    scalars, est_fields, takes_theta0 = _settings_of(base)
    known = (
        ("name", *scalars)
        + (("estimator",) if est_fields else ())
        + (("theta0",) if takes_theta0 else ())
    )
    _only(ctx, ["controller"], t, known)
    settings = {k: _positive(ctx, ["controller", k], v) for k, v in t.items() if k in scalars}
    est = {}
    if "estimator" in t:
        et = _table(ctx, ["controller", "estimator"], t["estimator"])
        _only(ctx, ["controller", "estimator"], et, est_fields)
        est = {k: _positive(ctx, ["controller", "estimator", k], v) for k, v in et.items()}
    theta0 = _vector(ctx, ["controller", "theta0"], t["theta0"], 6) if "theta0" in t else None
    if not settings and not est and theta0 is None:
        return name, name
    try:
        return name, _configured(base, params, plant, settings, est, theta0)
    except DrrsError as exc:
        raise ctx.fail(["controller"], str(exc)) from None


def _configured(
    base: Any,
    params: Any,
    plant: str | None,
    settings: dict[str, float],
    est: dict[str, float],
    theta0: list[float] | None,
) -> Any:
    """``base`` built again by its own constructor, with ``settings`` changed.

    Every other argument keeps the value ``base`` holds; the plant's
    parameters and model are the scenario's.
    """
    kwargs: dict[str, Any] = {}
    args: list[Any] = []
    for k in inspect.signature(type(base)).parameters:
        if k == "params":
            args.append(params)
        elif k == "plant":
            kwargs[k] = DEFAULT_PLANT if plant is None else plant
        elif k in settings:
            kwargs[k] = settings[k]
        elif k == "estimator" and est:
            kwargs[k] = dataclasses.replace(base.estimator, **dict[str, Any](est))
        elif k == "theta0" and theta0 is not None:
            kwargs[k] = np.asarray(theta0, dtype=float)
        elif hasattr(base, k):
            kwargs[k] = getattr(base, k)
    return type(base)(*args, **kwargs)


def _command(ctx: _Context, raw: Any) -> Command:
    t = _table(ctx, ["command"], raw)
    kind = _str(ctx, ["command", "kind"], t.get("kind", "step"), ("step", "harmonic", "steps"))
    try:
        if kind == "step":
            _only(ctx, ["command"], t, ("kind", "value"))
            if "value" not in t:
                return Step()
            return Step(_vector(ctx, ["command", "value"], t["value"], 2))
        if kind == "harmonic":
            _only(ctx, ["command"], t, ("kind", "amplitude", "frequency", "phase"))
            kw: dict[str, Any] = {}
            if "amplitude" in t:
                a = t["amplitude"]
                kw["amplitude"] = (
                    [_number(ctx, ["command", "amplitude"], a, allow_pi=True)] * 2
                    if not isinstance(a, list)
                    else _vector(ctx, ["command", "amplitude"], a, 2)
                )
            if "frequency" in t:
                kw["frequency"] = _positive(ctx, ["command", "frequency"], t["frequency"])
            if "phase" in t:
                kw["phase"] = _vector(ctx, ["command", "phase"], t["phase"], 2)
            return Harmonic(**kw)
        _only(ctx, ["command"], t, ("kind", "steps"))
        rows = t.get("steps")
        if not isinstance(rows, list) or not rows:
            raise ctx.fail(["command", "steps"], "expected a list of rows [t, rv, rh]")
        return Steps.from_rows([_vector(ctx, ["command", "steps"], r, 3) for r in rows])
    except CommandError as exc:
        raise ctx.fail(["command"], str(exc)) from None


def _output(
    ctx: _Context, raw: Any, known: Sequence[str], suffixes: Mapping[str, Sequence[str]]
) -> dict[str, str]:
    t = _table(ctx, ["output"], raw)
    _only(ctx, ["output"], t, known)
    out = {}
    for k, v in t.items():
        s = _relative_name(ctx, ["output", k], _str(ctx, ["output", k], v))
        if Path(s).suffix.lower() not in suffixes[k]:
            raise ctx.fail(["output", k], f"{s!r} must end in {', '.join(suffixes[k])}")
        out[k] = s
    return out
