"""Convergence of the sampled-data loop to the continuous one as the rate grows.

With the rates measured (to isolate the hold from the rate estimator), the
zero-order-hold loop differs from the continuous loop by O(h): the printed
observed order log2(e(h) / e(h/2)) should be close to 1.

    PYTHONPATH=src python benchmarks/sampled_convergence.py
"""

from __future__ import annotations

import math

import numpy as np

import drrs
from drrs.sampled import MeasuredRates, simulate_sampled
from drrs.simulation import simulate


def main() -> None:
    params = drrs.preset("paper")
    cmd = drrs.Step([math.pi / 4, -math.pi / 3])
    rates = [100.0, 200.0, 400.0, 800.0, 1600.0, 3200.0]
    for controller in ("oracle", "paper"):
        ref = simulate(
            params, controller=controller, command=cmd, duration=2.0, dt=1e-3, output_dt=0.01
        )
        errs = []
        for rate in rates:
            res = simulate_sampled(
                params,
                controller=controller,
                command=cmd,
                duration=2.0,
                rate=rate,
                estimator=MeasuredRates(),
                output_dt=0.01,
                max_substep=2.5e-4,
            )
            errs.append(float(np.max(np.abs(res.x - ref.x))))
        print(f"{controller}: max |x_sampled - x_continuous| over 2 s, paper preset")
        for i, (rate, e) in enumerate(zip(rates, errs, strict=True)):
            order = "" if i == 0 else f"  observed order {math.log2(errs[i - 1] / e):.3f}"
            print(f"  {rate:7g} Hz  h = {1e3 / rate:6.3f} ms  error {e:.3e}{order}")


if __name__ == "__main__":
    main()
