"""The description of a rig's effects: :class:`RigEffects`, its names, ranges and units.

The equations of the effects are in :mod:`drrs.effects` (the module notes);
everything here is importable from :mod:`drrs.effects` itself.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from drrs.checks import LAG_RANGE
from drrs.errors import ParameterError

#: Names accepted by :func:`drrs.effects.effects_with_overrides` and ``--effect NAME=VALUE``.
EFFECT_NAMES = (
    "gravity_torque",
    "rest_pitch",
    "viscous_v",
    "viscous_h",
    "coulomb_v",
    "coulomb_h",
    "coulomb_velocity",
    "disturbance_v",
    "disturbance_h",
    "rotor_lag",
    "rotor_limit",
    "encoder_counts",
    "noise_std",
    "input_delay",
)


#: Allowed range ``(low, high)`` of each effect, bounds included, checked when
#: a :class:`RigEffects` is made. Wide enough for any rig of the Monte-Carlo
#: distribution (whose torques :func:`drrs.effects.scaled_to` scales by the inertias),
#: narrow enough that the loop's arithmetic stays finite. ``rotor_lag``'s
#: range is :data:`drrs.checks.LAG_RANGE` (a lag under 1 ms is refused, not
#: taken as none: give 0 for none).
EFFECT_RANGES: dict[str, tuple[float, float]] = {
    "gravity_torque": (0.0, 1e6),
    "rest_pitch": (-math.pi / 2, math.pi / 2),
    "viscous_v": (0.0, 1e6),
    "viscous_h": (0.0, 1e6),
    "coulomb_v": (0.0, 1e6),
    "coulomb_h": (0.0, 1e6),
    "coulomb_velocity": (1e-6, 1e3),
    "disturbance_v": (-1e6, 1e6),
    "disturbance_h": (-1e6, 1e6),
    "rotor_lag": LAG_RANGE,
    "rotor_limit": (1e-3, 1e9),
    "encoder_counts": (0, 2**32),
    "noise_std": (0.0, 1.0),
    "input_delay": (0, 1000),
}
#: The effects for which 0 means "none" whatever their range (``rotor_lag``).
ZERO_MEANS_NONE = ("rotor_lag",)
#: Unit of each effect, for messages.
EFFECT_UNITS: dict[str, str] = {
    "gravity_torque": "N m",
    "rest_pitch": "rad",
    "viscous_v": "N m s/rad",
    "viscous_h": "N m s/rad",
    "coulomb_v": "N m",
    "coulomb_h": "N m",
    "coulomb_velocity": "rad/s",
    "disturbance_v": "N m",
    "disturbance_h": "N m",
    "rotor_lag": "s",
    "rotor_limit": "rad/s",
    "encoder_counts": "counts per revolution",
    "noise_std": "rad",
    "input_delay": "samples",
}


@dataclass(frozen=True)
class RigEffects:
    """Non-ideal effects of a rig; the defaults are the ideal plant.

    Parameters
    ----------
    gravity_torque : float
        ``M_b g D_m``, peak restoring gravity torque in pitch [N m], >= 0.
    rest_pitch : float
        Pitch at which gravity is in balance [rad], ``|rest_pitch| < pi/2``
        (0: the centre of mass is below the pivot with the arm level).
    viscous_v, viscous_h : float
        Viscous friction in pitch and yaw [N m s/rad], >= 0.
    coulomb_v, coulomb_h : float
        Kinetic Coulomb friction in pitch and yaw [N m], >= 0.
    coulomb_velocity : float
        Velocity scale of the smoothed sign of Coulomb friction [rad/s], > 0.
    disturbance_v, disturbance_h : float
        Constant disturbance torque about the pitch and yaw axes [N m].
    rotor_lag : float
        Time constant of the first-order rotor speed lag [s]: 0 (none) or
        from 1 ms to 1000 s (:data:`drrs.checks.LAG_RANGE`).
    rotor_limit : float
        Limit of ``|w_cmd|`` [rad/s], > 0 (``inf``: none).
    encoder_counts : int
        Encoder counts per revolution, >= 0 (0: no quantization). The
        resolution is ``2 pi / encoder_counts`` [rad].
    noise_std : float
        Standard deviation of white Gaussian noise on each measured angle
        [rad], >= 0, added before quantization.
    input_delay : int
        Samples between a command being computed and reaching the rotors, >= 0.

    Raises
    ------
    ParameterError
        If a value is not finite (``rotor_limit`` may be ``inf``), a magnitude
        is negative, a count is not a whole number, or a value is outside its
        range in :data:`EFFECT_RANGES` (the message names the field and the
        range).

    """

    gravity_torque: float = 0.0
    rest_pitch: float = 0.0
    viscous_v: float = 0.0
    viscous_h: float = 0.0
    coulomb_v: float = 0.0
    coulomb_h: float = 0.0
    coulomb_velocity: float = 5e-3
    disturbance_v: float = 0.0
    disturbance_h: float = 0.0
    rotor_lag: float = 0.0
    rotor_limit: float = math.inf
    encoder_counts: int = 0
    noise_std: float = 0.0
    input_delay: int = 0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise ParameterError(
                    f"effect {f.name}={value!r} is not a number; give it in SI units"
                ) from None
            if math.isnan(number) or (math.isinf(number) and f.name != "rotor_limit"):
                raise ParameterError(f"effect {f.name}={value} is not finite; give a finite value")
            if f.name in ("encoder_counts", "input_delay"):
                if number != int(number):
                    raise ParameterError(
                        f"effect {f.name}={value} must be a whole number of "
                        f"{'counts per revolution' if f.name == 'encoder_counts' else 'samples'}"
                    )
                object.__setattr__(self, f.name, int(number))
            else:
                object.__setattr__(self, f.name, number)
            if not f.name.startswith("disturbance") and f.name != "rest_pitch" and number < 0:
                raise ParameterError(
                    f"effect {f.name}={value} must not be negative; it is a physical magnitude"
                )
        if not abs(self.rest_pitch) < math.pi / 2:
            raise ParameterError(
                f"effect rest_pitch={self.rest_pitch} must be within (-pi/2, pi/2) rad; "
                "it is the pitch at which gravity balances"
            )
        if self.coulomb_velocity <= 0:
            raise ParameterError(
                f"effect coulomb_velocity={self.coulomb_velocity} must be positive, e.g. 5e-3 rad/s"
            )
        if self.rotor_limit <= 0:
            raise ParameterError(
                f"effect rotor_limit={self.rotor_limit} must be positive (inf for no limit)"
            )
        for name, (low, high) in EFFECT_RANGES.items():
            number = getattr(self, name)
            if number == 0.0 and name in ZERO_MEANS_NONE:
                continue
            if name == "rotor_limit" and math.isinf(number):
                continue
            if not (low <= number <= high):
                unit = EFFECT_UNITS[name]
                allowed = f"{low:g} to {high:g} {unit}"
                if name in ZERO_MEANS_NONE:
                    allowed = f"0 (none) or {allowed}"
                elif name == "rotor_limit":
                    allowed += " (inf for no limit)"
                raise ParameterError(
                    f"effect {name}={number:g} is outside its allowed range: give {allowed}"
                )

    @property
    def resolution(self) -> float:
        """Encoder resolution ``2 pi / encoder_counts`` [rad] (0 without quantization)."""
        return 2.0 * math.pi / self.encoder_counts if self.encoder_counts else 0.0

    @property
    def ideal(self) -> bool:
        """True when no effect is on (the plant is :func:`drrs.model.dynamics`)."""
        return self == RigEffects()
