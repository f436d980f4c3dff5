"""Ablations of the Aero 2's rig effects: removing one effect must not hurt a controller.

Each row runs ``--n`` plants of ``drrs.montecarlo.sample_draws(n, seed)`` in
the 500 Hz sampled loop with the Aero 2's effects scaled to each plant
(:func:`drrs.effects.scaled_to`), then changed as the row says, under the
plant's step and the paper's harmonic command, judged as the rig study
judges (:func:`drrs.montecarlo.runs.run_one`: the RMS of the tracking error
over the last 5 s below 0.02 rad). A plant *holds* when both its runs do.
Rows:

* ``all``: every effect of the preset;
* ``exact``: exact angles (``noise_std = 0``, ``encoder_counts = 0``);
* ``finer``: a finer encoder (65,536 counts, noise 2e-5 rad);
* ``nograv``: no gravity torque and no constant disturbance;
* ``nofriction``: no viscous or Coulomb friction;
* ``nolag``: rotors without lag;
* ``nodelay``: no input delay;
* ``nolimit``: no rotor speed limit.

A better sensor or a balanced arm makes the control problem no harder, so a
controller should hold at least as many plants in every row as in ``all``.

    PYTHONPATH=src python benchmarks/ablations.py --n 100 --seed 4444 [--rows all,exact]
        [--controllers robust,oracle] [--jobs 2] [--json OUT]

Prints the plants held per row and controller, and the indices of those that
fail; ``--json OUT`` also writes them, with each failing run's RMS errors.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import multiprocessing
import time
from typing import Any

import _record  # benchmarks/_record.py
from drrs.effects import RigEffects, preset_effects, scaled_to
from drrs.montecarlo import sample_draws
from drrs.montecarlo.distribution import Draw
from drrs.montecarlo.report import DEFAULT_DT
from drrs.montecarlo.rig import RunSetup, noise_entropy, plant_substep
from drrs.montecarlo.runs import run_one
from drrs.params import preset

PRESET = "quanser_aero2"
RATE = 500.0

#: The rows: name -> the fields of the scaled effects replaced.
ROWS: dict[str, dict[str, float]] = {
    "all": {},
    "exact": {"noise_std": 0.0, "encoder_counts": 0},
    "finer": {"noise_std": 2e-5, "encoder_counts": 65536},
    "nograv": {"gravity_torque": 0.0, "disturbance_v": 0.0, "disturbance_h": 0.0},
    "nofriction": {"viscous_v": 0.0, "viscous_h": 0.0, "coulomb_v": 0.0, "coulomb_h": 0.0},
    "nolag": {"rotor_lag": 0.0},
    "nodelay": {"input_delay": 0},
    "nolimit": {"rotor_limit": math.inf},
}


def row_effects(row: str, draw: Draw) -> RigEffects:
    """The preset's effects scaled to ``draw``'s plant, then changed as ``row`` says."""
    e = scaled_to(preset_effects(PRESET), draw.params, reference=preset(PRESET))
    return dataclasses.replace(e, **ROWS[row])  # type: ignore[arg-type]


def run_plant(task: tuple[str, str, Draw, int]) -> dict[str, Any]:
    """Both runs of one plant in one row: ``{"held": bool, "errors": {...}}``."""
    controller, row, draw, seed = task
    e = row_effects(row, draw)
    out: dict[str, Any] = {"index": draw.index, "errors": {}, "held": True}
    for kind in ("step", "harmonic"):
        setup = RunSetup(
            rate=RATE,
            effects=e,
            max_substep=plant_substep(draw.params, e),
            noise_entropy=noise_entropy(seed, draw.index, kind),
        )
        rec = run_one(draw, controller, kind, DEFAULT_DT, setup=setup)
        out["errors"][kind] = rec["tracking_error"]
        out["held"] = out["held"] and rec["success"]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=4444)
    ap.add_argument("--rows", default=",".join(ROWS), help="comma-separated rows")
    ap.add_argument("--controllers", default="robust,oracle")
    ap.add_argument("--jobs", type=int, default=2)
    _record.add_json_option(ap)
    args = ap.parse_args()
    rows = args.rows.split(",")
    for r in rows:
        if r not in ROWS:
            ap.error(f"unknown row {r!r}; choose from {', '.join(ROWS)}")
    controllers = args.controllers.split(",")
    draws = sample_draws(args.n, args.seed)
    results: dict[str, Any] = {}
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        for ctl in controllers:
            results[ctl] = {}
            for row in rows:
                t0 = time.perf_counter()
                tasks = [(ctl, row, d, args.seed) for d in draws]
                plants = pool.map(run_plant, tasks, chunksize=1)
                failed = [p for p in plants if not p["held"]]
                held = len(plants) - len(failed)
                results[ctl][row] = {
                    "held": held,
                    "n": len(plants),
                    "failed": [p["index"] for p in failed],
                    "failed_errors": {str(p["index"]): p["errors"] for p in failed},
                }
                dt = time.perf_counter() - t0
                print(
                    f"{ctl:8s} {row:11s} {held:4d}/{len(plants)}  ({dt:.0f} s) "
                    f"failed: {[p['index'] for p in failed]}",
                    flush=True,
                )
    print()
    print("row         " + "".join(f"{c:>10s}" for c in controllers))
    for row in rows:
        cells = "".join(
            f"{results[c][row]['held']:>6d}/{results[c][row]['n']:<3d}" for c in controllers
        )
        print(f"{row:11s} {cells}")
    _record.write(args, "ablations", results)
    return 0


if __name__ == "__main__":
    _record.run(main)
