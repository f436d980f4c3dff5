"""``ctc``: computed-torque control, the IOL law on a known model with a pole-placement outer loop.

The classic design of robotics: invert the model (:func:`~drrs.control.iol.iol`,
with the ``Theta`` of the plant it is given, as the oracle does) and place
the poles of the linear loop that remains instead of designing it by LQR.
Per axis ``i``, with the tracking error ``e = phi - r`` and the servo's
``q = integral of (r - phi)`` (held at zero for a command that moves)::

    v_i = ddr_i - 3 w de_i - 3 w^2 e_i + w^3 q_i

With the exact model the error then obeys ``e''' + 3 w e'' + 3 w^2 e' + w^3 e
= 0`` under a held command (a triple pole at ``-w``), and ``e'' + 3 w e' +
3 w^2 e = 0`` under a moving one. From rest at a step of size ``-e0`` the
first gives ``e(t) = e0 (1 + w t - w^2 t^2) exp(-w t)``.

The module holds all of the controller: its law as a kernel
(:func:`ctc_input`), the Python class that packs it, its compiled kind for
the loops (:mod:`drrs.fast.kinds`) and its registry entry
(:data:`CONTROLLERS`).
"""

from __future__ import annotations

from dataclasses import InitVar, dataclass, field

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command
from drrs.control.base import Controller
from drrs.control.iol import iol
from drrs.errors import ConfigError
from drrs.fast.bundles import ClosedLoop
from drrs.fast.jit import scalar_kernel
from drrs.fast.kinds import implements, law_input, register_kind
from drrs.layout import ORACLE_Y, STRUCTURE_CODES, KernelSpec
from drrs.model import DEFAULT_PLANT, check_plant, theta_true
from drrs.params import PlantParams

FloatArray = NDArray[np.float64]

#: The registry's entry: ``name -> factory`` of this module.
CONTROLLERS = {"ctc": "make_ctc"}

#: Default pole ``w`` of the outer loop [rad/s].
BANDWIDTH = 2.0

# the servo in the joint state y (plant x first)
_Q = ORACLE_Y.start("q")


@scalar_kernel
def ctc_input(
    y: FloatArray,
    q: FloatArray,
    theta: FloatArray,
    law: int,
    w: float,
    ref: FloatArray,
    om: FloatArray,
    s: float,
    c: float,
) -> None:
    """The rotor input of computed-torque control into ``om`` (2).

    ``y`` starts with the state ``x`` (4), ``q`` is the servo (2), ``theta``
    the model's ``Theta``, ``law`` its structure code, ``w`` the pole,
    ``ref`` (3, 2) the command's ``r, dr, ddr``, ``s, c`` the sine and cosine
    of the pitch. ``v`` as in the module's notes, then the IOL law.
    """
    a1 = 3.0 * w
    a2 = 3.0 * w * w
    a3 = w * w * w
    v0 = ref[2, 0] - a1 * (y[2] - ref[1, 0]) - a2 * (y[0] - ref[0, 0]) + a3 * q[0]
    v1 = ref[2, 1] - a1 * (y[3] - ref[1, 1]) - a2 * (y[1] - ref[0, 1]) + a3 * q[1]
    iol(y, theta, v0, v1, om, law, s, c)


@dataclass(frozen=True, eq=False)
class CTCController(Controller):
    """Computed-torque control on the model of ``params`` (see the module's notes).

    Parameters
    ----------
    params : PlantParams
        The model the law inverts (the true plant for an exact inverse).
    plant : {"gimbal", "paper"}
        The model's structure.
    bandwidth : float
        The outer loop's triple pole ``w`` [rad/s].

    Notes
    -----
    State ``z = q`` (2), the servo's integral of ``r - phi``, which
    integrates under a held command only.

    """

    params: InitVar[PlantParams]
    plant: InitVar[str] = DEFAULT_PLANT
    bandwidth: float = BANDWIDTH
    theta: FloatArray = field(init=False, repr=False)
    structure: str = field(init=False)

    name = "ctc"
    servo_slice = slice(0, 2)

    def __post_init__(self, params: PlantParams, plant: str) -> None:
        w = self.bandwidth
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not 0.0 < w < 1e3:
            raise ConfigError(f"bandwidth={w!r} must be a pole in rad/s, 0 < w < 1000, e.g. 2")
        object.__setattr__(self, "structure", check_plant(plant))
        object.__setattr__(self, "theta", theta_true(params, plant))

    def init(self, x0: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        return np.zeros(2)

    def control(self, t: float, x: FloatArray, z: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        x = np.ascontiguousarray(x, dtype=float)
        ref = np.array([command.r(t), command.dr(t), command.ddr(t)], dtype=float)
        om = np.empty(2)
        law = STRUCTURE_CODES[self.structure]
        q = np.ascontiguousarray(z[:2], dtype=float)
        w = float(self.bandwidth)
        ctc_input(x, q, self.theta, law, w, ref, om, np.sin(x[0]), np.cos(x[0]))
        return om

    def derivative(  # noqa: D102
        self, t: float, x: FloatArray, z: FloatArray, omega_in: FloatArray, command: Command
    ) -> FloatArray:
        if not command.constant:
            return np.zeros(2)
        return np.asarray(command.r(t), dtype=float) - np.asarray(x[:2], dtype=float)

    def linear_rates(self) -> FloatArray:  # noqa: D102
        return np.zeros(2)

    def theta_hat(self, z: FloatArray) -> FloatArray:  # noqa: D102
        return self.theta

    def kernel(self) -> KernelSpec | None:
        """The compiled ``ctc`` (this class only: a subclass describes itself)."""
        if type(self) is not CTCController:
            return None
        gains = np.array([float(self.bandwidth)])
        unused = np.zeros((2, 6)), np.zeros((2, 4))  # the LQR outer loops' gains
        return KernelSpec("ctc", self.structure, gains, self.theta, *unused)


class CTCLoop(ClosedLoop):
    """The compiled ``ctc``'s bundle: ``gains = [w]``, the model's ``Theta`` in ``theta_c``."""

    __slots__ = ()


register_kind("ctc", CTCLoop, ORACLE_Y)


@implements(law_input, CTCLoop)
def _ctc_law_input(
    t: float,
    y: FloatArray,
    lp: CTCLoop,
    ref: FloatArray,
    om: FloatArray,
    s: float,
    c: float,
    constant: bool,
) -> None:  # pragma: no cover - compiled
    ctc_input(y, y[_Q : _Q + 2], lp.theta_c, lp.law, lp.gains[0], ref, om, s, c)


def make_ctc(params: PlantParams, plant: str = DEFAULT_PLANT) -> CTCController:
    """Registry factory of ``ctc``: computed-torque control on the model of ``params``."""
    return CTCController(params, plant=plant)
