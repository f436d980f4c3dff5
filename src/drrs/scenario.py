"""Scenario files: a whole experiment in one TOML file (``drrs run-scenario``).

A ``run`` scenario (the default kind)::

    kind = "run"
    duration = 20.0          # [s]
    rate = 500.0             # [Hz]; absent: the continuous loop (drrs.simulate)
    seed = 0                 # measurement noise of the sampled loop
    dt = 1e-3                # integration step [s] (sampled loop: largest substep)
    output_dt = 0.01         # row spacing [s]
    phi_v_limit_deg = 80.0

    [plant]
    preset = "paper"         # drrs.preset names
    model = "gimbal"         # or "paper" (the paper's printed equations)
    beta_a = "pi/3"          # overrides of the preset: numbers or pi expressions

    [effects]                # rig effects of the sampled loop
    preset = "quanser_aero2" # or "none"
    rotor_lag = 0.1          # overrides (drrs.effects.EFFECT_NAMES)

    [controller]
    name = "paper"           # drrs.controller_names()
    q_weight = 10.0          # settings of that controller
    [controller.estimator]
    gamma = 1000.0

    [command]
    kind = "step"            # value = [rv, rh]
    # kind = "harmonic"      # amplitude, frequency, phase
    # kind = "steps"         # steps = [[t, rv, rh], ...]: piecewise constant

    [output]
    csv = "run.csv"          # relative to the output folder
    figure = "run.png"

A ``montecarlo`` scenario runs :func:`drrs.montecarlo.run_study`: top-level
``n``, ``seed``, ``dt``, ``duration``, ``jobs``, ``store`` (relative to the
output folder), ``rate``, ``[controller] name``, ``[plant] model``,
``[effects]`` and ``[output] json`` and ``figure``. An ``[effects]`` table
holding only a ``preset`` is scaled to each plant
(:func:`drrs.effects.scaled_to`); one with overrides is used as given on every
plant.

A scenario file is data, safe to run when someone else wrote it: it names no
network endpoint (a ``scheduler`` key is refused; the Dask scheduler is given
by ``--scheduler`` or ``run_scenario(scheduler=...)``), every file it names
is written inside the output folder (no absolute path, no ``..``, no symlink
leading out), no existing file is replaced without ``--overwrite``
(``overwrite=True``), and its sizes meet the limits of the command line
(:func:`drrs.validate.check_budget`). All of this is checked before any work.

Every key is checked: an unknown key, a value of the wrong type or out of
range is reported with the key and its line in the file. ``--set KEY=VALUE``
overrides a key (``duration=2``, ``plant.beta_a=pi/3``,
``command.value=[0.2,0.5]``); the value is read as TOML, else as a string.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs import plots
from drrs.commands import Command, Harmonic, Step
from drrs.control.designs import OracleController, PaperController, controller_names
from drrs.control.robust import RobustController, make_robust
from drrs.effects import (
    EFFECT_NAMES,
    RigEffects,
    effects_preset_names,
    effects_with_overrides,
    preset_effects,
)
from drrs.errors import CommandError, ConfigError, DrrsError
from drrs.estimation.finite_time import FiniteTimeEstimator
from drrs.estimation.least_squares import LeastSquaresEstimator
from drrs.model import DEFAULT_PLANT, PLANTS
from drrs.montecarlo import DEFAULT_DT, DURATION, RMS_FROM, run_study
from drrs.montecarlo.budget import check_study_budget
from drrs.montecarlo.rig import check_rate, sampled_settings
from drrs.params import PARAMETER_NAMES, preset, preset_names, with_overrides
from drrs.parsing import parse_number
from drrs.result import metadata_path
from drrs.runio import write_json_atomic
from drrs.sampled import simulate_sampled
from drrs.simulation import simulate
from drrs.validate import check_budget, check_scheduler, estimate_run

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

FloatArray = NDArray[np.float64]

KINDS = ("run", "montecarlo")


class StepSequence(Command):
    """A piecewise-constant command: ``r(t)`` is the value of the last step at or before ``t``.

    Before the first step's time the first value holds. The command counts as
    constant (the integral servo follows it), and its derivatives are zero
    between the switches.

    Parameters
    ----------
    steps : sequence of (t, rv, rh)
        Switch times [s], increasing and non-negative, and angles [rad].

    Raises
    ------
    CommandError
        If there is no step, a row is not three finite numbers, or the times
        do not increase.

    """

    constant = True

    def __init__(self, steps: Sequence[Sequence[float]]) -> None:
        try:
            arr = np.asarray(steps, dtype=float)
        except (TypeError, ValueError):
            raise CommandError("steps must be rows [t, rv, rh] of numbers") from None
        if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
            raise CommandError("steps must be a non-empty list of rows [t, rv, rh]")
        if not np.all(np.isfinite(arr)):
            raise CommandError("steps must be finite numbers")
        if arr[0, 0] < 0 or np.any(np.diff(arr[:, 0]) <= 0):
            raise CommandError("step times must be non-negative and increasing")
        self.times = arr[:, 0].copy()
        self.values = arr[:, 1:].copy()

    def _index(self, t: FloatArray) -> Any:
        return np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, None)

    def r(self, t: float) -> FloatArray:  # noqa: D102
        return self.values[int(self._index(np.asarray(t)))].copy()

    def r_many(self, t: FloatArray | Sequence[float]) -> FloatArray:  # noqa: D102
        return self.values[self._index(np.asarray(t, dtype=float).reshape(-1))]

    def dr(self, t: float) -> FloatArray:  # noqa: D102
        return np.zeros(2)

    def ddr(self, t: float) -> FloatArray:  # noqa: D102
        return np.zeros(2)

    def pitch_peak(self, duration: float) -> tuple[float, float] | None:  # noqa: D102
        live = [0] + [i for i in range(1, self.times.size) if self.times[i] <= duration]
        i = max(live, key=lambda j: abs(self.values[j, 0]))
        return float(max(self.times[i], 0.0)), float(self.values[i, 0])

    def describe(self) -> str:  # noqa: D102
        return f"{self.times.size} steps to {self.times[-1]:g} s"


# --- locating keys in the file ---------------------------------------------------

_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")


def line_of(text: str, key: Sequence[str]) -> int | None:
    """The 1-based line of ``key`` (a path of names) in TOML ``text``, if found.

    A table is found by its header, a key by ``name =`` inside its table, or
    as a dotted key; otherwise the first line assigning the last name.
    """
    if not key:
        return None
    want_table = ".".join(key)
    parent, name = ".".join(key[:-1]), key[-1]
    current = ""
    assign = re.compile(rf"^\s*(\"?){re.escape(name)}\1\s*=")
    dotted = re.compile(rf"^\s*{re.escape(want_table)}\s*=")
    lines = text.splitlines()
    for i, line in enumerate(lines, start=1):
        m = _HEADER.match(line)
        if m:
            current = m.group(1).replace(" ", "").replace('"', "")
            if current == want_table:
                return i
            continue
        if current == parent and assign.match(line):
            return i
        if current == "" and dotted.match(line):
            return i
    loose = re.compile(rf"(^|[\s{{,]){re.escape(name)}\s*=")
    for i, line in enumerate(lines, start=1):
        if loose.search(line.split("#", 1)[0]):
            return i
    return None


@dataclass
class _Context:
    """Where values come from, for error messages."""

    source: str
    text: str
    overridden: set[tuple[str, ...]] = field(default_factory=set)

    def where(self, key: Sequence[str]) -> str:
        k = tuple(key)
        dotted = ".".join(k)
        if any(k[: len(o)] == o for o in self.overridden):
            return f"--set {dotted}"
        line = line_of(self.text, k)
        return f"{self.source}:{line}: {dotted}" if line else f"{self.source}: {dotted}"

    def fail(self, key: Sequence[str], problem: str) -> ConfigError:
        return ConfigError(f"{self.where(key)}: {problem}")


# --- typed values ----------------------------------------------------------------


def _number(ctx: _Context, key: Sequence[str], v: Any, *, allow_pi: bool = False) -> float:
    if isinstance(v, bool):
        raise ctx.fail(key, f"expected a number, got {v!r}")
    if isinstance(v, (int, float)):
        x = float(v)
    elif allow_pi and isinstance(v, str):
        try:
            x = parse_number(v, ".".join(key))
        except ConfigError:
            raise ctx.fail(key, f'{v!r} is not a number (examples: 0.785, "pi/4")') from None
    else:
        raise ctx.fail(key, f"expected a number, got {type(v).__name__} {v!r}")
    if not math.isfinite(x):
        raise ctx.fail(key, f"{x} is not finite")
    return x


def _positive(ctx: _Context, key: Sequence[str], v: Any) -> float:
    x = _number(ctx, key, v)
    if x <= 0:
        raise ctx.fail(key, f"{x:g} must be positive")
    return x


def _int(ctx: _Context, key: Sequence[str], v: Any, *, lo: int = 0) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ctx.fail(key, f"expected an integer, got {v!r}")
    if v < lo:
        raise ctx.fail(key, f"{v} must be at least {lo}")
    return int(v)


def _str(ctx: _Context, key: Sequence[str], v: Any, choices: Sequence[str] | None = None) -> str:
    if not isinstance(v, str):
        raise ctx.fail(key, f"expected a string, got {v!r}")
    if choices is not None and v not in choices:
        raise ctx.fail(key, f"{v!r} is not one of {', '.join(choices)}")
    return v


def _vector(ctx: _Context, key: Sequence[str], v: Any, n: int) -> list[float]:
    if not isinstance(v, list) or len(v) != n:
        raise ctx.fail(key, f"expected a list of {n} numbers, got {v!r}")
    return [_number(ctx, key, x, allow_pi=True) for x in v]


def _table(ctx: _Context, key: Sequence[str], v: Any) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise ctx.fail(key, f"expected a table, got {v!r}")
    return v


def _only(
    ctx: _Context, key: Sequence[str], table: Mapping[str, Any], known: Sequence[str]
) -> None:
    for k in table:
        if k not in known:
            where = f"[{'.'.join(key)}]" if key else "the top level"
            raise ctx.fail(
                [*key, k], f"unknown key in {where}; known keys: {', '.join(sorted(known))}"
            )


# --- the parts of a scenario -----------------------------------------------------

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


def _relative_name(ctx: _Context, key: Sequence[str], name: str) -> str:
    """``name`` if it is a plain relative path (no ``..``, NUL or line break), else raise."""
    fix = "give a name relative to the --out folder, such as 'run.csv' or 'sub/run.csv'"
    if not name.strip() or any(c in name for c in "\0\n\r"):
        raise ctx.fail(key, f"{name[:60]!r} is empty or holds a NUL or line break; {fix}")
    p = Path(name)
    if p.is_absolute() or name.startswith("~"):
        raise ctx.fail(key, f"{name[:60]!r} is an absolute path; outputs stay inside --out: {fix}")
    if ".." in p.parts:
        raise ctx.fail(key, f"{name[:60]!r} climbs out with '..'; outputs stay inside --out: {fix}")
    return name


def _plant(ctx: _Context, raw: Any) -> tuple[Any, str | None]:
    t = _table(ctx, ["plant"], raw)
    _only(ctx, ["plant"], t, ("preset", "model", *PARAMETER_NAMES))
    name = _str(ctx, ["plant", "preset"], t.get("preset", "paper"), preset_names())
    model = None
    if "model" in t:
        model = _str(ctx, ["plant", "model"], t["model"], tuple(PLANTS))
    overrides = {
        k: _number(ctx, ["plant", k], v, allow_pi=True)
        for k, v in t.items()
        if k in PARAMETER_NAMES
    }
    try:
        params = with_overrides(preset(name), overrides)
    except DrrsError as exc:
        key = ["plant", next(iter(overrides))] if len(overrides) == 1 else ["plant"]
        raise ctx.fail(key, str(exc)) from None
    return params, model


def _effects(ctx: _Context, raw: Any, plant_preset: str) -> Any:
    t = _table(ctx, ["effects"], raw)
    _only(ctx, ["effects"], t, ("preset", *EFFECT_NAMES))
    name = _str(
        ctx, ["effects", "preset"], t.get("preset", plant_preset), (*effects_preset_names(), "none")
    )
    base = RigEffects() if name == "none" else preset_effects(name)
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


def _float_fields(cls: type) -> tuple[str, ...]:
    return tuple(
        f.name
        for f in dataclasses.fields(cls)
        if f.init and f.name not in ("estimator", "name") and f.type in ("float", float)
    )


def _controller_settings() -> dict[str, tuple[tuple[str, ...], tuple[str, ...], bool]]:
    """Per controller: its float settings, its estimator's, and whether it takes ``theta0``."""
    weights = ("q_weight", "r_weight")
    return {
        "paper": (weights, _float_fields(FiniteTimeEstimator), True),
        "oracle": (weights, (), False),
        "robust": (_float_fields(RobustController), _float_fields(LeastSquaresEstimator), False),
    }


