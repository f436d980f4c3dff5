"""Two baseline controllers: per-axis PID and LQR with integral action.

Neither adapts nor compensates the nonlinear terms of the plant: both are
designed on the *nominal* linear model at hover, the parameters the factory
is given. At ``x = 0``, ``Omega = 0`` both plants of :mod:`drrs.model` are::

    ddxi = Theta2 Omega        (A = [[0, I2], [0, 0]], B = [[0], [Theta2]])

so with ``Omega = Theta2_nom^-1 v`` each angle is a unit double integrator
``ddphi_i = v_i`` on the nominal plant.

``pid``
    Per axis, ``v = Kp e + Ki int(e) + Kd de/dt + ddr`` with ``e = r - phi`` and
    ``de/dt = dr - dphi`` (no derivative kick on a step, whose ``dr = 0``), and
    ``Omega = Theta2_nom^-1 v``. Tuning rule, pole placement: on the unit double
    integrator the error obeys ``e''' + Kd e'' + Kp e' + Ki e = 0``; placing
    the three poles at ``-w`` (``(s + w)^3``, critically damped, bandwidth
    ``w``) gives ``Kd = 3 w``, ``Kp = 3 w^2``, ``Ki = w^3``. Default
    ``w = 2 rad/s``.

``lqr``
    LQR of the nominal hover model augmented with the integrals of the error,
    ``z = [x; q]``, ``dq = r - phi``::

        A6 = [[A, 0], [-C, 0]],  B6 = [[B], [0]],  Omega = -Kx (x - x_d) - Kq q + Theta2^-1 ddr

    with ``x_d = [r, dr]``, minimizing ``int z' Q z + Omega' R Omega`` with
    ``Q = q I6`` and ``R = r Theta2' Theta2`` (the input weighted in the
    angular accelerations it causes, so the design does not depend on the
    plant's scale; default ``q = 10``, ``r = 1``). With that ``R`` the gain is
    ``[Kx, Kq] = Theta2^-1 K6``, ``K6`` the servo gain of
    :func:`drrs.control.outer.servo_gain`, and the poles of the loop closed on
    the nominal hover model are those of the drrs servo.

Both are the one linear law ``Omega = -Kx (x - x_d) + Kq q + M ddr``
(:meth:`_NominalServo.linear_law`), the compiled kernel :func:`linear_input`,
which the classes' ``control`` calls from Python, as the compiled closed loop
(:mod:`drrs.fast`) does. Both integrators are declared as ``servo_slice``
(``z[0:2]``), so the sampled loop freezes them while a command saturates.
"""

from __future__ import annotations

import math
from dataclasses import InitVar, dataclass, field

import numpy as np
from numpy.typing import NDArray

from drrs.checks import check_weights
from drrs.commands import Command
from drrs.control.base import Controller
from drrs.control.outer import lqr
from drrs.errors import ConfigError
from drrs.fast.bundles import ClosedLoop
from drrs.fast.jit import scalar_kernel
from drrs.fast.kinds import implements, law_input, register_kind, servo_always
from drrs.layout import LINEAR_GAINS, ORACLE_Y, KernelSpec
from drrs.model import check_plant, theta2, theta_true
from drrs.params import PlantParams

FloatArray = NDArray[np.float64]

#: The registry's entries: ``name -> factory`` of this module.
CONTROLLERS = {"pid": "make_pid", "lqr": "make_lqr"}

# the linear law's packed gains (drrs.layout.LINEAR_GAINS)
_KX = LINEAR_GAINS.start("kx")
_KQ = LINEAR_GAINS.start("kq")
_M = LINEAR_GAINS.start("m")

#: Default closed-loop bandwidth of the PID's pole placement [rad/s].
DEFAULT_PID_BANDWIDTH = 2.0


def hover_model(params: PlantParams) -> tuple[FloatArray, FloatArray]:
    """``(A, B)`` of the plant linearized at ``x = 0, Omega = 0`` (both plants)."""
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
    b = np.vstack([np.zeros((2, 2)), theta2(params)])
    return a, b


def pid_gains(bandwidth: float) -> tuple[float, float, float]:
    """``(Kp, Ki, Kd) = (3 w^2, w^3, 3 w)``: all three poles at ``-w`` on ``1/s^2``."""
    w = float(bandwidth)
    if not (math.isfinite(w) and w > 0):
        raise ConfigError(f"bandwidth={bandwidth!r} must be a positive number of rad/s")
    return 3.0 * w * w, w**3, 3.0 * w


