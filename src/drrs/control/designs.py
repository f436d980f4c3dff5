"""The paper's controllers: ``oracle`` (true Theta) and ``paper`` (adaptive).

Both are the IOL law of :mod:`drrs.control.iol` closed by the outer loops of
:mod:`drrs.control.outer`. ``paper`` feeds the law with the estimate of the
finite-time estimator of :mod:`drrs.estimation.finite_time`, with the paper's
gains and ``Theta_hat(0) = [1, -1, 0.1, 0, 0, 0.1]`` (sec. 4.1).
"""

from __future__ import annotations

import copy
import math
from dataclasses import InitVar, dataclass, field

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command
from drrs.control.base import Controller, OuterLoop
from drrs.control.disturbance import DisturbanceObserver
from drrs.control.iol import iol, iol_input, iol_law

# The registry lived here; its names stay importable from this module.
from drrs.control.registry import (
    ControllerFactory,
    controller_names,
    make_controller,
    register_controller,
)
from drrs.errors import ConfigError
from drrs.estimation.finite_time import P_THETA, FiniteTimeEstimator, paper_derivative_sc
from drrs.fast.bundles import ClosedLoop
from drrs.fast.kinds import implements, invert, register_kind, state_derivative
from drrs.layout import ORACLE_Y, PAPER_GAINS, PAPER_Y, PAPER_Z, KernelSpec
from drrs.model import DEFAULT_PLANT, accelerations, check_plant, theta_true
from drrs.params import PlantParams

__all__ = [
    "PAPER_THETA0",
    "ControllerFactory",
    "OracleController",
    "PaperController",
    "controller_names",
    "make_controller",
    "make_oracle",
    "make_paper",
    "register_controller",
]

FloatArray = NDArray[np.float64]

#: The registry's entries: ``name -> factory`` of this module.
CONTROLLERS = {"paper": "make_paper", "oracle": "make_oracle"}

# the controller state of ``paper`` (drrs.layout.PAPER_Z): servo, then the estimator
_Q = PAPER_Z.slice("q")
_EST = PAPER_Z.slice("est")

#: ``Theta_hat(0)`` of the paper (sec. 4.1): ``Theta2_hat = 0.1 I2``.
PAPER_THETA0 = np.array([1.0, -1.0, 0.1, 0.0, 0.0, 0.1])


#: Bandwidth [rad/s] of the rig's disturbance observer, whatever the rotors' lag:
#: the observer reads the modelled rotor input, not the rotors' response, so the
#: lag does not limit it (the law leads its compensation by the lag,
#: :func:`~drrs.control.iol.iol_law`). 10 rad/s is 20 times the paper's
#: harmonic and keeps the observer's gains on the rate noise moderate.
RIG_OBSERVER_BANDWIDTH = 10.0


#: Smallest LQR weight ``q`` (``Q = q I``, ``R = I``) of the rig's outer loop
#: (:func:`~drrs.control.outer.rig_gain`). The paper's ``q = 10`` leaves the
#: lagged loop soft: on the Monte-Carlo plants with the Aero 2's effects the
#: integral action and the rotors' lag then hunt against Coulomb friction and
#: the encoder's steps (a pitch limit cycle of 0.02-0.04 rad), and the
#: harmonic lags. Measured with the oracle on 500 plants (seed 0): q = 100
#: holds 479/500 at 100 Hz, q = 300 498/500 at 100 Hz and 499/500 at 500 Hz
#: (docs/rig.md).
RIG_Q_WEIGHT = 300.0


def _observer(bandwidth: float) -> DisturbanceObserver | None:
    return DisturbanceObserver(bandwidth) if bandwidth > 0.0 else None


