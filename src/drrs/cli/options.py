"""Options several subcommands share: their defaults, their declaration and their reading."""

from __future__ import annotations

import argparse
import inspect
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from drrs.commands import INTERPOLATIONS, Command, parse_command
from drrs.control.designs import controller_names
from drrs.effects import EFFECT_NAMES, RigEffects, effects_with_overrides, preset_effects
from drrs.errors import ConfigError
from drrs.params import PARAMETER_NAMES, PlantParams, preset, preset_names, with_overrides
from drrs.parsing import parse_number, parse_vector
from drrs.parsing import parse_sets as parse_sets
from drrs.presetfile import PresetFile, read_preset_file
from drrs.validate import PLANTS
from drrs.version import __version__

if TYPE_CHECKING:
    from numpy.typing import NDArray

    FloatArray = NDArray[Any]

#: Defaults shared by ``simulate``, ``run`` and ``replay``: the paper's plant,
#: controller and step command (section 4.1).
DEFAULT_PRESET = "paper"
DEFAULT_CONTROLLER = "paper"
DEFAULT_COMMAND = "step:pi/4,-pi/3"
DEFAULT_PLANT = "gimbal"


def _version() -> str:
    return __version__


def _accepts(func: Callable[..., Any], name: str) -> bool:
    try:
        return name in inspect.signature(func).parameters
    except (TypeError, ValueError):
        return False


def _plant_kw(func: Callable[..., Any], plant: str) -> dict[str, Any]:
    """``{"plant": plant}`` if ``func`` takes it; ``--plant paper`` needs that."""
    if _accepts(func, "plant"):
        return {"plant": plant}
    if plant != DEFAULT_PLANT:
        raise ConfigError(
            f"--plant {plant}: this version of drrs simulates only the {DEFAULT_PLANT}"
        )
    return {}


def _preset_file(args: argparse.Namespace) -> PresetFile | None:
    """The ``--preset-file`` of ``args`` read (and checked against ``--plant``), or ``None``."""
    path = getattr(args, "preset_file", None)
    if path is None:
        return None
    cached = getattr(args, "_preset_file_read", None)
    if isinstance(cached, PresetFile):
        return cached
    if args.preset not in (None, DEFAULT_PRESET):
        raise ConfigError(
            f"--preset {args.preset} and --preset-file {path} both give the plant; keep one"
        )
    pf = read_preset_file(path)
    if args.plant is not None and args.plant != pf.plant:
        raise ConfigError(
            f"--preset-file {path} holds for the {pf.plant} plant model, not the {args.plant}; "
            f"give --plant {pf.plant}"
        )
    args._preset_file_read = pf
    return pf


def _params(args: argparse.Namespace) -> PlantParams:
    pf = _preset_file(args)
    base = pf.params if pf is not None else preset(args.preset)
    return with_overrides(base, parse_sets(args.set))


def _preset_label(args: argparse.Namespace) -> str:
    """What the plant came from, for a run's metadata: the preset's name or the file."""
    path = getattr(args, "preset_file", None)
    return f"file:{path}" if path is not None else str(args.preset)


def _command(args: argparse.Namespace) -> Command:
    return parse_command(args.command, interp=args.interp)


def _x0(args: argparse.Namespace) -> FloatArray | None:
    if args.x0 is None:
        return None
    return np.array(parse_vector(args.x0, "--x0 PHI_V,PHI_H,DPHI_V,DPHI_H", 4))


