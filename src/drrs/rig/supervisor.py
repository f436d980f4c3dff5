"""A safety supervisor: stops the motors, with a clear reason, when a run goes wrong."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from drrs.errors import ConfigError
from drrs.rig.interface import Measurement

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SafetyLimits:
    """Limits beyond which a run is stopped.

    Parameters
    ----------
    pitch_limit : float
        Largest admissible ``|phi_v|`` [rad]; default 60 deg (the Aero 2's
        mechanical pitch range is about +-62 deg).
    yaw_limit : float
        Largest admissible ``|phi_h|`` [rad]; default ``inf`` (the Aero 2 yaw
        turns freely on a slip ring).
    rotor_limit : float
        Largest admissible ``|w|``, commanded or measured [rad/s]; ``inf``: none.
    rotor_margin : float
        Measured rotor speeds may exceed ``rotor_limit`` by this fraction
        (overshoot of the speed loop) before the run is stopped [-].
    stale_after : float
        The run stops when the sensors give no new reading (their ``seq`` does
        not advance) for longer than this [s].

    Raises
    ------
    ConfigError
        If a limit is not positive, or ``rotor_margin`` negative.

    """

    pitch_limit: float = math.radians(60.0)
    yaw_limit: float = math.inf
    rotor_limit: float = math.inf
    rotor_margin: float = 0.05
    stale_after: float = 0.05

    def __post_init__(self) -> None:
        for name in ("pitch_limit", "yaw_limit", "rotor_limit", "stale_after"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and not math.isnan(v)):
                raise ConfigError(f"safety limit {name}={v!r} must be a positive number")
        if not (self.rotor_margin >= 0 and math.isfinite(self.rotor_margin)):
            raise ConfigError(f"rotor_margin={self.rotor_margin!r} must be >= 0")


class Supervisor:
    """Checks every reading and every command against :class:`SafetyLimits`.

    The supervisor remembers only when the sensors last gave a new reading.
    Each check returns ``None`` when all is well, otherwise the reason to stop
    (one line, naming the fault, the value and the limit).
    """

    def __init__(self, limits: SafetyLimits | None = None) -> None:
        self.limits = SafetyLimits() if limits is None else limits
        self._last_seq: int | None = None
        self._last_fresh = 0.0

    def check_measurement(self, m: Measurement, now: float) -> str | None:
        """Check a reading taken at loop time ``now`` [s]."""
        lim = self.limits
        if self._last_seq is None or m.seq != self._last_seq:
            self._last_seq = m.seq
            self._last_fresh = now
        elif now - self._last_fresh > lim.stale_after:
            return (
                f"stale sensors: no new reading for {now - self._last_fresh:.3f} s "
                f"(limit {lim.stale_after:g} s)"
            )
        a = np.asarray(m.angles, dtype=float)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            return f"non-finite sensor reading: angles {a.tolist()}"
        if abs(a[0]) > lim.pitch_limit:
            return f"pitch limit: |phi_v| = {abs(a[0]):.4f} rad beyond {lim.pitch_limit:.4f} rad"
        if abs(a[1]) > lim.yaw_limit:
            return f"yaw limit: |phi_h| = {abs(a[1]):.4f} rad beyond {lim.yaw_limit:.4f} rad"
        if m.rotor_speed is not None:
            w = np.asarray(m.rotor_speed, dtype=float)
            if not np.all(np.isfinite(w)):
                return f"non-finite rotor speed reading: {w.tolist()}"
            top = lim.rotor_limit * (1.0 + lim.rotor_margin)
            if np.max(np.abs(w)) > top:
                return f"rotor limit: measured |w| = {np.max(np.abs(w)):.1f} rad/s beyond {top:.1f}"
        return None

    def check_command(self, w_cmd: FloatArray) -> str | None:
        """Check a rotor speed command before it is written."""
        w = np.asarray(w_cmd, dtype=float)
        if w.shape != (2,) or not np.all(np.isfinite(w)):
            return f"non-finite rotor command: {w.tolist()} (singular estimate?)"
        # A command scaled onto the limit, w * (limit / max|w|), may land an
        # ulp above it: that is the limit, not beyond it.
        if np.max(np.abs(w)) > self.limits.rotor_limit * (1.0 + 1e-12):
            return (
                f"rotor limit: commanded |w| = {np.max(np.abs(w)):.1f} rad/s beyond "
                f"{self.limits.rotor_limit:.1f}"
            )
        return None
