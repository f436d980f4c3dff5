"""Accuracy of ``drrs identify`` on simulated rigs of known plant.

Each case records 60 s of a simulated rig with every effect of the Aero 2
(gravity, friction, disturbance, rotor lag and limit, encoder quantization,
noise, one sample of delay) and identifies it (:func:`drrs.identify.identify`,
the input delay from the recording as ``drrs identify`` takes it):

* ``closed``: the real-time loop (:func:`drrs.rig.run_realtime` on a
  :class:`~drrs.rig.SimulatedRig` with a clock that moves only between
  samples, as ``drrs run --rig simulated --record`` records), ``oracle`` at
  500 Hz, the paper's harmonic or a sequence of steps;
* ``open``: open-loop rotor commands, five sines per rotor.

Plants: the ``quanser_aero2`` preset, and a variant (``J1 = 8e-3``,
``J2 = 0.028``, ``kf = 5e-6``, ``beta_b = pi/3``; the open-loop case also
with twice the gravity and other friction and disturbances). Prints per
case the relative error of each entry of ``Theta`` [%] and its error in
standard errors (``|z| < 1.96``: the 95 % interval covers the truth), then
the largest error and the intervals' coverage over all cases.

    PYTHONPATH=src python benchmarks/identify_accuracy.py [--seeds 3] [--json FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import _record  # benchmarks/_record.py
import drrs
from drrs.commands import Harmonic, parse_command
from drrs.control.designs import make_controller
from drrs.effects import measure, preset_effects
from drrs.effects.plant import PlantIntegrator
from drrs.identify import identify
from drrs.model import theta_true
from drrs.rig import Recorder, SimulatedRig, read_recording, run_realtime
from drrs.sampled import SampledController, angle_error_bound

AERO = drrs.preset("quanser_aero2")
EFF = preset_effects("quanser_aero2")
VARIANT = dataclasses.replace(AERO, J1=8e-3, J2=0.028, kf=5e-6, beta_b=math.pi / 3)
VARIANT_EFF = dataclasses.replace(
    EFF, gravity_torque=0.05, viscous_h=0.008, coulomb_h=0.0015, disturbance_v=-0.003,
    disturbance_h=0.001,
)  # fmt: skip
STEPS = "steps:0:0.3,1.0;10:-0.3,-1.0;20:0.4,2.0;30:-0.2,0.0;40:0.3,-2.0;50:0,1"


def _meta(params, effects):
    eff = {
        k: (None if isinstance(v, float) and math.isinf(v) else v)
        for k, v in dataclasses.asdict(effects).items()
    }
    return {"plant": "gimbal", "params": dataclasses.asdict(params), "effects": eff}


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


def closed(path, params, effects, command, seed):
    clock = _Clock()
    rig = SimulatedRig(params, effects, seed=seed, clock=clock)
    ctrl = SampledController(
        make_controller("oracle", params), command, rate=500.0,
        rotor_limit=effects.rotor_limit, actuator_lag=effects.rotor_lag,
        input_delay=effects.input_delay, angle_error=angle_error_bound(effects),
    )  # fmt: skip
    run_realtime(rig, ctrl, duration=60.0, record=path, meta=_meta(params, effects),
                 clock=clock, sleep=clock.sleep)  # fmt: skip


def open_loop(path, params, effects, seed, rate=500.0):
    rng = np.random.default_rng(seed)
    h = 1.0 / rate
    integ = PlantIntegrator(params, effects)
    s = np.zeros(6)
    pending = [np.zeros(2) for _ in range(effects.input_delay)]
    freqs = np.array([0.07, 0.13, 0.23, 0.37, 0.61])
    phases = rng.uniform(0, 2 * np.pi, (2, len(freqs)))
    with Recorder(path, _meta(params, effects)) as rec:
        for k in range(round(60.0 * rate)):
            t = k * h
            y = measure(s, effects, rng)
            a = np.sin(2 * np.pi * freqs[None, :] * t + phases).mean(axis=1)
            w = 0.8 * effects.rotor_limit * np.clip(1.6 * a, -1, 1)
            rec.append([k, t, t, y[0], y[1], 0.0, 0.0, w[0], w[1], 0.0, 0.0])
            pending.append(w)
            s = integ.advance(s, pending.pop(0), h)
        rec.close("completed")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3, help="seeds per case")
    _record.add_json_option(ap)
    args = ap.parse_args()
    cases = []
    for seed in range(args.seeds):
        cases += [
            ("closed harmonic aero2", lambda p, s=seed: closed(p, AERO, EFF, Harmonic(), s), AERO),
            ("closed steps aero2",
             lambda p, s=seed: closed(p, AERO, EFF, parse_command(STEPS), s), AERO),
            ("closed harmonic variant",
             lambda p, s=seed: closed(p, VARIANT, EFF, Harmonic(), s), VARIANT),
            ("open aero2", lambda p, s=seed: open_loop(p, AERO, EFF, s), AERO),
            ("open variant", lambda p, s=seed: open_loop(p, VARIANT, VARIANT_EFF, s), VARIANT),
        ]  # fmt: skip
    names = ("theta_v", "rho", "T11", "T12", "T21", "T22")
    print(f"{'case':26s} seed " + " ".join(f"{n:>14s}" for n in names) + "   lag [s]  time")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, make, params) in enumerate(cases):
            path = Path(tmp) / f"r{i}.csv"
            make(path)
            t0 = time.perf_counter()
            rec = read_recording(path)
            eff = rec.meta["effects"]
            ident = identify(rec, input_delay=int(eff["input_delay"]))
            spent = time.perf_counter() - t0
            truth = theta_true(params)
            err = 100 * (ident.theta - truth) / np.abs(truth)
            z = (ident.theta - truth) / ident.theta_std
            seed = i // 5
            rows.append({"case": label, "seed": seed, "error_percent": err.tolist(),
                         "z": z.tolist(), "rotor_lag": ident.rotor_lag.value})  # fmt: skip
            cells = " ".join(f"{e:+6.2f}% {q:+5.1f}z" for e, q in zip(err, z, strict=True))
            print(f"{label:26s} {seed:4d} {cells}   {ident.rotor_lag.value:.4f}  {spent:.1f} s")
    err = np.array([r["error_percent"] for r in rows])
    z = np.array([r["z"] for r in rows])
    worst = np.max(np.abs(err), axis=0)
    cover = np.mean(np.abs(z) < 1.96, axis=0)
    print(
        "largest |error| [%]: "
        + ", ".join(f"{n} {w:.2f}" for n, w in zip(names, worst, strict=True))
    )
    print("95 % intervals covering the truth: " + ", ".join(
        f"{n} {100 * c:.0f} %" for n, c in zip(names, cover, strict=True)
    ) + f"; all {100 * np.mean(np.abs(z) < 1.96):.0f} % of {z.size}")  # fmt: skip
    for kind in ("closed", "open"):
        sel = [r["case"].startswith(kind) for r in rows]
        print(f"  {kind}-loop cases: largest |error| {np.max(np.abs(err[sel])):.2f} %, "
              f"coverage {100 * np.mean(np.abs(z[sel]) < 1.96):.0f} %")  # fmt: skip
    _record.write(args, "identify_accuracy", {"rows": rows, "largest_error_percent": worst.tolist(),
                 "coverage": cover.tolist()})  # fmt: skip
    return 0 if np.all(worst < 5.0) else 1


if __name__ == "__main__":
    sys.exit(main())
