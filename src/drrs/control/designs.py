"""The paper's controllers: ``oracle`` (true Theta) and ``paper`` (adaptive).

Both are the IOL law of :mod:`drrs.control.iol` closed by the outer loops of
:mod:`drrs.control.outer`. ``paper`` feeds the law with the estimate of the
finite-time estimator of :mod:`drrs.estimation.finite_time`, with the paper's
gains and ``Theta_hat(0) = [1, -1, 0.1, 0, 0, 0.1]`` (sec. 4.1).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command
from drrs.control.base import Controller, OuterLoop
from drrs.control.baselines import make_lqr, make_pid
from drrs.control.iol import iol_input
from drrs.control.robust import make_robust
from drrs.errors import ConfigError
from drrs.estimation.finite_time import FiniteTimeEstimator
from drrs.layout import PAPER_GAINS, PAPER_Z, KernelSpec
from drrs.model import DEFAULT_PLANT, check_plant, theta_true
from drrs.params import PlantParams
from drrs.validate import check_arguments

FloatArray = NDArray[np.float64]

# the controller state of ``paper`` (drrs.layout.PAPER_Z): servo, then the estimator
_Q = PAPER_Z.slice("q")
_EST = PAPER_Z.slice("est")

#: ``Theta_hat(0)`` of the paper (sec. 4.1): ``Theta2_hat = 0.1 I2``.
PAPER_THETA0 = np.array([1.0, -1.0, 0.1, 0.0, 0.0, 0.1])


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

    """

    name = "oracle"

    def __init__(
        self,
        params: PlantParams,
        *,
        plant: str = DEFAULT_PLANT,
        q_weight: float = 10.0,
        r_weight: float = 1.0,
    ):
        self.structure = check_plant(plant)
        self.theta = theta_true(params, plant)
        self.outer = OuterLoop(q_weight=q_weight, r_weight=r_weight)

    def init(self, x0: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        return np.zeros(2)

    def control(self, t: float, x: FloatArray, z: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        return iol_input(x, self.theta, self.outer.v(t, x, z, command), self.structure)

    def derivative(  # noqa: D102
        self, t: float, x: FloatArray, z: FloatArray, omega_in: FloatArray, command: Command
    ) -> FloatArray:
        return self.outer.dq(t, x, command)

    def linear_rates(self) -> FloatArray:  # noqa: D102
        return np.zeros(2)

    def theta_hat(self, z: FloatArray) -> FloatArray:  # noqa: D102
        return self.theta

    def kernel(self) -> KernelSpec | None:
        """The compiled ``oracle`` (this class only: a subclass describes itself)."""
        if type(self) is not OracleController:
            return None
        o = self.outer
        return KernelSpec("oracle", self.structure, np.zeros(0), self.theta, o.k6, o.k4)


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

    """

    name = "paper"
    structure = "paper"

    def __init__(
        self,
        *,
        estimator: FiniteTimeEstimator | None = None,
        theta0: FloatArray | None = None,
        q_weight: float = 10.0,
        r_weight: float = 1.0,
    ) -> None:
        self.estimator = estimator if estimator is not None else FiniteTimeEstimator()
        theta0 = PAPER_THETA0 if theta0 is None else np.asarray(theta0, dtype=float)
        if theta0.shape != (6,) or not np.all(np.isfinite(theta0)):
            raise ConfigError("theta0 must be six finite numbers")
        if abs(theta0[2] * theta0[5] - theta0[3] * theta0[4]) == 0.0:
            raise ConfigError("theta0 gives a singular Theta2_hat; the IOL law cannot start")
        self.theta0 = theta0
        self.outer = OuterLoop(q_weight=q_weight, r_weight=r_weight)

    def init(self, x0: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        return np.concatenate([np.zeros(2), self.estimator.init(self.theta0, x0[2:4])])

    def control(self, t: float, x: FloatArray, z: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        theta = self.estimator.theta(z[_EST])
        return iol_input(x, theta, self.outer.v(t, x, z[_Q], command), "paper")

    def derivative(  # noqa: D102
        self, t: float, x: FloatArray, z: FloatArray, omega_in: FloatArray, command: Command
    ) -> FloatArray:
        return np.concatenate(
            [self.outer.dq(t, x, command), self.estimator.derivative(z[_EST], x, omega_in)]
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


#: ``factory(params, plant) -> Controller``; ``plant`` names the model it runs on.
ControllerFactory = Callable[..., Controller]

_REGISTRY: dict[str, ControllerFactory] = {
    "paper": lambda params, plant=DEFAULT_PLANT: PaperController(),
    "oracle": lambda params, plant=DEFAULT_PLANT: OracleController(params, plant=plant),
    "robust": make_robust,
    "pid": make_pid,
    "lqr": make_lqr,
}


def controller_names() -> tuple[str, ...]:
    """Names accepted by :func:`make_controller`."""
    return tuple(_REGISTRY)


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Add a named controller factory.

    ``factory(params, plant=...)`` or ``factory(params)``: ``params`` is the
    plant the controller may know (only an oracle reads it), ``plant`` the
    model it runs on (``"gimbal"`` or ``"paper"``), passed when the factory
    takes a ``plant`` argument.
    """
    _REGISTRY[name] = factory


def _takes_plant(factory: ControllerFactory) -> bool:
    try:
        return "plant" in inspect.signature(factory).parameters
    except (TypeError, ValueError):
        return False


def make_controller(
    name: str | Controller, params: PlantParams, *, plant: str = DEFAULT_PLANT
) -> Controller:
    """Build a controller by name for a run on ``plant`` (an instance is returned as is).

    ``params`` is the plant a controller may know: the ``oracle`` inverts it,
    the ``pid`` and ``lqr`` baselines are tuned on it as the nominal model;
    ``paper`` and ``robust`` do not read it.

    Raises
    ------
    ConfigError
        If the name or the plant is unknown.

    """
    check_arguments(controller=name, params=params)
    check_plant(plant)
    if isinstance(name, Controller):
        return name
    try:
        factory = _REGISTRY[name]
    except (KeyError, TypeError):
        raise ConfigError(
            f"unknown controller {name!r}; choose one of {', '.join(_REGISTRY)}"
        ) from None
    return factory(params, plant=plant) if _takes_plant(factory) else factory(params)
