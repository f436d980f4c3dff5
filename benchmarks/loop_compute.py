"""Real-time loop benchmark: the deadline misses the loop's own compute causes.

A deadline miss of :func:`drrs.rig.run_realtime` (a command written after the
next sample was due) has two causes: the host (the process was not running:
other processes, a virtual machine's CPU quota) and the loop's own work per
sample (reading, supervising, the controller step, writing, recording). This
benchmark separates them by CPU time, which a stalled process does not
accumulate:

1. *baseline*: a loop on the same schedule that does nothing but sleep to
   each deadline; the periods it wakes a full period late are the host's
   misses, which no loop can beat;
2. *loop*: ``run_realtime`` with the controller (default ``robust``, the
   costliest) on the ``SimulatedRig`` (``quanser_aero2``, every effect on),
   recording to a file. The rig is wrapped to read the thread's CPU clock
   (``time.thread_time``) around its calls: the loop's own CPU time for a
   sample is that of one pass of the loop (from this reading to the next)
   less the simulated rig's (its plant integration stands in for hardware
   I/O). A sample's miss is *caused by the compute* when the sample woke
   as punctually as the baseline does (lateness within the baseline's p99)
   and its own CPU time is longer than the time it had left, ``h -
   lateness``: it would have missed had the host not stalled it while it
   ran. A sample that woke later (the host stalled the loop before it, or it
   is one of the samples run back to back after a stall) misses by the host.

Prints the baseline's misses, the loop's misses and their ratio to the
baseline, the own CPU time per sample (median, p99, max) and how many
samples it alone took longer than a period, and the misses the compute
caused. The target: under 0.1 % of the samples.

    PYTHONPATH=src python benchmarks/loop_compute.py [--controller robust]
        [--rate 500] [--duration 10] [--priority 10] [--json FILE]

``--priority`` runs both loops under SCHED_FIFO (Linux, needs
CAP_SYS_NICE). Exit code 0 if the target is met.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np
from numpy.typing import NDArray

import _record  # benchmarks/_record.py
import drrs
from drrs.control.designs import make_controller
from drrs.effects import preset_effects
from drrs.rig import Measurement, Rig, SimulatedRig, read_recording, run_realtime
from drrs.rig.realtime import _realtime_priority
from drrs.sampled import SampledController, angle_error_bound

TARGET = 0.001


class TimedRig(Rig):
    """A rig whose calls are timed on the thread's CPU clock."""

    def __init__(self, rig: Rig) -> None:
        self.rig = rig
        self.read_at: list[float] = []  # CPU time at the start of each read
        self.rig_cpu: list[float] = []  # CPU time spent in the rig, per sample

    def read(self) -> Measurement:
        c0 = time.thread_time()
        m = self.rig.read()
        self.read_at.append(c0)
        self.rig_cpu.append(time.thread_time() - c0)
        return m

    def write(self, w_cmd: NDArray[np.float64]) -> float | None:
        c0 = time.thread_time()
        t = self.rig.write(w_cmd)
        self.rig_cpu[-1] += time.thread_time() - c0
        return t

    def stop_motors(self) -> None:
        self.rig.stop_motors()


def idle_loop(rate: float, duration: float) -> NDArray[np.float64]:
    """The lateness [s] of each wake-up of a loop that only sleeps to its deadlines."""
    h = 1.0 / rate
    n = round(duration * rate)
    late = np.zeros(n)
    t0 = time.monotonic()
    for k in range(n):
        due = t0 + k * h
        now = time.monotonic()
        if now < due:
            time.sleep(due - now)
            now = time.monotonic()
        late[k] = now - due
    return late


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="robust")
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--priority", type=int, default=None)
    ap.add_argument("--target", type=float, default=TARGET, help="largest compute miss rate")
    _record.add_json_option(ap)
    args = ap.parse_args(argv)
    h = 1.0 / args.rate
    us = 1e6

    params = drrs.preset("quanser_aero2")
    effects = preset_effects("quanser_aero2")
    command = drrs.Step([0.3, 1.0])
    sched = f"SCHED_FIFO {args.priority}" if args.priority else "normal scheduling"
    print(
        f"{args.controller} on SimulatedRig(quanser_aero2, every effect on), {args.rate:g} Hz "
        f"for {args.duration:g} s, {sched}; load average {os.getloadavg()[0]:.2f} on "
        f"{os.cpu_count()} cores"
    )
    with _realtime_priority(args.priority):
        idle = idle_loop(args.rate, args.duration)
    idle_misses = int(np.sum(idle > h))
    print(
        f"baseline (sleep only): {idle_misses} of {idle.size} periods woke a full period late "
        f"({100 * idle_misses / idle.size:.2f} %); lateness p99 {np.percentile(idle, 99) * us:.0f}"
        f" us, max {idle.max() * us:.0f} us"
    )
    ctrl = SampledController(
        make_controller(args.controller, params),
        command,
        rate=args.rate,
        rotor_limit=effects.rotor_limit,
        actuator_lag=effects.rotor_lag,
        input_delay=effects.input_delay,
        angle_error=angle_error_bound(effects),
    )
    rig = TimedRig(SimulatedRig(params, effects, seed=0))
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "run.csv")
        rep = run_realtime(rig, ctrl, duration=args.duration, record=path, priority=args.priority)
        rec = read_recording(path)
    print(f"loop: {rep.summary()}")
    n = rep.samples
    lateness = rec.column("lateness")[: n - 1]
    read_at = np.array(rig.read_at)
    own = np.diff(read_at)[: n - 1] - np.array(rig.rig_cpu)[: n - 1]
    punctual = lateness <= np.percentile(idle, 99)
    compute_misses = int(np.sum(punctual & (own > h - lateness)))
    over_period = int(np.sum(own > h))
    ratio = rep.misses / idle_misses if idle_misses else float("inf") if rep.misses else 1.0
    print(
        f"loop misses {rep.misses} ({100 * rep.miss_rate:.2f} %), {ratio:.2f} x the baseline's; "
        f"the loop's own CPU per sample (rig excluded): median {np.median(own) * us:.0f} us, "
        f"p99 {np.percentile(own, 99) * us:.0f} us, max {own.max() * us:.0f} us of the "
        f"{h * us:.0f} us period ({over_period} samples over a period)"
    )
    rate = compute_misses / max(1, n - 1)
    ok = rep.status == "completed" and rate < args.target
    print(
        f"misses caused by the loop's own compute: {compute_misses} of {n - 1} samples "
        f"({100 * rate:.3f} %, target < {100 * args.target:g} %): {'PASS' if ok else 'FAIL'}"
    )
    _record.write(
        args,
        "loop_compute",
        {
            "idle_misses": idle_misses,
            "idle_periods": int(idle.size),
            "misses": rep.misses,
            "samples": n,
            "ratio_to_idle": ratio,
            "own_cpu_median_us": float(np.median(own) * us),
            "own_cpu_p99_us": float(np.percentile(own, 99) * us),
            "own_cpu_max_us": float(own.max() * us),
            "compute_misses": compute_misses,
            "own_cpu_over_period": over_period,
            "status": rep.status,
        },
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
