"""The experiments of the paper's section 4, as data: plants, commands and controllers.

* ``step``: ``r = [pi/4, -pi/3]`` (sec. 4.1), Table 1 plant, ``paper`` controller;
* ``harmonic``: ``r = pi/4 [sin(t/2), cos(t/2)]`` (sec. 4.2);
* ``inertia_x*``: ``J1, J2, J3`` scaled by 0.1, 0.5, 1.5, 2 (sec. 4.3);
* ``motor_x*``: ``kf, ktau`` scaled by 0.5, 10, 100, 1000;
* ``beta_a_*``: ``beta_a`` in pi/8, pi/6, pi/4, pi/3 with ``beta_b = -beta_a``;
* :func:`comparison_experiments`: the Table 1 step and harmonic under each of
  :data:`COMPARED`.

The paper does not say which command its sweeps use; they use the step of
sec. 4.1 here, the experiment whose figures they mirror. They are run, drawn
and summarised by :mod:`drrs.experiments` (``drrs paper``) and are the Table 1
cases of :func:`drrs.montecarlo.compare_table1`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from drrs.commands import Command, Harmonic, Step
from drrs.params import PlantParams, preset

PAPER_STEP = Step([math.pi / 4, -math.pi / 3])


@dataclass(frozen=True)
class Experiment:
    """One closed-loop run: a name, a plant, a command and a controller."""

    name: str
    params: PlantParams
    command: Command
    controller: str = "paper"
    label: str = ""
    plant: str = "paper"


def paper_experiments(base: PlantParams | None = None, *, plant: str = "paper") -> list[Experiment]:
    """Every run of the paper's section 4, in figure order, on the plant model ``plant``."""
    p = preset("paper") if base is None else base
    runs = [
        Experiment("step", p, PAPER_STEP, label="Table 1", plant=plant),
        Experiment("harmonic", p, Harmonic(), label="Table 1", plant=plant),
    ]
    for a in (0.1, 0.5, 1.5, 2.0):
        q = dataclasses.replace(p, J1=a * p.J1, J2=a * p.J2, J3=a * p.J3)
        runs.append(
            Experiment(f"inertia_x{a:g}", q, PAPER_STEP, label=f"alpha = {a:g}", plant=plant)
        )
    for a in (0.5, 10.0, 100.0, 1000.0):
        q = dataclasses.replace(p, kf=a * p.kf, ktau=a * p.ktau)
        runs.append(Experiment(f"motor_x{a:g}", q, PAPER_STEP, label=f"alpha = {a:g}", plant=plant))
    for n in (8, 6, 4, 3):
        b = math.pi / n
        q = dataclasses.replace(p, beta_a=b, beta_b=-b)
        runs.append(
            Experiment(f"beta_a_pi/{n}", q, PAPER_STEP, label=f"beta_a = pi/{n}", plant=plant)
        )
    return runs


#: Controllers of the comparison figure, run on the Table 1 step and harmonic.
COMPARED = ("paper", "robust", "oracle")


def comparison_experiments(plant: str = "gimbal") -> list[Experiment]:
    """The Table 1 step and harmonic under each of :data:`COMPARED`, on ``plant``."""
    p = preset("paper")
    return [
        Experiment(f"{kind}:{ctrl}", p, cmd, controller=ctrl, label=ctrl, plant=plant)
        for kind, cmd in (("step", PAPER_STEP), ("harmonic", Harmonic()))
        for ctrl in COMPARED
    ]
