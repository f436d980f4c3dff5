"""A fuzzing campaign: the strategies of tests/test_fuzz_cli.py at scale, counted by outcome.

Draws ``--cli N`` command lines and ``--api M`` API calls (seeded by
``--seed``; the same seed draws the same cases), runs each in a process of
its own with a time limit (``--limit``, 60 s), ``--jobs`` at a time, judges
each against its oracle (``tests/fuzz_cases.py``) and prints the counts by
outcome: the exit codes, then every kind of problem (tracebacks, hangs,
wrong exit codes, files written outside the case's folder, files replaced
without ``--overwrite``, leftover temporary files, ...) with an example of
each. Every problem is written as a JSON line to ``--report``.

    python benchmarks/campaign.py --cli 5000 --api 500 --seed 1 --jobs 2
"""

from __future__ import annotations

import argparse
import collections
import json
import queue
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

import fuzz_strategies
from fuzz_cases import CATEGORIES, Case, judge
from fuzz_driver import Driver, make_inputs

#: What the campaign's summary names each category.
TITLES = {
    "traceback": "tracebacks",
    "hang": "hangs (killed at the time limit)",
    "wrong-exit": "wrong exit codes (against the oracle)",
    "stderr": "error not one line naming the input",
    "written-on-error": "files written by a refused command",
    "outside": "files written outside the output folder",
    "overwrite": "overwrites without --overwrite",
    "leftover-tmp": "leftover temporary files",
    "incomplete-output": "incomplete output files",
    "status-mismatch": "exit code not the run's status",
    "api-wrong-type": "API: another exception than DrrsError",
    "api-accepted": "API: hostile argument accepted",
    "api-silent-nan": "API: NaN returned silently",
}


def draw(strategy: st.SearchStrategy[Case], n: int, at: int) -> list[Case]:
    """``n`` cases of ``strategy``, the same for the same seed ``at``."""
    cases: list[Case] = []
    if n <= 0:
        return cases

    @seed(at)
    @settings(max_examples=n, database=None, deadline=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))  # fmt: skip
    @given(case=strategy)
    def collect(case: Case) -> None:
        cases.append(case)

    while len(cases) < n:  # Hypothesis may stop short of max_examples
        before = len(cases)
        collect()
        if len(cases) == before:
            break
        at += 1
    return cases[:n]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", type=int, default=100, help="command lines to run")
    ap.add_argument("--api", type=int, default=10, help="API calls to run")
    ap.add_argument("--seed", type=int, default=0, help="seed of the draws")
    ap.add_argument("--jobs", type=int, default=2, help="cases run at a time")
    ap.add_argument("--limit", type=float, default=60.0, help="time limit of one case [s]")
    ap.add_argument("--report", default="campaign.jsonl", help="the problems, as JSON lines")
    ap.add_argument(
        "--keep",
        action="store_true",
        help="keep every case's folder (default: those with a problem)",
    )
    args = ap.parse_args()

    t0 = time.monotonic()
    cases = draw(fuzz_strategies.cli_case(), args.cli, args.seed)
    cases += draw(fuzz_strategies.api_case(), args.api, args.seed + 1_000_003)
    print(f"drew {len(cases)} cases in {time.monotonic() - t0:.1f} s", file=sys.stderr)

    base = Path(tempfile.mkdtemp(prefix="drrs-campaign-"))
    drivers = [Driver(base / f"driver{j}", limit=args.limit) for j in range(args.jobs)]
    inputs = make_inputs(drivers[0])
    fuzz_strategies.INPUTS.update(inputs)

    todo: queue.Queue[tuple[int, Case]] = queue.Queue()
    for i, case in enumerate(cases):
        todo.put((i, case))
    codes: collections.Counter[str] = collections.Counter()
    found: collections.Counter[str] = collections.Counter()
    examples: dict[str, str] = {}
    lock = threading.Lock()
    done = [0]
    seconds: list[float] = []
    report = open(args.report, "w")  # noqa: SIM115

    def work(driver: Driver) -> None:
        while True:
            try:
                i, case = todo.get_nowait()
            except queue.Empty:
                return
            out = driver.run(case.argv, {**inputs, **case.files}, api=case.api)
            problems = judge(case, out)
            if not args.keep and not problems:
                driver.discard(out)
            key = "api" if case.api is not None else str(out.code)
            with lock:
                codes[key] += 1
                done[0] += 1
                seconds.append(out.seconds)
                for cat, detail in problems:
                    found[cat] += 1
                    row: dict[str, Any] = {
                        "case": i, "label": case.label, "category": cat, "detail": detail,
                        "argv": case.argv, "api": case.api, "code": out.code,
                        "stderr": out.stderr[-2000:],
                    }  # fmt: skip
                    report.write(json.dumps(row, default=repr) + "\n")
                    report.flush()
                    examples.setdefault(cat, f"{case.argv or case.api}: {detail}")
                if done[0] % 250 == 0:
                    print(f"{done[0]}/{len(cases)} cases, {time.monotonic() - t0:.0f} s, "
                          f"problems {dict(found)}", file=sys.stderr, flush=True)  # fmt: skip

    threads = [threading.Thread(target=work, args=(d,)) for d in drivers]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for d in drivers:
        d.close()
    report.close()

    n_cli = sum(v for k, v in codes.items() if k != "api")
    print(f"campaign: {n_cli} command lines and {codes.get('api', 0)} API calls, seed "
          f"{args.seed}, {args.jobs} jobs, {time.monotonic() - t0:.0f} s "
          f"(slowest case {max(seconds, default=0):.1f} s)")  # fmt: skip
    shown = ", ".join(f"{k}: {v}" for k, v in sorted(codes.items(), key=lambda kv: kv[0]))
    print(f"exit codes: {shown}")
    for cat in CATEGORIES:
        print(f"  {TITLES[cat]:45s} {found.get(cat, 0)}")
    for cat, text in examples.items():
        print(f"e.g. {cat}: {text[:300]}")
    print(f"problems written to {args.report}; case folders under {base}")
    return 1 if found else 0


if __name__ == "__main__":
    raise SystemExit(main())
