"""Presets in files: a plant and its rig effects as TOML, e.g. what ``drrs identify`` wrote.

A preset file has a ``[params]`` table (every field of
:class:`~drrs.params.PlantParams`), an ``[effects]`` table (fields of
:class:`~drrs.effects.RigEffects`; a missing one is the ideal plant's), the
``plant`` model it holds for (``"gimbal"`` or ``"paper"``) and ``format =
1``. Any other top-level table (``drrs identify`` writes ``[identified]``, the
fit with its intervals) is kept for the reader and ignored here::

    format = 1
    plant = "gimbal"

    [params]
    J1 = 0.001
    J2 = 0.0232
    ...

    [effects]
    gravity_torque = 0.0252
    rotor_lag = 0.16
    ...

``drrs simulate``, ``run``, ``replay`` and ``montecarlo`` read one with
``--preset-file FILE``, a scenario with ``preset_file = "FILE"`` in its
``[plant]`` table, Python with :func:`read_preset_file` or
:func:`preset_from_file`.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drrs.atomic import atomic_write
from drrs.effects import EFFECT_NAMES, RigEffects, effects_with_overrides
from drrs.errors import ConfigError, DrrsError
from drrs.params import PARAMETER_NAMES, PlantParams

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: The preset file format this version reads and writes.
FORMAT = 1
_PLANTS = ("gimbal", "paper")
_INT_EFFECTS = ("encoder_counts", "input_delay")


@dataclass(frozen=True)
class PresetFile:
    """A preset read from a file: the plant, its effects and the plant model."""

    params: PlantParams
    effects: RigEffects
    plant: str
    source: str
    extra: dict[str, Any] = dataclasses.field(default_factory=dict)


def read_preset_file(path: str | Path) -> PresetFile:
    """Read a preset file (module notes).

    Raises
    ------
    ConfigError
        If the file is missing, not TOML, or a key is missing, unknown or
        invalid (the message names the file and the key).

    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"preset file {str(path)!r} does not exist or is not a file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    fmt = data.get("format")
    if fmt != FORMAT:
        raise ConfigError(
            f"{path}: format = {fmt!r}; this drrs reads preset files of format {FORMAT} "
            "(write one with drrs identify)"
        )
    plant = data.get("plant", "gimbal")
    if plant not in _PLANTS:
        raise ConfigError(f"{path}: plant = {plant!r}; choose 'gimbal' or 'paper'")
    raw = data.get("params")
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: no [params] table; give {' '.join(PARAMETER_NAMES)}")
    unknown = sorted(set(raw) - set(PARAMETER_NAMES))
    missing = [k for k in PARAMETER_NAMES if k not in raw]
    if unknown or missing:
        what = f"unknown {', '.join(unknown)}" if unknown else f"missing {', '.join(missing)}"
        raise ConfigError(f"{path}: [params] {what}; the keys are {' '.join(PARAMETER_NAMES)}")
    for k in PARAMETER_NAMES:
        if isinstance(raw[k], bool) or not isinstance(raw[k], (int, float)):
            raise ConfigError(f"{path}: [params] {k} = {raw[k]!r} is not a number")
    try:
        params = PlantParams(**{k: float(raw[k]) for k in PARAMETER_NAMES})
    except DrrsError as exc:
        raise ConfigError(f"{path}: [params]: {exc}") from None
    eff_raw = data.get("effects", {})
    if not isinstance(eff_raw, dict):
        raise ConfigError(f"{path}: effects must be a table")
    overrides: dict[str, float] = {}
    for k, v in eff_raw.items():
        if k not in EFFECT_NAMES:
            raise ConfigError(
                f"{path}: [effects] unknown {k!r}; the keys are {' '.join(EFFECT_NAMES)}"
            )
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{path}: [effects] {k} = {v!r} is not a number")
        if k in _INT_EFFECTS and float(v) != int(v):
            raise ConfigError(f"{path}: [effects] {k} = {v!r} must be a whole number")
        overrides[k] = int(v) if k in _INT_EFFECTS else float(v)
    try:
        effects = effects_with_overrides(RigEffects(), overrides)
    except DrrsError as exc:
        raise ConfigError(f"{path}: [effects]: {exc}") from None
    extra = {k: v for k, v in data.items() if k not in ("format", "plant", "params", "effects")}
    return PresetFile(params=params, effects=effects, plant=plant, source=str(path), extra=extra)


def preset_from_file(path: str | Path) -> PlantParams:
    """The plant parameters of a preset file (:func:`read_preset_file` for all of it)."""
    return read_preset_file(path).params


# ---------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------


def toml_value(v: Any) -> str:
    """``v`` as a TOML value: a number (``repr``, exact), string, bool or list of them."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML value for {type(v).__name__}")


def preset_text(
    params: PlantParams,
    effects: RigEffects,
    *,
    plant: str = "gimbal",
    header: str = "",
    tables: dict[str, dict[str, Any]] | None = None,
) -> str:
    """The text of a preset file; ``tables`` are further ``[name]`` tables of plain values."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines += [f"format = {FORMAT}", f"plant = {toml_value(plant)}", "", "[params]"]
    lines += [f"{k} = {toml_value(float(getattr(params, k)))}" for k in PARAMETER_NAMES]
    lines += ["", "[effects]"]
    for k in EFFECT_NAMES:
        v = getattr(effects, k)
        lines.append(f"{k} = {toml_value(int(v) if k in _INT_EFFECTS else float(v))}")
    for name, table in (tables or {}).items():
        lines += ["", f"[{name}]"]
        lines += [f"{k} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def write_preset_file(path: str | Path, text: str, *, overwrite: bool = False) -> None:
    """Write a preset file's text atomically; an existing file only with ``overwrite``.

    Raises
    ------
    ConfigError
        If ``path`` exists and ``overwrite`` is false, or is a folder.

    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{str(path)!r} is a folder; give a file name for the preset")
    if path.exists() and not overwrite:
        raise ConfigError(f"{str(path)!r} already exists; choose another name or pass --overwrite")

    def write(tmp: str) -> None:
        Path(tmp).write_text(text, encoding="utf-8")

    atomic_write(path, write, suffix=".toml")
