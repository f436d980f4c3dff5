"""The ``drrs`` command line.

Every input error is reported as one line on standard error with exit code 2,
and no output file is left behind.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from drrs.commands import Command, Step, parse_command
from drrs.control.designs import controller_names
from drrs.effects import EFFECT_NAMES, RigEffects, effects_with_overrides, preset_effects
from drrs.errors import ConfigError, DrrsError
from drrs.params import PARAMETER_NAMES, PlantParams, preset, preset_names, with_overrides
from drrs.simulation import DEFAULT_PHI_V_LIMIT, Result, simulate


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def parse_sets(items: Sequence[str]) -> dict[str, float]:
    """Parse ``NAME=VALUE`` items of ``--set`` (values may use ``pi``, e.g. ``pi/4``)."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(f"--set {item!r}: expected NAME=VALUE, e.g. --set kf=4e-3")
        if name not in PARAMETER_NAMES:
            raise ConfigError(
                f"--set {item!r}: unknown parameter {name!r}; "
                f"settable names are {' '.join(PARAMETER_NAMES)}"
            )
        out[name] = parse_number(text, f"--set {name}")
    return out


def parse_number(text: str, what: str) -> float:
    """A float, or a simple expression in ``pi`` such as ``-pi/4`` or ``3*pi/4``."""
    t = text.strip().lower()
    try:
        return float(t)
    except ValueError:
        pass
    allowed = set("0123456789.e+-*/() pi")
    if t and set(t) <= allowed:
        try:
            value = eval(t, {"__builtins__": {}}, {"pi": math.pi})
            return float(value)
        except Exception:
            pass
    raise ConfigError(f"{what}: {text!r} is not a number (examples: 0.785, pi/4, -3*pi/4)")


def _plant_and_command(args: argparse.Namespace) -> tuple[PlantParams, Command]:
    """The plant (``--preset`` with ``--set``) and command (default the paper's step)."""
    params = with_overrides(preset(args.preset), parse_sets(args.set))
    return params, parse_command(args.command) if args.command else Step()


def _write_run(res: Result, out: str, label: str) -> int:
    """Write ``res`` as CSV and report it in one line on standard error."""
    res.to_csv(out)
    print(
        f"{res.controller}, {res.command}{label}: {res.status} ({res.message}); "
        f"{len(res.t)} rows written to {out}",
        file=sys.stderr,
    )
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    if Path(args.out).is_dir():
        raise ConfigError(f"--out {args.out!r} is a folder; give a CSV file path")
    if args.rate is not None or args.effects is not None or args.effect:
        return _cmd_simulate_sampled(args)
    params, command = _plant_and_command(args)
    res = simulate(
        params,
        controller=args.controller,
        command=command,
        duration=args.duration,
        dt=args.dt,
        output_dt=args.output_dt,
        phi_v_limit=math.radians(args.phi_v_limit),
    )
    return _write_run(res, args.out, "")


