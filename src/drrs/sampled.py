"""Sampled-data control: the loop a lab runs on a rig.

A :class:`SampledController` wraps any continuous-time
:class:`~drrs.control.base.Controller` and runs it at a fixed rate from what a
rig measures, the encoder angles:

1. the rates are estimated from the angles by a :class:`RateEstimator`
   (default :class:`FilteredDifferentiator`, discretized exactly);
2. ``Omega`` is computed from the estimated state and turned into a rotor
   speed command ``w = sign(Omega) sqrt(|Omega|)``, clipped to the rotor limit;
3. the controller state ``z`` is advanced over one period with the estimated
   state and the command held, by one ETDRK4 step that integrates the stiff
   linear part ``linear_rates()`` exactly (filters and forgetting integrals
   stay stable at any rate).

:func:`simulate_sampled` closes the loop around the continuous plant with rig
effects (:mod:`drrs.effects`), integrated between samples under zero-order
hold, and returns the same :class:`~drrs.simulation.Result` as
:func:`drrs.simulate`.

Anti-windup
-----------
When a command saturates, the servo integrator is frozen for that period
(conditional integration). The wrapper finds the integrator through a hook:
a controller may declare ``servo_slice``, a :class:`slice` of ``z`` holding
the integrator (``None``: it has none). Controllers that have no such
attribute but carry an :class:`~drrs.control.base.OuterLoop` as ``outer``
(``paper``, ``oracle``) keep the integrator ``q`` in ``z[0:2]``, which is
used. ``servo_slice=`` on :class:`SampledController` overrides both.

"""

from __future__ import annotations

import dataclasses
import functools
import math
from abc import ABC, abstractmethod
from collections import deque
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from drrs.commands import Command, Harmonic, Step
from drrs.control.base import Controller, OuterLoop
from drrs.control.designs import make_controller
from drrs.effects import (
    RigEffects,
    applied_rotor_speed,
    dynamics_with_effects,
    measure,
    packed_effects,
)
from drrs.errors import ConfigError
from drrs.integrators import ETDRK4Coefficients, etdrk4_step
from drrs.model import DEFAULT_PLANT, check_plant, p, rotor_speed, theta_true
from drrs.params import PlantParams
from drrs.simulation import (
    DEFAULT_PHI_V_LIMIT,
    STATUS_LIMIT,
    STATUS_NONFINITE,
    STATUS_OK,
    Result,
    check_start,
)
from drrs.validate import check_arguments

FloatArray = NDArray[np.float64]

#: Default sample rate of a rig loop [Hz] (Quanser examples).
DEFAULT_RATE = 500.0


def _check_positive(name: str, value: float, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} is not a number; give it in {unit}") from None
    if not (math.isfinite(v) and v > 0):
        raise ConfigError(f"{name}={value!r} must be a positive, finite number of {unit}")
    return v


# ---------------------------------------------------------------------------
# Rate estimation
# ---------------------------------------------------------------------------


