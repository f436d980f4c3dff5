"""The Monte-Carlo distribution of plants and step commands (see :mod:`drrs.montecarlo`).

* ``beta_a, beta_b`` uniform on the circle, kept when ``|sin(beta_a - beta_b)| >= 0.25``;
* ``J2, J3`` log-uniform on ``[1e-3, 1] kg m^2`` (three decades each),
  ``J1`` log-uniform on ``[max(|J2 - J3|, 1e-3 (J2 + J3)), J2 + J3]``, so the
  rigid-body triangle inequalities hold and ``J1`` spans three decades;
* ``kf`` log-uniform on ``[4e-6, 4e-3] N s^2/rad^2`` (Quanser Aero 2 to the
  paper's Table 1), ``ktau`` log-uniform on ``[4e-7, 4e-4] N m s^2/rad^2``,
  ``ell`` log-uniform on ``[0.1, 1] m``;
* step command ``r_v`` uniform on ``[-pi/4, pi/4]``, ``r_h`` uniform on
  ``[-pi/2, pi/2]`` rad (safe angles: the pitch limit is 80 deg).

Same seed, same draws: they come from one :class:`numpy.random.Generator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drrs.errors import ConfigError
from drrs.params import PlantParams

MIN_GEOMETRY_SINE = 0.25

#: The sampling distribution, as written into the report.
DISTRIBUTION = {
    "beta_a, beta_b": "uniform on [-pi, pi) each, kept when |sin(beta_a - beta_b)| >= 0.25",
    "J2, J3": "log-uniform on [1e-3, 1] kg m^2 each",
    "J1": "log-uniform on [max(|J2 - J3|, 1e-3 (J2 + J3)), J2 + J3] kg m^2",
    "kf": "log-uniform on [4e-6, 4e-3] N s^2/rad^2",
    "ktau": "log-uniform on [4e-7, 4e-4] N m s^2/rad^2",
    "ell": "log-uniform on [0.1, 1] m",
    "step": "r_v uniform on [-pi/4, pi/4], r_h uniform on [-pi/2, pi/2] rad",
    "harmonic": "the paper's r(t) = pi/4 [sin(t/2), cos(t/2)]",
}


@dataclass(frozen=True)
class Draw:
    """One sampled plant and step command."""

    index: int
    params: PlantParams
    step: tuple[float, float]


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def sample_plant(rng: np.random.Generator) -> PlantParams:
    """Draw one plant from the documented distribution (see the module docstring)."""
    while True:
        ba = float(rng.uniform(-math.pi, math.pi))
        bb = float(rng.uniform(-math.pi, math.pi))
        if abs(math.sin(ba - bb)) >= MIN_GEOMETRY_SINE:
            break
    j2 = _log_uniform(rng, 1e-3, 1.0)
    j3 = _log_uniform(rng, 1e-3, 1.0)
    lo = max(abs(j2 - j3), 1e-3 * (j2 + j3))
    j1 = _log_uniform(rng, lo, j2 + j3)
    # Guard the triangle inequality against rounding at the interval ends.
    j1 = min(max(j1, abs(j2 - j3) * (1 + 1e-9)), (j2 + j3) * (1 - 1e-9))
    return PlantParams(
        J1=j1,
        J2=j2,
        J3=j3,
        kf=_log_uniform(rng, 4e-6, 4e-3),
        ktau=_log_uniform(rng, 4e-7, 4e-4),
        ell=_log_uniform(rng, 0.1, 1.0),
        beta_a=ba,
        beta_b=bb,
    )


def sample_draws(n: int, seed: int) -> list[Draw]:
    """``n`` plants with their step commands, from ``numpy.random.default_rng(seed)``."""
    if n < 1:
        raise ConfigError(f"n={n} must be a positive number of plants")
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        p = sample_plant(rng)
        step = (
            float(rng.uniform(-math.pi / 4, math.pi / 4)),
            float(rng.uniform(-math.pi / 2, math.pi / 2)),
        )
        out.append(Draw(index=i, params=p, step=step))
    return out
