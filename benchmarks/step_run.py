"""Benchmark (a): the paper's 20 s step run, compiled fast path vs solve_ivp.

Both integrate the same closed-loop equations (Table 1 plant, ``paper``
controller, step ``[pi/4, -pi/3]``): the fast path with its ETDRK4 kernels
(step halving on the plant state), the baseline with
``scipy.integrate.solve_ivp`` (LSODA, ``rtol = 1e-8``, ``atol = 1e-10``) on
the readable reference right-hand side. Prints, with median wall times:

* the fast path at the benchmark's settings (``--dt``, ``--atol``,
  ``--rtol``; default a 20 ms base step halved until the error estimate is
  below ``1e-9 + 1e-7 |x|``) against LSODA: the ratio (target >= 25x) and the
  largest angle difference of the two trajectories;
* the fast path at ``drrs.simulate``'s defaults (1 ms, ``1e-7 + 1e-5 |x|``);
* LSODA at ``rtol = 1e-6``, with its own difference from the ``rtol = 1e-8``
  solution: a looser baseline, still more accurate than the timed fast run,
  and the fast run's ratio against it;
* separately, the one-time compilation cost and the cost of loading the
  compiled kernels from the on-disk cache in a fresh process.

    .venv/bin/python benchmarks/step_run.py [--repeat N] [--dt S] [--atol A] [--rtol R]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

import _record  # benchmarks/_record.py
import drrs
from drrs.control.designs import make_controller
from drrs.model import accelerations, theta_true

STEP = drrs.Step([math.pi / 4, -math.pi / 3])
DURATION = 20.0


def baseline(params, rtol=1e-8, atol=1e-10, plant="gimbal"):
    ctrl = make_controller("paper", params, plant=plant)
    th = theta_true(params, plant)
    x0 = np.zeros(4)
    y0 = np.concatenate([x0, ctrl.init(x0, STEP)])

    def rhs(t, y):
        x, z = y[:4], y[4:]
        om = ctrl.control(t, x, z, STEP)
        dd = accelerations(x, om, th, plant)
        return np.concatenate([[x[2], x[3], dd[0], dd[1]], ctrl.derivative(t, x, z, om, STEP)])

    t_eval = np.linspace(0.0, DURATION, 2001)
    return solve_ivp(rhs, (0.0, DURATION), y0, method="LSODA", rtol=rtol, atol=atol, t_eval=t_eval)


def fast(params, dt=1e-3, atol=1e-7, rtol=1e-5, plant="gimbal"):
    return drrs.simulate(
        params,
        controller="paper",
        command=STEP,
        duration=DURATION,
        dt=dt,
        output_dt=max(dt, 0.01),
        atol=atol,
        rtol=rtol,
        engine="fast",
        plant=plant,
    )


def timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def first_call_cost(cache_dir: str) -> float:
    code = (
        "import time, drrs; t0 = time.perf_counter(); "
        "drrs.simulate(drrs.preset('paper'), controller='paper', duration=0.01, engine='fast'); "
        "print(time.perf_counter() - t0)"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--dt", type=float, default=2e-2, help="base step of the timed fast run [s]")
    ap.add_argument("--atol", type=float, default=1e-9)
    ap.add_argument("--rtol", type=float, default=1e-7)
    ap.add_argument("--plant", default="gimbal", choices=["gimbal", "paper"])
    _record.add_json_option(ap)
    args = ap.parse_args()
    p = drrs.preset("paper")
    with tempfile.TemporaryDirectory() as cache:
        compile_s = first_call_cost(cache)
        load_s = first_call_cost(cache)
    settings = (args.dt, args.atol, args.rtol, args.plant)
    defaults = (1e-3, 1e-7, 1e-5, args.plant)
    fast(p, *settings)  # warm
    t_fast = [timed(fast, p, *settings)[0] for _ in range(args.repeat)]
    t_default = [timed(fast, p, *defaults)[0] for _ in range(args.repeat)]
    t_base, t_loose = [], []
    for _ in range(args.repeat):
        dt, sol = timed(baseline, p, 1e-8, 1e-10, args.plant)
        t_base.append(dt)
        dt, loose = timed(baseline, p, 1e-6, 1e-8, args.plant)
        t_loose.append(dt)

    def dev(res):
        # compare at the output times the fast run shares with LSODA's 0.01 s grid
        idx = np.round(res.t / 0.01).astype(int)
        return float(np.max(np.abs(res.x[:, :2] - sol.y[:2, idx].T)))

    mf, md = statistics.median(t_fast), statistics.median(t_default)
    mb, ml = statistics.median(t_base), statistics.median(t_loose)
    dev_loose = float(np.max(np.abs(loose.y[:2] - sol.y[:2])))
    print(f"{args.plant} plant, the paper's 20 s step under the paper's controller")
    print(f"solve_ivp LSODA rtol=1e-8 (baseline):          median {mb * 1e3:8.1f} ms")
    dev_fast, dev_default = dev(fast(p, *settings)), dev(fast(p, *defaults))
    print(
        f"fast path dt={args.dt:g} s, tol {args.atol:g} + {args.rtol:g}|x|: median "
        f"{mf * 1e3:8.1f} ms; speed-up {mb / mf:5.1f}x (target >= 25x); "
        f"max |angle - LSODA| {dev_fast:.1e} rad"
    )
    print(
        f"fast path at simulate's defaults (1 ms, 1e-7 + 1e-5|x|): median {md * 1e3:8.1f} ms; "
        f"speed-up {mb / md:5.1f}x; max |angle - LSODA| {dev_default:.1e} rad"
    )
    print(
        f"solve_ivp LSODA rtol=1e-6 (a looser baseline): median {ml * 1e3:8.1f} ms; "
        f"max |angle - LSODA 1e-8| {dev_loose:.1e} rad; fast path {ml / mf:5.1f}x faster"
    )
    print(
        f"one-time compilation (fresh cache, incl. import): {compile_s:.2f} s; "
        f"load from cache in a new process: {load_s:.2f} s"
    )
    _record.write(
        args,
        "step_run",
        {
            "lsoda_1e-8_ms": mb * 1e3,
            "fast_ms": mf * 1e3,
            "fast_speedup": mb / mf,
            "fast_max_angle_error_rad": dev_fast,
            "defaults_ms": md * 1e3,
            "defaults_speedup": mb / md,
            "defaults_max_angle_error_rad": dev_default,
            "lsoda_1e-6_ms": ml * 1e3,
            "compile_s": compile_s,
            "load_s": load_s,
        },
    )


if __name__ == "__main__":
    main()
