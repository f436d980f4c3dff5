"""The small interface a rig driver implements.

A rig reads its sensors, takes rotor speed commands and can stop its motors;
nothing else. A driver for real hardware (e.g. a Quanser HIL board) subclasses
:class:`Rig`; :class:`~drrs.rig.simulated.SimulatedRig` stands in for it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from types import TracebackType

import numpy as np
from numpy.typing import NDArray

from drrs.errors import DrrsError

FloatArray = NDArray[np.float64]


class RigError(DrrsError):
    """A rig could not be used as asked (stopped, disconnected, misconfigured)."""


@dataclass(frozen=True)
class Measurement:
    """One reading of a rig's sensors.

    Attributes
    ----------
    t : float
        Time of the reading on the rig's monotonic clock, from its first
        reading [s].
    angles : (2,) array
        Encoder angles ``[phi_v, phi_h]`` [rad].
    rotor_speed : (2,) array or None
        Measured rotor speeds [rad/s], if the rig has tachometers.
    seq : int
        Sample counter of the sensors; a value that does not advance means
        the readings are stale.

    """

    t: float
    angles: FloatArray
    rotor_speed: FloatArray | None
    seq: int


class Rig(ABC):
    """A dual-rotor rig: sensors in, rotor speed commands out.

    Use it as a context manager so that the motors stop however the block ends.
    """

    @abstractmethod
    def read(self) -> Measurement:
        """Read the sensors now."""

    @abstractmethod
    def write(self, w_cmd: FloatArray) -> float | None:
        """Command the rotor speeds ``[w_a, w_b]`` [rad/s] until the next write.

        Returns the rig time [s] (clock of :attr:`Measurement.t`) at which the
        command took effect, or ``None`` if the rig does not know it.
        """

    @abstractmethod
    def stop_motors(self) -> None:
        """Stop both rotors now; later writes are ignored."""

    def close(self) -> None:
        """Release the rig; stops the motors."""
        self.stop_motors()

    def __enter__(self) -> Rig:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
