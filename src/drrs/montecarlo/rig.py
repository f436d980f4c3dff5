"""The Monte-Carlo study on a rig: sample rate, effects, initial states (:mod:`drrs.montecarlo`).

A study with a ``rate`` (or ``effects``) runs every plant in the sampled-data
loop (:func:`drrs.sampled.simulate_sampled`): the controller at ``rate`` Hz
from the encoder angles, the plant with rig effects between samples.

* **Effects.** A preset name (``"quanser_aero2"``) is scaled to each plant by
  :func:`drrs.effects.scaled_to` from the preset's own plant
  (:func:`drrs.params.preset` of the same name), so that every plant is a rig
  of its own size; a :class:`~drrs.effects.RigEffects` object is used as
  given on every plant. ``rate`` alone means the ideal effects (exact angles,
  no rotor limit); ``effects`` alone means :data:`DEFAULT_RATE`.
* **Plant substep.** The plant is integrated between samples by RK4 with
  substeps of at most :data:`SAMPLED_MAX_SUBSTEP`, and short enough for the
  stiffest friction of the plant (:func:`plant_substep`).
* **Noise.** The angle noise of plant ``i``'s step run comes from
  ``numpy.random.default_rng([seed, i, 1])``, of its harmonic run from
  ``[seed, i, 2]``: deterministic per plant, whatever the number of plants
  or workers, and the same for the oracle's check of the run.
* **Initial state** (``initial="random"``; default ``"rest"``, all zero):
  plant ``i`` starts at the state drawn from ``numpy.random.default_rng([seed,
  i, 0])``, uniform in :data:`INITIAL_RANGES`, for both its runs and in the
  continuous as in the sampled loop.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from drrs.effects import SCALING_RULE, RigEffects, effects_preset_names, preset_effects, scaled_to
from drrs.errors import ConfigError
from drrs.model import DEFAULT_PLANT
from drrs.params import PlantParams, preset, preset_names
from drrs.sampled.controller import DEFAULT_RATE

#: Initial-state options of the study.
INITIAL_MODES = ("rest", "random")

#: Ranges of the random initial state ``[phi_v, phi_h, dphi_v, dphi_h]``
#: [rad, rad, rad/s, rad/s], each uniform. Pitch: an arm left where the last
#: run, friction or a hand put it, within about 17 deg of level; yaw: any
#: heading (the yaw is free to turn, so a run may start on the far side of
#: its command); rates: an arm still swinging or nudged, up to about 30 deg/s.
INITIAL_RANGES: dict[str, tuple[float, float]] = {
    "phi_v": (-0.3, 0.3),
    "phi_h": (-math.pi, math.pi),
    "dphi_v": (-0.5, 0.5),
    "dphi_h": (-0.5, 0.5),
}

#: Streams of ``numpy.random.default_rng([seed, plant index, stream])``.
STREAM_INITIAL = 0
STREAM_NOISE = {"step": 1, "harmonic": 2}

#: Largest RK4 substep of the plant between samples [s] (that of simulate_sampled).
SAMPLED_MAX_SUBSTEP = 1e-3
#: Smallest substep :func:`plant_substep` gives [s].
SAMPLED_MIN_SUBSTEP = 1e-6
#: Sample rates the study accepts [Hz]: a rig's loop runs at tens of hertz to a
#: few kilohertz; above this the continuous study is the better model.
MIN_RATE = 1.0
MAX_RATE = 1e4


@dataclass(frozen=True)
class RunSetup:
    """What a run is given besides its plant, command and controller.

    Attributes
    ----------
    x0 : the initial state ``[phi_v, phi_h, dphi_v, dphi_h]``
    rate : the sample rate [Hz], ``None`` for the continuous loop
    effects : the rig effects on this plant (already scaled), sampled loop only
    max_substep : the plant's largest RK4 substep between samples [s]
    noise_entropy : entropy of the noise generator, ``(seed, index, stream)``
    command_rate : the command's rate the sampled law is given, ``"exact"`` (the
        study's) or ``"filtered"`` (:class:`~drrs.sampled.SampledController`)
    """

    x0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    rate: float | None = None
    effects: RigEffects | None = None
    max_substep: float = SAMPLED_MAX_SUBSTEP
    noise_entropy: tuple[int, ...] = ()
    command_rate: str = "exact"


def check_rate(rate: float | None) -> float | None:
    """Return ``rate`` if the study can run at it, else raise a one-line error."""
    if rate is None:
        return None
    if isinstance(rate, bool) or not isinstance(rate, (int, float)):
        raise ConfigError(f"rate={rate!r} must be a number of hertz, e.g. 500")
    r = float(rate)
    if not math.isfinite(r) or r <= 0:
        raise ConfigError(f"rate {r:g} Hz must be a positive finite sample rate, e.g. 500")
    if not MIN_RATE <= r <= MAX_RATE:
        raise ConfigError(
            f"rate {r:g} Hz is outside the {MIN_RATE:g}-{MAX_RATE:g} Hz a rig's loop runs at; "
            "give e.g. 500, or no rate for the continuous study"
        )
    return r


def check_initial(initial: str) -> str:
    """Return ``initial`` if it names an initial-state option, else raise."""
    if initial not in INITIAL_MODES:
        raise ConfigError(f"initial={initial!r}: choose one of {', '.join(INITIAL_MODES)}")
    return initial


def initial_state(
    seed: int, index: int, initial: str = "rest"
) -> tuple[float, float, float, float]:
    """The initial state of plant ``index`` of a study of ``seed`` (see the module notes)."""
    if check_initial(initial) == "rest":
        return (0.0, 0.0, 0.0, 0.0)
    rng = np.random.default_rng([int(seed), int(index), STREAM_INITIAL])
    v = [float(rng.uniform(lo, hi)) for lo, hi in INITIAL_RANGES.values()]
    return (v[0], v[1], v[2], v[3])


def noise_entropy(seed: int, index: int, kind: str) -> tuple[int, int, int]:
    """Entropy of the noise generator of plant ``index``'s ``kind`` run."""
    return (int(seed), int(index), STREAM_NOISE[kind])