def _controller(ctx: _Context, raw: Any, params: Any, plant: str | None) -> tuple[str, Any]:
    """The controller's name and what to pass as ``controller=`` (the name or an instance)."""
    t = _table(ctx, ["controller"], raw)
    name = _str(ctx, ["controller", "name"], t.get("name", "paper"), controller_names())
    table = _controller_settings()
    if name not in table:
        _only(ctx, ["controller"], t, ("name",))
        return name, name
    scalars, est_fields, takes_theta0 = table[name]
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
        return name, _build_controller(name, params, plant, settings, est, theta0)
    except DrrsError as exc:
        raise ctx.fail(["controller"], str(exc)) from None


def _build_controller(
    name: str,
    params: Any,
    plant: str | None,
    settings: dict[str, float],
    est: dict[str, float],
    theta0: list[float] | None,
) -> Any:
    """The controller ``name`` with settings, for a run on ``plant`` (default the default)."""
    model = DEFAULT_PLANT if plant is None else plant
    kwargs: dict[str, Any] = dict(settings)

    if name == "paper":
        return PaperController(
            estimator=FiniteTimeEstimator(**est),
            theta0=None if theta0 is None else np.asarray(theta0),
            **kwargs,
        )
    if name == "oracle":
        return OracleController(params, plant=model, **kwargs)
    base = make_robust(params, model)
    if est:
        kwargs["estimator"] = dataclasses.replace(base.estimator, **dict[str, Any](est))
    return dataclasses.replace(base, **kwargs)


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
        return StepSequence([_vector(ctx, ["command", "steps"], r, 3) for r in rows])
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
    s["params"], s["model"] = _plant(ctx, plant_raw)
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
        s["effects"] = _effects(ctx, data.get("effects", {}), preset_name)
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
        effects = _effects(ctx, data["effects"], "paper")
        table = data["effects"]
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


