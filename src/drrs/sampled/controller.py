"""The sampled-data controller: a continuous-time law run at a fixed rate from encoder angles.

:class:`SampledController` wraps any :class:`~drrs.control.base.Controller`;
one :meth:`SampledController.step` per sample estimates the state from the
angles (:mod:`drrs.sampled.rates`), computes the rotor speed command, and
advances the law's state ``z`` over the period by one ETDRK4 step. Its state
between samples is a :class:`SampledState`. The compiled form of the same
step lives in :mod:`drrs.fast.sampled_step`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from drrs.checks import check_positive
from drrs.commands import Command
from drrs.control.base import Controller
from drrs.errors import ConfigError
from drrs.integrators import ETDRK4Coefficients, etdrk4_step
from drrs.model import p, rotor_speed
from drrs.sampled.rates import FilteredDifferentiator, RateEstimator

if TYPE_CHECKING:
    from drrs.fast.sampled_step import FastState, _CompiledStep

FloatArray = NDArray[np.float64]

#: Default sample rate of a rig loop [Hz] (Quanser examples).
DEFAULT_RATE = 500.0


@dataclass(frozen=True)
class SampledState:
    """State of a :class:`SampledController` between samples.

    Attributes
    ----------
    est : rate-estimator state
    z : continuous controller state
    x_hat : (4,) last estimated plant state [rad, rad/s]
    omega : (2,) ``Omega`` [rad^2/s^2] acting over the last period (the
        command after the rotor limit, or its lagged value under
        ``actuator_lag``); the controller's state update over the next period
        is given it through the rate estimate's low-pass
        (:meth:`RateEstimator.filter_input`)
    saturated : whether the last command hit the rotor limit
    k : number of samples taken
    w_model : (2,) rotor speeds [rad/s] of the actuator model at the next sample
    pending : commands (2,) [rad/s] computed but not yet acting, oldest first
        (``input_delay`` of them)

    """

    est: FloatArray
    z: FloatArray
    x_hat: FloatArray
    omega: FloatArray
    saturated: bool
    k: int
    w_model: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(2))
    pending: tuple[FloatArray, ...] = ()


#: Engines of :class:`SampledController`'s step.
ENGINES = ("auto", "compiled", "reference")


class _Auto:
    """Marker: find the servo integrator through the controller's hook."""


AUTO = _Auto()


def find_servo_slice(controller: Controller) -> slice | None:
    """The slice of ``z`` holding the servo integrator (see the module's Anti-windup)."""
    sl = controller.servo_slice
    if sl is not None and not isinstance(sl, slice):
        raise ConfigError("controller.servo_slice must be a slice of z or None")
    return sl