@dataclass(frozen=True)
class ScaledEffects:
    """A rig's effects with the plant they belong to, scaled to each plant of a study.

    What ``--effects PRESET`` does with a named preset, for effects from
    elsewhere (a preset file, :func:`drrs.read_preset_file`):
    :func:`drrs.effects.scaled_to` ``(effects, params, reference=reference)``.
    ``name`` labels the study's report and store key.
    """

    effects: RigEffects
    reference: PlantParams
    name: str


#: What a study's ``effects`` may be: a preset name, effects used as given, or scaled ones.
StudyEffects = str | RigEffects | ScaledEffects


def sampled_settings(
    rate: float | None, effects: StudyEffects | None
) -> tuple[float | None, StudyEffects | None]:
    """The study's ``(rate, effects)``: ``None, None`` continuous, else a rate and effects.

    ``effects`` alone gives :data:`DEFAULT_RATE`; ``rate`` alone the ideal
    effects. A preset name is checked here.

    Raises
    ------
    ConfigError
        For a rate outside :data:`MIN_RATE`-:data:`MAX_RATE`, or an unknown
        preset (naming the known ones).

    """
    r = check_rate(rate)
    if effects is None:
        return (r, RigEffects()) if r is not None else (None, None)
    if isinstance(effects, str):
        if effects not in effects_preset_names():
            raise ConfigError(
                f"unknown effects preset {effects!r}; choose one of "
                f"{', '.join(effects_preset_names())}"
            )
        if effects not in preset_names():
            raise ConfigError(
                f"effects preset {effects!r} has no plant preset of the same name to scale from"
            )
    elif not isinstance(effects, (RigEffects, ScaledEffects)):
        raise ConfigError(
            f"effects={effects!r} must be a preset name ({', '.join(effects_preset_names())}), "
            "a drrs.effects.RigEffects or a drrs.montecarlo.rig.ScaledEffects"
        )
    return (DEFAULT_RATE if r is None else r), effects


def plant_effects(effects: StudyEffects, params: PlantParams) -> RigEffects:
    """The effects on one plant: a preset scaled to it, or the object as given."""
    if isinstance(effects, RigEffects):
        return effects
    if isinstance(effects, ScaledEffects):
        return scaled_to(effects.effects, params, reference=effects.reference)
    return scaled_to(preset_effects(effects), params, reference=preset(effects))


def plant_substep(params: PlantParams, effects: RigEffects, plant: str = DEFAULT_PLANT) -> float:
    """The plant's RK4 substep between samples [s]: at most :data:`SAMPLED_MAX_SUBSTEP`.

    Friction is the stiff part of a rig's dynamics: near rest the smoothed
    Coulomb friction is a viscous drag ``c / v_c``. On a plant whose scaled
    friction is large against its inertia, the substep is ``1 / k`` with
    ``k = max[(b_v + c_v / v_c) / J2, (b_h + c_h / v_c) / J_yaw]`` (``J_yaw``:
    ``min(J1, J3)`` on the gimbal, whose yaw inertia ``J1 s^2 + J3 c^2`` lies
    between them, ``J3`` on the paper's model), so that ``k h <= 1``: well
    inside RK4's stability bound (2.78) and accurate. Not below
    :data:`SAMPLED_MIN_SUBSTEP`.
    """
    e = effects
    vc = e.coulomb_velocity
    j_yaw = min(params.J1, params.J3) if plant == "gimbal" else params.J3
    k = max(
        (e.viscous_v + e.coulomb_v / vc) / params.J2,
        (e.viscous_h + e.coulomb_h / vc) / j_yaw,
    )
    if k <= 0:
        return SAMPLED_MAX_SUBSTEP
    return max(SAMPLED_MIN_SUBSTEP, min(SAMPLED_MAX_SUBSTEP, 1.0 / k))


def effects_config(effects: StudyEffects | None) -> dict[str, Any] | None:
    """How the study's effects enter its store key and report (``None``: continuous).

    A preset: its name, its values, the scaling rule and the reference plant
    it is scaled from (so a change to any of them is another study); an
    object: its values, unscaled.
    """
    if effects is None:
        return None
    if isinstance(effects, str):
        return {
            "preset": effects,
            "values": finite_effects(preset_effects(effects)),
            "scaling": SCALING_RULE,
            "reference_plant": dataclasses.asdict(preset(effects)),
            "ideal": preset_effects(effects).ideal,
        }
    if isinstance(effects, ScaledEffects):
        return {
            "preset": effects.name,
            "values": finite_effects(effects.effects),
            "scaling": SCALING_RULE,
            "reference_plant": dataclasses.asdict(effects.reference),
            "ideal": effects.effects.ideal,
        }
    return {
        "preset": None,
        "values": finite_effects(effects),
        "scaling": None,
        "reference_plant": None,
        "ideal": effects.ideal,
    }


def initial_config(initial: str) -> dict[str, Any]:
    """The initial-state option as in the store key and report."""
    if check_initial(initial) == "rest":
        return {"mode": "rest"}
    return {
        "mode": "random",
        "ranges": {k: list(v) for k, v in INITIAL_RANGES.items()},
        "generator": "numpy.random.default_rng([seed, plant index, 0])",
    }


def finite_effects(effects: RigEffects) -> dict[str, Any]:
    """The effects as strict JSON (an infinite rotor limit as ``None``)."""
    out = dataclasses.asdict(effects)
    return {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()
    }
