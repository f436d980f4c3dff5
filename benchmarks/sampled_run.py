"""Benchmark: one whole sampled run, the compiled loop against the reference loop.

For each controller (``--controller``: ``oracle``, ``robust``, ``paper`` or
``all``, the default), one ``--duration`` (20 s) run of
:func:`drrs.sampled.simulate_sampled` at ``--rate`` (500 Hz) on the
``quanser_aero2`` plant with every rig effect of its preset (step ``[0.3,
1.0]``, noise seed 0; ``robust`` and the oracle run their rig laws):

* ``compiled``: the default engine, the whole loop in compiled calls; the
  best of ``--repeat`` runs after a warm-up that compiles or loads the kernels;
* ``reference``: ``engine="reference"``, the readable loop and controller
  step, one run: the baseline measured in the same invocation.

Prints the wall time of each, their ratio, whether the compiled run meets
the 20 ms target, and the largest difference of the two runs' states and
commands (relative to their size; the measurements must be equal).

    PYTHONPATH=src python benchmarks/sampled_run.py [--controller all] [--rate 500]
        [--duration 20] [--repeat 5] [--json FILE]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import _record  # benchmarks/_record.py
import drrs
from drrs.effects import preset_effects
from drrs.sampled import simulate_sampled

TARGET_MS = 20.0
CONTROLLERS = ("oracle", "robust", "paper")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", choices=(*CONTROLLERS, "all"), default="all")
    ap.add_argument("--rate", type=float, default=500.0, help="sample rate [Hz]")
    ap.add_argument("--duration", type=float, default=20.0, help="length of the run [s]")
    ap.add_argument("--repeat", type=int, default=5, help="timed compiled runs (best kept)")
    _record.add_json_option(ap)
    args = ap.parse_args()
    for name in ("rate", "duration"):
        value = getattr(args, name)
        if not (value > 0 and np.isfinite(value)):
            ap.error(f"--{name} {value!r} must be a positive, finite number")
    params = drrs.preset("quanser_aero2")
    effects = preset_effects("quanser_aero2")
    names = CONTROLLERS if args.controller == "all" else (args.controller,)
    print(
        f"quanser_aero2 with its rig effects, step [0.3, 1.0], {args.duration:g} s at "
        f"{args.rate:g} Hz ({round(args.duration * args.rate)} samples)"
    )
    print(
        f"{'controller':<10} {'compiled ms':>12} {'reference ms':>13} {'ratio':>8} "
        f"{'<= 20 ms':>9} {'max dev':>9}  status"
    )
    results: dict[str, dict[str, float | bool | str]] = {}
    ok = True
    for name in names:
        kw = dict(
            controller=name,
            command=drrs.Step([0.3, 1.0]),
            duration=args.duration,
            rate=args.rate,
            effects=effects,
            seed=0,
        )
        simulate_sampled(params, **{**kw, "duration": 0.1})  # compile or load the kernels
        best = np.inf
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            fast = simulate_sampled(params, **kw)
            best = min(best, time.perf_counter() - t0)
        t0 = time.perf_counter()
        ref = simulate_sampled(params, engine="reference", **kw)
        t_ref = time.perf_counter() - t0
        same_y = bool(np.array_equal(fast.meta["y"], ref.meta["y"]))
        dev = 0.0
        for a, b in (
            (fast.x, ref.x),
            (fast.theta_hat, ref.theta_hat),
            (fast.meta["w_cmd"], ref.meta["w_cmd"]),
        ):
            dev = max(dev, float(np.max(np.abs(a - b))) / max(1.0, float(np.max(np.abs(b)))))
        same = same_y and fast.status == ref.status and dev < 1e-6
        ok = ok and same
        met = 1e3 * best <= TARGET_MS
        print(
            f"{name:<10} {1e3 * best:12.1f} {1e3 * t_ref:13.1f} {t_ref / best:7.1f}x "
            f"{'yes' if met else 'NO':>9} {dev:9.1e}  {fast.status}"
            + ("" if same else "  (runs differ)")
        )
        results[name] = {
            "compiled_ms": 1e3 * best,
            "reference_ms": 1e3 * t_ref,
            "ratio": t_ref / best,
            "target_met": met,
            "max_relative_deviation": dev,
            "measurements_equal": same_y,
            "status": fast.status,
        }
    _record.write(args, "sampled_run", results)
    return 0 if ok else 1


if __name__ == "__main__":
    _record.run(main)
