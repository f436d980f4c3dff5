"""Whole trajectories of every controller, for a bit-for-bit comparison of two trees.

For ``n`` plants of the Monte-Carlo distribution (seed 2024), a step and the
harmonic: every built-in controller of the older set (``paper``, ``oracle``,
``robust``, ``pid``, ``lqr``) in the continuous loop, and the compiled ones
(``paper``, ``oracle``, ``robust``) sampled at 500 Hz with the Aero 2's
effects scaled to the plant. ``--compare`` names every array that differs in
any bit, with its largest difference::

    PYTHONPATH=OLD/src python benchmarks/trajectories.py old.npz [n]
    PYTHONPATH=NEW/src python benchmarks/trajectories.py new.npz [n]
    python benchmarks/trajectories.py --compare old.npz new.npz
"""

import sys

import numpy as np


def run(out, n):
    from drrs import simulate
    from drrs.commands import Harmonic, Step
    from drrs.montecarlo.distribution import sample_draws
    from drrs.montecarlo.rig import plant_effects, plant_substep
    from drrs.sampled import simulate_sampled

    arrs = {}
    for d in sample_draws(n, 2024):
        eff = plant_effects("quanser_aero2", d.params)
        sub = plant_substep(d.params, eff)
        for ctl in ("paper", "oracle", "robust", "pid", "lqr"):
            for kind, cmd in (("step", Step(d.step)), ("harm", Harmonic())):
                r = simulate(
                    d.params, controller=ctl, command=cmd, duration=20.0, dt=1e-3, output_dt=0.01
                )
                key = f"{d.index}/{ctl}/{kind}/cont"
                arrs[key + "/t"] = r.t
                arrs[key + "/x"] = r.x
                arrs[key + "/om"] = r.omega
                if ctl in ("pid", "lqr"):
                    continue
                r = simulate_sampled(
                    d.params,
                    controller=ctl,
                    command=cmd,
                    duration=20.0,
                    rate=500.0,
                    effects=eff,
                    seed=np.random.default_rng([7, d.index]),
                    output_dt=0.01,
                    max_substep=sub,
                )
                key = f"{d.index}/{ctl}/{kind}/samp"
                arrs[key + "/t"] = r.t
                arrs[key + "/x"] = r.x
                arrs[key + "/om"] = r.omega
                arrs[key + "/th"] = r.theta_hat
    np.savez(out, **arrs)
    print(len(arrs), "arrays")


def compare(a, b):
    A, B = np.load(a), np.load(b)
    bad = 0
    for k in A.files:
        if k not in B.files:
            print("missing", k)
            bad += 1
            continue
        x, y = A[k], B[k]
        if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
            d = np.nanmax(np.abs(x - y)) if x.shape == y.shape else "shape"
            print("differs", k, d)
            bad += 1
    print(len(A.files), "arrays,", bad, "differ")


if __name__ == "__main__":
    if sys.argv[1] == "--compare":
        compare(sys.argv[2], sys.argv[3])
    else:
        run(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 6)
