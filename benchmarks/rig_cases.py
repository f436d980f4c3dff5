"""Rig cases: starts away from rest, wrong specs, a plant change; pass/fail per case.

Each case runs a 20 s step and reports the RMS error of both angles over the
last 5 s (target: below 0.02 rad). Cases:

* initial state (Aero 2 preset, every effect, 500 Hz sampled loop; and the
  Table 1 plant in continuous time): at rest with the yaw at 0.5 or 2 rad,
  a yaw rate of 0.2 rad/s, and a start already moving;
* specs the loop is told off by 2x either way (Aero 2, 500 Hz): the rotor
  time constant, and the angle error (noise and quantization);
* a plant change at 10 s (continuous): rotor b at 0.3x on 10 plants of the
  Monte-Carlo distribution; the case also needs the relearnt ``Theta2``
  within 20 % at 20 s (a case that tracks but has not relearnt prints its
  RMS and "not relearnt").
  Two commands: their step, held at rest from before the change (an arm
  at rest needs almost no rotor input, so the data say little about the
  new rotor), and the paper's harmonic (``change-moving``: the rotors keep
  working after the change; judged on the RMS over 15-20 s, whose
  references move, and the same 20 %).

    PYTHONPATH=src python benchmarks/rig_cases.py [--controller robust] [--only initial]

(``--only``: initial, specs, change or change-moving.)

Exit code 0 if every case passes, 1 otherwise. ``--json FILE`` records the
results (see benchmarks/_record.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import sys
import time

import numpy as np

import _record  # benchmarks/_record.py
import drrs
from drrs.effects import preset_effects
from drrs.metrics import rms_error
from drrs.sampled import angle_error_bound, simulate_sampled
from drrs.simulation import PlantChange

STEP = drrs.Step([0.3, 1.0])
THRESHOLD = 0.02
#: Largest relative error of the relearnt ``Theta2`` after a plant change.
RELEARNT = 0.2

STARTS = {
    "yaw 0.5 rad at rest": [0.0, 0.5, 0.0, 0.0],
    "yaw 2 rad at rest": [0.0, 2.0, 0.0, 0.0],
    "yaw rate 0.2 rad/s": [0.0, 0.0, 0.0, 0.2],
    "moving [0.1, -0.5, 0.3, -0.3]": [0.1, -0.5, 0.3, -0.3],
}


def _rms(res: drrs.Result) -> float:
    if not res.ok:
        return math.inf
    return float(np.max(rms_error(res, t_from=15.0)))


#: A case: its name, the RMS error over the last 5 s [rad] (inf for a run that
#: stopped early), and why it fails apart from the RMS ("" if nothing).
Case = tuple[str, float, str]


def initial_cases(controller: str) -> list[Case]:
    out = []
    aero, eff = drrs.preset("quanser_aero2"), preset_effects("quanser_aero2")
    table1 = drrs.preset("paper")
    for name, x0 in STARTS.items():
        res = simulate_sampled(
            aero, controller=controller, command=STEP, rate=500.0, effects=eff, x0=np.array(x0)
        )
        out.append((f"Aero 2, 500 Hz, {name}", _rms(res), ""))
        res = drrs.simulate(table1, controller=controller, command=STEP, x0=np.array(x0), dt=0.005)
        out.append((f"Table 1, continuous, {name}", _rms(res), ""))
    return out


def spec_cases(controller: str) -> list[Case]:
    out = []
    aero, eff = drrs.preset("quanser_aero2"), preset_effects("quanser_aero2")
    for f in (0.5, 2.0):
        res = simulate_sampled(
            aero,
            controller=controller,
            command=STEP,
            rate=500.0,
            effects=eff,
            actuator_lag=eff.rotor_lag * f,
        )
        out.append((f"Aero 2, told rotor lag x{f:g}", _rms(res), ""))
    for f in (0.5, 2.0):
        told = angle_error_bound(dataclasses.replace(eff, noise_std=eff.noise_std * f))
        res = simulate_sampled(
            aero, controller=controller, command=STEP, rate=500.0, effects=eff, angle_error=told
        )
        out.append((f"Aero 2, told noise x{f:g}", _rms(res), ""))
    return out


def _change_cases(controller: str, moving: bool) -> list[Case]:
    from drrs.montecarlo import sample_draws

    out = []
    for d in sample_draws(10, 7):
        res = drrs.simulate(
            d.params,
            controller=controller,
            command=drrs.Harmonic() if moving else drrs.Step(list(d.step)),
            dt=0.005,
            plant_change=PlantChange(t=10.0, rotor_gain=(1.0, 0.3)),
        )
        after = np.asarray(res.meta["theta_true_after_change"])
        err = float(np.linalg.norm(res.theta_hat[-1, 2:] - after[2:]) / np.linalg.norm(after[2:]))
        # pass: tracking within the threshold and Theta2 relearnt (RELEARNT)
        what = "the harmonic" if moving else "its step"
        out.append(
            (
                f"plant {d.index}, {what}, rotor b x0.3 at 10 s (Theta2 error {err:.1%})",
                _rms(res),
                "" if err < RELEARNT else f"not relearnt (Theta2 error at least {RELEARNT:.0%})",
            )
        )
    return out


#: The case groups, by their ``--only`` name.
GROUPS = {
    "initial": initial_cases,
    "specs": spec_cases,
    "change": functools.partial(_change_cases, moving=False),
    "change-moving": functools.partial(_change_cases, moving=True),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="robust")
    ap.add_argument("--only", choices=list(GROUPS), default=None)
    _record.add_json_option(ap)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    results: list[Case] = []
    for name, fn in GROUPS.items():
        if args.only in (None, name):
            results += fn(args.controller)
    n_ok = 0
    for name, rms, failure in results:
        ok = rms < THRESHOLD and not failure
        n_ok += ok
        why = f": {failure}" if failure else ""
        print(f"{'pass' if ok else 'FAIL'}  RMS {rms:9.4g} rad  {name}{why}")
    print(f"{args.controller}: {n_ok}/{len(results)} cases pass ({time.perf_counter() - t0:.0f} s)")
    _record.write(
        args,
        "rig_cases",
        {
            "controller": args.controller,
            "cases": {name: rms for name, rms, _ in results},
            "failures": {name: failure for name, _, failure in results if failure},
            "passed": n_ok,
        },
    )
    return 0 if n_ok == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
