"""Verdicts of every controller's studies, for comparing two trees record by record.

Runs :func:`drrs.montecarlo.run_study` for each controller (``paper``,
``oracle``, ``robust``, ``pid``, ``lqr``), in the continuous loop and sampled
at 500 Hz with the Aero 2's effects, and writes every record's status,
verdict and judged errors to a JSON file. ``--compare A B`` then prints, per
study, the number of records whose verdict or status differs and the largest
difference of a judged error [rad], and exits 1 if any verdict differs or an
error differs by more than 1e-6 rad::

    PYTHONPATH=OLD/src python benchmarks/verdicts.py old.json
    PYTHONPATH=NEW/src python benchmarks/verdicts.py new.json
    python benchmarks/verdicts.py --compare old.json new.json

``--n`` plants per study (default 500); ``--n-slow`` for the sampled studies
of a controller without a compiled sampled step (none of the built-ins
today; default 100); ``--seed``;
``--only KEY ...`` (e.g. ``robust/aero2``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

CONTROLLERS = ("paper", "oracle", "robust", "pid", "lqr")
COMPILED = ("paper", "oracle", "robust", "pid", "lqr")
MODES = ("continuous", "aero2")


def run(out: str, n: int, n_slow: int, seed: int, only: list[str] | None) -> None:
    from drrs.montecarlo.study import run_study

    res: dict[str, list[dict[str, object]]] = {}
    for ctl in CONTROLLERS:
        for mode in MODES:
            key = f"{ctl}/{mode}"
            if only and key not in only:
                continue
            t0 = time.perf_counter()
            kw = {} if mode == "continuous" else {"rate": 500.0, "effects": "quanser_aero2"}
            size = n if (ctl in COMPILED or mode == "continuous") else n_slow
            rep = run_study(controller=ctl, n=size, seed=seed, jobs=2, **kw)
            res[key] = [
                {
                    "i": r["index"],
                    "cmd": r["command"],
                    "status": r["status"],
                    "ok": r["success"],
                    "err": r["tracking_error"],
                }
                for r in rep["runs"]
            ]
            held = sum(bool(r["ok"]) for r in res[key])
            print(f"{key}: {held}/{len(res[key])} in {time.perf_counter() - t0:.1f} s", flush=True)
            with open(out, "w") as fh:
                json.dump(res, fh)


def compare(a: str, b: str) -> int:
    with open(a) as fa, open(b) as fb:
        old, new = json.load(fa), json.load(fb)
    bad = 0
    for key in old:
        if key not in new:
            print(f"{key}: only in {a}")
            continue
        ra, rb = old[key], new[key]
        if len(ra) != len(rb):
            print(f"{key}: {len(ra)} records against {len(rb)}")
            bad += 1
            continue
        flips = [
            (x["i"], x["cmd"])
            for x, y in zip(ra, rb, strict=True)
            if (x["ok"], x["status"]) != (y["ok"], y["status"])
        ]
        worst = 0.0
        for x, y in zip(ra, rb, strict=True):
            for u, v in zip(x["err"], y["err"], strict=True):
                if (u is None) != (v is None):
                    worst = float("inf")
                elif u is not None:
                    worst = max(worst, abs(u - v))
        print(f"{key}: {len(ra)} records, {len(flips)} verdicts differ {flips[:5]}, "
              f"largest judged error difference {worst:.3g} rad")  # fmt: skip
        bad += bool(flips) or worst > 1e-6
    print("verdicts identical" if not bad else "verdicts DIFFER")
    return 1 if bad else 0


def main() -> int:
    if len(sys.argv) == 4 and sys.argv[1] == "--compare":
        return compare(sys.argv[2], sys.argv[3])
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", help="JSON file of the records")
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--n-slow", type=int, default=100)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--only", nargs="*")
    a = ap.parse_args()
    run(a.out, a.n, a.n_slow, a.seed, a.only)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
