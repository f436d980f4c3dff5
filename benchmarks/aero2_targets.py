"""Target check: a controller on the Quanser Aero 2 preset with every rig effect on.

Holds a step of [0.3, 1.0] rad (or, with ``--command harmonic``, tracks the
paper's harmonic) for 20 s and reports the RMS error over the last 5 s, at
each rate, on the nominal plant and on plants whose kf and inertias are off
by +-30 % from what the controller is given. The target is RMS < 0.02 rad
on both angles in every case.

    PYTHONPATH=src python benchmarks/aero2_targets.py --controller oracle
    PYTHONPATH=src python benchmarks/aero2_targets.py --controller robust --command harmonic

Exit code 0 if every case meets the target, 1 otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

import _record  # benchmarks/_record.py
import drrs
from drrs.effects import preset_effects
from drrs.metrics import max_abs_rotor_speed, rms_error
from drrs.sampled import FilteredDifferentiator, simulate_sampled


def cases(params: drrs.PlantParams, m: float) -> list[tuple[str, drrs.PlantParams]]:
    def scaled(fk: float, fj: float) -> drrs.PlantParams:
        return dataclasses.replace(
            params, kf=params.kf * fk, J1=params.J1 * fj, J2=params.J2 * fj, J3=params.J3 * fj
        )

    out = [("nominal", params)]
    for fk in (1 - m, 1 + m):
        out.append((f"kf x{fk:g}", scaled(fk, 1.0)))
    for fj in (1 - m, 1 + m):
        out.append((f"J x{fj:g}", scaled(1.0, fj)))
    for fk in (1 - m, 1 + m):
        for fj in (1 - m, 1 + m):
            out.append((f"kf x{fk:g}, J x{fj:g}", scaled(fk, fj)))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="oracle")
    ap.add_argument("--plant", default="gimbal", choices=["gimbal", "paper"])
    ap.add_argument("--rates", default="500,100", help="comma-separated sample rates [Hz]")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--window", type=float, default=5.0, help="RMS over the last WINDOW s")
    ap.add_argument("--threshold", type=float, default=0.02, help="target RMS [rad]")
    ap.add_argument("--mismatch", type=float, default=0.3, help="relative error of kf, J")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--command",
        default="step",
        choices=["step", "harmonic"],
        help="the step [0.3, 1.0] (default) or the paper's harmonic",
    )
    ap.add_argument(
        "--actuator-lag",
        type=float,
        default=None,
        help="rotor time constant the controller is told [s] (default: the preset's)",
    )
    ap.add_argument(
        "--bandwidth",
        type=float,
        default=None,
        help="bandwidth of the rate filter [rad/s] (default: FilteredDifferentiator's)",
    )
    _record.add_json_option(ap)
    args = ap.parse_args(argv)
    estimator = None if args.bandwidth is None else FilteredDifferentiator(bandwidth=args.bandwidth)

    nominal = drrs.preset("quanser_aero2")
    effects = preset_effects("quanser_aero2")
    command = drrs.Step([0.3, 1.0]) if args.command == "step" else drrs.Harmonic()
    rates = [float(r) for r in args.rates.split(",")]
    lag = effects.rotor_lag if args.actuator_lag is None else args.actuator_lag
    print(
        f"controller {args.controller}; quanser_aero2 ({args.plant} plant), every effect on; "
        f"{command.describe()}; "
        f"controller told rotor lag {lag:g} s; rate filter "
        f"{(estimator or FilteredDifferentiator()).bandwidth:g} rad/s"
    )
    print(
        f"target: RMS error over the last {args.window:g} s of {args.duration:g} s "
        f"< {args.threshold:g} rad\n"
    )
    print(
        f"{'rate':>6}  {'plant':<20} {'status':<12} {'rms_v':>9} {'rms_h':>9} "
        f"{'max|w|':>7}  {'s':>5}  result"
    )
    failures = 0
    worst = 0.0
    cases_out = []
    for rate in rates:
        for label, plant in cases(nominal, args.mismatch):
            t0 = time.perf_counter()
            res = simulate_sampled(
                plant,
                controller=args.controller,
                controller_params=nominal,
                command=command,
                duration=args.duration,
                rate=rate,
                effects=effects,
                seed=args.seed,
                actuator_lag=args.actuator_lag,
                estimator=estimator,
                plant=args.plant,
            )
            el = time.perf_counter() - t0
            rms = rms_error(res, t_from=args.duration - args.window)
            ok = res.ok and bool(np.all(rms < args.threshold))
            failures += not ok
            if res.ok:
                worst = max(worst, float(np.max(rms)))
            cases_out.append(
                {"rate": rate, "plant": label, "status": res.status, "rms": rms.tolist(), "ok": ok}
            )
            print(
                f"{rate:6g}  {label:<20} {res.status:<12} {rms[0]:9.2e} {rms[1]:9.2e} "
                f"{np.max(max_abs_rotor_speed(res)):7.1f}  {el:5.1f}  "
                f"{'PASS' if ok else 'FAIL'}"
            )
    total = len(rates) * len(cases(nominal, args.mismatch))
    print(
        f"\n{total - failures}/{total} cases meet the target; worst RMS of the completed "
        f"runs {worst:.2e} rad ({worst / args.threshold:.2f} of the threshold)"
    )
    _record.write(
        args,
        "aero2_targets",
        {"passed": total - failures, "cases": total, "worst_rms_rad": worst, "runs": cases_out},
    )
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
