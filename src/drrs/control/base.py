"""The continuous-time controller contract used by the simulator.

A controller is a configured, immutable object; its dynamic state ``z`` (servo
integrator, filters, estimates) is an explicit vector owned by the caller:

* ``init(x0, command) -> z0``
* ``control(t, x, z, command) -> Omega`` (2,) [rad^2/s^2]
* ``derivative(t, x, z, Omega, command) -> dz``
* ``linear_rates() -> L``: diagonal of the stiff linear part of ``dz`` (zeros
  where there is none), used by the exponential integrator;
* ``theta_hat(z) -> (6,)``: the parameter vector the IOL law is using.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command
from drrs.control.outer import servo_gain, tracking_gain

FloatArray = NDArray[np.float64]


class Controller(ABC):
    """Abstract base of continuous-time controllers."""

    name: str = "controller"

    @abstractmethod
    def init(self, x0: FloatArray, command: Command) -> FloatArray:
        """Initial controller state."""

    @abstractmethod
    def control(self, t: float, x: FloatArray, z: FloatArray, command: Command) -> FloatArray:
        """Rotor input ``Omega`` at time ``t``."""

    @abstractmethod
    def derivative(
        self, t: float, x: FloatArray, z: FloatArray, omega_in: FloatArray, command: Command
    ) -> FloatArray:
        """Time derivative of the controller state."""

    @abstractmethod
    def linear_rates(self) -> FloatArray:
        """Diagonal of the stiff linear part of :meth:`derivative`."""

    @abstractmethod
    def theta_hat(self, z: FloatArray) -> FloatArray:
        """The ``Theta`` (6,) used by the law in state ``z``."""


class OuterLoop:
    """Integral LQR servo for constant commands, LQR tracking otherwise.

    Its state is the servo integrator ``q`` (2,) (unused, held at 0, while
    tracking).
    """

    def __init__(self, *, q_weight: float = 10.0, r_weight: float = 1.0) -> None:
        self.k6 = servo_gain(q_weight, r_weight)
        self.k4 = tracking_gain(q_weight, r_weight)

    def v(self, t: float, x: FloatArray, q: FloatArray, command: Command) -> FloatArray:
        """Desired angular acceleration ``v`` (2,) [rad/s^2]."""
        if command.constant:
            return -(self.k6[:, :4] @ x + self.k6[:, 4:] @ q)
        xd = np.concatenate([command.r(t), command.dr(t)])
        return -(self.k4 @ (x - xd)) + command.ddr(t)

    @staticmethod
    def dq(t: float, x: FloatArray, command: Command) -> FloatArray:
        """``dq = r - y`` for constant commands, 0 otherwise."""
        if command.constant:
            return command.r(t) - x[:2]
        return np.zeros(2)