class RateEstimator(ABC):
    """Estimates the state ``[phi_v, phi_h, dphi_v, dphi_h]`` from sampled measurements.

    The estimator's state is an explicit vector: ``init(y0, h) -> e0`` and
    ``update(e, y, h) -> (x_hat, e)``, ``h`` being the sample period [s].
    """

    #: True if the estimator needs the rates in the measurement (analysis only).
    measures_rates: bool = False

    @abstractmethod
    def init(self, y0: FloatArray, h: float) -> FloatArray:
        """Initial estimator state from the first measurement (plant assumed at rest)."""

    def rate_noise(self, angle_error: float) -> float:
        """Size of the rate error [rad/s] caused by an angle error of ``angle_error`` [rad].

        An estimator that does not know it returns 0 (no noise floor).
        """
        return 0.0

    def delay(self) -> float:
        """Delay [s] of the rate estimate behind the true rate at low frequency (0: none)."""
        return 0.0

    @abstractmethod
    def update(self, e: FloatArray, y: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
        """Take the measurement ``y`` taken one period after the last; return ``(x_hat, e)``."""


@functools.lru_cache(maxsize=32)
def _foh_filter(bandwidth: float, damping: float, h: float) -> tuple[FloatArray, ...]:
    """Exact first-order-hold discretization of the differentiator filter.

    Returns ``(Ad, b0, b1)`` with ``s_k = Ad s_{k-1} + b0 y_{k-1} + b1 y_k``.
    """
    w, zeta = bandwidth, damping
    a = np.array([[0.0, 1.0], [-(w**2), -2.0 * zeta * w]])
    b = np.array([0.0, w**2])
    # Augmented state [s, u, du/dt] with u linear over the period.
    m = np.zeros((4, 4))
    m[:2, :2] = a
    m[:2, 2] = b
    m[2, 3] = 1.0
    e = scipy.linalg.expm(m * h)
    ad = e[:2, :2]
    g0 = e[:2, 2]
    g1 = e[:2, 3] / h
    return ad, g0 - g1, g1


@dataclass(frozen=True)
class FilteredDifferentiator(RateEstimator):
    """Second-order filtered differentiation of each encoder angle.

    Parameters
    ----------
    bandwidth : float
        Natural frequency ``wf`` of the filter [rad/s].
    damping : float
        Damping ratio ``zeta`` of the filter [-].

    Notes
    -----
    Per angle, the continuous filter ``dp = v``, ``dv = wf^2 (y - p) - 2 zeta wf v``
    gives ``v = s wf^2 / (s^2 + 2 zeta wf s + wf^2) y``: the derivative of ``y``
    low-passed at ``wf``, unit gain at DC, so a ramp's slope is recovered
    exactly once the transient has decayed. It is discretized exactly under a
    first-order hold of the samples (``y`` linear between samples), via the
    matrix exponential of the augmented system, so it is stable at any sample
    rate and ``v_k`` already uses ``y_k``. The position fed to the controller
    is the measured angle itself (no filter lag on position).

    """

    bandwidth: float = 60.0
    damping: float = 0.9

    def __post_init__(self) -> None:
        _check_positive("differentiator bandwidth", self.bandwidth, "rad/s")
        _check_positive("differentiator damping", self.damping, "(dimensionless)")

    def init(self, y0: FloatArray, h: float) -> FloatArray:  # noqa: D102
        y0 = np.asarray(y0, dtype=float)
        return np.array([y0[0], 0.0, y0[1], 0.0, y0[0], y0[1]])

    def rate_noise(self, angle_error: float) -> float:
        """Peak gain ``wf / (2 zeta)`` of the filter times the angle error [rad/s].

        ``|H(j w)| = wf u / sqrt((1 - u^2)^2 + 4 zeta^2 u^2)`` with ``u = w / wf``
        is largest at ``u = 1``, where it is ``wf / (2 zeta)``: the most an
        angle error oscillating at any one frequency is amplified into the
        rate estimate.
        """
        return float(self.bandwidth) / (2.0 * float(self.damping)) * float(angle_error)

    def delay(self) -> float:
        """Group delay ``2 zeta / wf`` [s] of the filter's low-pass part at low frequency."""
        return 2.0 * float(self.damping) / float(self.bandwidth)

    def update(self, e: FloatArray, y: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:  # noqa: D102
        ad, b0, b1 = _foh_filter(float(self.bandwidth), float(self.damping), float(h))
        y = np.asarray(y, dtype=float)
        out = np.empty(6)
        out[0:2] = ad @ e[0:2] + b0 * e[4] + b1 * y[0]
        out[2:4] = ad @ e[2:4] + b0 * e[5] + b1 * y[1]
        out[4:6] = y[:2]
        return np.array([y[0], y[1], out[1], out[3]]), out


@dataclass(frozen=True)
class MeasuredRates(RateEstimator):
    """The rates are measured: ``y`` is the full state (4,). For analysis only.

    A rig measures only the angles; this estimator isolates the effect of
    sampling and hold from that of rate estimation (e.g. in convergence tests).
    """

    measures_rates: bool = dataclasses.field(default=True, init=False)

    def init(self, y0: FloatArray, h: float) -> FloatArray:  # noqa: D102
        return np.zeros(0)

    def rate_noise(self, angle_error: float) -> float:  # noqa: D102
        return 0.0

    def update(self, e: FloatArray, y: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:  # noqa: D102
        y = np.asarray(y, dtype=float)
        if y.shape != (4,):
            raise ConfigError("MeasuredRates needs the full state (4,) as measurement")
        return y.copy(), e


def angle_error_bound(effects: RigEffects) -> float:
    """Size of the error of the measured angles [rad] under ``effects``.

    Half an encoder count (the rounding error of :func:`drrs.effects.quantize`)
    plus three standard deviations of the noise.
    """
    return 0.5 * effects.resolution + 3.0 * effects.noise_std


# ---------------------------------------------------------------------------
# The sampled-data controller
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SampledState:
    """State of a :class:`SampledController` between samples.

    Attributes
    ----------
    est : rate-estimator state
    z : continuous controller state
    x_hat : (4,) last estimated plant state [rad, rad/s]
    omega : (2,) ``Omega`` [rad^2/s^2] given to the controller's state update
        over the last period (the command after the rotor limit, or its
        lagged value under ``actuator_lag``)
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


def compiled_step_supported(
    controller: Controller, estimator: RateEstimator, command: Command
) -> bool:
    """True if the compiled step covers this loop (exact types, no subclasses).

    Covered: what the compiled closed loop covers
    (:func:`drrs.fast.engine.fast_supported`: ``robust``, ``paper``,
    ``oracle`` under :class:`~drrs.commands.Step` or
    :class:`~drrs.commands.Harmonic`), with a :class:`FilteredDifferentiator`.
    """
    from drrs.fast.engine import fast_supported

    return (
        type(estimator) is FilteredDifferentiator
        and type(command) in (Step, Harmonic)
        and fast_supported(controller, command)
    )


class _Auto:
    """Marker: find the servo integrator through the controller's hook."""


AUTO = _Auto()


def find_servo_slice(controller: Controller) -> slice | None:
    """The slice of ``z`` holding the servo integrator (see the module's Anti-windup)."""
    if hasattr(controller, "servo_slice"):
        sl = controller.servo_slice
        if sl is not None and not isinstance(sl, slice):
            raise ConfigError("controller.servo_slice must be a slice of z or None")
        return sl
    if isinstance(getattr(controller, "outer", None), OuterLoop):
        return slice(0, 2)
    return None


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

    A controller that has a method ``for_sampled_loop(*, rate_noise,
    actuator_lag, latency)`` is replaced by what it returns: its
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
        self.rate = _check_positive("rate", rate, "Hz")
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
        adapt = getattr(controller, "for_sampled_loop", None)
        if callable(adapt):
            controller = adapt(
                rate_noise=self.rate_noise,
                actuator_lag=float(actuator_lag),
                latency=(self.input_delay + 1) * self.h + float(self.estimator.delay()),
            )
        self.controller = controller
        if not (rotor_limit > 0):
            raise ConfigError(f"rotor_limit={rotor_limit!r} must be positive (inf for none)")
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
        omega = np.asarray(ctrl.control(t, x_hat, state.z, cmd), dtype=float)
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

        def nonlinear(tt: float, zz: FloatArray) -> FloatArray:
            dz = np.asarray(ctrl.derivative(tt, x_hat, zz, omega_c, cmd), dtype=float) - rates * zz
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


class FastState:
    """Flat state of the compiled step (:meth:`SampledController.step_fast`).

    Its arrays are updated in place by every step. ``xz`` is ``x_hat`` (4)
    followed by ``z``; ``pending`` is a ring (``input_delay``, 2) of the
    commands not yet acting, the oldest at row ``head``.
    """

    __slots__ = ("est", "head", "k", "omega", "pending", "saturated", "w_model", "xz")

    def __init__(self, state: SampledState) -> None:
        self.est = np.array(state.est, dtype=float)
        self.xz = np.concatenate([state.x_hat, state.z]).astype(float)
        self.omega = np.array(state.omega, dtype=float)
        self.w_model = np.array(state.w_model, dtype=float)
        self.pending = np.array(state.pending, dtype=float).reshape(len(state.pending), 2)
        self.head = 0
        self.k = int(state.k)
        self.saturated = bool(state.saturated)

    def to_state(self) -> SampledState:
        """The same state as a :class:`SampledState` (copies)."""
        d = self.pending.shape[0]
        return SampledState(
            est=self.est.copy(),
            z=self.xz[4:].copy(),
            x_hat=self.xz[:4].copy(),
            omega=self.omega.copy(),
            saturated=self.saturated,
            k=self.k,
            w_model=self.w_model.copy(),
            pending=tuple(self.pending[(self.head + i) % d].copy() for i in range(d)),
        )


class _CompiledStep:
    """The packed settings of a :class:`SampledController` for the compiled step."""

    def __init__(self, sc: SampledController) -> None:
        from drrs.fast.engine import _encode_command, closed_loop, kernel_spec
        from drrs.fast.sampled_kernels import SampledLoop, sampled_step

        ctrl = sc.controller
        est = sc.estimator
        assert isinstance(est, FilteredDifferentiator)
        spec = kernel_spec(ctrl)
        assert spec is not None
        self._fn = sampled_step
        rates = np.ascontiguousarray(sc._rates, dtype=float)
        nz = rates.size
        # the plant model is not integrated here: theta_p and plant are unused
        joint_rates = np.concatenate([np.zeros(4), rates])
        cmd = _encode_command(sc.command)
        self.lp = closed_loop(spec, cmd, joint_rates, np.zeros(6), spec.law)
        if sc.servo_slice is None:
            lo, hi = 0, 0
        else:
            lo, hi, stride = sc.servo_slice.indices(nz)
            if stride != 1:
                raise ConfigError("the compiled step needs a servo_slice of stride 1")
            hi = max(lo, hi)
        ad, b0, b1 = _foh_filter(float(est.bandwidth), float(est.damping), float(sc.h))
        co = sc._co

        def f64(a: FloatArray) -> FloatArray:
            return np.ascontiguousarray(a, dtype=np.float64)

        self.sl = SampledLoop(
            h=float(sc.h),
            rate_filter=f64(np.column_stack([ad, b0, b1])),
            co=f64(np.stack([co.e, co.e2, co.q, co.f1, co.f2, co.f3])),
            rotor_limit=float(sc.rotor_limit),
            anti_windup=bool(sc.anti_windup),
            servo_lo=int(lo),
            servo_hi=int(hi),
            lag=float(sc.actuator_lag),
        )
        # row 9 holds the reference (6) and Omega (2) of the law
        self.work = np.zeros((10, max(nz + 4, 8)))

    def step_fast(self, t: float, y: FloatArray, fs: FastState) -> FloatArray:
        """One sample on ``fs`` (updated in place); returns ``w_cmd`` (2,)."""
        w_cmd = np.empty(2)
        finite, saturated, head = self._fn(
            self.lp,
            self.sl,
            float(t),
            np.asarray(y, dtype=float),
            fs.k == 0,
            fs.est,
            fs.xz,
            fs.omega,
            fs.w_model,
            fs.pending,
            fs.head,
            w_cmd,
            self.work,
        )
        fs.k += 1
        if finite:
            fs.saturated = bool(saturated)
            fs.head = int(head)
        return w_cmd

    def step(self, t: float, y: FloatArray, state: SampledState) -> tuple[FloatArray, SampledState]:
        fs = FastState(state)
        w_cmd = self.step_fast(t, y, fs)
        return w_cmd, fs.to_state()


# ---------------------------------------------------------------------------
# The plant between samples
# ---------------------------------------------------------------------------


class PlantIntegrator:
    """The extended plant with its rig effects, packed once for many intervals.

    :meth:`advance` integrates over one interval with a command held (ZOH):
    classical RK4 with ``ceil(duration / max_step)`` equal substeps; the right-
    hand side is smooth between samples (Coulomb friction is smoothed), so the
    error is ``O(max_step^4)``.

    Parameters
    ----------
    params, effects
        The plant.
    theta : array (6,), optional
        ``theta_true(params, plant)`` (default), or another ``Theta`` to integrate with.
    plant : {"gimbal", "paper"}
        The plant model (:mod:`drrs.model`); default the physical gimbal.
    max_step : float
        Largest substep [s].

    Notes
    -----
    This is the fast path, compiled (:func:`drrs.fast.plant_kernels.advance`;
    a real-time rig simulation calls it at every sample);
    :func:`advance_plant_reference` is the same scheme on
    :func:`drrs.effects.dynamics_with_effects`, and the two are tested equal.

    """

    def __init__(
        self,
        params: PlantParams,
        effects: RigEffects,
        *,
        theta: FloatArray | None = None,
        plant: str = DEFAULT_PLANT,
        max_step: float = 1e-3,
    ) -> None:
        from drrs.fast import plant_kernels as pk

        check_arguments(params=params, effects=effects, max_step=max_step)
        self.plant = check_plant(plant)
        self.max_step = _check_positive("max_step", max_step, "seconds")
        self._consts = packed_effects(effects, params, plant)
        th = theta_true(params, plant) if theta is None else theta
        self._theta = np.array(th, dtype=float)
        if self._theta.shape != (6,) or not np.all(np.isfinite(self._theta)):
            raise ConfigError("theta must be six finite numbers (the plant's Theta)")
        self._advance = pk.advance

    def advance(self, s: FloatArray, w_cmd: FloatArray, duration: float) -> FloatArray:
        """The extended state (6,) after ``duration`` [s] from ``s`` with ``w_cmd`` held."""
        if duration <= 0:
            return np.array(s, dtype=float)
        n = max(1, math.ceil(duration / self.max_step - 1e-9))
        out = np.empty(6)
        self._advance(
            np.ascontiguousarray(s, dtype=float),
            np.ascontiguousarray(w_cmd, dtype=float),
            n,
            duration / n,
            self._theta,
            self._consts,
            out,
        )
        return out


def advance_plant(
    s: FloatArray,
    w_cmd: FloatArray,
    duration: float,
    params: PlantParams,
    effects: RigEffects,
    *,
    theta: FloatArray | None = None,
    plant: str = DEFAULT_PLANT,
    max_step: float = 1e-3,
) -> FloatArray:
    """Integrate the extended plant over ``duration`` with ``w_cmd`` held (ZOH).

    One interval of :class:`PlantIntegrator` (which loops over many intervals
    should hold instead of packing the plant at every call).

    Parameters
    ----------
    s : array (6,)
        Extended state (:func:`drrs.effects.dynamics_with_effects`).
    w_cmd : array (2,)
        Rotor speed command [rad/s], held.
    duration : float
        Interval [s], >= 0.
    params, effects
        The plant.
    theta : array (6,), optional
        ``theta_true(params, plant)``, precomputed.
    plant : {"gimbal", "paper"}
        The plant model; default the physical gimbal.
    max_step : float
        Largest substep [s].

    """
    integrator = PlantIntegrator(params, effects, theta=theta, plant=plant, max_step=max_step)
    return integrator.advance(s, w_cmd, duration)


def advance_plant_reference(
    s: FloatArray,
    w_cmd: FloatArray,
    duration: float,
    params: PlantParams,
    effects: RigEffects,
    *,
    plant: str = DEFAULT_PLANT,
    max_step: float = 1e-3,
) -> FloatArray:
    """Readable reference of :func:`advance_plant`: RK4 on ``dynamics_with_effects``."""
    if duration <= 0:
        return np.array(s, dtype=float)
    th = theta_true(params, plant)
    n = max(1, math.ceil(duration / max_step - 1e-9))
    dt = duration / n
    y = np.array(s, dtype=float)
    w = np.asarray(w_cmd, dtype=float)

    def f(yy: FloatArray) -> FloatArray:
        return dynamics_with_effects(yy, w, params, effects, theta=th, plant=plant)

    for _ in range(n):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        y = y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y


# ---------------------------------------------------------------------------
# Sampled-data simulation
# ---------------------------------------------------------------------------


def simulate_sampled(
    params: PlantParams,
    *,
    controller: str | Controller = "paper",
    command: Command | None = None,
    duration: float = 20.0,
    rate: float = DEFAULT_RATE,
    effects: RigEffects | None = None,
    controller_params: PlantParams | None = None,
    estimator: RateEstimator | None = None,
    anti_windup: bool = True,
    actuator_lag: float | None = None,
    x0: FloatArray | None = None,
    seed: int | np.random.Generator = 0,
    output_dt: float | None = None,
    max_substep: float = 1e-3,
    phi_v_limit: float = DEFAULT_PHI_V_LIMIT,
    engine: str = "auto",
    plant: str = DEFAULT_PLANT,
) -> Result:
    """Simulate the sampled-data loop: continuous plant, controller at ``rate``.

    Parameters
    ----------
    params : PlantParams
        The true plant.
    controller : str or Controller
        A registered name or an instance (continuous-time contract).
    command : Command, optional
        Default the paper's :class:`~drrs.commands.Step`.
    duration : float
        Length of the run [s]; ``round(duration * rate)`` periods are run.
    rate : float
        Sample rate [Hz].
    effects : RigEffects, optional
        Rig effects; default none (the ideal plant).
    controller_params : PlantParams, optional
        What the controller believes the plant is (``oracle`` uses it);
        default ``params``. Use it to study model error.
    estimator : RateEstimator, optional
        Default :class:`FilteredDifferentiator`.
    anti_windup : bool
        Conditional integration of the servo while a command saturates.
    actuator_lag : float, optional
        Rotor time constant the controller is told [s] (see
        :class:`SampledController`); default ``effects.rotor_lag`` (a lab
        identifies it); 0: the controller ignores the lag.
    x0 : (4,), optional
        Initial plant state, default at rest at zero; the rotors start at rest.
    seed : int or numpy.random.Generator
        Source of the measurement noise.
    output_dt : float, optional
        Spacing of the returned rows [s], a multiple of ``1/rate``; default every
        sample.
    max_substep : float
        Largest RK4 substep of the plant between samples [s].
    phi_v_limit : float
        The run stops when ``|phi_v|`` reaches this [rad].
    engine : {"auto", "compiled", "reference"}
        The controller's step (see :class:`SampledController`).
    plant : {"gimbal", "paper"}
        The plant model (:mod:`drrs.model`): the physical gimbal (default) or
        the paper's printed equations; a controller given by name is built for it.

    Returns
    -------
    Result
        Rows at the sample instants: true state, rotor speeds acting on the arm,
        ``theta_hat``. ``meta`` holds ``rate``, ``effects`` and, for every
        returned row, the measured angles ``y`` and the command ``w_cmd``.

    Raises
    ------
    ConfigError, CommandError
        For a non-positive rate, duration or step, an ``output_dt`` that is not
        a multiple of the period, or an unsafe initial state or command.

    Notes
    -----
    At sample ``k`` (``t_k = k h``) the encoders are read, the controller
    computes ``w_cmd``, and the command computed ``input_delay`` samples
    earlier is held on the rotors over ``[t_k, t_{k+1})`` (rotors at rest
    before the first command arrives). The plant, with its effects, is
    integrated between samples by :func:`advance_plant`.

    """
    check_arguments(
        params=params,
        controller=controller,
        command=command,
        duration=duration,
        rate=rate,
        effects=effects,
        controller_params=controller_params,
        actuator_lag=actuator_lag,
        x0=x0,
        output_dt=output_dt,
        max_substep=max_substep,
        phi_v_limit=phi_v_limit,
        engine=engine,
        anti_windup=anti_windup,
        plant=plant,
    )
    command = Step() if command is None else command
    effects = RigEffects() if effects is None else effects
    rate = _check_positive("rate", rate, "Hz")
    duration = _check_positive("duration", duration, "seconds")
    max_substep = _check_positive("max_substep", max_substep, "seconds")
    if not (0 < phi_v_limit < math.pi / 2):
        raise ConfigError(
            f"phi_v_limit={phi_v_limit!r} rad must lie in (0, pi/2): the model is singular at pi/2"
        )
    h = 1.0 / rate
    n = round(duration * rate)
    if n < 1:
        raise ConfigError(f"duration={duration} s is shorter than one period at {rate:g} Hz")
    if output_dt is None:
        every = 1
    else:
        output_dt = _check_positive("output_dt", output_dt, "seconds")
        every = max(1, round(output_dt * rate))
        if abs(every * h - output_dt) > 1e-9 * max(1.0, output_dt):
            raise ConfigError(
                f"output_dt={output_dt} s is not a multiple of the sample period {h:g} s; "
                "choose a multiple"
            )
    check_plant(plant)
    ctrl = make_controller(
        controller, params if controller_params is None else controller_params, plant=plant
    )
    x0 = check_start(x0, command, duration, phi_v_limit)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    sc = SampledController(
        ctrl,
        command,
        rate=rate,
        estimator=estimator,
        rotor_limit=effects.rotor_limit,
        anti_windup=anti_windup,
        actuator_lag=effects.rotor_lag if actuator_lag is None else actuator_lag,
        input_delay=effects.input_delay,
        angle_error=angle_error_bound(effects),
        engine=engine,
    )
    theta_p = theta_true(params, plant)
    integrator = PlantIntegrator(params, effects, theta=theta_p, plant=plant, max_step=max_substep)
    s = np.concatenate([x0, np.zeros(2)])
    pending: deque[FloatArray] = deque(np.zeros(2) for _ in range(effects.input_delay))

    def measurement(ss: FloatArray) -> FloatArray:
        y = measure(ss, effects, rng)
        if sc.estimator.measures_rates:
            return np.concatenate([y, ss[2:4]])
        return y

    rows_t: list[float] = []
    rows_x: list[FloatArray] = []
    rows_w: list[FloatArray] = []
    rows_th: list[FloatArray] = []
    rows_y: list[FloatArray] = []
    rows_cmd: list[FloatArray] = []
    status, message = STATUS_OK, f"completed {n * h:g} s at {rate:g} Hz"
    y = measurement(s)
    st = sc.init(y)
    with np.errstate(all="ignore"):
        for k in range(n + 1):
            t = k * h
            if k > 0:
                y = measurement(s)
            w_cmd, st = sc.step(t, y, st)
            if not np.all(np.isfinite(w_cmd)):
                status = STATUS_NONFINITE
                message = f"rotor command stopped being finite at t={t:.4f} s (singular estimate?)"
                break
            if effects.input_delay:
                pending.append(w_cmd)
                w_applied = pending.popleft()
            else:
                w_applied = w_cmd
            if k % every == 0 or k == n:
                rows_t.append(t)
                rows_x.append(s[:4].copy())
                rows_w.append(applied_rotor_speed(s, w_applied, effects))
                rows_th.append(sc.theta_hat(st))
                rows_y.append(np.asarray(y[:2], dtype=float))
                rows_cmd.append(w_cmd)
            if k == n:
                break
            s_new = integrator.advance(s, w_applied, h)
            if not np.all(np.isfinite(s_new)):
                status = STATUS_NONFINITE
                message = f"plant state stopped being finite after t={t:.4f} s"
                break
            s = s_new
            if abs(s[0]) >= phi_v_limit:
                status = STATUS_LIMIT
                message = (
                    f"|phi_v| reached the limit of {math.degrees(phi_v_limit):.1f} deg "
                    f"at t={t + h:.3f} s"
                )
                rows_t.append(t + h)
                rows_x.append(s[:4].copy())
                rows_w.append(applied_rotor_speed(s, w_applied, effects))
                rows_th.append(sc.theta_hat(st))
                rows_y.append(measure(s, effects, rng))
                rows_cmd.append(w_cmd)
                break
    if not rows_t:
        rows_t.append(0.0)
        rows_x.append(s[:4].copy())
        rows_w.append(np.zeros(2))
        rows_th.append(sc.theta_hat(st))
        rows_y.append(np.asarray(y[:2], dtype=float))
        rows_cmd.append(np.zeros(2))
    tt = np.array(rows_t)
    return Result(
        t=tt,
        x=np.array(rows_x),
        omega=np.array(rows_w),
        theta_hat=np.array(rows_th),
        r=command.r_many(tt),
        status=status,
        message=message,
        theta_true=theta_p,
        controller=getattr(ctrl, "name", type(ctrl).__name__),
        command=command.describe(),
        meta={
            "rate": rate,
            "effects": dataclasses.asdict(effects),
            "y": np.array(rows_y),
            "w_cmd": np.array(rows_cmd),
        },
        plant=plant,
    )