@scalar_kernel
def linear_input(
    x: FloatArray, q: FloatArray, gains: FloatArray, ref: FloatArray, om: FloatArray
) -> None:
    """The linear law ``Omega = -Kx (x - [r, dr]) + Kq q + M ddr`` into ``om`` (2).

    ``x`` is the state (4), ``q`` the integrals of ``r - phi`` (2), ``ref``
    (3, 2) the command's ``r, dr, ddr``, ``gains`` the packed ``Kx`` (2, 4),
    ``Kq`` (2, 2) and ``M`` (2, 2), row-major (:data:`drrs.layout.LINEAR_GAINS`).
    Per rotor ``i``, with ``e = x - [r, dr]``::

        Omega_i = -(Kx_i . e) + (Kq_i . q) + (M_i . ddr)
    """
    e0 = x[0] - ref[0, 0]
    e1 = x[1] - ref[0, 1]
    e2 = x[2] - ref[1, 0]
    e3 = x[3] - ref[1, 1]
    for i in range(2):
        kx = _KX + 4 * i
        kq = _KQ + 2 * i
        m = _M + 2 * i
        om[i] = (
            -(gains[kx] * e0 + gains[kx + 1] * e1 + gains[kx + 2] * e2 + gains[kx + 3] * e3)
            + (gains[kq] * q[0] + gains[kq + 1] * q[1])
            + (gains[m] * ref[2, 0] + gains[m + 1] * ref[2, 1])
        )


class LinearLoop(ClosedLoop):
    """The compiled linear law's bundle (``pid``, ``lqr``): ``gains`` packs ``Kx, Kq, M``."""

    __slots__ = ()


# The compiled kind (drrs.fast.kinds): its servo integrates under every command.
register_kind("linear", LinearLoop, ORACLE_Y)

# the servo in the joint state y (plant x first)
_Q = ORACLE_Y.start("q")


@implements(law_input, LinearLoop)
def _linear_law_input(
    t: float,
    y: FloatArray,
    lp: LinearLoop,
    ref: FloatArray,
    om: FloatArray,
    s: float,
    c: float,
    constant: bool,
) -> None:  # pragma: no cover - compiled
    linear_input(y, y[_Q : _Q + 2], lp.gains, ref, om)


@implements(servo_always, LinearLoop)
def _linear_servo_always(lp: LinearLoop) -> bool:  # pragma: no cover - compiled
    return True


def _nominal_inverse(params: PlantParams) -> FloatArray:
    t2 = theta2(params)
    sv = np.linalg.svd(t2, compute_uv=False)
    if not (sv[-1] > 1e-12 * sv[0]):
        raise ConfigError("the nominal Theta2 is singular; the baselines cannot invert it")
    return np.asarray(np.linalg.inv(t2), dtype=float)


