"""Machine-readable records of benchmark runs (``--json FILE``).

Each benchmark given ``--json FILE`` writes, besides its printed table, one
JSON object: the benchmark's name, its arguments, its results (the numbers it
printed, same-run baselines included), and where it ran (UTC time, the git
commit of the working tree, Python and library versions, CPU count), so that
a later change can be compared against it::

    python benchmarks/step_run.py --json before.json
    ...change...
    python benchmarks/step_run.py --json after.json
    python benchmarks/_record.py before.json after.json   # ratios of the numbers

The file is written atomically (a failed run leaves no half-written file).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from drrs.runio import write_json_atomic

SCHEMA = 1


def add_json_option(ap: argparse.ArgumentParser) -> None:
    """The ``--json FILE`` option of every benchmark."""
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the results as JSON")


def _commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() + ("+modified" if dirty else "")


def _versions() -> dict[str, str]:
    import numba
    import scipy

    import drrs

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "drrs": drrs.__version__,
    }


def write(args: argparse.Namespace, name: str, results: dict[str, Any]) -> None:
    """Write the record of ``name`` to ``args.json`` (nothing if it is not given)."""
    path = getattr(args, "json", None)
    if not path:
        return
    record = {
        "schema": SCHEMA,
        "benchmark": name,
        "when_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "commit": _commit(),
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        },
        "versions": _versions(),
        "arguments": {k: v for k, v in vars(args).items() if k != "json"},
        "results": results,
    }
    write_json_atomic(path, record)
    print(f"wrote {path}")


def run(main: Callable[[], int | None]) -> NoReturn:
    """Run a benchmark's ``main`` and exit with its code; a refused setting is one line, code 2."""
    from drrs.errors import DrrsError

    try:
        code = main()
    except DrrsError as exc:
        print(f"{Path(sys.argv[0]).name}: error: {exc}", file=sys.stderr)
        sys.exit(2)
    sys.exit(code or 0)


def _numbers(d: Any, prefix: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_numbers(v, f"{prefix}{k}."))
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        out[prefix[:-1]] = float(d)
    return out


def compare(before: str, after: str) -> None:
    """Print every number the two records share, and its ratio after / before."""
    a, b = (json.loads(Path(p).read_text()) for p in (before, after))
    if a.get("benchmark") != b.get("benchmark"):
        sys.exit(f"not the same benchmark: {a.get('benchmark')!r} vs {b.get('benchmark')!r}")
    na, nb = _numbers(a["results"]), _numbers(b["results"])
    print(f"{a['benchmark']}: {a.get('commit')} -> {b.get('commit')}")
    for key in sorted(set(na) & set(nb)):
        ratio = nb[key] / na[key] if na[key] else float("nan")
        print(f"  {key:<48} {na[key]:12.4g} {nb[key]:12.4g}  x{ratio:.3f}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Compare two benchmark records.")
    ap.add_argument("before")
    ap.add_argument("after")
    ns = ap.parse_args()
    compare(ns.before, ns.after)
