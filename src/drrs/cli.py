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

from drrs.commands import Step, parse_command
from drrs.control.designs import controller_names
from drrs.errors import ConfigError, DrrsError
from drrs.params import PARAMETER_NAMES, preset, preset_names, with_overrides
from drrs.simulation import DEFAULT_PHI_V_LIMIT, simulate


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
            value = eval(t, {"__builtins__": {}}, {"pi": math.pi})  # noqa: S307 - filtered charset
            return float(value)
        except Exception:  # noqa: BLE001 - any failure is a malformed number
            pass
    raise ConfigError(f"{what}: {text!r} is not a number (examples: 0.785, pi/4, -3*pi/4)")


def _cmd_simulate(args: argparse.Namespace) -> int:
    params = with_overrides(preset(args.preset), parse_sets(args.set))
    command = parse_command(args.command) if args.command else Step()
    res = simulate(
        params,
        controller=args.controller,
        command=command,
        duration=args.duration,
        dt=args.dt,
        output_dt=args.output_dt,
        phi_v_limit=math.radians(args.phi_v_limit),
    )
    res.to_csv(args.out)
    print(
        f"{res.controller}, {res.command}: {res.status} ({res.message}); "
        f"{len(res.t)} rows written to {args.out}",
        file=sys.stderr,
    )
    return 0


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
    from drrs.montecarlo import plot_geometry, run_study, write_json_atomic

    if args.controller not in controller_names():
        raise ConfigError(
            f"unknown controller {args.controller!r}; choose one of {', '.join(controller_names())}"
        )
    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise ConfigError(f"--out {args.out!r} must name a .json file")

    def progress(done: int, total: int) -> None:
        if not args.quiet and (done % 50 == 0 or done == total):
            print(f"montecarlo {args.controller}: {done}/{total} runs", file=sys.stderr)

    report = run_study(
        controller=args.controller,
        n=args.n,
        seed=args.seed,
        dt=args.dt,
        jobs=args.jobs,
        progress=progress,
    )
    write_json_atomic(out, report)
    plot_geometry(report, out.with_suffix(".png"))
    lo, hi = report["ci95"]
    print(
        f"{args.controller}: success {report['successes']}/{report['n']} = "
        f"{100 * report['success_rate']:.1f} % (95 % CI {100 * lo:.1f}-{100 * hi:.1f} %); "
        f"wrote {out} and {out.with_suffix('.png')}",
        file=sys.stderr,
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``drrs`` argument parser."""
    parser = _Parser(prog="drrs", description="Adaptive control of dual-rotor rotational systems.")
    sub = parser.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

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
    s.set_defaults(func=_cmd_simulate)

    m = sub.add_parser(
        "montecarlo", help="success rate of a controller over random plants (JSON and PNG)"
    )
    m.add_argument("--controller", default="robust", help=f"one of {', '.join(controller_names())}")
    m.add_argument("--n", type=int, default=500, help="number of random plants")
    m.add_argument("--seed", type=int, default=0, help="seed of the draws")
    m.add_argument("--dt", type=float, default=5e-3, help="integration step [s]")
    m.add_argument("--jobs", type=int, default=2, help="worker processes")
    m.add_argument("--quiet", action="store_true", help="no progress output")
    m.add_argument("--out", required=True, help="JSON file to write (the PNG goes next to it)")
    m.set_defaults(func=_cmd_montecarlo)
    return parser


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
    except KeyboardInterrupt:
        print(f"drrs {args.cmd}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
