"""The law given the command's rate through the rate filter, against the exact rate.

Runs the paper's harmonic on the Monte-Carlo study's plants in the sampled
loop twice: with the command's exact rate (the study's, the baseline
measured in the same invocation) and with ``command_rate="filtered"``
(:class:`drrs.sampled.SampledController`), every other setting the study's
(each plant's effects, substep and noise). Prints, for each, the plants
held (the harmonic's run judged a success) and the judged error (median
and 90th percentile over the plants of the larger angle's, RMS over the
last 5 s with the rig's effects), then the ratios filtered / exact.

    PYTHONPATH=src python benchmarks/command_rate.py [--controller robust] [--rate 500]
        [--effects none|quanser_aero2] [--n 500] [--seed 0] [--json FILE]

Steps are left out: a constant command is not filtered, so its runs are
the same in both.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

import _record  # benchmarks/_record.py
from drrs.montecarlo import DEFAULT_DT, run_one, sample_draws
from drrs.montecarlo.rig import sampled_settings
from drrs.montecarlo.study import run_setups


def _study(draws, setups, controller: str, command_rate: str) -> list[dict]:
    out = []
    for d, s in zip(draws, setups, strict=True):
        setup = dataclasses.replace(s, command_rate=command_rate)
        out.append(run_one(d, controller, "harmonic", DEFAULT_DT, setup=setup))
    return out


def _judged(records: list[dict]) -> np.ndarray:
    return np.array(
        [
            max(r["tracking_error"]) if r["tracking_error"][0] is not None else np.inf
            for r in records
        ]
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="robust")
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--effects", choices=("none", "quanser_aero2"), default="none")
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    _record.add_json_option(ap)
    args = ap.parse_args(argv)
    if args.n < 1:
        ap.error("--n must be at least 1")
    draws = sample_draws(args.n, args.seed)
    # the study's own settings: "none" is the ideal plant, sampled
    rate, effects = sampled_settings(args.rate, None if args.effects == "none" else args.effects)
    setups = run_setups(draws, seed=args.seed, rate=rate, effects=effects, initial="rest")
    setups = setups[1::2]  # each plant's harmonic (the tasks go step, harmonic)
    results = {}
    print(
        f"{args.controller}, the harmonic on {args.n} plants (seed {args.seed}), "
        f"{args.rate:g} Hz, effects {args.effects}"
    )
    print(f"{'command rate':14s} {'held':>9s} {'median':>10s} {'p90':>10s} {'time':>7s}")
    for mode in ("exact", "filtered"):
        t0 = time.perf_counter()
        recs = _study(draws, setups, args.controller, mode)
        wall = time.perf_counter() - t0
        err = _judged(recs)
        held = sum(bool(r["success"]) for r in recs)
        med, p90 = float(np.median(err)), float(np.percentile(err, 90))
        results[mode] = {"held": held, "median": med, "p90": p90, "seconds": wall}
        print(f"{mode:14s} {held:5d}/{args.n:<4d}{med:10.3g} {p90:10.3g} {wall:6.1f}s")
    e, f = results["exact"], results["filtered"]
    ratios = {k: f[k] / e[k] for k in ("median", "p90")}
    print(
        f"filtered / exact: median {ratios['median']:.3g}, p90 {ratios['p90']:.3g}; "
        f"plants held {f['held']} against {e['held']}"
    )
    _record.write(
        args,
        "command_rate",
        {"controller": args.controller, **results, "ratios": ratios},
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
