"""Physical parameters of a dual-rotor rotational system (DRRS).

The plant is a rigid arm on a ball joint (pitch ``phi_v``, yaw ``phi_h``) with a
rotor at each end. All quantities are SI.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from drrs.errors import ParameterError

#: Smallest admissible ``|sin(beta_a - beta_b)|``. Below it the allocation
#: matrix is so close to singular (paper, Remark 3) that the moments demanded by
#: any controller need rotor speeds orders of magnitude above the nominal ones.
MIN_GEOMETRY_SINE = 1e-3

PARAMETER_NAMES = ("J1", "J2", "J3", "kf", "ktau", "ell", "beta_a", "beta_b")


@dataclass(frozen=True)
class PlantParams:
    """Parameters of the DRRS, validated at construction.

    Parameters
    ----------
    J1, J2, J3 : float
        Principal moments of inertia of the arm about its own axis ``i_C``, the
        pitch axis ``j_C`` and the yaw-normal axis ``k_C`` [kg m^2].
    kf : float
        Thrust coefficient, ``f = kf * w|w|`` [N s^2/rad^2].
    ktau : float
        Reaction-torque coefficient, ``tau = ktau * w|w|`` [N m s^2/rad^2].
    ell : float
        Distance from the pivot to each rotor [m].
    beta_a, beta_b : float
        Tilt of each rotor axis about the arm ``i_C`` [rad].

    Raises
    ------
    ParameterError
        If a value is not finite, a length, inertia or coefficient is not
        positive, the inertias violate the rigid-body triangle inequalities, or
        ``|sin(beta_a - beta_b)| < MIN_GEOMETRY_SINE`` (the rotors cannot
        produce an arbitrary moment, paper Remark 3).

    Notes
    -----
    Variants are made with :func:`dataclasses.replace`, which validates again.

    """

    J1: float
    J2: float
    J3: float
    kf: float
    ktau: float
    ell: float
    beta_a: float
    beta_b: float

    def __post_init__(self) -> None:
        for name in PARAMETER_NAMES:
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ParameterError(
                    f"{name}={value!r} is not a number; give it in SI units"
                ) from None
            if not math.isfinite(value):
                raise ParameterError(f"{name}={value} is not finite; give a finite value")
            object.__setattr__(self, name, value)
        for name in ("J1", "J2", "J3", "kf", "ktau", "ell"):
            if getattr(self, name) <= 0.0:
                raise ParameterError(
                    f"{name}={getattr(self, name)} must be positive; "
                    "inertias, coefficients and the arm length are physical magnitudes"
                )
        j = (self.J1, self.J2, self.J3)
        names = ("J1", "J2", "J3")
        for i in range(3):
            others = [j[k] for k in range(3) if k != i]
            # A tiny relative slack admits the limiting (planar) bodies.
            if j[i] > sum(others) * (1.0 + 1e-12):
                raise ParameterError(
                    f"{names[i]}={j[i]:g} exceeds the sum of the other two inertias "
                    f"({sum(others):g}): no rigid body has these principal moments; "
                    "the triangle inequality J_i <= J_j + J_k must hold"
                )
        s = math.sin(self.beta_a - self.beta_b)
        if abs(s) < MIN_GEOMETRY_SINE:
            raise ParameterError(
                f"singular rotor geometry: |sin(beta_a - beta_b)| = {abs(s):.2e} "
                f"(beta_a={self.beta_a:g}, beta_b={self.beta_b:g}); the rotors cannot "
                "produce an arbitrary moment. Tilt one rotor so that beta_a - beta_b "
                "is away from a multiple of pi"
            )


_PRESETS: dict[str, PlantParams] = {
    # Table 1 of the paper.
    "paper": PlantParams(
        J1=6.25e-4,
        J2=0.02,
        J3=0.02,
        kf=4e-3,
        ktau=7.5e-4,
        ell=1.0,
        beta_a=math.pi / 4,
        beta_b=-math.pi / 4,
    ),
    # Quanser Aero 2 in helicopter mode (figures and sources in docs/model.md,
    # "A real rig"). Its rig effects (gravity, friction, rotor lag and limit,
    # encoders) are drrs.effects.preset_effects("quanser_aero2").
    "quanser_aero2": PlantParams(
        # ASSUMED: J1, the inertia about the arm's own axis, is not published.
        # 1e-3 kg m^2 is a slender arm with a rotor at each end; the triangle
        # inequality J3 <= J1 + J2 asks for J1 >= 6e-4 kg m^2.
        J1=1.0e-3,
        # Pitch and yaw inertia: Aero 2 user manual, Table 2.2; Quanser CAD files.
        J2=0.0232,
        J3=0.0238,
        # Thrust coefficient: experimental identification, 3.73e-6 to 4.03e-6
        # N s^2/rad^2.
        kf=3.8e-6,
        # Reaction-torque coefficient: derived from motor data, uncertain.
        ktau=4e-7,
        # Thrust arm D_t: Aero 2 user manual.
        ell=0.168,
        # Helicopter mode: front rotor thrusting vertically, back rotor
        # horizontally (configuration).
        beta_a=0.0,
        beta_b=math.pi / 2,
    ),
}


def preset_names() -> tuple[str, ...]:
    """Names accepted by :func:`preset`."""
    return tuple(_PRESETS)


def preset(name: str = "paper") -> PlantParams:
    """Return a named parameter set.

    Parameters
    ----------
    name : str
        ``"paper"``: Table 1 of the paper. ``"quanser_aero2"``: the Quanser
        Aero 2 in helicopter mode (docs/model.md, "A real rig"; J1 assumed).

    Raises
    ------
    ParameterError
        If the name is unknown.

    """
    try:
        return _PRESETS[name]
    except KeyError:
        raise ParameterError(
            f"unknown preset {name!r}; choose one of {', '.join(_PRESETS)}"
        ) from None


def with_overrides(params: PlantParams, overrides: dict[str, float]) -> PlantParams:
    """Return ``params`` with some fields replaced, validating names and values.

    Raises
    ------
    ParameterError
        If a name is not a plant parameter, or the result is invalid.

    """
    for name in overrides:
        if name not in PARAMETER_NAMES:
            raise ParameterError(
                f"unknown parameter {name!r}; settable names are {' '.join(PARAMETER_NAMES)}"
            )
    return dataclasses.replace(params, **overrides)
