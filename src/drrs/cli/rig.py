"""``drrs run`` and ``drrs replay``: a controller in real time on a rig, and its recording."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from typing import Any

import numpy as np

from drrs.cli.interrupts import _SIGNALS
from drrs.cli.options import (
    DEFAULT_PLANT,
    DEFAULT_PRESET,
    _add_plant_options,
    _add_run_options,
    _add_sampled_options,
    _add_verdict_options,
    _command,
    _criterion,
    _effects_from_args,
    _finite_option,
    _params,
    _plant_kw,
    _preset_file,
    _preset_label,
    _version,
    _x0,
    parse_sets,
)
from drrs.cli.usage import _Parser
from drrs.commands import parse_command
from drrs.control.designs import make_controller
from drrs.effects import RigEffects, effects_with_overrides, preset_effects
from drrs.errors import ConfigError, DrrsError
from drrs.params import PlantParams, preset, preset_names, with_overrides
from drrs.rig import (
    Rig,
    SafetyLimits,
    SimulatedRig,
    Supervisor,
    read_recording,
    replay_model,
    run_realtime,
)
from drrs.rig.quanser import SPEED_LOOP_LAG, Aero2Rig
from drrs.rig.recorder import check_record_path
from drrs.sampled import SampledController, angle_error_bound
from drrs.simulation import DEFAULT_PHI_V_LIMIT, check_start
from drrs.validate import check_budget, check_output_path, estimate_run
from drrs.verdict import EXIT_INTERRUPTED, EXIT_OK, errors, judge, window_rms

RIGS = ("simulated", "aero2")


class _RigDefault(str):
    """``--preset``'s default, which a real rig replaces with its own preset."""

    __slots__ = ()


def _cmd_run(args: argparse.Namespace) -> int:
    if args.rig not in RIGS:
        raise ConfigError(
            f"unknown rig {args.rig[:40]!r}; the command line knows {' and '.join(map(repr, RIGS))}"
        )
    aero2 = args.rig == "aero2"
    if not aero2 and (args.virtual or args.board_id is not None):
        raise ConfigError("--virtual and --board-id are options of --rig aero2; drop them")
    if isinstance(args.preset, _RigDefault):
        # a preset file gives the plant instead; the rig's default gives way to it
        args.preset = "quanser_aero2" if aero2 and args.preset_file is None else str(args.preset)
    check_record_path(args.record, overwrite=args.overwrite)
    check_output_path(args.record, "--record")
    for name in ("duration", "rate", "max_lateness"):
        _finite_option(f"--{name.replace('_', '-')}", getattr(args, name))
    if not (math.isfinite(args.pitch_limit) and 0 < args.pitch_limit < 90):
        raise ConfigError(
            f"--pitch-limit {args.pitch_limit:g} must lie between 0 and 90 deg (safety pitch_limit)"
        )
    if not (math.isfinite(args.yaw_limit) and args.yaw_limit >= 0):
        raise ConfigError(f"--yaw-limit {args.yaw_limit:g} must be 0 (none) or positive [deg]")
    if args.rotor_limit is not None and not (args.rotor_limit > 0):
        raise ConfigError(f"--rotor-limit {args.rotor_limit:g} must be positive [rad/s]")
    if args.fsync_every < 0:
        raise ConfigError(f"--fsync-every {args.fsync_every} must be 0 (never) or positive")
    crit = _criterion(args)
    sets = parse_sets(args.set)
    params = _params(args)
    command = _command(args)
    x0 = _x0(args)
    effects = _effects_from_args(args)
    if aero2:
        effects = _aero2_effects(effects, args.effect)
    # The command's limits are simulate's, and the supervisor's pitch limit.
    limit = min(DEFAULT_PHI_V_LIMIT, math.radians(args.pitch_limit))
    check_start(x0, command, args.duration, limit)
    est = estimate_run(duration=args.duration, dt=1e-3, output_dt=None, rate=args.rate)
    check_budget(
        dataclasses.replace(est, seconds=args.duration, csv_bytes=est.rows * 220.0),
        out=args.record,
    )
    rotor_limit = effects.rotor_limit if args.rotor_limit is None else args.rotor_limit
    limits = SafetyLimits(
        pitch_limit=math.radians(args.pitch_limit),
        yaw_limit=math.radians(args.yaw_limit) if args.yaw_limit else math.inf,
        rotor_limit=rotor_limit,
    )
    actuator_lag = effects.rotor_lag if args.actuator_lag is None else args.actuator_lag
    ctrl = SampledController(
        make_controller(args.controller, params),
        command,
        rate=args.rate,
        rotor_limit=rotor_limit,
        actuator_lag=actuator_lag,
        input_delay=effects.input_delay,
        angle_error=angle_error_bound(effects),
    )
    meta: dict[str, object] = {
        "rig": args.rig,
        "preset": _preset_label(args),
        "plant": args.plant,
        "sets": sets,
        "params": dataclasses.asdict(params),
        "command_spec": args.command,
        "interp": args.interp,
        "x0": None if x0 is None else x0.tolist(),
        "effects": dataclasses.asdict(effects),
        "actuator_lag": actuator_lag,
        "seed": args.seed,
        "drrs_version": _version(),
    }
    rig: Rig
    if aero2:
        if x0 is not None:
            raise ConfigError("--x0 cannot be given to a real rig: it starts where the arm is")
        rig = Aero2Rig(args.rate, board_id=args.board_id or "0", virtual=args.virtual)
        meta["board"] = rig.identifier
        meta["speed_loop_lag"] = rig.lag
    else:
        rig = SimulatedRig(
            params,
            effects,
            seed=args.seed,
            x0=x0,
            **_plant_kw(SimulatedRig, args.plant),
        )
    with rig:
        report = run_realtime(
            rig,
            ctrl,
            duration=args.duration,
            record=args.record,
            meta=meta,
            supervisor=Supervisor(limits),
            priority=args.priority,
            fsync_every=args.fsync_every,
            max_lateness=args.max_lateness,
            overwrite=args.overwrite,
        )
    rec = read_recording(args.record)
    t = rec.column("k") / args.rate
    y = np.column_stack([rec.column("phi_v"), rec.column("phi_h")])
    r = command.r_many(t)
    final, rms = errors(t, y, r, rms_from=args.rms_from)
    w, window = window_rms(t, y, r)
    v = judge(
        report.status, final, rms, rms_from=args.rms_from, window_rms=w, window=window, **crit
    )
    code = v.exit_code
    if report.status == "interrupted":
        code = _SIGNALS.code() if _SIGNALS.first is not None else EXIT_INTERRUPTED
    board = f"; {rig.timing()}" if isinstance(rig, Aero2Rig) else ""
    print(
        f"drrs run: {report.status} ({report.reason}); {v.summary()}; "
        f"{report.summary().split('; ', 1)[1]}{board}; recorded to {args.record}",
        file=sys.stderr,
    )
    return code


