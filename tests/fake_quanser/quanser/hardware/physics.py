"""The physics of the fake Aero 2, written from first principles, apart from drrs's plant code.

State: pitch ``th`` and yaw ``ps`` of the arm [rad], the pitch rate ``dth``
and the yaw angular momentum ``p`` about the vertical shaft, and for each
motor its current ``i`` [A], speed ``w`` [rad/s] and angle ``q`` [rad].

Motor (each): ``L di/dt = V - R i - k w`` and ``Jr dw/dt = k i - kd w|w|``
(propeller drag). The current is advanced exactly for the step with ``w``
held (``L/R`` = 0.14 ms is far below the step), the speed by Euler.

Helicopter geometry, in the arm's frame: the front rotor (motor 0, at
``ell`` from the pivot) thrusts along the arm's normal, ``f0 = kf w0|w0|``,
raising the front; its reaction torque ``r0`` acts on the arm about the same
normal. The back rotor (motor 1) thrusts sideways, ``f1 = kf w1|w1|``,
turning the arm about its normal with moment ``-ell f1``; its reaction
``r1`` acts about the pitch axis. Moments about the arm's normal reach the
vertical yaw shaft times ``cos(th)``.

The reaction torque of a rotor is its propeller's drag, ``r = kd w|w|``
(default), what the motor holds at a steady speed. On the mechanism the
stator feels the motor's whole torque ``k i = kd w|w| + Jr dw/dt``, the
rotor's acceleration too; ``FAKE_QUANSER_REACTION=motor`` simulates that.

Gimbal (Lagrange, kinetic energy ``1/2 [J2 dth^2 + (J1 s^2 + J3 c^2) dps^2]``)::

    J2 ddth = (J1 - J3) s c dps^2 + ell f0 + r1 - m g d sin(th) - bv dth + dv - friction
    dp/dt   = c (r0 - ell f1) - bh dps + dh - friction,   dps = p / (J1 s^2 + J3 c^2)

Dry friction with stiction on each axis (Karnopp): an axis at rest stays at
rest while the other torques on it are below the static friction; moving, it
feels the kinetic friction against its motion, and a step that would reverse
the motion stops it. Hard stops at +-62 deg of pitch. Sensors: quadrature
encoders (whole counts, ``floor``), speeds as counts per second over the last
sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

G = 9.80665


@dataclass(frozen=True)
class Constants:
    """Physical constants of the fake rig (SI)."""

    # Motor, Aero 2 user manual Table 2.
    R: float = 8.4
    k: float = 0.042
    L: float = 1.16e-3
    # Rotor with propeller: 0.16 s * k^2 / R, the identified time constant.
    Jr: float = 0.16 * 0.042**2 / 8.4
    current_limit: float = 2.0
    # Propeller thrust and drag torque coefficients [N s^2, N m s^2].
    kf: float = 3.9e-6
    kd: float = 4.2e-7
    ell: float = 0.168
    # Arm: inertias about its own axis, the pitch axis and its normal.
    J1: float = 1.1e-3
    J2: float = 0.0222
    J3: float = 0.0229
    # Mass and centre-of-mass offset below the pivot.
    m: float = 1.07
    d: float = 0.0026
    # Viscous [N m s], kinetic and static dry friction [N m], constant torques.
    bv: float = 0.006
    bh: float = 0.005
    cv: float = 0.0004
    ch: float = 0.0025
    sv: float = 0.0006
    sh: float = 0.0035
    dv: float = 0.001
    dh: float = -0.001
    pitch_stop: float = math.radians(62.0)


COUNTS = (2048, 2048, 2880, 4096)
REST = 1e-4  # below this speed [rad/s] an axis counts as at rest


def _dry(v: float, free: float, kinetic: float) -> float:
    """The kinetic friction on an axis moving at ``v``, or breaking away under ``free``."""
    if abs(v) > REST:
        return -math.copysign(kinetic, v)
    return -math.copysign(kinetic, free)


class Aero2Physics:
    """The fake rig's state, advanced by :meth:`advance` with the motor voltages held."""

    def __init__(
        self, c: Constants | None = None, substep: float = 2.5e-4, reaction: str = "drag"
    ) -> None:
        if reaction not in ("drag", "motor"):
            raise ValueError(f"reaction={reaction!r} must be 'drag' or 'motor'")
        self.c = Constants() if c is None else c
        self.reaction = reaction
        self.substep = substep
        self.th = self.ps = self.dth = self.p = 0.0
        self.i = [0.0, 0.0]
        self.w = [0.0, 0.0]
        self.q = [0.0, 0.0]
        self.t = 0.0

    def yaw_inertia(self) -> float:
        s, co = math.sin(self.th), math.cos(self.th)
        return self.c.J1 * s * s + self.c.J3 * co * co

    @property
    def dps(self) -> float:
        return self.p / self.yaw_inertia()

    def advance(self, dt: float, volts: tuple[float, float]) -> None:
        n = max(1, math.ceil(dt / self.substep - 1e-9))
        h = dt / n
        for _ in range(n):
            self._step(h, volts)
        self.t += dt

    def _step(self, h: float, volts: tuple[float, float]) -> None:
        c = self.c
        decay = math.exp(-c.R * h / c.L)
        for j in (0, 1):
            target = (volts[j] - c.k * self.w[j]) / c.R
            i = target + (self.i[j] - target) * decay
            self.i[j] = max(-c.current_limit, min(c.current_limit, i))
            w = self.w[j]
            self.w[j] = w + h * (c.k * self.i[j] - c.kd * w * abs(w)) / c.Jr
            self.q[j] += h * self.w[j]
        f0 = c.kf * self.w[0] * abs(self.w[0])
        f1 = c.kf * self.w[1] * abs(self.w[1])
        if self.reaction == "motor":
            r0, r1 = c.k * self.i[0], c.k * self.i[1]
        else:
            r0, r1 = c.kd * self.w[0] * abs(self.w[0]), c.kd * self.w[1] * abs(self.w[1])
        s, co = math.sin(self.th), math.cos(self.th)
        dps = self.dps
        # pitch
        free_v = (
            (c.J1 - c.J3) * s * co * dps * dps
            + c.ell * f0
            + r1
            - c.m * G * c.d * s
            - c.bv * self.dth
            + c.dv
        )
        if abs(self.dth) <= REST and abs(free_v) <= c.sv:
            self.dth = 0.0  # stuck
        else:
            dth = self.dth + h * (free_v + _dry(self.dth, free_v, c.cv)) / c.J2
            if self.dth != 0.0 and dth * self.dth < 0.0:
                dth = 0.0  # the motion would reverse within the step: it stops
            self.dth = dth
        # yaw momentum
        free_h = co * (r0 - c.ell * f1) - c.bh * dps + c.dh
        if abs(dps) <= REST and abs(free_h) <= c.sh:
            self.p = 0.0
        else:
            p = self.p + h * (free_h + _dry(dps, free_h, c.ch))
            if self.p != 0.0 and p * self.p < 0.0:
                p = 0.0
            self.p = p
        # angles (semi-implicit: the new rates)
        self.th += h * self.dth
        self.ps += h * self.p / self.yaw_inertia()
        if abs(self.th) > c.pitch_stop:
            self.th = math.copysign(c.pitch_stop, self.th)
            self.dth = 0.0

    def counts(self) -> tuple[int, int, int, int]:
        """The four encoders' counts: motor 0, motor 1, pitch, yaw."""
        angles = (self.q[0], self.q[1], self.th, self.ps)
        return tuple(  # type: ignore[return-value]
            math.floor(a * n / (2.0 * math.pi)) for a, n in zip(angles, COUNTS, strict=True)
        )
