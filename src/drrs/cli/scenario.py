"""``drrs run-scenario``: the whole experiment one TOML scenario file describes."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from drrs.cli.usage import _Parser
from drrs.scenario import load_scenario, run_scenario
from drrs.verdict import verdict


def add_parser(subparsers: argparse._SubParsersAction[_Parser]) -> Any:
    """Add the ``drrs run-scenario`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(
        "run-scenario",
        help="run a whole experiment (run or Monte-Carlo study) from one TOML file",
        description=(
            "Run the experiment a TOML scenario file describes; see examples/*.toml. A run "
            "exits with the code drrs simulate gives its status (3 at the pitch limit, 4 "
            "nonfinite)."
        ),
    )
    p.add_argument("file", metavar="FILE.toml", help="the scenario file")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key: duration=2, plant.beta_a=pi/3, command.value=[0.2,0.5]; repeatable",
    )
    p.add_argument("--out", default=".", help="folder the outputs are written to (default: .)")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace output files that exist (without it an existing file is refused)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run a montecarlo scenario on Dask: 'local' starts a LocalCluster of its jobs "
        "workers, anything else is a scheduler address (tcp://host:8786); a scenario file "
        "never names one. Connect only to a cluster you control",
    )
    p.add_argument(
        "--explore",
        action="store_true",
        help="an exploratory run: exit 0 when a run scenario completes, tracked or not",
    )
    p.set_defaults(func=_cmd_run_scenario)
    return p


def _cmd_run_scenario(args: argparse.Namespace) -> int:
    """Handler of ``drrs run-scenario``."""
    sc = load_scenario(args.file, args.set)
    done = run_scenario(sc, args.out, scheduler=args.scheduler, overwrite=args.overwrite)
    files = ", ".join(str(p) for p in done["written"]) or "nothing (no [output])"
    if sc.kind == "run":
        res = done["result"]
        # The verdict and exit code drrs simulate gives the same run (drrs.verdict).
        v = verdict(res, explore=args.explore)
        how = str(res.message) if res.status == "ok" else f"{res.status} ({res.message})"
        print(
            f"drrs run-scenario {sc.name}: {res.controller}, {res.command}: {how}; "
            f"{v.summary()}; wrote {files}",
            file=sys.stderr,
        )
        return v.exit_code
    rep = done["report"]
    print(
        f"drrs run-scenario {sc.name}: {rep['controller']} success {rep['successes']}/{rep['n']}; "
        f"wrote {files}",
        file=sys.stderr,
    )
    return 0