def _aero2_effects(effects: RigEffects, given: list[str]) -> RigEffects:
    """The effects the controller is told on an Aero 2: the speed loop's lag, no input delay.

    The adapter's rotor-speed loop (:mod:`drrs.rig.quanser`) makes the rotors
    follow a speed command with the lag :data:`~drrs.rig.quanser.SPEED_LOOP_LAG`,
    and writes each command as soon as it is computed from the sample just
    read; an ``--effect rotor_lag=`` or ``input_delay=`` given says otherwise.
    """
    named = {item.partition("=")[0].strip() for item in given}
    changes: dict[str, float] = {}
    if "rotor_lag" not in named:
        changes["rotor_lag"] = SPEED_LOOP_LAG
    if "input_delay" not in named:
        changes["input_delay"] = 0
    return effects_with_overrides(effects, changes)


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-12)
    if isinstance(a, dict) and isinstance(b, dict):
        return set(a) == set(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return _same(float(a), float(b))
    return a == b


def _cmd_replay(args: argparse.Namespace) -> int:
    rec = read_recording(args.record)
    if args.preset_file is not None:
        return _replay_through_file(args, rec)
    meta = rec.meta

    def setting(option: str, given: object, key: str, fallback: object) -> Any:
        recorded = meta.get(key)
        if recorded is None:
            return fallback if given is None else given
        if given is not None and not _same(given, recorded):
            raise ConfigError(
                f"{option} {given} differs from the recording's {key} {recorded}; replay "
                "uses what the recording says: drop the option"
            )
        return recorded

    preset_name = setting("--preset", args.preset, "preset", DEFAULT_PRESET)
    recorded_params = meta.get("params")
    from_file = str(preset_name).startswith("file:") and isinstance(recorded_params, dict)
    if not from_file and preset_name not in preset_names():
        raise ConfigError(f"the recording's preset {preset_name!r} is not one of {preset_names()}")
    plant = setting("--plant", args.plant, "plant", DEFAULT_PLANT)
    sets = setting("--set", parse_sets(args.set) if args.set else None, "sets", {})
    recorded_effects = meta.get("effects")
    base: RigEffects | None = None
    if args.effects == "none":
        base = RigEffects()
    elif args.effects == "preset" and not from_file:
        base = preset_effects(str(preset_name))
    elif isinstance(recorded_effects, dict):
        base = RigEffects(**recorded_effects)
    args.preset = preset_name
    effects = _effects_from_args(args, base)
    if isinstance(recorded_effects, dict):
        mine = dataclasses.asdict(effects)
        differ = [k for k in mine if not _same(mine[k], recorded_effects.get(k))]
        if differ:
            raise ConfigError(
                "rig effects differ from the recording's: "
                + ", ".join(f"{k} {mine[k]} (recorded {recorded_effects.get(k)})" for k in differ)
                + "; replay uses what the recording says: drop --effects/--effect"
            )
    if from_file:
        # the run's own parameters (its preset file's, with its --set applied)
        assert isinstance(recorded_params, dict)
        params = PlantParams(**{k: float(v) for k, v in recorded_params.items()})
    else:
        params = with_overrides(
            preset(str(preset_name)), {k: float(v) for k, v in dict(sets).items()}
        )
    return _replay_report(rec, params, effects, str(plant), f"{preset_name}, {plant}")


def _replay_through_file(args: argparse.Namespace, rec: Any) -> int:
    """``drrs replay --preset-file FILE``: the recording through that file's model."""
    pf = _preset_file(args)
    assert pf is not None
    plant = pf.plant if args.plant is None else args.plant
    base = RigEffects() if args.effects == "none" else pf.effects
    effects = _effects_from_args(args, base)
    params = with_overrides(pf.params, parse_sets(args.set))
    return _replay_report(rec, params, effects, plant, f"{args.preset_file}, {plant}")


def _replay_report(
    rec: Any, params: PlantParams, effects: RigEffects, plant: str, label: str
) -> int:
    meta = rec.meta
    fit = replay_model(rec, params, effects, plant=plant)
    state = "complete" if rec.complete else "cut short (no end mark)"
    tail = ""
    spec, rate = meta.get("command_spec"), meta.get("rate")
    if isinstance(spec, str) and isinstance(rate, (int, float)) and rate > 0:
        try:
            cmd = parse_command(spec, interp=str(meta.get("interp", "linear")))
            t = rec.column("k") / float(rate)
            y = np.column_stack([rec.column("phi_v"), rec.column("phi_h")])
            final, rms = errors(t, y, cmd.r_many(t))
            tail = (
                f"; recorded run against its command {spec}: final error "
                f"[{final[0]:.3g}, {final[1]:.3g}] rad, RMS error [{rms[0]:.3g}, {rms[1]:.3g}] rad"
            )
        except DrrsError:
            tail = f"; the recorded command {spec!r} cannot be rebuilt here"
    print(
        f"drrs replay: {len(fit.t)} samples, recording {state}; model ({label}"
        f") minus record: RMS [{fit.residual_rms[0]:.3g}, {fit.residual_rms[1]:.3g}] rad, "
        f"max [{fit.residual_max[0]:.3g}, {fit.residual_max[1]:.3g}] rad{tail}"
    )
    return EXIT_OK


def add_parsers(sub: argparse._SubParsersAction[_Parser]) -> None:
    """Add the ``drrs run`` and ``drrs replay`` subcommands to ``sub``."""
    r = sub.add_parser(
        "run",
        help="run a controller in real time on a rig, recording each sample",
        description="Run a sampled controller in real time on a rig under a safety "
        "supervisor, recording every sample as it goes (readable after a kill).",
    )
    r.add_argument(
        "--rig",
        default="simulated",
        help="the rig: simulated, or aero2 (a Quanser Aero 2 through Quanser's HIL SDK)",
    )
    r.add_argument(
        "--virtual",
        action="store_true",
        help="with --rig aero2: the virtual Aero 2 of Quanser Interactive Labs",
    )
    r.add_argument(
        "--board-id", default=None, help="with --rig aero2: the board identifier (default 0)"
    )
    _add_run_options(r)
    # --preset's default depends on the rig: quanser_aero2 on an Aero 2
    for action in r._actions:
        if action.dest == "preset":
            action.default = _RigDefault(DEFAULT_PRESET)
    r.add_argument("--duration", type=float, default=5.0, help="length of the run [s]")
    r.add_argument("--record", required=True, help="recording file, appended sample by sample")
    r.add_argument("--pitch-limit", type=float, default=60.0, help="safety |phi_v| limit [deg]")
    r.add_argument(
        "--yaw-limit", type=float, default=0.0, help="safety |phi_h| limit [deg], 0: none"
    )
    r.add_argument(
        "--rotor-limit", type=float, default=None, help="rotor speed limit [rad/s] (default: rig's)"
    )
    r.add_argument(
        "--priority", type=int, default=None, help="SCHED_FIFO priority (Linux) (default: normal)"
    )
    r.add_argument("--fsync-every", type=int, default=0, help="force to disk every N samples")
    r.add_argument(
        "--max-lateness",
        type=float,
        default=0.1,
        help="stop when a sample starts this late [s] (a stalled loop is unsafe)",
    )
    r.add_argument("--overwrite", action="store_true", help="replace an existing recording")
    _add_sampled_options(r, rate_default=500.0)
    _add_verdict_options(r)
    r.set_defaults(func=_cmd_run)

    q = sub.add_parser(
        "replay",
        help="replay a recorded run through the model",
        description="Replay a recording through the model it was made with (preset, plant, "
        "parameters and effects from the recording's metadata; an option that contradicts "
        "them is an error).",
    )
    q.add_argument("--record", required=True, help="recording file")
    _add_plant_options(q, from_recording=True)
    q.add_argument(
        "--effects",
        choices=("preset", "none"),
        default=None,
        help="model effects (default: the recording's)",
    )
    q.add_argument(
        "--effect",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a model effect (default: the recording's)",
    )
    q.set_defaults(func=_cmd_replay)
