"""``drrs identify``: fit a recording's plant and write it as a preset file."""

from __future__ import annotations

import argparse
import sys

from drrs.cli.usage import _Parser
from drrs.errors import ConfigError
from drrs.identify import identify_file, summary
from drrs.identify.fit import MAX_DELAY
from drrs.validate import PLANTS
from drrs.verdict import EXIT_OK


def _cmd_identify(args: argparse.Namespace) -> int:
    if args.input_delay is not None and not 0 <= args.input_delay <= MAX_DELAY:
        raise ConfigError(
            f"--input-delay {args.input_delay} must be a whole number of samples, 0 to {MAX_DELAY}"
        )
    if args.rotor_lag is not None and not (0.0 < args.rotor_lag < 10.0):
        raise ConfigError(f"--rotor-lag {args.rotor_lag:g} must be a time constant in seconds")
    done = identify_file(
        args.recording,
        args.out,
        overwrite=args.overwrite,
        plant=args.plant,
        input_delay=args.input_delay,
        rotor_lag=args.rotor_lag,
    )
    ident, phys = done.identification, done.physical
    if not args.quiet:
        print(
            f"drrs identify: {ident.samples} samples at {ident.rate:.6g} Hz, {ident.plant} plant; "
            "values and 95 % intervals:",
            file=sys.stderr,
        )
        print(summary(ident), file=sys.stderr)
        for note in ident.notes:
            print(f"  note: {note}", file=sys.stderr)
        if phys.clipped:
            print(
                f"  note: fitted below zero and written as 0: {', '.join(phys.clipped)}",
                file=sys.stderr,
            )
    print(
        f"drrs identify: wrote {args.out} (params by the convention: J2, ell and "
        f"ktau/(kf ell) of {phys.base}; their Theta's chi2 from the fit {phys.chi2:.3g})",
        file=sys.stderr,
    )
    return EXIT_OK


def add_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    """Add the ``drrs identify`` subcommand to ``sub``."""
    s = sub.add_parser(
        "identify",
        help="fit a recording's plant (Theta, torques, rotor lag) and write a preset file",
        description="Fit the plant of a recording (drrs run --record): its Theta, the "
        "gravity torque, friction and disturbance, and the rotors' lag, each with a 95 % "
        "interval; write them as a TOML preset that drrs simulate, run, replay and "
        "montecarlo read with --preset-file.",
    )
    s.add_argument("recording", help="recording file (drrs run --record FILE)")
    s.add_argument("--out", required=True, help="preset file to write (TOML, e.g. rig.toml)")
    s.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    s.add_argument(
        "--plant",
        default=None,
        choices=PLANTS,
        help="plant model fitted (default: the recording's, else gimbal)",
    )
    s.add_argument(
        "--input-delay",
        type=int,
        default=None,
        metavar="N",
        help=f"input delay [samples] (default: the recording's; fitted, 0 to {MAX_DELAY}, when "
        "it states none)",
    )
    s.add_argument(
        "--rotor-lag",
        type=float,
        default=None,
        metavar="S",
        help="the rotors' time constant [s], if known (default: fitted)",
    )
    s.add_argument("--quiet", action="store_true", help="only the closing line")
    s.set_defaults(func=_cmd_identify)
