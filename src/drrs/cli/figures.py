"""``drrs plot`` and ``drrs animate``: a run read from a file, drawn as a figure or an animation."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from drrs.animate import DEFAULT_DPI, DEFAULT_FPS, animate_run, geometry_for
from drrs.animate import FORMATS as ANIMATION_FORMATS
from drrs.cli.usage import _Parser
from drrs.commands import INTERPOLATIONS, parse_command
from drrs.errors import ConfigError
from drrs.params import PARAMETER_NAMES, preset_names
from drrs.parsing import parse_sets
from drrs.plots import FORMATS as FIGURE_FORMATS
from drrs.plots import plot_run, save
from drrs.runio import read_run


def add_parsers(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    """Add ``drrs plot`` and ``drrs animate`` to ``subparsers``."""
    _add_plot_parser(subparsers)
    _add_animate_parser(subparsers)


def _add_plot_parser(subparsers: argparse._SubParsersAction[_Parser]) -> Any:
    """Add the ``drrs plot`` subcommand to ``subparsers`` (an argparse subparsers action)."""
    p = subparsers.add_parser(
        "plot",
        help="draw a run (a drrs simulate CSV or a drrs run recording) as PNG, SVG or PDF",
        description="Draw the standard panels of a run: angles against the command, tracking "
        "error (when the command is known), rates, rotor speeds and the estimates.",
    )
    p.add_argument("run", metavar="RUN", help="a drrs simulate CSV or a drrs run recording")
    p.add_argument(
        "--command",
        default=None,
        help="the run's command, to draw the reference and the error: step:RV,RH | "
        "steps:T1:RV,RH;T2:RV,RH;... | harmonic | harmonic:A,W | csv:PATH (a recording's own "
        "command is used by default)",
    )
    p.add_argument(
        "--interp",
        default="linear",
        choices=INTERPOLATIONS,
        help="interpolation of a csv:PATH command (as the run's --interp)",
    )
    p.add_argument(
        "--rotor-scale",
        choices=("auto", "linear", "symlog", "log"),
        default="auto",
        help="axis of the rotor speeds (auto: symlog when they span more than a decade)",
    )
    p.add_argument("--plant", default=None, help="plant model to name in the title")
    p.add_argument("--title", default="", help="figure title (default: file and command)")
    p.add_argument("--dpi", type=int, default=110, help="resolution of a PNG [dots per inch]")
    p.add_argument("--out", required=True, help="figure file: .png, .svg or .pdf")
    p.set_defaults(func=_cmd_plot)
    return p


def _cmd_plot(args: argparse.Namespace) -> int:
    """Handler of ``drrs plot``: read the run, draw it, write the figure atomically."""
    out = check_output(args.out, tuple(FIGURE_FORMATS), "figure")
    if not (0 < args.dpi <= 1200):
        raise ConfigError(f"--dpi {args.dpi} must lie in 1..1200")
    run = read_run(args.run)
    if args.command:
        run = run.with_command(parse_command(args.command, interp=args.interp))
    fig = plot_run(run, title=args.title, plant=args.plant, rotor_scale=args.rotor_scale)
    save(fig, out, dpi=args.dpi)
    print(f"drrs plot: {len(run.t)} rows of {args.run} drawn to {out}", file=sys.stderr)
    return 0


def _add_animate_parser(subparsers: argparse._SubParsersAction[_Parser]) -> Any:
    """Add the ``drrs animate`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(
        "animate",
        help="animate a run (simulate CSV or recording): the arm in 3D beside its angles",
        description="Draw the arm in 3D with its rotors and thrust arrows, beside the angle "
        "traces, as a GIF (Pillow) or an MP4 (imageio-ffmpeg).",
    )
    p.add_argument("run", metavar="RUN", help="a drrs simulate CSV or a drrs run recording")
    p.add_argument("--out", required=True, help="animation file: .gif or .mp4")
    p.add_argument("--fps", type=int, default=DEFAULT_FPS, help="frames per second")
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="length of the animation [s] (default: the run's, real time)",
    )
    g.add_argument("--stride", type=int, default=None, metavar="N", help="a frame every N rows")
    p.add_argument(
        "--preset",
        default=None,
        choices=preset_names(),
        help="plant whose geometry is drawn (default: the recording's, else paper)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"override a parameter ({' '.join(PARAMETER_NAMES)}); beta_a, beta_b, ell are drawn",
    )
    p.add_argument(
        "--command",
        default=None,
        help="the run's command, to draw the reference (the syntax of drrs simulate)",
    )
    p.add_argument(
        "--interp",
        default="linear",
        choices=INTERPOLATIONS,
        help="interpolation of a csv:PATH command (as the run's --interp)",
    )
    p.add_argument("--dpi", type=int, default=DEFAULT_DPI, help="frames are 9 x 4.5 inches")
    p.add_argument("--title", default=None, help="title (default: file and command)")
    p.set_defaults(func=_cmd_animate)
    return p


def _cmd_animate(args: argparse.Namespace) -> int:
    """Handler of ``drrs animate``."""
    out = Path(args.out)
    if out.is_dir():
        raise ConfigError(f"--out {args.out!r} is a folder; give a .gif or .mp4 file path")
    if out.suffix.lower() not in ANIMATION_FORMATS:
        raise ConfigError(f"--out {args.out!r}: give a file ending in .gif or .mp4")
    sets = parse_sets(args.set)
    run = read_run(args.run)
    if args.command:
        run = run.with_command(parse_command(args.command, interp=args.interp))
    params = geometry_for(run, args.preset, sets)
    title = (
        args.title
        if args.title is not None
        else run.label + (f": {run.command}" if run.command else "")
    )
    n = animate_run(
        run, params, out, fps=args.fps, duration=args.duration, stride=args.stride,
        dpi=args.dpi, title=title,
    )  # fmt: skip
    print(f"drrs animate: {n} frames of {args.run} written to {out}", file=sys.stderr)
    return 0


def check_output(path: str | Path, suffixes: Sequence[str], what: str) -> Path:
    """Refuse an output path that is a folder or has an unknown suffix.

    Raises
    ------
    ConfigError
        If ``path`` is a folder, or its suffix is not one of ``suffixes``.

    """
    out = Path(path)
    if out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a folder; give a {what} file path")
    if out.suffix.lower() not in suffixes:
        raise ConfigError(
            f"--out {str(out)!r}: give a file ending in {', '.join(suffixes)} for the {what}"
        )
    return out
