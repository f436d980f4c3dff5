"""Scale of the Monte-Carlo study: wall time and peak memory of ``run_study``.

Targets: 10 000 plants (20 000 runs) of the ``robust`` controller within 20 s,
of any other within 60 s, all within 2 GiB; of the sampled loop with a rig's
effects (``--rate 500 --effects quanser_aero2``) within 180 s. Runs
:func:`drrs.montecarlo.run_study` on ``--n`` plants with ``--jobs`` workers
(or on Dask with ``--scheduler``) and prints

* wall time (process or cluster start-up included), runs per second, and the
  ratio of the wall time to its target (20 000 runs: 20 s for ``robust`` in
  the continuous loop, 60 s for any other controller);
* a baseline measured in the same invocation: ``--n-small`` of the study's
  plants, evenly spread over it (run times vary from plant to plant), run in
  this process one after the other once the kernels are loaded; from it the
  serial time of all ``--n`` plants and the parallel speed-up (serial
  estimate / wall) as a ratio. The baseline's records must equal the study's
  records of the same runs (exit code 1 otherwise);
* peak resident memory in MiB from ``resource.getrusage``: this process
  (``RUSAGE_SELF``), its largest child (``RUSAGE_CHILDREN`` reports the
  maximum over the waited-for children, not their sum), and their sum, an
  upper bound on the parent and any one worker at once, against 2 GiB. With
  ``jobs`` workers alive together the bound is ``self + jobs * child``,
  printed too.

Usage (from the repository root)::

    PYTHONPATH=src python benchmarks/montecarlo_scale.py   # robust, n 10000, 2 jobs
    PYTHONPATH=src python benchmarks/montecarlo_scale.py --controller paper --n 20
    PYTHONPATH=src python benchmarks/montecarlo_scale.py --controller robust --n 2
    PYTHONPATH=src python benchmarks/montecarlo_scale.py --controller paper --n 200 \
        --scheduler local
    PYTHONPATH=src python benchmarks/montecarlo_scale.py --rate 500 --effects quanser_aero2

The ``paper``, ``oracle`` and ``robust`` loops run on the compiled path
(about 1.6 ms per 20 s robust run on the gimbal at the study's 20 ms default step).

Options: ``--controller``, ``--n``, ``--n-small`` (default ``min(n, 100)``:
run times vary from plant to plant, and ten plants missed the slow ones of
``lqr``), ``--jobs``, ``--seed``, ``--dt``, ``--rate``, ``--effects``,
``--scheduler`` (as for ``drrs montecarlo``; the baseline runs the study's own
setups: the sampled loop, each plant's effects, substep and noise),
``--store FILE.sqlite`` (stream into a store; give a new file, or the study
resumes instead of running), ``--quiet`` (no progress bar),
``--json FILE`` (the numbers as a record, see ``benchmarks/_record.py``).
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import _record  # benchmarks/_record.py
import drrs
import drrs.montecarlo
from drrs.montecarlo import run_one, run_study, sample_draws, wilson_interval
from drrs.montecarlo.study import RunSetup, run_setups

TARGET_N = 10_000
TARGET_WALL = 60.0
#: The target of ``robust`` in the continuous loop [s] (every other controller: 60 s).
TARGET_WALL_ROBUST = 20.0
#: The target of the sampled loop with a rig's effects [s].
TARGET_WALL_SAMPLED = 180.0
TARGET_MIB = 2048.0


def max_rss_mib(who: int) -> float:
    """Peak resident set size of ``who`` (RUSAGE_SELF or RUSAGE_CHILDREN) in MiB."""
    rss = resource.getrusage(who).ru_maxrss
    # Linux reports KiB, macOS bytes.
    return rss / (1024.0 * 1024.0) if sys.platform == "darwin" else rss / 1024.0


#: The keys the study adds to a run's record (``montecarlo.study._judge_feasibility``).
FEASIBILITY_KEYS = {"oracle", "infeasible", "infeasible_reason"}


def warm_up(controller: str, seed: int, dt: float, plant: str, setup: RunSetup | None) -> None:
    """Load the kernels of both commands and the report's scipy.stats here (not timed)."""
    wilson_interval(1, 2)
    drrs.montecarlo.warm_up(controller, sample_draws(1, seed)[0], dt, plant, setup)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="robust")
    ap.add_argument("--plant", default="gimbal", choices=["gimbal", "paper"])
    ap.add_argument("--n", type=int, default=TARGET_N, help="plants of the study")
    ap.add_argument("--n-small", type=int, default=None, help="plants of the serial baseline")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dt", type=float, default=drrs.montecarlo.DEFAULT_DT)
    ap.add_argument("--rate", type=float, default=None, help="sampled loop at this rate [Hz]")
    ap.add_argument("--effects", default=None, help="rig effects preset of the sampled loop")
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--store", default=None)
    ap.add_argument("--quiet", action="store_true")
    _record.add_json_option(ap)
    args = ap.parse_args(argv)
    n_small = min(args.n, 100) if args.n_small is None else max(1, min(args.n_small, args.n))
    common = {"controller": args.controller, "seed": args.seed, "dt": args.dt, "plant": args.plant}
    sampled = {"rate": args.rate, "effects": args.effects}
    if args.rate is not None and args.effects:
        target = TARGET_WALL_SAMPLED
    elif args.rate is None and args.controller == "robust":
        target = TARGET_WALL_ROBUST
    else:
        target = TARGET_WALL

    # Baseline: n_small plants spread evenly over the study, run here one by one.
    draws = sample_draws(args.n, args.seed)
    chosen = draws[:: max(1, args.n // n_small)][:n_small]
    setups = run_setups(chosen, seed=args.seed, initial="rest", plant=args.plant, **sampled)
    warm_up(args.controller, args.seed, args.dt, args.plant, setups[0])
    t0 = time.perf_counter()
    small = [
        run_one(d, args.controller, kind, args.dt, plant=args.plant, setup=setups[2 * i + k])
        for i, d in enumerate(chosen)
        for k, kind in enumerate(("step", "harmonic"))
    ]
    t_small = time.perf_counter() - t0
    per_run = t_small / len(small)

    t0 = time.perf_counter()
    report = run_study(
        **common,
        n=args.n,
        jobs=args.jobs,
        scheduler=args.scheduler,
        store=args.store,
        progress=not args.quiet,
        **sampled,
    )
    wall = time.perf_counter() - t0
    runs = 2 * args.n
    serial = per_run * runs
    # the study adds each record's feasibility (its oracle check) to what run_one records
    study = [report["runs"][2 * d.index + k] for d in chosen for k in (0, 1)]
    same = all(
        rec == {key: full[key] for key in rec} and set(full) - set(rec) <= FEASIBILITY_KEYS
        for rec, full in zip(small, study, strict=True)
    )

    where = f"scheduler {args.scheduler}" if args.scheduler else "processes"
    loop = (
        f"sampled {args.rate:g} Hz, effects {args.effects}"
        if args.rate is not None
        else "continuous"
    )
    print(
        f"controller {args.controller} ({args.plant} plant, {loop}), {args.n} plants = "
        f"{runs} runs, {args.jobs} jobs ({where})"
    )
    print(
        f"success {report['successes']}/{args.n} = {100 * report['success_rate']:.1f} %; "
        f"baseline records equal the study's: {'yes' if same else 'NO'}"
    )
    print(f"wall time          {wall:9.2f} s")
    print(f"runs per second    {runs / wall:9.1f}")
    print(f"wall / {target:.0f} s target {wall / target:8.3f}")
    print(
        f"baseline           {t_small:9.2f} s for {len(small)} runs in one process "
        f"({1e3 * per_run:.1f} ms per run)"
    )
    print(
        f"serial estimate    {serial:9.2f} s for {runs} runs; "
        f"speed-up {serial / wall:.2f} x on {args.jobs} jobs "
        f"(efficiency {serial / wall / max(args.jobs, 1):.2f})"
    )
    me = max_rss_mib(resource.RUSAGE_SELF)
    child = max_rss_mib(resource.RUSAGE_CHILDREN)
    print(f"peak RSS self      {me:9.1f} MiB")
    print(f"peak RSS child     {child:9.1f} MiB (largest child)")
    print(
        f"peak RSS sum       {me + child:9.1f} MiB = {(me + child) / TARGET_MIB:.3f} of the "
        f"{TARGET_MIB:.0f} MiB target (bound on parent plus one worker)"
    )
    print(
        f"peak RSS bound     {me + args.jobs * child:9.1f} MiB "
        f"= {(me + args.jobs * child) / TARGET_MIB:.3f} of the target "
        f"(self + {args.jobs} x child: every worker at its peak at once)"
    )
    _record.write(
        args,
        "montecarlo_scale",
        {
            "successes": report["successes"],
            "runs": runs,
            "wall_s": wall,
            "runs_per_s": runs / wall,
            "wall_over_target": wall / target,
            "baseline_ms_per_run": 1e3 * per_run,
            "serial_estimate_s": serial,
            "parallel_speedup": serial / wall,
            "baseline_equals_study": bool(same),
            "peak_rss_self_mib": me,
            "peak_rss_child_mib": child,
            "peak_rss_bound_mib": me + args.jobs * child,
        },
    )
    return 0 if same else 1


if __name__ == "__main__":
    _record.run(main)
