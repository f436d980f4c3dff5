"""The ``drrs`` command line.

Every input error is reported as one line on standard error with exit code 2,
before any work starts, and no output file is left behind. A run's summary
line says whether it completed and whether it tracked its command (the RMS
error over its last 5 s below 0.02 rad), with its final and RMS error; its
exit code says how it ended (:mod:`drrs.verdict`): 0 completed and tracked
(or met its ``--require-rms`` / ``--require-final`` criterion), 3 pitch
limit, 4 not finite, 5 supervisor trip, 6 criterion missed, 7 completed
without tracking (0 with ``--explore``), 130 interrupted (Ctrl-C), 143
terminated (SIGTERM).

The package has one module per concept: :mod:`~drrs.cli.parser` (the argument
parser), :mod:`~drrs.cli.usage` (its one-line errors and help layout),
:mod:`~drrs.cli.options` (options several subcommands share),
:mod:`~drrs.cli.progress` (progress and summary lines),
:mod:`~drrs.cli.interrupts` (signals and their exit codes), and one module per
group of subcommands: :mod:`~drrs.cli.simulate`, :mod:`~drrs.cli.rig` (``run``,
``replay``), :mod:`~drrs.cli.identify` (``identify``), :mod:`~drrs.cli.figures`
(``plot``, ``animate``),
:mod:`~drrs.cli.scenario` (``run-scenario``) and :mod:`~drrs.cli.study`
(``paper``, ``montecarlo``). No module outside this package imports it.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from drrs.cli.interrupts import _SIGNALS, FORCE_EXIT_AFTER, _exit_after_signal, _interrupted
from drrs.cli.interrupts import _in_main_thread as _in_main_thread
from drrs.cli.interrupts import _inside_compiled_call as _inside_compiled_call
from drrs.cli.interrupts import _Signals as _Signals
from drrs.cli.options import (
    DEFAULT_COMMAND,
    DEFAULT_CONTROLLER,
    DEFAULT_PLANT,
    DEFAULT_PRESET,
)
from drrs.cli.options import _accepts as _accepts
from drrs.cli.options import _add_plant_options as _add_plant_options
from drrs.cli.options import _add_run_options as _add_run_options
from drrs.cli.options import _add_sampled_options as _add_sampled_options
from drrs.cli.options import _add_verdict_options as _add_verdict_options
from drrs.cli.options import _command as _command
from drrs.cli.options import _criterion as _criterion
from drrs.cli.options import _effects_from_args as _effects_from_args
from drrs.cli.options import _finite_option as _finite_option
from drrs.cli.options import _params as _params
from drrs.cli.options import _phi_v_limit as _phi_v_limit
from drrs.cli.options import _plant_kw as _plant_kw
from drrs.cli.options import _version as _version
from drrs.cli.options import _x0 as _x0
from drrs.cli.parser import build_parser, join_vector_values
from drrs.cli.progress import _quiet as _quiet
from drrs.cli.progress import _report as _report
from drrs.cli.progress import _Ticker as _Ticker
from drrs.cli.rig import _cmd_replay as _cmd_replay
from drrs.cli.rig import _cmd_run as _cmd_run
from drrs.cli.rig import _same as _same
from drrs.cli.simulate import _cmd_simulate as _cmd_simulate
from drrs.cli.study import _cmd_montecarlo as _cmd_montecarlo
from drrs.cli.study import _cmd_paper as _cmd_paper
from drrs.cli.study import _jobs as _jobs
from drrs.cli.usage import EPILOG
from drrs.cli.usage import _Formatter as _Formatter
from drrs.cli.usage import _Parser as _Parser
from drrs.errors import DrrsError
from drrs.montecarlo.budget import MONTECARLO_BYTES_PER_RUN
from drrs.parsing import parse_number, parse_sets
from drrs.validate import PROGRESS_AFTER
from drrs.verdict import EXIT_USAGE

# The "name as name" imports keep the names of the former single module
# drrs.cli importable from it.

__all__ = [
    "DEFAULT_COMMAND",
    "DEFAULT_CONTROLLER",
    "DEFAULT_PLANT",
    "DEFAULT_PRESET",
    "EPILOG",
    "FORCE_EXIT_AFTER",
    "MONTECARLO_BYTES_PER_RUN",
    "PROGRESS_AFTER",
    "build_parser",
    "main",
    "parse_number",
    "parse_sets",
]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``drrs`` console script; returns the exit code."""
    console = argv is None
    _SIGNALS.reset()
    with _SIGNALS.installed():
        try:
            code = _main(argv)
        except KeyboardInterrupt:
            code = _interrupted()
    if console:
        _exit_after_signal(code)
    return code


class _StderrHandler(logging.Handler):
    """The ``drrs`` logger's lines on the standard error of the moment, as they are."""

    def emit(self, record: logging.LogRecord) -> None:
        print(record.getMessage(), file=sys.stderr, flush=True)


def _notices(quiet: bool) -> None:
    """The ``drrs`` logger's notices (a kernel compiling) on standard error unless ``quiet``."""
    logger = logging.getLogger("drrs")
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        logger.addHandler(_StderrHandler())
    logger.setLevel(logging.WARNING if quiet else logging.INFO)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(join_vector_values(sys.argv[1:] if argv is None else argv))
    except SystemExit as exc:  # --help, --version, or a usage error (already printed)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    _notices(bool(getattr(args, "quiet", False)))
    _SIGNALS.cmd = args.cmd
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except DrrsError as exc:
        msg = " ".join(str(exc).split())
        print(f"drrs {args.cmd}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print(
            f"drrs {args.cmd}: error: out of memory; shorten --duration or raise --output-dt",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        print(f"drrs {args.cmd}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_USAGE
