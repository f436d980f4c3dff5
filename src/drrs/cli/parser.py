"""The ``drrs`` argument parser: one-line usage errors, and each subcommand's options."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any, NoReturn

from drrs.cli import rig, simulate, study
from drrs.cli.options import _version
from drrs.verdict import EXIT_USAGE, exit_codes_text

EPILOG = "exit codes:\n" + exit_codes_text()


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's layout and shows each option's default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "%(default)" not in text
            and "default" not in text
            and action.option_strings
            and default is not None
            and default is not False
            and default != []
            and default is not argparse.SUPPRESS
        ):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit code 2."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        kwargs.setdefault("epilog", EPILOG)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message.splitlines()[0][:300]}\n")


#: Options whose value is a comma-separated list of numbers, which may start with a minus.
VECTOR_OPTIONS = ("--x0",)


def join_vector_values(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``--x0 -0.1,0,0,0`` written as ``--x0=-0.1,0,0,0``.

    argparse takes a word that starts with ``-`` for an option unless it is a
    single negative number; a list of numbers with a comma in it is never an
    option, so it is handed to the option before it.
    """
    out: list[str] = []
    words = list(argv)
    i = 0
    while i < len(words):
        word = words[i]
        nxt = words[i + 1] if i + 1 < len(words) else None
        if word in VECTOR_OPTIONS and nxt is not None and nxt.startswith("-") and "," in nxt:
            out.append(f"{word}={nxt}")
            i += 2
            continue
        out.append(word)
        i += 1
    return out


def build_parser() -> argparse.ArgumentParser:
    """The ``drrs`` argument parser."""
    parser = _Parser(prog="drrs", description="Adaptive control of dual-rotor rotational systems.")
    parser.add_argument("--version", action="version", version=f"drrs {_version()}")
    sub = parser.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    simulate.add_parser(sub)
    rig.add_parsers(sub)
    # Figures, animations and scenario files: each module adds its subcommand,
    # whose handler is its main(args).
    from drrs import animate, plots, scenario

    for module in (plots, animate, scenario):
        module.add_parser(sub)

    study.add_parsers(sub)
    return parser