@dataclass(frozen=True, eq=False)
class OracleController(Controller):
    """IOL with the true ``Theta``: the closed loop is exactly linear.

    Parameters
    ----------
    params : PlantParams
        The plant, whose ``Theta`` the law uses.
    plant : {"gimbal", "paper"}
        The plant model the law inverts: the oracle knows the structure and
        the parameters of the plant it runs on, so ``ddxi = v`` exactly there.
    q_weight, r_weight : float
        LQR weights of the outer loop (``Q = q I``, ``R = r I``).
    lag : float
        Rotor time constant the law accounts for [s] (0: none; see
        :class:`~drrs.control.base.OuterLoop`).
    integral_tracking : bool
        Integral action also under a time-varying command.
    disturbance_bandwidth : float
        Bandwidth of a :class:`~drrs.control.disturbance.DisturbanceObserver`
        [rad/s] (0: none). On a rig (:meth:`for_sampled_loop`) the oracle
        knows the plant's ``Theta`` but not its gravity, friction or
        disturbance torques; the observer estimates those.

    Attributes
    ----------
    structure : str
        The plant model the law inverts.
    theta : (6,)
        The true ``Theta`` of ``params`` on that model.
    outer : OuterLoop
        The LQR outer loop, whose integrator is ``z[0:2]``; the observer's
        state, if any, is ``z[2:8]``.

    """

    params: InitVar[PlantParams]
    plant: InitVar[str] = field(default=DEFAULT_PLANT, kw_only=True)
    q_weight: float = field(default=10.0, kw_only=True)
    r_weight: float = field(default=1.0, kw_only=True)
    lag: float = field(default=0.0, kw_only=True)
    integral_tracking: bool = field(default=False, kw_only=True)
    disturbance_bandwidth: float = field(default=0.0, kw_only=True)
    structure: str = field(init=False)
    theta: FloatArray = field(init=False, repr=False)
    outer: OuterLoop = field(init=False, repr=False)
    observer: DisturbanceObserver | None = field(init=False, repr=False)

    name = "oracle"
    servo_slice = slice(0, 2)

    def __post_init__(self, params: PlantParams, plant: str) -> None:
        object.__setattr__(self, "structure", check_plant(plant))
        object.__setattr__(self, "theta", theta_true(params, plant))
        object.__setattr__(self, "outer", self._outer_loop())
        object.__setattr__(self, "observer", _observer(self.disturbance_bandwidth))

    def _outer_loop(self) -> OuterLoop:
        return OuterLoop(
            q_weight=self.q_weight,
            r_weight=self.r_weight,
            lag=self.lag,
            integral_tracking=self.integral_tracking,
        )

    @property
    def uses_rotor_state(self) -> bool:  # type: ignore[override]
        """With a rotor ``lag`` the law needs the rotors' present input."""
        return self.lag > 0.0

    def for_sampled_loop(
        self,
        *,
        rate_noise: float,
        actuator_lag: float,
        latency: float = 0.0,
        rotor_limit: float = math.inf,
    ) -> OracleController:
        """The oracle on a rig: the rotors' lag in the law, and integral action while tracking.

        The outer loop (:class:`~drrs.control.base.OuterLoop`) gets
        ``lag = actuator_lag``, ``integral_tracking``, a ``q_weight`` of at
        least :data:`RIG_Q_WEIGHT`, and a disturbance observer of
        :data:`RIG_OBSERVER_BANDWIDTH`. Unchanged for rotors without lag and
        exact measurements (``rate_noise == 0``, ``actuator_lag == 0``).
        """
        if actuator_lag == 0.0 and rate_noise == 0.0:
            return self
        c = copy.copy(self)
        object.__setattr__(c, "lag", float(actuator_lag))
        object.__setattr__(c, "integral_tracking", True)
        object.__setattr__(c, "q_weight", max(float(c.q_weight), RIG_Q_WEIGHT))
        object.__setattr__(c, "disturbance_bandwidth", RIG_OBSERVER_BANDWIDTH)
        object.__setattr__(c, "outer", c._outer_loop())
        object.__setattr__(c, "observer", _observer(c.disturbance_bandwidth))
        return c

    def init(self, x0: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        if self.observer is None:
            return np.zeros(2)
        return np.concatenate([np.zeros(2), self.observer.init(x0)])

    def control(self, t: float, x: FloatArray, z: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        if self.observer is None:
            return iol_law(self.outer, t, x, z, command, self.theta, self.structure)
        d_hat, dd_hat = self.observer.estimate(z[2:])
        return iol_law(self.outer, t, x, z[:2], command, self.theta, self.structure, d_hat, dd_hat)

    def derivative(  # noqa: D102
        self, t: float, x: FloatArray, z: FloatArray, omega_in: FloatArray, command: Command
    ) -> FloatArray:
        dq = self.outer.dq(t, x, command)
        if self.observer is None:
            return dq
        a = accelerations(x, omega_in, self.theta, self.structure)
        return np.concatenate([dq, self.observer.derivative(x, z[2:], a)])

    def linear_rates(self) -> FloatArray:  # noqa: D102
        if self.observer is None:
            return np.zeros(2)
        return np.concatenate([np.zeros(2), self.observer.linear_rates()])

    def theta_hat(self, z: FloatArray) -> FloatArray:  # noqa: D102
        return self.theta

    def kernel(self) -> KernelSpec | None:
        """The compiled ``oracle`` (this class only: a subclass describes itself).

        Its rig law (a rotor lag, integral tracking, a disturbance observer)
        runs in the compiled sampled step only.
        """
        if type(self) is not OracleController:
            return None
        o = self.outer
        rig = o.rig_law(self.disturbance_bandwidth)
        return KernelSpec("oracle", self.structure, np.zeros(0), self.theta, o.k6, o.k4, rig)


@dataclass(frozen=True, eq=False, init=False)
class PaperController(Controller):
    """The paper's adaptive IOL controller (eq. adaptive_IOL_control_law).

    It is the paper's design on any plant: the law and the estimator assume
    the paper's printed model (``Theta = [Theta1, Theta2]``), also when the
    plant it runs on is the physical gimbal.

    Parameters
    ----------
    estimator : FiniteTimeEstimator, optional
        Gains; default the paper's ``gamma=1e3, lambda=0.8, c1=c2=0.1, a1=a2=0.5``.
    theta0 : (6,), optional
        ``Theta_hat(0)``; default :data:`PAPER_THETA0`.
    q_weight, r_weight : float
        LQR weights of the outer loop.

    Notes
    -----
    State ``z = [q (2), estimator state]``.

    """

    estimator: FiniteTimeEstimator
    theta0: FloatArray = field(repr=False)
    q_weight: float
    r_weight: float
    outer: OuterLoop = field(repr=False)

    name = "paper"
    structure = "paper"
    servo_slice = slice(0, 2)

    def __init__(
        self,
        *,
        estimator: FiniteTimeEstimator | None = None,
        theta0: FloatArray | None = None,
        q_weight: float = 10.0,
        r_weight: float = 1.0,
    ) -> None:
        theta0 = PAPER_THETA0 if theta0 is None else np.asarray(theta0, dtype=float)
        if theta0.shape != (6,) or not np.all(np.isfinite(theta0)):
            raise ConfigError("theta0 must be six finite numbers")
        if abs(theta0[2] * theta0[5] - theta0[3] * theta0[4]) == 0.0:
            raise ConfigError("theta0 gives a singular Theta2_hat; the IOL law cannot start")
        settings: dict[str, object] = {
            "estimator": estimator if estimator is not None else FiniteTimeEstimator(),
            "theta0": theta0,
            "q_weight": q_weight,
            "r_weight": r_weight,
            "outer": OuterLoop(q_weight=q_weight, r_weight=r_weight),
        }
        for key, value in settings.items():
            object.__setattr__(self, key, value)

    def init(self, x0: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        return np.concatenate([np.zeros(2), self.estimator.init(self.theta0, x0[2:4])])

    def control(self, t: float, x: FloatArray, z: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        theta = self.estimator.theta(z[_EST])
        return iol_input(x, theta, self.outer.v(t, x, z[_Q], command), "paper")

    def derivative(  # noqa: D102
        self, t: float, x: FloatArray, z: FloatArray, omega_in: FloatArray, command: Command
    ) -> FloatArray:
        return self.sampled_derivative(t, x, z, omega_in, command, x, omega_in)

    def sampled_derivative(  # noqa: D102
        self,
        t: float,
        x: FloatArray,
        z: FloatArray,
        omega_in: FloatArray,
        command: Command,
        x_data: FloatArray,
        omega_data: FloatArray,
    ) -> FloatArray:
        # the servo on the newest sample, the estimator on the replayed hold
        return np.concatenate(
            [self.outer.dq(t, x, command), self.estimator.derivative(z[_EST], x_data, omega_data)]
        )

    def linear_rates(self) -> FloatArray:  # noqa: D102
        return np.concatenate([np.zeros(2), self.estimator.linear_rates()])

    def theta_hat(self, z: FloatArray) -> FloatArray:  # noqa: D102
        return self.estimator.theta(z[_EST])

    def kernel(self) -> KernelSpec | None:
        """The compiled ``paper`` (this class only: a subclass describes itself)."""
        if type(self) is not PaperController:
            return None
        e = self.estimator
        gains = PAPER_GAINS.pack(
            {"gamma": e.gamma, "lam": e.lam, "c1": e.c1, "c2": e.c2, "a1": e.a1, "a2": e.a2}
        )
        o = self.outer
        return KernelSpec("paper", "paper", gains, self.theta0, o.k6, o.k4)


# The compiled kinds (drrs.fast.kinds). The oracle takes every default: the
# law's fixed Theta, the servo its only state, no identification phase.


class OracleLoop(ClosedLoop):
    """The compiled ``oracle``'s bundle: IOL with the true ``Theta`` (``theta_c``)."""

    __slots__ = ()


class PaperLoop(ClosedLoop):
    """The compiled ``paper``'s bundle: IOL with the finite-time estimate in the state."""

    __slots__ = ()


register_kind("oracle", OracleLoop, ORACLE_Y)
register_kind("paper", PaperLoop, PAPER_Y)


@implements(invert, PaperLoop)
def _paper_invert(
    y: FloatArray, lp: PaperLoop, v0: float, v1: float, om: FloatArray, s: float, c: float
) -> None:  # pragma: no cover - compiled
    iol(y, y[P_THETA : P_THETA + 6], v0, v1, om, lp.law, s, c)


@implements(state_derivative, PaperLoop)
def _paper_derivative(
    y: FloatArray, om: FloatArray, lp: PaperLoop, out: FloatArray, s: float, c: float
) -> None:  # pragma: no cover - compiled
    paper_derivative_sc(y, om, lp.gains, out, s, c)


def make_paper(params: PlantParams, plant: str = DEFAULT_PLANT) -> PaperController:
    """Registry factory of ``paper``: the paper's design, whatever the plant."""
    return PaperController()


def make_oracle(params: PlantParams, plant: str = DEFAULT_PLANT) -> OracleController:
    """Registry factory of ``oracle``: IOL with the true ``Theta`` of ``params`` on ``plant``."""
    return OracleController(params, plant=plant)
