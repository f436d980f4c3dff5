"""Loading a scenario file: ``--set`` overrides, then the checks of a run or a study."""

from __future__ import annotations

import inspect
import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drrs.control.designs import controller_names
from drrs.errors import ConfigError
from drrs.model import PLANTS
from drrs.montecarlo import DEFAULT_DT, DURATION, RMS_FROM, run_study
from drrs.montecarlo.budget import check_study_budget
from drrs.montecarlo.rig import ScaledEffects, check_rate, sampled_settings
from drrs.sampled import simulate_sampled
from drrs.simulation import simulate
from drrs.validate import check_budget, estimate_run

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib
from drrs.scenario.parts import (
    MONTECARLO_KEYS,
    RUN_KEYS,
    _command,
    _controller,
    _effects,
    _no_endpoint,
    _output,
    _plant,
    _preset_file,
)
from drrs.scenario.values import (
    _Context,
    _int,
    _number,
    _only,
    _positive,
    _relative_name,
    _str,
    _table,
)

KINDS = ("run", "montecarlo")

# --- loading ---------------------------------------------------------------------


def parse_set(item: str) -> tuple[list[str], Any]:
    """``KEY=VALUE`` of ``--set``: a dotted key and a TOML value (else a string).

    Raises
    ------
    ConfigError
        If the item has no ``=`` or an empty key.

    """
    key, sep, text = item.partition("=")
    parts = [p.strip() for p in key.split(".")]
    if not sep or not all(parts):
        raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. --set duration=2")
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()
    return parts, value


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    kind : ``"run"`` or ``"montecarlo"``
    name : its name (default the file's stem)
    source : the file (for messages)
    settings : the validated values, ready for :func:`run_scenario`

    """

    kind: str
    name: str
    source: str
    settings: dict[str, Any]


def load_scenario(path: str | Path, sets: Sequence[str] = ()) -> Scenario:
    """Read and validate a scenario file, with ``--set`` overrides.

    Raises
    ------
    ConfigError
        If the file is missing or not TOML, or a key is unknown, of the wrong
        type or out of range (the message names the key and its line).

    """
    path = Path(path)
    if path.is_dir() or not path.is_file():
        raise ConfigError(f"scenario {str(path)!r} does not exist or is not a file")
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    ctx = _Context(str(path), text)
    for item in sets:
        key, value = parse_set(item)
        node = data
        for i, k in enumerate(key[:-1]):
            nxt = node.setdefault(k, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"--set {item!r}: {'.'.join(key[: i + 1])} is not a table")
            node = nxt
        node[key[-1]] = value
        ctx.overridden.add(tuple(key))
    kind = _str(ctx, ["kind"], data.get("kind", "run"), KINDS)
    name = _str(ctx, ["name"], data.get("name", path.stem))
    if "description" in data:
        _str(ctx, ["description"], data["description"])
    build = _validate_run if kind == "run" else _validate_montecarlo
    return Scenario(kind=kind, name=name, source=str(path), settings=build(ctx, data))


def _validate_run(ctx: _Context, data: dict[str, Any]) -> dict[str, Any]:
    _no_endpoint(ctx, data)
    _only(ctx, [], data, RUN_KEYS)
    s: dict[str, Any] = {}
    plant_raw = data.get("plant", {})
    s["params"], s["model"], pf = _plant(ctx, plant_raw)
    preset_name = plant_raw.get("preset", "paper") if isinstance(plant_raw, dict) else "paper"
    s["duration"] = _positive(ctx, ["duration"], data.get("duration", 20.0))
    s["rate"] = _positive(ctx, ["rate"], data["rate"]) if "rate" in data else None
    s["seed"] = _int(ctx, ["seed"], data.get("seed", 0))
    s["dt"] = _positive(ctx, ["dt"], data.get("dt", 1e-3))
    s["output_dt"] = (
        _positive(ctx, ["output_dt"], data["output_dt"]) if "output_dt" in data else None
    )
    lim = _number(ctx, ["phi_v_limit_deg"], data.get("phi_v_limit_deg", 80.0))
    if not 0 < lim < 90:
        raise ctx.fail(["phi_v_limit_deg"], f"{lim:g} must lie in (0, 90) deg")
    s["phi_v_limit"] = math.radians(lim)
    if s["rate"] is None:
        for key in ("effects", "actuator_lag", "seed"):
            if key in data:
                raise ctx.fail([key], "applies to the sampled loop only: give rate too")
        s["effects"] = None
    else:
        s["effects"] = _effects(
            ctx, data.get("effects", {}), preset_name, None if pf is None else pf.effects
        )
    if "actuator_lag" in data:
        lag = _number(ctx, ["actuator_lag"], data["actuator_lag"])
        if lag < 0:
            raise ctx.fail(["actuator_lag"], f"{lag:g} must be at least 0 s")
        s["actuator_lag"] = lag
    else:
        s["actuator_lag"] = None
    s["controller_name"], s["controller"] = _controller(
        ctx, data.get("controller", {}), s["params"], s["model"]
    )
    s["command"] = _command(ctx, data.get("command", {}))
    s["output"] = _output(
        ctx,
        data.get("output", {}),
        ("csv", "figure"),
        {"csv": (".csv",), "figure": (".png", ".svg", ".pdf")},
    )
    if s["model"] is not None:
        _check_accepts(ctx, "plant", ["plant", "model"], s["rate"] is not None)
    if s["rate"] is not None and s["output_dt"] is not None:
        every = round(s["output_dt"] * s["rate"])
        if every < 1 or abs(every / s["rate"] - s["output_dt"]) > 1e-9 * max(1.0, s["output_dt"]):
            raise ctx.fail(["output_dt"], f"{s['output_dt']:g} s is not a multiple of 1/rate")
    s["estimate"] = _run_budget(ctx, s)
    return s


#: What to change when a run scenario is too large (the keys of the file).
RUN_HINT = "shorten duration, raise output_dt or dt, or lower rate"
#: The same for a Monte-Carlo scenario: continuous, sampled.
STUDY_HINTS = ("lower n, shorten duration or raise dt", "lower n, shorten duration or lower rate")


def _run_budget(ctx: _Context, s: Mapping[str, Any]) -> Any:
    """The run's estimate, refused as ``drrs simulate`` refuses the same sizes."""
    if s["rate"] is None:
        output_dt = 0.01 if s["output_dt"] is None else s["output_dt"]
        if output_dt < s["dt"]:
            raise ctx.fail(
                ["output_dt"], f"{output_dt:g} s must not be smaller than dt {s['dt']:g} s"
            )
    else:
        output_dt = s["output_dt"]
    est = estimate_run(duration=s["duration"], dt=s["dt"], output_dt=output_dt, rate=s["rate"])
    try:
        return check_budget(est, hint=RUN_HINT)
    except ConfigError as exc:
        raise ConfigError(f"{ctx.source}: {exc}") from None


def _check_accepts(ctx: _Context, param: str, key: Sequence[str], sampled: bool) -> None:
    fn: Callable[..., Any] = simulate_sampled if sampled else simulate
    if param not in inspect.signature(fn).parameters:
        raise ctx.fail(key, f"this version of drrs.{fn.__name__} takes no {param}= option")


def _validate_montecarlo(ctx: _Context, data: dict[str, Any]) -> dict[str, Any]:
    _no_endpoint(ctx, data)
    _only(ctx, [], data, MONTECARLO_KEYS)
    s: dict[str, Any] = {}
    s["n"] = _int(ctx, ["n"], data.get("n", 20), lo=1)
    s["seed"] = _int(ctx, ["seed"], data.get("seed", 0))
    s["dt"] = _positive(ctx, ["dt"], data.get("dt", DEFAULT_DT))
    s["duration"] = _positive(ctx, ["duration"], data.get("duration", DURATION))
    if s["duration"] <= RMS_FROM:
        raise ctx.fail(["duration"], f"{s['duration']:g} s must exceed {RMS_FROM:g} s (RMS window)")
    # More processes than cores run no faster; a file gets no more than the cores.
    s["jobs"] = min(_int(ctx, ["jobs"], data.get("jobs", 1), lo=1), os.cpu_count() or 1)
    s["store"] = (
        _relative_name(ctx, ["store"], _str(ctx, ["store"], data["store"]))
        if "store" in data
        else None
    )
    c = _table(ctx, ["controller"], data.get("controller", {}))
    _only(ctx, ["controller"], c, ("name",))
    s["controller"] = _str(ctx, ["controller", "name"], c.get("name", "robust"), controller_names())
    accepted = inspect.signature(run_study).parameters
    extra: dict[str, Any] = {}
    if "rate" in data:
        if "rate" not in accepted:
            raise ctx.fail(
                ["rate"], "this version of drrs.montecarlo.run_study has no sampled loop"
            )
        extra["rate"] = _positive(ctx, ["rate"], data["rate"])
        try:
            check_rate(extra["rate"])
        except ConfigError as exc:
            raise ctx.fail(["rate"], str(exc)) from None
    if "effects" in data:
        if "effects" not in accepted:
            raise ctx.fail(
                ["effects"], "this version of drrs.montecarlo.run_study has no rig effects"
            )
        table = data["effects"]
        if isinstance(table, dict) and "preset_file" in table:
            # a preset file's effects are scaled to each plant from the file's own
            # plant, as drrs montecarlo --preset-file does
            _only(ctx, ["effects"], table, ("preset_file",))
            pf = _preset_file(ctx, ["effects", "preset_file"], table["preset_file"])
            extra["effects"] = ScaledEffects(pf.effects, pf.params, f"file:{pf.source}")
        else:
            effects = _effects(ctx, table, "paper")
            name = table.get("preset", "paper")
            # A preset alone is scaled to each plant, as ``drrs montecarlo --effects``
            # does; with overrides the effects are used as given on every plant.
            extra["effects"] = name if set(table) == {"preset"} and name != "none" else effects
    if "plant" in data:
        t = _table(ctx, ["plant"], data["plant"])
        _only(ctx, ["plant"], t, ("model",))
        if "model" in t:
            if "plant" not in accepted:
                raise ctx.fail(["plant", "model"], "this drrs.montecarlo.run_study has no plant=")
            extra["plant"] = _str(ctx, ["plant", "model"], t["model"], tuple(PLANTS))
    s["extra"] = extra
    s["output"] = _output(
        ctx,
        data.get("output", {}),
        ("json", "figure"),
        {"json": (".json",), "figure": (".png", ".svg", ".pdf")},
    )

    try:
        rate, _ = sampled_settings(extra.get("rate"), extra.get("effects"))
    except ConfigError as exc:
        raise ctx.fail(["effects"], str(exc)) from None
    try:
        s["estimate"] = check_study_budget(
            n=s["n"],
            dt=s["dt"],
            rate=rate,
            jobs=s["jobs"],
            duration=s["duration"],
            hints=STUDY_HINTS,
        )
    except ConfigError as exc:
        raise ConfigError(f"{ctx.source}: {exc}") from None
    return s