def _criterion(args: argparse.Namespace) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in ("require_rms", "require_final"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise ConfigError(
                f"--{name.replace('_', '-')} {v:g} must be a non-negative angle [rad]"
            )
        out[name] = v
    out["explore"] = bool(getattr(args, "explore", False))
    if not (math.isfinite(args.rms_from) and args.rms_from >= 0):
        raise ConfigError(f"--rms-from {args.rms_from:g} must be a non-negative time [s]")
    return out


def _phi_v_limit(args: argparse.Namespace) -> float:
    v = args.phi_v_limit
    if not (math.isfinite(v) and 0 < v < 90):
        raise ConfigError(f"--phi-v-limit {v:g} must lie between 0 and 90 deg")
    return math.radians(v)


def seed_option(text: str) -> int:
    """The value of a ``--seed`` option: a non-negative integer (argparse ``type``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text[:40]!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} must be a non-negative integer, e.g. 0")
    return value


def _finite_option(name: str, value: float | None, *, positive: bool = True) -> None:
    if value is None:
        return
    if not math.isfinite(value) or (positive and value <= 0):
        raise ConfigError(f"{name} {value:g} must be a positive finite number")


def _effects_from_args(args: argparse.Namespace, base: RigEffects | None = None) -> RigEffects:
    if base is None:
        pf = _preset_file(args)
        if args.effects == "none":
            base = RigEffects()
        else:
            base = pf.effects if pf is not None else preset_effects(args.preset)
    overrides: dict[str, float] = {}
    for item in args.effect:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(
                f"--effect {item[:60]!r}: expected NAME=VALUE, e.g. --effect rotor_lag=0.1"
            )
        overrides[name] = parse_number(text, f"--effect {name[:30]}")
    return effects_with_overrides(base, overrides)


def _add_plant_options(s: argparse.ArgumentParser, *, from_recording: bool = False) -> None:
    dflt = "the recording's" if from_recording else None
    s.add_argument(
        "--preset",
        default=None if from_recording else DEFAULT_PRESET,
        choices=preset_names(),
        help="base plant parameters" + (f" (default: {dflt})" if dflt else ""),
    )
    s.add_argument(
        "--preset-file",
        default=None,
        metavar="FILE",
        help="base plant parameters and rig effects from a preset file (TOML, e.g. written "
        "by drrs identify) instead of --preset"
        + (" (replays through that model instead of the recording's)" if from_recording else ""),
    )
    s.add_argument(
        "--plant",
        default=None if from_recording else DEFAULT_PLANT,
        choices=PLANTS,
        help="plant model: gimbal (the physical equations of motion) or paper (the paper's "
        "printed equations)" + (f" (default: {dflt})" if dflt else ""),
    )
    s.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"override a plant parameter ({' '.join(PARAMETER_NAMES)}; SI; values may be "
        "written pi/4); repeatable" + (f" (default: {dflt})" if dflt else ""),
    )


def _add_run_options(s: argparse.ArgumentParser) -> None:
    _add_plant_options(s)
    s.add_argument(
        "--controller", default=DEFAULT_CONTROLLER, choices=controller_names(), help="controller"
    )
    s.add_argument(
        "--command",
        default=DEFAULT_COMMAND,
        metavar="SPEC",
        help="step:RV,RH | steps:T1:RV,RH;T2:RV,RH;... | harmonic | harmonic:A,W | csv:PATH "
        "(rad, rad/s, s; default: %(default)s, the paper's step)",
    )
    s.add_argument(
        "--interp",
        default="linear",
        choices=INTERPOLATIONS,
        help="interpolation of a csv:PATH command: linear (straight lines, no acceleration "
        "fed forward), previous (hold each sample, followed like steps) or cubic (a natural "
        "spline, which overshoots between plateaus)",
    )
    s.add_argument(
        "--x0",
        default=None,
        metavar="PHI_V,PHI_H,DPHI_V,DPHI_H",
        help="initial state, four numbers [rad, rad, rad/s, rad/s], |PHI_V| below the pitch "
        "limit; may start with a minus (default: at rest at zero)",
    )


def _add_verdict_options(s: argparse.ArgumentParser) -> None:
    s.add_argument(
        "--require-rms",
        type=float,
        default=None,
        metavar="RAD",
        help="exit 6 unless the RMS error (largest axis) is at most this (in place of the "
        "default criterion: RMS error over the last 5 s below 0.02 rad)",
    )
    s.add_argument(
        "--require-final",
        type=float,
        default=None,
        metavar="RAD",
        help="exit 6 unless the final error (largest axis) is at most this",
    )
    s.add_argument(
        "--rms-from",
        type=float,
        default=0.0,
        metavar="S",
        help="start of the reported RMS error window [s]",
    )
    s.add_argument(
        "--explore",
        action="store_true",
        help="an exploratory run: exit 0 when it completes, tracked or not (the summary "
        "still says whether it tracked its command)",
    )


def _add_sampled_options(s: argparse.ArgumentParser, *, rate_default: float | None) -> None:
    s.add_argument(
        "--rate",
        type=float,
        default=rate_default,
        metavar="HZ",
        help="run the controller sampled at this rate [Hz] from encoder angles, on the "
        "plant with rig effects" + (" (default: continuous)" if rate_default is None else ""),
    )
    s.add_argument(
        "--effects",
        choices=("preset", "none"),
        default=None,
        help="rig effects: the preset's (default with --rate) or none (the ideal plant)",
    )
    s.add_argument(
        "--effect",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"override a rig effect ({' '.join(EFFECT_NAMES)}); repeatable",
    )
    s.add_argument("--seed", type=seed_option, default=0, help="seed of the measurement noise")
    s.add_argument(
        "--actuator-lag",
        type=float,
        default=None,
        metavar="S",
        help="rotor time constant the controller is told [s] (default: the rig's rotor_lag; "
        "0: none)",
    )
