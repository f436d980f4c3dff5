"""Target check: the Aero 2 step under host stalls, with measured and with nominal intervals.

The loop of :func:`drrs.sampled.simulate_sampled` on the ``quanser_aero2``
preset (every rig effect on), step ``[0.3, 1.0]`` rad for 20 s at 500 Hz,
is run three ways per controller (``robust`` and ``oracle`` by default):

* ``on time``: every sample at ``k h``;
* ``stalls, measured``: the samples of a host that stalls the process
  (:func:`drrs.sampled.stalled_sample_times`: 2-28 ms about every 100 ms,
  seeded, the overdue samples then taken back to back 0.15 ms apart), the
  controller given each sample's time, so that it integrates over the
  measured interval;
* ``stalls, nominal``: the same samples, the controller given ``k h``, as if
  every interval were the period (what the loop did before it measured them).

Prints, per run, the status, the RMS error over the last 5 s (the target:
< 0.02 rad on both angles, as ``benchmarks/aero2_targets.py``), the error of
the rate estimates the controller worked from (the rate filter re-run on the
run's angles over the intervals the controller was given, against the true
rates: RMS and largest [rad/s]), and the largest jump of the rotor command
between two samples [rad/s]. Exit code 0 if every run with measured intervals
meets the target.

    PYTHONPATH=src python benchmarks/late_samples.py [--controllers robust,oracle]
        [--duration 20] [--seed 0] [--json FILE]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import _record  # benchmarks/_record.py
import drrs
from drrs.effects import preset_effects
from drrs.metrics import rms_error
from drrs.result import Result
from drrs.sampled import FilteredDifferentiator, simulate_sampled, stalled_sample_times

RATE = 500.0
COMMAND = drrs.Step([0.3, 1.0])


def rate_errors(res: Result, nominal: bool) -> tuple[float, float]:
    """RMS and largest error [rad/s] of the rate estimates the controller of ``res`` had.

    The default rate filter of the run, re-run on its measured angles over the
    intervals the controller was given (``h`` for ``nominal``), against the
    plant's true rates at the samples.
    """
    f = FilteredDifferentiator()
    y = np.asarray(res.meta["y"], dtype=float)
    h = 1.0 / float(res.meta["rate"])
    e = f.init(y[0], h)
    est = np.zeros((len(y), 2))
    for k in range(1, len(y)):
        x_hat, e = f.update(e, y[k], h if nominal else float(res.t[k] - res.t[k - 1]))
        est[k] = x_hat[2:4]
    err = est - res.x[:, 2:4]
    return float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controllers", default="robust,oracle")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--window", type=float, default=5.0, help="RMS over the last WINDOW s")
    ap.add_argument("--threshold", type=float, default=0.02, help="target RMS [rad]")
    ap.add_argument("--seed", type=int, default=0, help="seed of the stalls and the noise")
    _record.add_json_option(ap)
    args = ap.parse_args(argv)

    params = drrs.preset("quanser_aero2")
    effects = preset_effects("quanser_aero2")
    times = stalled_sample_times(args.duration, RATE, seed=args.seed)
    gaps = np.diff(times)
    h = 1.0 / RATE
    late = gaps > 1.5 * h
    print(
        f"quanser_aero2, every effect on; {COMMAND.describe()}; {args.duration:g} s at "
        f"{RATE:g} Hz; target RMS over the last {args.window:g} s < {args.threshold:g} rad"
    )
    print(
        f"stalls (seed {args.seed}): {int(np.sum(late))} late samples "
        f"({np.sum(late) / args.duration:.1f} per s), intervals up to "
        f"{1e3 * gaps.max():.1f} ms, {1e2 * np.sum(gaps[late]) / args.duration:.0f} % of the "
        f"time stalled; {int(np.sum(gaps < 0.5 * h))} catch-up samples "
        f"{1e3 * gaps.min():.2f} ms apart\n"
    )
    print(
        f"{'controller':<10} {'samples':<18} {'status':<8} {'rms_v':>9} {'rms_h':>9} "
        f"{'rate rms':>9} {'rate max':>9} {'max|dw|':>8} {'s':>5}  result"
    )
    runs = []
    failures = 0
    for name in args.controllers.split(","):
        for label, kw in (
            ("on time", {}),
            ("stalls, measured", {"sample_times": times}),
            ("stalls, nominal", {"sample_times": times, "controller_times": "nominal"}),
        ):
            t0 = time.perf_counter()
            res = simulate_sampled(
                params,
                controller=name,
                command=COMMAND,
                duration=args.duration,
                rate=RATE,
                effects=effects,
                seed=args.seed,
                **kw,  # type: ignore[arg-type]
            )
            el = time.perf_counter() - t0
            rms = rms_error(res, t_from=res.t[-1] - args.window)
            rate_rms, rate_max = rate_errors(res, label == "stalls, nominal")
            jump = float(np.max(np.abs(np.diff(res.meta["w_cmd"], axis=0))))
            ok = res.ok and bool(np.all(rms < args.threshold))
            if label == "stalls, measured":
                failures += not ok
            runs.append(
                {
                    "controller": name,
                    "samples": label,
                    "status": res.status,
                    "rms": rms.tolist(),
                    "rate_error_rms": rate_rms,
                    "rate_error_max": rate_max,
                    "max_command_jump": jump,
                    "ok": ok,
                }
            )
            print(
                f"{name:<10} {label:<18} {res.status:<8} {rms[0]:9.2e} {rms[1]:9.2e} "
                f"{rate_rms:9.3f} {rate_max:9.3f} {jump:8.1f} {el:5.1f}  {'PASS' if ok else 'FAIL'}"
            )
    print(
        f"\nwith measured intervals: "
        f"{'every run meets the target' if not failures else f'{failures} run(s) miss it'}"
    )
    _record.write(args, "late_samples", {"runs": runs, "failures": failures})
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