class SampledController:
    """Run a continuous-time controller at a fixed rate from encoder angles.

    Parameters
    ----------
    controller : Controller
        Any controller of the :mod:`drrs.control.base` contract.
    command : Command
        The reference.
    rate : float
        Sample rate [Hz], default 500.
    estimator : RateEstimator, optional
        Default :class:`FilteredDifferentiator`.
    rotor_limit : float
        Limit of the rotor speed command [rad/s] (``inf``: none).
    anti_windup : bool
        Freeze the servo integrator while a command saturates.
    servo_slice : slice or None, optional
        Where the integrator sits in ``z``; default found by
        :func:`find_servo_slice`.
    actuator_lag : float
        Time constant of the rotors [s], if known (0: rotors follow the command
        at once). The controller's state update (its estimator) is then given
        the ``Omega`` of the lagged rotors, averaged over the period, instead
        of the command; the command itself is unchanged.
    input_delay : int
        Samples between computing a command and its acting on the rotors, if
        known. The state update is then given the command that acts over the
        period (the one computed ``input_delay`` samples earlier; the rotors
        are at rest before the first), the command itself is unchanged.
    angle_error : float
        Size of the error of the measured angles [rad]: half an encoder count
        plus three standard deviations of the noise (see
        :func:`angle_error_bound`); 0 for exact angles.
    engine : {"auto", "compiled", "reference"}
        ``"compiled"``: the numba step of :mod:`drrs.fast.sampled_kernels`,
        for the loops :func:`compiled_step_supported` covers (else a
        :class:`~drrs.errors.ConfigError`); ``"reference"``: the Python step;
        ``"auto"`` (default): compiled where covered. The two are tested
        equal; the chosen one is :attr:`engine`.

    Notes
    -----
    ``init(y0) -> state``; ``step(t, y, state) -> (w_cmd, state)`` with ``w_cmd``
    the rotor speed command (2,) [rad/s], to be held for one period. A
    non-finite ``Omega`` (singular estimate) is returned as a non-finite
    command, for the caller's supervisor to act on.

    The controller is replaced by what its ``for_sampled_loop(*, rate_noise,
    actuator_lag, latency)`` returns (by default itself): its
    settings for a loop whose rate estimates carry errors of size
    ``rate_noise`` [rad/s] (the rate estimator's
    :meth:`RateEstimator.rate_noise` of ``angle_error``), whose rotors lag by
    ``actuator_lag`` [s], and which answers a change of the arm's motion after
    ``latency = (input_delay + 1) h + delay`` [s], ``delay`` being the rate
    estimator's :meth:`RateEstimator.delay`. ``robust`` uses it to set its
    identification above the noise and within the rotors' bandwidth.

    """

    def __init__(
        self,
        controller: Controller,
        command: Command,
        *,
        rate: float = DEFAULT_RATE,
        estimator: RateEstimator | None = None,
        rotor_limit: float = math.inf,
        anti_windup: bool = True,
        servo_slice: slice | _Auto | None = AUTO,
        actuator_lag: float = 0.0,
        input_delay: int = 0,
        angle_error: float = 0.0,
        engine: str = "auto",
    ) -> None:
        if engine not in ENGINES:
            raise ConfigError(f"engine={engine!r} must be one of {', '.join(ENGINES)}")
        self.command = command
        self.rate = check_positive("rate", rate, "Hz")
        self.h = 1.0 / self.rate
        self.estimator = FilteredDifferentiator() if estimator is None else estimator
        if not (angle_error >= 0 and math.isfinite(angle_error)):
            raise ConfigError(f"angle_error={angle_error!r} must be >= 0 radians")
        if not (actuator_lag >= 0 and math.isfinite(actuator_lag)):
            raise ConfigError(f"actuator_lag={actuator_lag!r} must be >= 0 seconds")
        if isinstance(input_delay, bool) or not isinstance(input_delay, int) or input_delay < 0:
            raise ConfigError(f"input_delay={input_delay!r} must be a whole number of samples >= 0")
        self.input_delay = input_delay
        self.rate_noise = float(self.estimator.rate_noise(float(angle_error)))
        if not (rotor_limit > 0):
            raise ConfigError(f"rotor_limit={rotor_limit!r} must be positive (inf for none)")
        controller = controller.for_sampled_loop(
            rate_noise=self.rate_noise,
            actuator_lag=float(actuator_lag),
            latency=(self.input_delay + 1) * self.h + float(self.estimator.delay()),
            rotor_limit=float(rotor_limit),
        )
        self.controller = controller
        self.rotor_limit = float(rotor_limit)
        self.anti_windup = bool(anti_windup)
        self.servo_slice = (
            find_servo_slice(controller) if isinstance(servo_slice, _Auto) else servo_slice
        )
        self.actuator_lag = float(actuator_lag)
        self._rates = np.asarray(controller.linear_rates(), dtype=float)
        self._co = ETDRK4Coefficients.build(self._rates, self.h)
        self._kernel: _CompiledStep | None = None
        if engine != "reference":
            from drrs.fast.sampled_step import _CompiledStep, compiled_step_supported

            supported = compiled_step_supported(controller, self.estimator, command)
            if engine == "compiled" and not supported:
                raise ConfigError(
                    "engine='compiled' covers RobustController, PaperController and "
                    "OracleController with FilteredDifferentiator under Step or Harmonic only"
                )
            if supported:
                self._kernel = _CompiledStep(self)
        self.engine = "compiled" if self._kernel is not None else "reference"

    def init(self, y0: FloatArray) -> SampledState:
        """State before the first sample; ``y0`` is the first measurement."""
        y0 = np.asarray(y0, dtype=float)
        at_rest = np.array([y0[0], y0[1], 0.0, 0.0])
        x0 = y0.copy() if self.estimator.measures_rates else at_rest
        z0 = np.asarray(self.controller.init(x0, self.command), dtype=float)
        return SampledState(
            est=self.estimator.init(y0, self.h),
            z=z0,
            x_hat=x0,
            omega=np.zeros(2),
            saturated=False,
            k=0,
            pending=tuple(np.zeros(2) for _ in range(self.input_delay)),
        )

    def step(self, t: float, y: FloatArray, state: SampledState) -> tuple[FloatArray, SampledState]:
        """One sample: estimate, command, and advance ``z`` to ``t + h``.

        Parameters
        ----------
        t : float
            Time of the sample [s] (the nominal ``k h`` of a fixed-rate loop).
        y : array (2,)
            Measured angles [rad] ((4,) state for :class:`MeasuredRates`).
        state : SampledState
            From :meth:`init` or the previous :meth:`step`.

        Returns
        -------
        (w_cmd (2,) [rad/s], state)

        """
        if self._kernel is not None:
            return self._kernel.step(t, y, state)
        ctrl, cmd = self.controller, self.command
        if state.k == 0:
            # The first sample starts the estimator (plant assumed at rest).
            y = np.asarray(y, dtype=float)
            est = self.estimator.init(y, self.h)
            x_hat = y.copy() if self.estimator.measures_rates else np.array([y[0], y[1], 0.0, 0.0])
        else:
            x_hat, est = self.estimator.update(state.est, y, self.h)
        x_law = np.concatenate([x_hat, p(state.w_model)]) if ctrl.uses_rotor_state else x_hat
        omega = np.asarray(ctrl.control(t, x_law, state.z, cmd), dtype=float)
        if not np.all(np.isfinite(omega)):
            bad = np.full(2, math.nan)
            return bad, dataclasses.replace(state, est=est, x_hat=x_hat, k=state.k + 1)
        w_unsat = rotor_speed(omega)
        saturated = bool(np.any(np.abs(w_unsat) > self.rotor_limit))
        w_cmd = np.clip(w_unsat, -self.rotor_limit, self.rotor_limit) if saturated else w_unsat
        if state.pending:
            w_act, pending = state.pending[0], (*state.pending[1:], w_cmd)
        else:
            w_act, pending = w_cmd, ()
        if self.actuator_lag > 0:
            # tau dw = w_act - w over the period, exactly: end value and mean.
            decay = math.exp(-self.h / self.actuator_lag)
            gap = state.w_model - w_act
            w_model = w_act + gap * decay
            omega_c = p(w_act + gap * (self.actuator_lag / self.h) * (1.0 - decay))
        else:
            w_model = w_act
            omega_c = p(w_act)
        freeze = self.servo_slice if (saturated and self.anti_windup) else None
        rates = self._rates
        # the input of the last period through the rates' low-pass, as the
        # estimated rates see it (the controller's state update regresses one on the other)
        omega_seen, est = self.estimator.filter_input(est, state.omega, self.h)

        def nonlinear(tt: float, zz: FloatArray) -> FloatArray:
            dz = np.asarray(ctrl.derivative(tt, x_hat, zz, omega_seen, cmd), dtype=float)
            dz -= rates * zz
            if freeze is not None:
                dz[freeze] = 0.0
            return dz

        z_new = etdrk4_step(nonlinear, t, state.z, self.h, self._co)[0] if state.z.size else state.z
        return w_cmd, SampledState(
            est=est,
            z=z_new,
            x_hat=x_hat,
            omega=omega_c,
            saturated=saturated,
            k=state.k + 1,
            w_model=w_model,
            pending=pending,
        )

    def fast_state(self, state: SampledState) -> FastState:
        """``state`` as the flat, in-place state of :meth:`step_fast`."""
        from drrs.fast.sampled_step import FastState

        return FastState(state)

    def step_fast(self, t: float, y: FloatArray, fs: FastState) -> FloatArray:
        """:meth:`step` on a :class:`FastState`, updated in place; returns ``w_cmd`` (2,).

        Only for the compiled engine (``self.engine == "compiled"``); it
        skips building a :class:`SampledState` per sample.
        ``fs.to_state()`` gives the equivalent :class:`SampledState`.
        """
        if self._kernel is None:
            raise ConfigError("step_fast needs the compiled engine (see compiled_step_supported)")
        return self._kernel.step_fast(t, y, fs)

    def theta_hat(self, state: SampledState) -> FloatArray:
        """The ``Theta`` (6,) the law is using in ``state``."""
        return np.asarray(self.controller.theta_hat(state.z), dtype=float)
