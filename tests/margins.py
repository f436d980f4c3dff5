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
    """Run every case and print its largest ratio, then the largest of all."""
    for rig in (True, False):
        for command in ts.COMMANDS:
            ts._robust_side_by_side(rig, command)
    for case in ts._side_by_side_cases():
        ts._paper_oracle_side_by_side(*case.values)
    worst = 0.0
    for key, ratios in ts._MARGINS.items():
        name, ratio = max(ratios.items(), key=lambda kv: kv[1])
        worst = max(worst, ratio)
        print(f"{key}: largest ratio {ratio:.3g} ({name})")
    print(f"largest ratio of all: {worst:.3g} (margin {1 / worst if worst else float('inf'):.3g})")


if __name__ == "__main__":
    main()