class _NominalServo(Controller):
    """What both baselines share: the integral ``q`` of ``r - phi`` and a fixed ``Theta``.

    Subclasses (frozen dataclasses) hold ``theta``, the nominal ``Theta``, and
    define :meth:`control`.
    """

    servo_slice = slice(0, 2)
    theta: FloatArray
    gains: FloatArray

    def init(self, x0: FloatArray, command: Command) -> FloatArray:
        return np.zeros(2)

    def derivative(
        self, t: float, x: FloatArray, z: FloatArray, omega_in: FloatArray, command: Command
    ) -> FloatArray:
        return command.r(t) - x[:2]

    def linear_rates(self) -> FloatArray:
        return np.zeros(2)

    def theta_hat(self, z: FloatArray) -> FloatArray:
        """The nominal ``Theta`` (fixed; the baselines do not adapt)."""
        return self.theta

    def control(self, t: float, x: FloatArray, z: FloatArray, command: Command) -> FloatArray:
        """The linear law at ``t``: the kernel :func:`linear_input` of :attr:`gains`."""
        ref = np.empty((3, 2))
        ref[0] = command.r(t)
        ref[1] = command.dr(t)
        ref[2] = command.ddr(t)
        om = np.empty(2)
        linear_input(
            np.asarray(x, dtype=float), np.asarray(z[:2], dtype=float), self.gains, ref, om
        )
        return om

    def linear_law(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Kx, Kq, M)`` of the law as ``Omega = -Kx (x - [r, dr]) + Kq q + M ddr``."""
        raise NotImplementedError

    def _pack_gains(self) -> None:
        # the law's gains as the kernel reads them, once, at construction
        kx, kq, m = self.linear_law()
        gains = LINEAR_GAINS.pack({"kx": kx.ravel(), "kq": kq.ravel(), "m": m.ravel()})
        object.__setattr__(self, "gains", gains)

    def kernel(self) -> KernelSpec | None:
        """The compiled linear law (this class only: a subclass describes itself)."""
        if type(self) not in (PIDController, LQRController):
            return None
        unused = np.zeros((2, 6)), np.zeros((2, 4))
        return KernelSpec("linear", "gimbal", self.gains, self.theta, *unused)


@dataclass(frozen=True, eq=False)
class PIDController(_NominalServo):
    """Per-axis PID on the angles through the nominal ``Theta2^-1`` (see the module notes).

    Parameters
    ----------
    params : PlantParams
        The nominal plant (its ``Theta2`` maps the desired accelerations to ``Omega``).
    plant : {"gimbal", "paper"}
        Which model's ``Theta`` :meth:`theta_hat` reports (the law itself uses
        only ``Theta2``, the same in both).
    bandwidth : float
        ``w`` of the pole placement [rad/s].

    Attributes
    ----------
    kp, ki, kd : float
        The gains of :func:`pid_gains`.
    t2_inv : (2, 2)
        The nominal ``Theta2^-1``.
    theta : (6,)
        The nominal ``Theta`` on ``plant``.
    gains : array
        The law's ``Kx, Kq, M`` packed for :func:`linear_input`.

    Notes
    -----
    State ``z = q`` (2,), the integrals of ``r - phi``.

    """

    params: InitVar[PlantParams]
    plant: InitVar[str] = field(default="gimbal", kw_only=True)
    bandwidth: float = field(default=DEFAULT_PID_BANDWIDTH, kw_only=True)
    kp: float = field(init=False)
    ki: float = field(init=False)
    kd: float = field(init=False)
    t2_inv: FloatArray = field(init=False, repr=False)
    theta: FloatArray = field(init=False, repr=False)
    gains: FloatArray = field(init=False, repr=False)

    name = "pid"

    def __post_init__(self, params: PlantParams, plant: str) -> None:
        kp, ki, kd = pid_gains(self.bandwidth)
        derived: dict[str, object] = {
            "kp": kp,
            "ki": ki,
            "kd": kd,
            "bandwidth": float(self.bandwidth),
            "t2_inv": _nominal_inverse(params),
            "theta": theta_true(params, check_plant(plant)),
        }
        for key, item in derived.items():
            object.__setattr__(self, key, item)
        self._pack_gains()

    def linear_law(self) -> tuple[FloatArray, FloatArray, FloatArray]:  # noqa: D102
        eye = np.eye(2)
        kx = self.t2_inv @ np.hstack([self.kp * eye, self.kd * eye])
        return kx, self.ki * self.t2_inv, self.t2_inv


@dataclass(frozen=True, eq=False)
class LQRController(_NominalServo):
    """LQR with integral action on the nominal hover model (see the module notes).

    Parameters
    ----------
    params : PlantParams
        The nominal plant.
    plant : {"gimbal", "paper"}
        Which model's ``Theta`` :meth:`theta_hat` reports.
    q_weight, r_weight : float
        ``Q = q I6``, ``R = r Theta2' Theta2``.

    Attributes
    ----------
    gain : (2, 6) ``[Kx, Kq]``, ``Omega = -Kx (x - x_d) - Kq q + Theta2^-1 ddr``.
    a6, b6 : the augmented nominal pair the gain was designed on.
    t2_inv : (2, 2) the nominal ``Theta2^-1``.
    theta : (6,) the nominal ``Theta`` on ``plant``.
    gains : the law's ``Kx, Kq, M`` packed for :func:`linear_input`.

    """

    params: InitVar[PlantParams]
    plant: InitVar[str] = field(default="gimbal", kw_only=True)
    q_weight: float = field(default=10.0, kw_only=True)
    r_weight: float = field(default=1.0, kw_only=True)
    gain: FloatArray = field(init=False, repr=False)
    a6: FloatArray = field(init=False, repr=False)
    b6: FloatArray = field(init=False, repr=False)
    t2_inv: FloatArray = field(init=False, repr=False)
    theta: FloatArray = field(init=False, repr=False)
    gains: FloatArray = field(init=False, repr=False)

    name = "lqr"

    def __post_init__(self, params: PlantParams, plant: str) -> None:
        check_weights(self.q_weight, self.r_weight)
        t2_inv = _nominal_inverse(params)
        a, b = hover_model(params)
        c = np.hstack([np.eye(2), np.zeros((2, 2))])
        a6 = np.block([[a, np.zeros((4, 2))], [-c, np.zeros((2, 2))]])
        b6 = np.vstack([b, np.zeros((2, 2))])
        # The Riccati equation is solved in the input u = Theta2 Omega, where it is
        # the unit double integrator's (R = r I), and mapped back: the same optimum as
        # R = r Theta2' Theta2 in Omega, but well conditioned whatever the plant's scale
        # (the direct CARE fails on Monte-Carlo plants whose Theta2 spans decades).
        gain = t2_inv @ lqr(
            a6, b6 @ _nominal_inverse(params), self.q_weight * np.eye(6), self.r_weight * np.eye(2)
        )
        derived: dict[str, object] = {
            "t2_inv": t2_inv,
            "a6": a6,
            "b6": b6,
            "gain": gain,
            "theta": theta_true(params, check_plant(plant)),
        }
        for key, item in derived.items():
            object.__setattr__(self, key, item)
        self._pack_gains()

    def linear_law(self) -> tuple[FloatArray, FloatArray, FloatArray]:  # noqa: D102
        return self.gain[:, :4], -self.gain[:, 4:], self.t2_inv


def make_pid(params: PlantParams, plant: str = "gimbal") -> PIDController:
    """Registry factory of ``pid`` on the nominal ``params``."""
    return PIDController(params, plant=plant)


def make_lqr(params: PlantParams, plant: str = "gimbal") -> LQRController:
    """Registry factory of ``lqr`` on the nominal ``params``."""
    return LQRController(params, plant=plant)
