"""Benchmark (a): the paper's 20 s step run, compiled fast path vs solve_ivp.

Both integrate the same closed-loop equations (Table 1 plant, ``paper``
controller, step ``[pi/4, -pi/3]``): the fast path with its fixed-step
ETDRK4 kernels, the baseline with ``scipy.integrate.solve_ivp`` (LSODA,
``rtol = 1e-8``) on the readable reference right-hand side. Prints the
median wall times of each, their ratio (target >= 25x), the agreement of the
two trajectories, and, separately, the one-time compilation cost and the cost
of loading the compiled kernels from the on-disk cache in a fresh process.

    .venv/bin/python benchmarks/step_run.py [--repeat N]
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

import drrs
from drrs.control.designs import make_controller
from drrs.model import accelerations, theta_true

STEP = drrs.Step([math.pi / 4, -math.pi / 3])
DURATION = 20.0


def baseline(params):
    ctrl = make_controller("paper", params)
    th = theta_true(params)
    x0 = np.zeros(4)
    y0 = np.concatenate([x0, ctrl.init(x0, STEP)])

    def rhs(t, y):
        x, z = y[:4], y[4:]
        om = ctrl.control(t, x, z, STEP)
        dd = accelerations(x, om, th)
        return np.concatenate([[x[2], x[3], dd[0], dd[1]], ctrl.derivative(t, x, z, om, STEP)])

    t_eval = np.linspace(0.0, DURATION, 2001)
    return solve_ivp(rhs, (0.0, DURATION), y0, method="LSODA", rtol=1e-8, atol=1e-10, t_eval=t_eval)


def fast(params):
    return drrs.simulate(params, controller="paper", command=STEP, duration=DURATION, engine="fast")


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
    args = ap.parse_args()
    p = drrs.preset("paper")
    with tempfile.TemporaryDirectory() as cache:
        compile_s = first_call_cost(cache)
        load_s = first_call_cost(cache)
    fast(p)  # warm
    t_fast = [timed(fast, p)[0] for _ in range(args.repeat)]
    t_base = []
    for _ in range(max(1, args.repeat // 2)):
        dt, sol = timed(baseline, p)
        t_base.append(dt)
    res = fast(p)
    dev = np.max(np.abs(res.x - sol.y[:4].T))
    mf, mb = statistics.median(t_fast), statistics.median(t_base)
    print(f"fast path (ETDRK4 kernels), 20 s step run: median {mf * 1e3:8.1f} ms")
    print(f"solve_ivp LSODA rtol=1e-8, same equations: median {mb * 1e3:8.1f} ms")
    print(f"speed-up: {mb / mf:.1f}x (target >= 25x)")
    print(f"max |x_fast - x_lsoda|: {dev:.2e}")
    print(
        f"one-time compilation (fresh cache, incl. import): {compile_s:.2f} s; "
        f"load from cache in a new process: {load_s:.2f} s"
    )


if __name__ == "__main__":
    main()
