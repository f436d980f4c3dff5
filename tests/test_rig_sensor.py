"""``robust`` on a rig: a better sensor, or an effect removed, does not make it fail.

The plants are of the Monte-Carlo distribution (``sample_draws(40, 99991)``),
with the Aero 2's effects scaled to each (:func:`drrs.effects.scaled_to`),
in the 500 Hz sampled loop, judged as the rig study judges
(:func:`drrs.montecarlo.runs.run_one`: the RMS of the tracking error over
the last 5 s below 0.02 rad, both angles). Among them plants whose pitch
inertia ``J2`` is a few percent of ``J1`` and ``J3`` (22, 36), whose pitch
answers the rotors hundreds of times more than the yaw.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from typing import Any

import pytest

from drrs.control.robust import RobustController
from drrs.effects import RigEffects, preset_effects, scaled_to
from drrs.montecarlo import sample_draws
from drrs.montecarlo.report import DEFAULT_DT
from drrs.montecarlo.rig import RunSetup, noise_entropy, plant_substep
from drrs.montecarlo.runs import run_one
from drrs.params import preset

SEED = 99991
PLANTS = (2, 20, 22, 36)

#: Sensors from the Aero 2's (2048 counts, noise 2e-4 rad) to exact angles, each
#: at least as good as the one before.
SENSORS: dict[str, dict[str, Any]] = {
    "aero2": {},
    "finer": {"encoder_counts": 65536, "noise_std": 2e-5},
    "exact": {"encoder_counts": 0, "noise_std": 0.0},
}


@functools.cache
def _draws() -> tuple[Any, ...]:
    return tuple(sample_draws(max(PLANTS) + 1, SEED))


def _effects(index: int, **changes: Any) -> RigEffects:
    p = _draws()[index].params
    e = scaled_to(preset_effects("quanser_aero2"), p, reference=preset("quanser_aero2"))
    return dataclasses.replace(e, **changes)


@functools.cache
def _holds(index: int, sensor: str, kind: str) -> bool:
    draw = _draws()[index]
    e = _effects(index, **SENSORS[sensor])
    setup = RunSetup(
        rate=500.0,
        effects=e,
        max_substep=plant_substep(draw.params, e),
        noise_entropy=noise_entropy(SEED, index, kind),
    )
    rec = run_one(draw, "robust", kind, DEFAULT_DT, setup=setup)
    return bool(rec["success"])


@pytest.mark.parametrize("index", PLANTS)
@pytest.mark.parametrize("kind", ["step", "harmonic"])
def test_robust_holds_with_every_effect_and_with_exact_angles(index: int, kind: str) -> None:
    assert _holds(index, "aero2", kind), f"plant {index} ({kind}) fails with every effect"
    assert _holds(index, "exact", kind), f"plant {index} ({kind}) fails with exact angles"


@pytest.mark.parametrize("index", PLANTS)
@pytest.mark.parametrize("kind", ["step", "harmonic"])
def test_a_better_sensor_holds_where_a_worse_one_does(index: int, kind: str) -> None:
    for worse, better in itertools.pairwise(SENSORS):
        if _holds(index, worse, kind):
            assert _holds(index, better, kind), (
                f"plant {index} ({kind}) holds with the {worse} sensor, not the {better} one"
            )


def test_below_the_noise_floor_the_rules_are_those_at_the_floor() -> None:
    """The rules a rig's sensor gets, from the Aero 2's rate noise down to none.

    Every setting is monotone in the noise the rules allow for, which does
    not fall below the floor: ``rate_measurable = 4 max(noise, floor)``.
    """
    from drrs.control.robust_rig import RIG_MEASURABLE_NOISE, RIG_RATE_NOISE_FLOOR

    c = RobustController()
    noises = [0.071, 0.05, RIG_RATE_NOISE_FLOOR, 0.01, 1e-4, 0.0]
    rigs = [c.for_sampled_loop(rate_noise=n, actuator_lag=0.16, latency=0.2) for n in noises]
    for n, r in zip(noises, rigs, strict=True):
        want = RIG_MEASURABLE_NOISE * max(n, 1.0 / 30.0)
        assert r.rate_measurable == pytest.approx(want)
        assert (r.measure, r.estimator.torques, r.pulse_ratio < math.inf) == ("pitch", True, True)
    at_floor = rigs[2]
    assert all(r == at_floor for r in rigs[3:])
    assert rigs[0].rate_measurable > rigs[1].rate_measurable > at_floor.rate_measurable
