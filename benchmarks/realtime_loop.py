"""Real-time loop benchmark: a controller on the SimulatedRig at a fixed rate.

Runs the whole rig loop (read, supervise, control, write, record) in wall-clock
time and prints the deadline-miss rate, the wake-up lateness and jitter, and
the compute time per sample. The target is under 1 % deadline misses for 5 s
at 500 Hz.

    PYTHONPATH=src python benchmarks/realtime_loop.py [--rate 500] [--duration 5]
        [--controller oracle] [--priority 10] [--repeat 3]

``--priority`` runs the loop under SCHED_FIFO (Linux, needs CAP_SYS_NICE), as
a rig computer would. Exit code 0 if the best run meets the target.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

import drrs
from drrs.control.designs import make_controller
from drrs.effects import preset_effects
from drrs.rig import SimulatedRig, read_recording, run_realtime
from drrs.sampled import SampledController
from loop_compute import idle_loop as idle_lateness  # benchmarks/loop_compute.py


def idle_loop(rate: float, duration: float) -> tuple[float, float, float]:
    """The same schedule with no work: the machine's own stalls.

    Returns the fraction of periods whose wake-up came a full period late
    (a miss even for a loop that does nothing), the p99 and the max lateness [s]
    (the wake-ups of :func:`loop_compute.idle_loop`).
    """
    late = idle_lateness(rate, duration)
    h = 1.0 / rate
    return float(np.mean(late > h)), float(np.percentile(late, 99)), float(np.max(late))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="oracle")
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--priority", type=int, default=None)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--target", type=float, default=0.01, help="largest miss rate")
    args = ap.parse_args(argv)

    params = drrs.preset("quanser_aero2")
    effects = preset_effects("quanser_aero2")
    command = drrs.Step([0.3, 1.0])
    sched = f"SCHED_FIFO {args.priority}" if args.priority else "normal scheduling"
    print(
        f"{args.controller} on SimulatedRig(quanser_aero2, every effect on), "
        f"{args.rate:g} Hz for {args.duration:g} s, "
        f"{sched}; "
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )
    idle_miss, idle_p99, idle_max = idle_loop(args.rate, args.duration)
    print(
        f"idle loop (no work, same schedule): {100 * idle_miss:.2f} % of periods woke a full "
        f"period late; lateness p99 {idle_p99 * 1e6:.0f} us, max {idle_max * 1e6:.0f} us"
    )
    rates = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            ctrl = SampledController(
                make_controller(args.controller, params),
                command,
                rate=args.rate,
                rotor_limit=effects.rotor_limit,
            )
            rig = SimulatedRig(params, effects, seed=i)
            path = os.path.join(tmp, f"run{i}.csv")
            rep = run_realtime(
                rig, ctrl, duration=args.duration, record=path, priority=args.priority
            )
            rec = read_recording(path)
            print(f"run {i + 1}: {rep.summary()}")
            comp = rec.column("compute")
            print(
                f"       compute: median {np.median(comp) * 1e6:.0f} us, "
                f"{100 * np.mean(comp > 1 / args.rate):.2f} % of samples over one period"
            )
            print(
                f"       miss rate {rep.miss_rate:.4f} (target < {args.target:g}); "
                f"recorded {rec.data.shape[0]} samples; compute/period "
                f"{rep.compute_mean * rep.rate:.3f}; final angles "
                f"[{rig.state[0]:.3f}, {rig.state[1]:.3f}] rad"
            )
            rates.append(rep.miss_rate if rep.status == "completed" else 1.0)
    best = min(rates)
    print(
        f"best miss rate {best:.4f}, worst {max(rates):.4f} over {len(rates)} run(s): "
        f"{'PASS' if best < args.target else 'FAIL'}"
    )
    return 0 if best < args.target else 1


if __name__ == "__main__":
    sys.exit(main())
