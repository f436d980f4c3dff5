"""Scenario files: a whole experiment in one TOML file (``drrs run-scenario``).

A ``run`` scenario (the default kind)::

    kind = "run"
    duration = 20.0          # [s]
    rate = 500.0             # [Hz]; absent: the continuous loop (drrs.simulate)
    seed = 0                 # measurement noise of the sampled loop
    dt = 1e-3                # integration step [s] (sampled loop: largest substep)
    output_dt = 0.01         # row spacing [s]
    phi_v_limit_deg = 80.0

    [plant]
    preset = "paper"         # drrs.preset names
    model = "gimbal"         # or "paper" (the paper's printed equations)
    beta_a = "pi/3"          # overrides of the preset: numbers or pi expressions
    # preset_file = "rig.toml"  # instead of preset: a preset file (drrs identify),
                             # relative to this file; its effects are the base of
                             # [effects] unless that names a preset

    [effects]                # rig effects of the sampled loop
    preset = "quanser_aero2" # or "none"
    rotor_lag = 0.1          # overrides (drrs.effects.EFFECT_NAMES)

    [controller]
    name = "paper"           # drrs.controller_names()
    q_weight = 10.0          # settings of that controller
    [controller.estimator]
    gamma = 1000.0

    [command]
    kind = "step"            # value = [rv, rh]
    # kind = "harmonic"      # amplitude, frequency, phase
    # kind = "steps"         # steps = [[t, rv, rh], ...]: piecewise constant

    [output]
    csv = "run.csv"          # relative to the output folder
    figure = "run.png"

A ``montecarlo`` scenario runs :func:`drrs.montecarlo.run_study`: top-level
``n``, ``seed``, ``dt``, ``duration``, ``jobs``, ``store`` (relative to the
output folder), ``rate``, ``[controller] name``, ``[plant] model``,
``[effects]`` and ``[output] json`` and ``figure``. An ``[effects]`` table
holding only a ``preset`` is scaled to each plant
(:func:`drrs.effects.scaled_to`); one with overrides is used as given on every
plant; one holding only ``preset_file = "rig.toml"`` (a preset file, relative
to the scenario's folder) is scaled to each plant from the file's own plant.

A scenario file is data, safe to run when someone else wrote it: it names no
network endpoint (a ``scheduler`` key is refused; the Dask scheduler is given
by ``--scheduler`` or ``run_scenario(scheduler=...)``), every file it names
is written inside the output folder (no absolute path, no ``..``, no symlink
leading out), no existing file is replaced without ``--overwrite``
(``overwrite=True``), and its sizes meet the limits of the command line
(:func:`drrs.validate.check_budget`). All of this is checked before any work.

Every key is checked: an unknown key, a value of the wrong type or out of
range is reported with the key and its line in the file. ``--set KEY=VALUE``
overrides a key (``duration=2``, ``plant.beta_a=pi/3``,
``command.value=[0.2,0.5]``); the value is read as TOML, else as a string.
"""

from __future__ import annotations

from drrs.scenario.load import KINDS, Scenario, load_scenario, parse_set
from drrs.scenario.run import run_scenario
from drrs.scenario.values import line_of

__all__ = ["KINDS", "Scenario", "line_of", "load_scenario", "parse_set", "run_scenario"]