# --- running ---------------------------------------------------------------------


#: The first bytes of an SQLite file (a result store a study resumes).
SQLITE_HEADER = b"SQLite format 3\x00"


def _is_sqlite(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            return fh.read(len(SQLITE_HEADER)) == SQLITE_HEADER
    except OSError:
        return False


def _targets(scenario: Scenario, out: Path) -> list[tuple[str, Path]]:
    """Every file the scenario writes: its key, and the path inside ``out``."""
    names = scenario.settings["output"]
    found = [(f"output.{k}", out / v) for k, v in names.items()]
    if scenario.kind == "run" and "csv" in names:
        found.append(("output.csv (its metadata)", metadata_path(out / names["csv"])))
    return found


def _check_inside(where: str, path: Path, inside: Path) -> Path:
    """``path`` resolved, if it lies inside the resolved folder ``inside``, else raise."""
    real = path.resolve()
    if real == inside or not real.is_relative_to(inside):
        raise ConfigError(
            f"{where} {str(path)!r} leads outside the --out folder {str(inside)!r} (through a "
            "symlink); give a name inside --out that no symlink leads out of"
        )
    probe = real.parent
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(f"{where} {str(path)!r}: {str(probe)!r} is not a folder")
    return real


def _preflight(
    scenario: Scenario, out: Path, *, scheduler: str | None, overwrite: bool
) -> str | None:
    """Check where the scenario writes and connects, before any work; the scheduler checked.

    Raises
    ------
    ConfigError
        For an output leading outside ``out`` or onto an existing file (without
        ``overwrite``), a store that is not one, a run's CSV the disk cannot
        hold, or a ``scheduler`` that cannot be used.
    """
    src = scenario.source
    s = scenario.settings
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} exists and is not a folder")
    inside = out.resolve()
    seen: dict[Path, str] = {}
    for key, path in _targets(scenario, out):
        where = f"{src}: {key}"
        real = _check_inside(where, path, inside)
        if real in seen:
            raise ConfigError(f"{where} {str(path)!r} is also {seen[real]}; give another name")
        seen[real] = key
        if path.is_dir():
            raise ConfigError(f"{where} {str(path)!r} is a folder; give a file name")
        if (path.exists() or path.is_symlink()) and not overwrite:
            raise ConfigError(
                f"{where} {str(path)!r} exists; give --overwrite to replace it, or another name"
            )
    if scenario.kind == "run":
        if scheduler is not None:
            raise ConfigError(
                f"--scheduler applies to a montecarlo scenario; {src} is a run: drop --scheduler"
            )
        if "csv" in s["output"]:
            check_budget(s["estimate"], out=out / s["output"]["csv"], hint=RUN_HINT)
        return None
    if s["store"] is not None:
        path = out / s["store"]
        where = f"{src}: store"
        real = _check_inside(where, path, inside)
        if real in seen:
            raise ConfigError(f"{where} {str(path)!r} is also {seen[real]}; give another name")
        if path.is_dir():
            raise ConfigError(f"{where} {str(path)!r} is a folder; give a file name")
        # An existing store is resumed; any other existing file is not written over.
        if path.exists() and not _is_sqlite(path) and not overwrite:
            raise ConfigError(
                f"{where} {str(path)!r} exists and is not a result store; give --overwrite to "
                "replace it, or another name"
            )
    return check_scheduler(scheduler)


