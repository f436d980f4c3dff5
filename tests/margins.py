"""Measure the margins of the engine comparisons of ``test_sampled.py``.

Runs every case of the side-by-side comparisons (the default and the slow
ones) and prints, per case, the largest ratio of difference to bound of each
check (a ratio of 1 is the bound). Run it on two machine setups to see what
the tolerances leave, for example::

    python tests/margins.py
    NUMBA_CPU_NAME=generic NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4" python tests/margins.py
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import test_sampled as ts


def main() -> None:
    """Run the cases and print their margins, worst first."""
    for rig, command in [(r, c) for r in (True, False) for c in ts.COMMANDS]:
        rate, duration = (100.0, 14.0) if rig else (500.0, 6.0)
        ts._engines_side_by_side(
            "robust", "quanser_aero2", command, rate=rate, duration=duration, rig=rig
        )
    for case in ts._side_by_side_cases():
        controller, name, command = case.values
        ctrl = controller.removesuffix("-paper-loop")
        preset, rate, duration, limits = ts.SIDE_BY_SIDE[name]
        ts._engines_side_by_side(
            ctrl,
            preset,
            command,
            rate=rate,
            duration=duration,
            rotor_limit=None if limits is None else limits[ctrl, command.constant],
            rig=ctrl == controller,
        )
    worst = 0.0
    for key, ratios in ts._MARGINS.items():
        name, ratio = max(ratios.items(), key=lambda kv: kv[1])
        worst = max(worst, ratio)
        print(f"{key}: largest ratio {ratio:.3g} ({name})")
    print(f"largest ratio of all: {worst:.3g} (margin {1 / worst if worst else float('inf'):.3g})")


if __name__ == "__main__":
    main()
