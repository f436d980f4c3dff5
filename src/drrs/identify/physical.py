"""A canonical :class:`~drrs.params.PlantParams` and :class:`~drrs.effects.RigEffects` for a fit.

A recording determines ``Theta`` (6,) and each torque over its joint's
inertia; the simulator takes physical parameters. They are not all
determined: scaling ``J1, J2, J3``, ``kf`` and ``ktau`` by one factor leaves
the motion unchanged, ``kf`` enters only as ``kf ell``, and the rotors'
moments only through ``C``'s columns ``r [cos a_a, sin a_a]`` and
``-r [cos a_b, sin a_b]`` with ``r = sqrt((kf ell)^2 + ktau^2)`` and
``a = beta + atan2(ktau, kf ell)``. The convention here: **``J2``, ``ell``
and the ratio ``ktau / (kf ell)`` are those of the recording's own
parameters** (its metadata, else the ``quanser_aero2`` preset). The five
remaining numbers ``(J1/J2, J3/J2, r/J2, a_a, a_b)`` are fitted to the
identified ``Theta`` in the metric of its covariance.

``PlantParams`` gives both rotors the same coefficients, so its ``Theta`` has
five degrees of freedom against the fit's six: the columns of
``diag(J2, J3) Theta2`` have equal norms. The distance of the fit from that
set (``chi2`` with one degree of freedom) is reported: a large value says
the rig's rotors differ, which the simulator cannot represent.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from drrs.effects import RigEffects, effects_with_overrides, preset_effects
from drrs.errors import ConfigError, DrrsError
from drrs.identify.fit import Identification
from drrs.model import theta_true
from drrs.params import PARAMETER_NAMES, PlantParams, preset, preset_names, with_overrides

FloatArray = NDArray[np.float64]

#: The preset whose parameters fix the convention when a recording names none.
FALLBACK_PRESET = "quanser_aero2"


@dataclass(frozen=True)
class Physical:
    """The canonical parameters of an identification (module notes)."""

    params: PlantParams
    effects: RigEffects
    theta: FloatArray  # Theta of params
    chi2: float  # (theta - fit)' cov^-1 (theta - fit), one degree of freedom
    base: str  # where J2, ell and ktau/(kf ell) came from
    clipped: tuple[str, ...]  # effects fitted negative and written as 0


def base_of(meta: Mapping[str, Any]) -> tuple[PlantParams, RigEffects, str]:
    """The parameters and effects a recording was made with, from its metadata."""
    params: PlantParams | None = None
    label = ""
    raw = meta.get("params")
    if isinstance(raw, dict) and set(PARAMETER_NAMES) <= set(raw):
        try:
            params = PlantParams(**{k: float(raw[k]) for k in PARAMETER_NAMES})
            label = "the recording's parameters"
        except (DrrsError, TypeError, ValueError):
            params = None
    name = meta.get("preset")
    if params is None and isinstance(name, str) and name in preset_names():
        sets = meta.get("sets")
        try:
            params = with_overrides(preset(name), dict(sets) if isinstance(sets, dict) else {})
            label = f"the recording's preset {name!r}"
        except DrrsError:
            params = None
    if params is None:
        params = preset(FALLBACK_PRESET)
        label = f"the {FALLBACK_PRESET!r} preset (the recording names no valid plant)"
    eff_raw = meta.get("effects")
    effects = preset_effects(FALLBACK_PRESET)
    if isinstance(eff_raw, dict):
        try:
            clean = {
                k: (math.inf if v is None and k == "rotor_limit" else v) for k, v in eff_raw.items()
            }
            effects = effects_with_overrides(RigEffects(), clean)
        except (DrrsError, TypeError, ValueError):
            pass
    return params, effects, label


def _theta_of(z: FloatArray, plant: str) -> FloatArray:
    u, q, g, aa, ab = z
    head = [u - q, u / q] if plant == "gimbal" else [u - q, (1.0 - u) / q]
    return np.array(
        [
            *head,
            g * math.cos(aa),
            -g * math.cos(ab),
            g * math.sin(aa) / q,
            -g * math.sin(ab) / q,
        ]
    )


def _start(theta: FloatArray, plant: str) -> FloatArray:
    a, b = theta[0], theta[1]
    if plant == "gimbal":
        q = a / (b - 1.0) if abs(b - 1.0) > 1e-9 else 1.0
        u = b * q
    else:
        q = (1.0 - a) / (1.0 + b) if abs(1.0 + b) > 1e-9 else 1.0
        u = 1.0 - b * q
    q = q if q > 0 else 1.0
    t11, t12, t21, t22 = theta[2:]
    aa = math.atan2(q * t21, t11)
    ab = math.atan2(-q * t22, -t12)
    g = 0.5 * (math.hypot(t11, q * t21) + math.hypot(t12, q * t22))
    return np.array([u, q, g, aa, ab])


def physical(ident: Identification, meta: Mapping[str, Any]) -> Physical:
    """The canonical parameters and effects reproducing ``ident`` (module notes).

    Raises
    ------
    ConfigError
        If no rigid body has the identified ``Theta`` (the fitted inertia
        ratios violate the triangle inequalities).

    """
    base, base_eff, label = base_of(meta)
    cov = ident.theta_cov
    # whiten by the covariance; a floor keeps a degenerate one invertible
    cov = cov + np.diag(np.maximum(np.diag(cov), 1e-30) * 1e-9)
    w = np.linalg.cholesky(np.linalg.inv(cov)).T

    def resid(z: FloatArray) -> FloatArray:
        return np.asarray(w @ (_theta_of(z, ident.plant) - ident.theta), dtype=float)

    z0 = _start(ident.theta, ident.plant)
    lo = np.array([1e-9, 1e-9, 0.0, -np.inf, -np.inf])
    z0 = np.maximum(z0, lo + 1e-12)
    sol = least_squares(resid, z0, bounds=(lo, np.full(5, np.inf)), x_scale="jac")
    u, q, g, aa, ab = (float(v) for v in sol.x)
    j2 = base.J2
    delta = math.atan2(base.ktau, base.kf * base.ell)
    r = g * j2
    try:
        params = PlantParams(
            J1=u * j2,
            J2=j2,
            J3=q * j2,
            kf=r * math.cos(delta) / base.ell,
            ktau=r * math.sin(delta),
            ell=base.ell,
            beta_a=math.remainder(aa - delta, 2 * math.pi),
            beta_b=math.remainder(ab - delta, 2 * math.pi),
        )
    except DrrsError as exc:
        raise ConfigError(
            f"no rigid body has the identified Theta ({exc}); the recording's model does "
            "not fit this plant: check --plant and that the rig is a dual-rotor arm"
        ) from None
    effects, clipped = _effects(ident, params, base_eff)
    th = theta_true(params, ident.plant)
    d = th - ident.theta
    chi2 = float(d @ np.linalg.solve(cov, d))
    return Physical(params, effects, th, chi2, label, clipped)


def _effects(
    ident: Identification, params: PlantParams, base: RigEffects
) -> tuple[RigEffects, tuple[str, ...]]:
    j2, j3 = params.J2, params.J3
    values = {
        "gravity_torque": ident.pitch["gravity_j2"].value * j2,
        "viscous_v": ident.pitch["viscous_j2"].value * j2,
        "coulomb_v": ident.pitch["coulomb_j2"].value * j2,
        "disturbance_v": ident.pitch["disturbance_j2"].value * j2,
        "viscous_h": ident.yaw["viscous_j3"].value * j3,
        "coulomb_h": ident.yaw["coulomb_j3"].value * j3,
        "disturbance_h": ident.yaw["disturbance_j3"].value * j3,
    }
    clipped = tuple(k for k, v in values.items() if not k.startswith("disturbance") and v < 0.0)
    for k in clipped:
        values[k] = 0.0
    values.update(
        rest_pitch=0.0,
        coulomb_velocity=ident.coulomb_velocity,
        rotor_lag=ident.rotor_lag.value,
    )
    eff = dataclasses.replace(effects_with_overrides(base, values), input_delay=ident.input_delay)
    return eff, clipped
