"""The ``drrs`` argument parser: every subcommand, each added by the module that runs it."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from drrs.cli import figures, identify, rig, scenario, simulate, study
from drrs.cli.options import _version
from drrs.cli.usage import EPILOG as EPILOG
from drrs.cli.usage import _Formatter as _Formatter
from drrs.cli.usage import _Parser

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
    identify.add_parser(sub)
    figures.add_parsers(sub)
    scenario.add_parser(sub)
    study.add_parsers(sub)
    return parser