def _cmd_paper(args: argparse.Namespace) -> int:
    from drrs.experiments import run_paper

    run_paper(
        Path(args.out),
        duration=args.duration,
        jobs=args.jobs,
        progress=not args.quiet,
    )
    return 0


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from drrs.montecarlo import DEFAULT_DT, plot_geometry, run_study, write_json_atomic

    if args.controller not in controller_names():
        raise ConfigError(
            f"unknown controller {args.controller!r}; choose one of {', '.join(controller_names())}"
        )
    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise ConfigError(f"--out {args.out!r} must name a .json file")
    if args.store is not None and Path(args.store).resolve() == out.resolve():
        raise ConfigError(f"--store {args.store!r} is the --out file; give another path")
    report = run_study(
        controller=args.controller,
        n=args.n,
        seed=args.seed,
        dt=DEFAULT_DT if args.dt is None else args.dt,
        jobs=args.jobs,
        scheduler=None if args.scheduler in (None, "none") else args.scheduler,
        store=args.store,
        progress=not args.quiet,
    )
    write_json_atomic(out, report)
    plot_geometry(report, out.with_suffix(".png"))
    lo, hi = report["ci95"]
    print(
        f"{args.controller}: success {report['successes']}/{report['n']} = "
        f"{100 * report['success_rate']:.2f} % (95 % CI {100 * lo:.2f}-{100 * hi:.2f} %); "
        f"wrote {out} and {out.with_suffix('.png')}",
        file=sys.stderr,
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``drrs`` argument parser."""
    parser = _Parser(prog="drrs", description="Adaptive control of dual-rotor rotational systems.")
    sub = parser.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    _add_rig_parsers(sub)
    # Figures, animations and scenario files: each module adds its subcommand,
    # whose handler is its main(args).
    from drrs import animate, plots, scenario

    for module in (plots, animate, scenario):
        module.add_parser(sub)

    p = sub.add_parser("paper", help="reproduce every experiment of the paper's section 4")
    p.add_argument("--out", required=True, help="output folder for figures and metrics.json")
    p.add_argument("--duration", type=float, default=20.0, help="length of each run [s]")
    p.add_argument("--jobs", type=int, default=0, help="worker processes (0: one per core)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_paper)

    s = sub.add_parser("simulate", help="simulate one closed-loop run and write it as CSV")
    s.add_argument("--preset", default="paper", choices=preset_names(), help="base plant")
    s.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"override a plant parameter ({' '.join(PARAMETER_NAMES)}); repeatable",
    )
    s.add_argument("--controller", default="paper", help=f"one of {', '.join(controller_names())}")
    s.add_argument(
        "--command",
        default=None,
        help="step:RV,RH | harmonic | harmonic:A,W | csv:PATH (default: the paper's step)",
    )
    s.add_argument("--duration", type=float, default=20.0, help="length of the run [s]")
    s.add_argument("--dt", type=float, default=1e-3, help="integration step [s]")
    s.add_argument("--output-dt", type=float, default=0.01, help="CSV row spacing [s]")
    s.add_argument(
        "--phi-v-limit",
        type=float,
        default=math.degrees(DEFAULT_PHI_V_LIMIT),
        help="stop when |phi_v| reaches this [deg]",
    )
    s.add_argument("--out", required=True, help="CSV file to write")
    _add_sampled_options(s, rate_default=None)
    s.set_defaults(func=_cmd_simulate)

    m = sub.add_parser(
        "montecarlo", help="success rate of a controller over random plants (JSON and PNG)"
    )
    m.add_argument("--controller", default="robust", help=f"one of {', '.join(controller_names())}")
    m.add_argument("--n", type=int, default=500, help="number of random plants")
    m.add_argument("--seed", type=int, default=0, help="seed of the draws")
    m.add_argument(
        "--dt", type=float, default=None, help="base integration step [s] (default 0.02)"
    )
    m.add_argument(
        "--jobs", type=int, default=2, help="worker processes (Dask workers with --scheduler local)"
    )
    m.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on Dask: 'local' starts a LocalCluster of --jobs workers, anything else is a "
        "scheduler address (tcp://host:8786); default: this machine's processes",
    )
    m.add_argument(
        "--store",
        default=None,
        metavar="FILE.sqlite",
        help="SQLite store the runs stream into; the same command with the same store resumes "
        "where it stopped",
    )
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.add_argument("--out", required=True, help="JSON file to write (the PNG goes next to it)")
    m.set_defaults(func=_cmd_montecarlo)
    return parser


# --- Sampled-data loop and rigs -------------------------------------------------


def _add_sampled_options(s: argparse.ArgumentParser, *, rate_default: float | None) -> None:
    s.add_argument(
        "--rate",
        type=float,
        default=rate_default,
        metavar="HZ",
        help="run the controller sampled at this rate [Hz] from encoder angles, on the "
        "plant with rig effects" + ("" if rate_default is None else f" (default {rate_default:g})"),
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
    s.add_argument("--seed", type=int, default=0, help="seed of the measurement noise")
    s.add_argument(
        "--actuator-lag",
        type=float,
        default=None,
        metavar="S",
        help="rotor time constant the controller is told [s] (default: the rig's rotor_lag; "
        "0: none)",
    )


def _effects_from_args(args: argparse.Namespace) -> RigEffects:
    base = RigEffects() if args.effects == "none" else preset_effects(args.preset)
    overrides: dict[str, float] = {}
    for item in args.effect:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(
                f"--effect {item!r}: expected NAME=VALUE, e.g. --effect rotor_lag=0.1"
            )
        overrides[name] = parse_number(text, f"--effect {name}")
    return effects_with_overrides(base, overrides)


def _cmd_simulate_sampled(args: argparse.Namespace) -> int:
    from drrs.sampled import simulate_sampled

    if args.rate is None:
        raise ConfigError(
            "--effects and --effect apply to the sampled loop: give --rate HZ too (e.g. --rate 500)"
        )
    params, command = _plant_and_command(args)
    effects = _effects_from_args(args)
    res = simulate_sampled(
        params,
        controller=args.controller,
        command=command,
        duration=args.duration,
        rate=args.rate,
        effects=effects,
        seed=args.seed,
        actuator_lag=args.actuator_lag,
        output_dt=args.output_dt,
        max_substep=args.dt,
        phi_v_limit=math.radians(args.phi_v_limit),
    )
    return _write_run(res, args.out, ", sampled")


def _cmd_run(args: argparse.Namespace) -> int:
    import dataclasses
    import signal
    import threading

    from drrs.control.designs import make_controller
    from drrs.rig import SafetyLimits, SimulatedRig, Supervisor, run_realtime
    from drrs.sampled import SampledController, angle_error_bound

    params = with_overrides(preset(args.preset), parse_sets(args.set))
    command = parse_command(args.command) if args.command else Step([0.3, 1.0])
    effects = _effects_from_args(args)
    if args.rig != "simulated":
        raise ConfigError(f"unknown rig {args.rig!r}; the command line knows 'simulated'")
    rotor_limit = effects.rotor_limit if args.rotor_limit is None else args.rotor_limit
    limits = SafetyLimits(
        pitch_limit=math.radians(args.pitch_limit),
        yaw_limit=math.radians(args.yaw_limit) if args.yaw_limit else math.inf,
        rotor_limit=rotor_limit,
    )
    ctrl = SampledController(
        make_controller(args.controller, params),
        command,
        rate=args.rate,
        rotor_limit=rotor_limit,
        actuator_lag=effects.rotor_lag if args.actuator_lag is None else args.actuator_lag,
        input_delay=effects.input_delay,
        angle_error=angle_error_bound(effects),
    )
    meta: dict[str, object] = {
        "rig": args.rig,
        "preset": args.preset,
        "sets": parse_sets(args.set),
        "command_spec": args.command or "step:0.3,1.0",
        "effects": dataclasses.asdict(effects),
        "seed": args.seed,
    }

    def _terminate(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    # SIGTERM ends the run like Ctrl-C: motors stopped, recording closed.
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if in_main else None
    try:
        rig = SimulatedRig(params, effects, seed=args.seed)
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
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)
    print(f"drrs run: {report.summary()}; recorded to {args.record}", file=sys.stderr)
    if report.status == "interrupted":
        return 130
    return 0 if report.status == "completed" else 1


def _cmd_replay(args: argparse.Namespace) -> int:
    from drrs.rig import read_recording, replay_model

    rec = read_recording(args.record)
    meta_effects = rec.meta.get("effects")
    if args.effects is None and not args.effect and isinstance(meta_effects, dict):
        effects = RigEffects(**meta_effects)
    else:
        effects = _effects_from_args(args)
    params = with_overrides(preset(args.preset), parse_sets(args.set))
    fit = replay_model(rec, params, effects)
    state = "complete" if rec.complete else "cut short (no end mark)"
    print(
        f"drrs replay: {len(fit.t)} samples, recording {state}; model minus record: "
        f"RMS [{fit.residual_rms[0]:.3g}, {fit.residual_rms[1]:.3g}] rad, "
        f"max [{fit.residual_max[0]:.3g}, {fit.residual_max[1]:.3g}] rad"
    )
    return 0


def _add_rig_parsers(sub: argparse._SubParsersAction[_Parser]) -> None:
    r = sub.add_parser("run", help="run a controller in real time on a rig, recording each sample")
    r.add_argument("--rig", default="simulated", help="the rig: simulated (default)")
    r.add_argument("--preset", default="quanser_aero2", choices=preset_names(), help="plant")
    r.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="override a parameter"
    )
    r.add_argument("--controller", default="oracle", help=f"one of {', '.join(controller_names())}")
    r.add_argument("--command", default=None, help="as for simulate (default step:0.3,1.0)")
    r.add_argument("--duration", type=float, default=5.0, help="length of the run [s]")
    r.add_argument("--record", required=True, help="recording file, appended sample by sample")
    r.add_argument("--pitch-limit", type=float, default=60.0, help="safety |phi_v| limit [deg]")
    r.add_argument(
        "--yaw-limit", type=float, default=0.0, help="safety |phi_h| limit [deg], 0: none"
    )
    r.add_argument(
        "--rotor-limit", type=float, default=None, help="rotor speed limit [rad/s] (default: rig's)"
    )
    r.add_argument("--priority", type=int, default=None, help="SCHED_FIFO priority (Linux)")
    r.add_argument("--fsync-every", type=int, default=0, help="force to disk every N samples")
    r.add_argument(
        "--max-lateness",
        type=float,
        default=0.1,
        help="stop when a sample starts this late [s] (a stalled loop is unsafe)",
    )
    r.add_argument("--overwrite", action="store_true", help="replace an existing recording")
    _add_sampled_options(r, rate_default=500.0)
    r.set_defaults(func=_cmd_run)

    q = sub.add_parser("replay", help="replay a recorded run through the model")
    q.add_argument("--record", required=True, help="recording file")
    q.add_argument("--preset", default="quanser_aero2", choices=preset_names(), help="model")
    q.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="override a parameter"
    )
    q.add_argument(
        "--effects",
        choices=("preset", "none"),
        default=None,
        help="model effects (default: those in the recording)",
    )
    q.add_argument("--effect", action="append", default=[], metavar="NAME=VALUE")
    q.set_defaults(func=_cmd_replay)


# -------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``drrs`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except DrrsError as exc:
        print(f"drrs {args.cmd}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(
            f"drrs {args.cmd}: error: {exc.strerror or exc}: {exc.filename or ''}", file=sys.stderr
        )
        return 2
    except KeyboardInterrupt:
        print(f"drrs {args.cmd}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
