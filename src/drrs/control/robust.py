"""An adaptive IOL controller that needs neither the geometry nor the scale.

The paper's structure is kept: the IOL law of :mod:`drrs.control.iol`, fed
with an online estimate of ``Theta`` from the paper's filtered data matrices,
closed by the paper's LQR outer loops. Three things change, because the
literal design only works near its own Table 1 (DESIGN.md sec. 2):

1. **Identification phase.** The sign, rotation and scale of ``Theta2`` are
   unknown over decades, so no fixed ``Theta_hat(0)`` can start the IOL law
   safely. The controller first applies a rotating excitation
   ``Omega = A [cos(w t), sin(w t)]`` whose amplitude starts tiny, ``A(0) =
   a_start``, and grows exponentially, ``dA/dt = rho A``, until the measured
   angular rate reaches ``rate_measurable`` (then ``A`` is held), never beyond
   ``a_max``, and shrinks again if an angle leaves ``angle_safe``. The closed
   loop starts once the response has been measurable for ``t_hold`` and the
   estimate has settled on an accepted least-squares solution.
2. **Least squares instead of the gradient update.** The estimate follows the
   regularized least-squares solution of the same data matrices
   (:mod:`drrs.estimation.least_squares`), which is invariant under the scale
   of the rotor coefficients and inertias, projected so that ``|Theta1| <= 1``
   and ``Theta2_hat`` stays invertible and well conditioned. It keeps learning
   after the switch, and its forgetting lets it follow a plant that changes
   during the run.
3. **No windup before the switch.** The servo integrator starts only with the
   closed loop.

What it assumes (the documented bounds)
----------------------------------------
* The geometry is non-degenerate: ``Theta2`` has ``sigma_min / sigma_max``
  above ``rcond_min`` of the estimator (default 1e-6).
* Scale: the input gain ``g = |Theta2|_2`` [s^-2 per rad^2/s^2] lies in
  ``[rate_measurable w / a_max, rate_measurable w / a_start]``, with the
  defaults ``[1.6e-10, 16]``; the amplitude then reaches the measurable level
  within ``ln(a_max / a_start) / rho``, at most 0.19 s, and the loop closes
  about ``t_hold`` plus a few ``1 / kappa`` later. Nothing else about
  ``J1..J3, kf, ktau, ell, beta_a, beta_b`` is used.
* The run starts at (or near) rest, as all the paper's runs do.

References
----------
Excitation whose amplitude is set by the measured response: related to the
relay experiment of K. J. Astrom and T. Hagglund, "Automatic tuning of simple
regulators with specifications on phase and amplitude margins", Automatica
20(5), 1984, 645-651, which likewise lets the plant fix the size of its own
test signal; certainty equivalence after an
identification phase: K. J. Astrom and B. Wittenmark, *Adaptive Control*, 2nd
ed., Addison-Wesley, 1995, ch. 3 and 4. Least squares, projection and
forgetting: see :mod:`drrs.estimation.least_squares`.

"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command
from drrs.control.base import Controller, OuterLoop
from drrs.control.iol import iol_input
from drrs.errors import ConfigError
from drrs.estimation.least_squares import LeastSquaresEstimator
from drrs.params import PlantParams

FloatArray = NDArray[np.float64]

# Layout of the controller state: servo q (2), closed-loop clock (1),
# measurable clock (1), log amplitude (1), then the estimator.
_Q = slice(0, 2)
_RUN = 2
_MEAS = 3
_LOGA = 4
_EST = 5


def check_geometry(params: PlantParams, *, rcond_min: float = 1e-6) -> None:
    """Refuse a plant whose input matrix is too close to singular for ``robust``.

    Raises
    ------
    ConfigError
        If ``sigma_min / sigma_max`` of ``Theta2`` is below ``rcond_min``.

    Notes
    -----
    This checks the assumption of :class:`RobustController` on a given plant
    (used by tools that know the plant, such as the Monte-Carlo study); the
    controller itself never reads the plant.

    """
    from drrs.estimation.least_squares import reciprocal_condition_2x2
    from drrs.model import theta2

    rc = reciprocal_condition_2x2(theta2(params))
    if rc < rcond_min:
        raise ConfigError(
            f"singular geometry for the robust controller: sigma_min/sigma_max of Theta2 is "
            f"{rc:.2e} < {rcond_min:g} (beta_a={params.beta_a:g}, beta_b={params.beta_b:g}); "
            "the rotors cannot produce an arbitrary moment"
        )


@dataclass(frozen=True)
class RobustController(Controller):
    """Adaptive IOL with an identification phase and least-squares estimation.

    Parameters
    ----------
    estimator : LeastSquaresEstimator
        Estimator gains.
    a_start : float
        Initial excitation amplitude [rad^2/s^2].
    a_max : float
        Largest excitation amplitude, the rotor limit while learning [rad^2/s^2].
    rho : float
        Growth rate of the excitation amplitude [1/s].
    frequency : float
        Excitation frequency ``w`` [rad/s].
    rate_measurable : float
        Angular rate at which the response counts as measurable [rad/s].
    angle_safe : float
        Largest angle excursion allowed while learning [rad].
    t_hold : float
        Time the response must have been measurable before the loop closes [s].
    settle_tol : float
        Relative distance of ``Theta2_hat`` from the least-squares solution
        below which the loop may close [-].
    q_weight, r_weight : float
        LQR weights of the outer loop.

    """

    estimator: LeastSquaresEstimator = field(default_factory=LeastSquaresEstimator)
    a_start: float = 1e-2
    a_max: float = 1e9
    rho: float = 6.0 * math.log(10.0) / 0.1
    frequency: float = 40.0
    rate_measurable: float = 4e-3
    angle_safe: float = 0.1
    t_hold: float = 0.02
    settle_tol: float = 1e-2
    q_weight: float = 10.0
    r_weight: float = 1.0
    name: str = field(default="robust", init=False)

    def __post_init__(self) -> None:
        for fname in (
            "a_start",
            "a_max",
            "rho",
            "frequency",
            "rate_measurable",
            "angle_safe",
            "t_hold",
            "settle_tol",
        ):
            v = getattr(self, fname)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{fname}={v!r} must be positive and finite")
        if self.a_max <= self.a_start:
            raise ConfigError("a_max must exceed a_start")
        outer = OuterLoop(q_weight=self.q_weight, r_weight=self.r_weight)
        object.__setattr__(self, "_outer", outer)

    @property
    def outer(self) -> OuterLoop:
        """The LQR outer loop."""
        out: OuterLoop = self.__dict__["_outer"]
        return out

    # --- contract -----------------------------------------------------------------------
    def init(self, x0: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        head = np.array([0.0, 0.0, 0.0, 0.0, math.log(self.a_start)])
        return np.concatenate([head, self.estimator.init(np.zeros(6), x0[2:4])])

    @staticmethod
    def closed(z: FloatArray) -> bool:
        """True once the identification phase is over."""
        return bool(z[_RUN] > 0.0)

    def control(self, t: float, x: FloatArray, z: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        if z[_RUN] > 0.0:
            theta = self.estimator.theta(z[_EST:])
            return iol_input(x, theta, self.outer.v(t, x, z[_Q], command))
        a = math.exp(min(z[_LOGA], math.log(self.a_max)))
        wt = self.frequency * t
        return np.array([a * math.cos(wt), a * math.sin(wt)])

    def derivative(  # noqa: D102
        self, t: float, x: FloatArray, z: FloatArray, omega_in: FloatArray, command: Command
    ) -> FloatArray:
        dest, target = self.estimator.derivative(z[_EST:], x, omega_in)
        head = np.zeros(_EST)
        if z[_RUN] > 0.0:
            head[_Q] = self.outer.dq(t, x, command)
            head[_RUN] = 1.0
            return np.concatenate([head, dest])
        measured = z[_MEAS] > 0.0 or math.hypot(x[2], x[3]) >= self.rate_measurable
        unsafe = max(abs(x[0]), abs(x[1])) > self.angle_safe
        if unsafe:
            head[_LOGA] = -self.rho
        elif not measured and z[_LOGA] < math.log(self.a_max):
            head[_LOGA] = self.rho
        if measured:
            head[_MEAS] = 1.0
        if z[_MEAS] >= self.t_hold and target is not None:
            th = self.estimator.theta(z[_EST:])
            err = float(np.linalg.norm(th[2:] - target[2:]))
            if err <= self.settle_tol * float(np.linalg.norm(target[2:])):
                head[_RUN] = 1.0
        return np.concatenate([head, dest])

    def linear_rates(self) -> FloatArray:  # noqa: D102
        return np.concatenate([np.zeros(_EST), self.estimator.linear_rates()])

    def theta_hat(self, z: FloatArray) -> FloatArray:  # noqa: D102
        return self.estimator.theta(z[_EST:])


def make_robust(params: PlantParams) -> RobustController:
    """Registry factory.

    The controller never reads the plant; the factory only refuses, with a
    clear message, a plant outside the controller's assumption (see
    :func:`check_geometry`), which no controller could handle.
    """
    ctrl = RobustController()
    check_geometry(params, rcond_min=ctrl.estimator.rcond_min)
    return ctrl
