"""Benchmark: one sample of a controller in a sampled loop, per engine.

The measurements of one closed-loop run of the controller (``--controller``:
``robust``, the default, ``paper``, ``oracle`` or ``all`` of them in turn;
``quanser_aero2`` plant with every rig effect of its preset, step
``[0.3, 1.0]``, 500 Hz; ``robust`` goes through its identification phase
into closed loop) are fed, sample by sample, to three
:class:`drrs.sampled.SampledController` steps of the same settings:

* ``reference``: ``step`` on the Python path (``engine="reference"``);
* ``compiled``: ``step`` on the numba kernel (``engine="compiled"``), which
  still builds a :class:`~drrs.sampled.SampledState` per sample;
* ``step_fast``: the numba kernel on a :class:`~drrs.sampled.FastState`
  updated in place (no per-sample state objects);
* ``jittered``: ``step_fast`` given sample times off the period by up to
  +-10 us (as a real-time loop measures them), so that every sample redoes
  its advance over the measured interval (not compared with the reference).

Prints, for each, the median and 90th percentile of the wall time per call
[us] (``time.perf_counter_ns`` around each call, after a warm-up that also
compiles or loads the kernel), the ratio reference / compiled of the medians,
whether the 20 us target is met, and the largest deviation of the compiled
paths from the reference (command relative to ``max(1, |w|)``, ``z``
relative to ``max(1, |z|)``).

    PYTHONPATH=src .venv/bin/python benchmarks/sampled_step.py [--controller robust]
        [--duration 12] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import _record  # benchmarks/_record.py
import drrs
from drrs.control.designs import make_controller
from drrs.effects import preset_effects
from drrs.sampled import SampledController, angle_error_bound, simulate_sampled

RATE = 500.0
TARGET_US = 20.0
COMMAND = drrs.Step([0.3, 1.0])


CONTROLLERS = ("robust", "paper", "oracle")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--controller",
        choices=(*CONTROLLERS, "all"),
        default="robust",
        help="the controller to time (all: each in turn)",
    )
    ap.add_argument("--duration", type=float, default=12.0, help="length of the run [s]")
    ap.add_argument("--repeat", type=int, default=3, help="passes over the samples per engine")
    _record.add_json_option(ap)
    args = ap.parse_args()
    names = CONTROLLERS if args.controller == "all" else (args.controller,)
    results = {}
    for i, name in enumerate(names):
        if i:
            print()
        results[name] = bench(name, args.duration, args.repeat)
    _record.write(args, "sampled_step", results)


def bench(controller: str, duration: float, repeat: int) -> dict[str, float]:
    """Time and compare the engines on ``controller``; print the table, return its numbers."""
    params = drrs.preset("quanser_aero2")
    eff = preset_effects("quanser_aero2")
    res = simulate_sampled(
        params,
        controller=controller,
        command=COMMAND,
        duration=duration,
        rate=RATE,
        effects=eff,
        seed=0,
        engine="reference",
    )
    ys = [np.asarray(y, dtype=float) for y in res.meta["y"]]

    def make(engine: str) -> SampledController:
        return SampledController(
            make_controller(controller, params),
            COMMAND,
            rate=RATE,
            rotor_limit=eff.rotor_limit,
            actuator_lag=eff.rotor_lag,
            input_delay=eff.input_delay,
            angle_error=angle_error_bound(eff),
            engine=engine,
        )

    ref, comp = make("reference"), make("compiled")
    # warm-up: compile / load the kernel
    st = comp.init(ys[0])
    comp.step(0.0, ys[0], st)
    comp.step_fast(0.0, ys[0], comp.fast_state(st))

    times: dict[str, list[float]] = {"reference": [], "compiled": [], "step_fast": []}
    ws: dict[str, list[np.ndarray]] = {k: [] for k in times}
    zs: dict[str, list[np.ndarray]] = {k: [] for k in times}
    times["jittered"] = []
    jitter = 1e-5 * np.random.default_rng(0).uniform(-1.0, 1.0, len(ys))
    jitter[0] = 0.0
    clock = time.perf_counter_ns
    for rep in range(repeat):
        for name, sc in (("reference", ref), ("compiled", comp)):
            s = sc.init(ys[0])
            for k, y in enumerate(ys):
                t = k / RATE
                t0 = clock()
                w, s = sc.step(t, y, s)
                times[name].append((clock() - t0) / 1e3)
                if rep == 0:
                    ws[name].append(w)
                    zs[name].append(s.z)
        fs = comp.fast_state(comp.init(ys[0]))
        for k, y in enumerate(ys):
            t = k / RATE
            t0 = clock()
            w = comp.step_fast(t, y, fs)
            times["step_fast"].append((clock() - t0) / 1e3)
            if rep == 0:
                ws["step_fast"].append(w)
                zs["step_fast"].append(fs.xz[4:].copy())
        fs = comp.fast_state(comp.init(ys[0]))
        for k, y in enumerate(ys):
            t = k / RATE + jitter[k]
            t0 = clock()
            comp.step_fast(t, y, fs)
            times["jittered"].append((clock() - t0) / 1e3)

    head = f"{controller} on quanser_aero2 with effects, {len(ys)} samples at {RATE:g} Hz"
    if controller == "robust":
        closed = next((k for k, z in enumerate(zs["reference"]) if z[2] > 0.0), None)
        head += f" (loop closes at sample {closed})"
    print(f"{head}, {repeat} passes per engine")
    med = {k: float(np.median(v)) for k, v in times.items()}
    print(
        f"{'engine':<10} {'median [us]':>12} {'p90 [us]':>10} {'ref/this':>9}  <= {TARGET_US:g} us"
    )
    for name, v in times.items():
        p90 = float(np.percentile(v, 90))
        ok = "yes" if med[name] <= TARGET_US else "no"
        print(f"{name:<10} {med[name]:12.2f} {p90:10.2f} {med['reference'] / med[name]:9.1f}  {ok}")
    w_ref = np.array(ws["reference"])
    z_ref = np.array(zs["reference"])
    out = {f"{k}_median_us": v for k, v in med.items()}
    for name in ("compiled", "step_fast"):
        dw = (
            np.abs(np.array(ws[name]) - w_ref) / np.maximum(1.0, np.abs(w_ref).max(axis=1))[:, None]
        )
        dz = np.abs(np.array(zs[name]) - z_ref) / np.maximum(1.0, np.abs(z_ref))
        print(f"max deviation {name} vs reference: w {dw.max():.2e}, z {dz.max():.2e}")
        out[f"{name}_speedup"] = med["reference"] / med[name]
        out[f"{name}_max_deviation_w"] = float(dw.max())
        out[f"{name}_max_deviation_z"] = float(dz.max())
    return out


if __name__ == "__main__":
    main()