def run_scenario(
    scenario: Scenario,
    out_dir: str | Path = ".",
    *,
    scheduler: str | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Run a scenario and write its outputs into ``out_dir``.

    Parameters
    ----------
    scenario : Scenario
        From :func:`load_scenario`.
    out_dir : path
        The folder every output goes to; a file named in the scenario that
        would lead outside it (through a symlink) is refused.
    scheduler : str, optional
        A Monte-Carlo scenario's Dask scheduler (``"local"`` or an address),
        as :func:`drrs.montecarlo.run_study` takes it; a file never names one.
    overwrite : bool
        Replace existing output files; without it an existing one is refused.

    Returns
    -------
    dict
        ``{"result": Result}`` (run) or ``{"report": dict}`` (montecarlo), and
        ``"written"``: the paths of the files written.

    Raises
    ------
    ConfigError
        Before any work: for an output leading outside ``out_dir``, an existing
        output without ``overwrite``, a ``store`` that is an existing file but
        no result store, a CSV the disk cannot hold, a ``scheduler`` that
        cannot be reached or is given to a run.

    """
    out = Path(out_dir)
    scheduler = _preflight(scenario, out, scheduler=scheduler, overwrite=overwrite)
    s = scenario.settings
    if scenario.kind == "montecarlo":
        return _run_montecarlo(scenario, out, scheduler)
    kwargs: dict[str, Any] = {}
    if s["model"] is not None:
        kwargs["plant"] = s["model"]
    if s["rate"] is None:
        res = simulate(
            s["params"],
            controller=s["controller"],
            command=s["command"],
            duration=s["duration"],
            dt=s["dt"],
            output_dt=0.01 if s["output_dt"] is None else s["output_dt"],
            phi_v_limit=s["phi_v_limit"],
            **kwargs,
        )
    else:
        res = simulate_sampled(
            s["params"],
            controller=s["controller"],
            command=s["command"],
            duration=s["duration"],
            rate=s["rate"],
            effects=s["effects"],
            seed=s["seed"],
            actuator_lag=s["actuator_lag"],
            output_dt=s["output_dt"],
            max_substep=s["dt"],
            phi_v_limit=s["phi_v_limit"],
            **kwargs,
        )
    written = []
    if "csv" in s["output"]:
        path = out / s["output"]["csv"]
        res.to_csv(path)
        written.append(path)
    if "figure" in s["output"]:
        path = out / s["output"]["figure"]
        sampled = f", sampled at {s['rate']:g} Hz" if s["rate"] else ""
        fig = plots.plot_response(
            [(s["controller_name"], res)],
            title=f"{scenario.name}: {res.command}{sampled}",
            plant=s["model"] or DEFAULT_PLANT,
        )
        plots.save(fig, path)
        written.append(path)
    return {"result": res, "written": written}


def _run_montecarlo(scenario: Scenario, out: Path, scheduler: str | None) -> dict[str, Any]:
    s = scenario.settings
    store = s["store"]
    if store is not None:
        path = out / store
        if path.exists() and not _is_sqlite(path):
            path.unlink()  # not a store: replaced, as --overwrite asked (_preflight)
        store = str(path)
        path.parent.mkdir(parents=True, exist_ok=True)
    report = run_study(
        controller=s["controller"],
        n=s["n"],
        seed=s["seed"],
        dt=s["dt"],
        jobs=s["jobs"],
        scheduler=scheduler,
        store=store,
        duration=s["duration"],
        **s["extra"],
    )
    written = []
    if "json" in s["output"]:
        path = out / s["output"]["json"]
        write_json_atomic(path, report)
        written.append(path)
    if "figure" in s["output"]:
        path = out / s["output"]["figure"]
        plots.save(plots.plot_montecarlo(report, title=""), path)
        written.append(path)
    return {"report": report, "written": written}
