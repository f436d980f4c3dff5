"""Benchmark (a): the paper's 20 s step run, compiled fast path vs solve_ivp.

Both integrate the same closed-loop equations (Table 1 plant, the paper's
controller unless ``--controller``, step ``[pi/4, -pi/3]``): the fast path
with its exponential RK4 kernels (Hochbruck-Ostermann, step halving on the
plant state), the baseline with ``scipy.integrate.solve_ivp`` (LSODA,
``rtol = 1e-8``, ``atol = 1e-10``) on the readable reference right-hand side.
Prints, with median wall times:

* the fast path at ``drrs.simulate``'s defaults (a 10 ms base step, halved
  where the error estimate exceeds ``1e-7 + 1e-5 |x|``) against LSODA: the
  ratio (target >= 25x for ``paper``) and the largest angle difference of the
  two trajectories (target <= 1e-6 rad);
* with ``--dt``, ``--atol`` or ``--rtol``, the fast path at those settings too;
* LSODA at ``rtol = 1e-6``, with its own difference from the ``rtol = 1e-8``
  solution: a looser baseline, and the fast run's ratio against it;
* the runs alternate (fast, LSODA, LSODA looser, ``--repeat`` times), so that
  a change of the machine's load reaches all of them alike;
* separately, the one-time compilation cost and the cost of loading the
  compiled kernels from the on-disk cache in a fresh process.

    .venv/bin/python benchmarks/step_run.py [--repeat N] [--plant gimbal|paper]
        [--controller paper|robust|oracle] [--dt S] [--atol A] [--rtol R]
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


def baseline(params, rtol=1e-8, atol=1e-10, plant="gimbal", controller="paper"):
    ctrl = make_controller(controller, params, plant=plant)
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


def fast(params, settings, plant="gimbal", controller="paper"):
    """The fast path at ``drrs.simulate``'s defaults, updated with ``settings``."""
    kw = dict(settings)
    if "dt" in kw:
        kw["output_dt"] = max(kw["dt"], 0.01)
    return drrs.simulate(
        params,
        controller=controller,
        command=STEP,
        duration=DURATION,
        engine="fast",
        plant=plant,
        **kw,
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
    ap.add_argument("--dt", type=float, help="base step of an extra timed fast run [s]")
    ap.add_argument("--atol", type=float, help="its absolute step tolerance")
    ap.add_argument("--rtol", type=float, help="its relative step tolerance")
    ap.add_argument("--plant", default="gimbal", choices=["gimbal", "paper"])
    ap.add_argument("--controller", default="paper", choices=["paper", "robust", "oracle"])
    _record.add_json_option(ap)
    args = ap.parse_args()
    p = drrs.preset("paper")
    with tempfile.TemporaryDirectory() as cache:
        compile_s = first_call_cost(cache)
        load_s = first_call_cost(cache)
    extra = {k: getattr(args, k) for k in ("dt", "atol", "rtol") if getattr(args, k) is not None}
    where = (args.plant, args.controller)
    fast(p, {}, *where)  # warm
    # the runs alternate, so that a change of the machine's load reaches all of them
    t_default, t_extra, t_base, t_loose = [], [], [], []
    for _ in range(args.repeat):
        t_default.append(timed(fast, p, {}, *where)[0])
        if extra:
            t_extra.append(timed(fast, p, extra, *where)[0])
        dt, sol = timed(baseline, p, 1e-8, 1e-10, *where)
        t_base.append(dt)
        dt, loose = timed(baseline, p, 1e-6, 1e-8, *where)
        t_loose.append(dt)

    def dev(res):
        # compare at the output times the fast run shares with LSODA's 0.01 s grid
        idx = np.round(res.t / 0.01).astype(int)
        return float(np.max(np.abs(res.x[:, :2] - sol.y[:2, idx].T)))

    md = statistics.median(t_default)
    mb, ml = statistics.median(t_base), statistics.median(t_loose)
    dev_loose = float(np.max(np.abs(loose.y[:2] - sol.y[:2])))
    res = fast(p, {}, *where)
    dev_default = dev(res)
    paper = args.controller == "paper"  # the targets are the paper controller's
    print(f"{args.plant} plant, the paper's 20 s step under the {args.controller} controller")
    print(f"solve_ivp LSODA rtol=1e-8 (baseline):          median {mb * 1e3:8.1f} ms")
    print(
        f"fast path at simulate's defaults (dt {res.meta['dt'] * 1e3:g} ms, "
        f"{res.meta['atol']:g} + {res.meta['rtol']:g}|x|, smallest step "
        f"{res.meta['smallest_step'] * 1e3:.3g} ms): median {md * 1e3:8.1f} ms; speed-up "
        f"{mb / md:5.1f}x{' (target >= 25x)' * paper}; max |angle - LSODA| "
        f"{dev_default:.1e} rad{' (target <= 1e-6)' * paper}"
    )
    record = {
        "lsoda_1e-8_ms": mb * 1e3,
        "fast_ms": md * 1e3,
        "fast_speedup": mb / md,
        "fast_max_angle_error_rad": dev_default,
        "lsoda_1e-6_ms": ml * 1e3,
        "compile_s": compile_s,
        "load_s": load_s,
    }
    if extra:
        me = statistics.median(t_extra)
        dev_extra = dev(fast(p, extra, *where))
        shown = ", ".join(f"{k}={v:g}" for k, v in extra.items())
        print(
            f"fast path at {shown}: median {me * 1e3:8.1f} ms; speed-up {mb / me:5.1f}x; "
            f"max |angle - LSODA| {dev_extra:.1e} rad"
        )
        record.update(
            {
                "settings_ms": me * 1e3,
                "settings_speedup": mb / me,
                "settings_max_angle_error_rad": dev_extra,
            }
        )
    print(
        f"solve_ivp LSODA rtol=1e-6 (a looser baseline): median {ml * 1e3:8.1f} ms; "
        f"max |angle - LSODA 1e-8| {dev_loose:.1e} rad; fast path {ml / md:5.1f}x faster"
    )
    print(
        f"one-time compilation (fresh cache, incl. import): {compile_s:.2f} s; "
        f"load from cache in a new process: {load_s:.2f} s"
    )
    _record.write(args, "step_run", record)


if __name__ == "__main__":
    main()
