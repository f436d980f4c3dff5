"""The sampled-data controller: a continuous-time law run at a fixed rate from encoder angles.

:class:`SampledController` wraps any :class:`~drrs.control.base.Controller`;
one :meth:`SampledController.step` per sample estimates the state from the
angles (:mod:`drrs.sampled.rates`), computes the rotor speed command, and
advances the law's state ``z`` over the period by one ETDRK4 step. Its state
between samples is a :class:`~drrs.sampled.state.SampledState`. The compiled form of the same
step lives in :mod:`drrs.fast.sampled_step`.

Measured intervals
------------------
``step(t, y, state)`` takes ``t`` as the measured time of the sample. The
interval since the previous sample, ``dt = t - state.t_prev``, is what the
rate estimator is updated over, and what ``z`` and the actuator-lag model
are advanced over, so a late sample (the host stalled the process) or an
early one (the loop catching up) is integrated over the time that actually
passed, with the inputs that were actually held.

The time of the *next* sample is not known when a command is computed, so
each step advances ``z`` and the lag model over the nominal period ``h`` (a
prediction for a sample on time) and keeps where it started: ``z_start``,
``w_start``, the command acting, ``x_hat`` and the saturation flag. The next
step measures ``dt``: if it is the period (within :data:`INTERVAL_TOLERANCE`
of ``h``, far below a clock's resolution), the prediction is the state at
that sample; otherwise the advance is redone from the kept start over ``dt``,
in ``m = max(1, round(dt / h))`` equal ETDRK4 steps (none longer than 1.5
periods, so a long gap is integrated as accurately as the nominal steps; their
coefficients come from :func:`~drrs.integrators.direct_coefficients`, a few
operations per distinct rate, while the period's are built once). This is
exact for the measured interval and causal (it uses nothing the loop did not
have), and on time it is today's step operation for operation: a loop whose
samples are all on time gives the same commands and states bit for bit. A
late sample costs one more advance (the discarded prediction), nothing on time.

Hold
----
Between two samples the law's state ``z`` is integrated on signals known
only at the samples: the estimated state and the input the rate estimate saw
(:meth:`RateEstimator.filter_input`). The servo integrator and a disturbance
observer are given the newest sample, held. An estimator regresses the change
of the rates on the input, and for it both are reconstructed alike
(:meth:`~drrs.control.base.Controller.sampled_derivative`): over the period
after ``t_k`` the state goes linearly from ``x_hat(t_(k-1))`` to
``x_hat(t_k)`` and the input from its value at ``t_(k-1)`` to its value at
``t_k``, the interval before replayed one period late (a first-order hold,
exact for signals linear over the period, with the same delay for both).
Holding the newest sample instead reconstructs each signal with an error of
the order of its change over a period, the size of the changes the estimator
regresses: on plants whose yaw inertia changes a hundredfold with the pitch
(``rho = J1/J3 ~ 100``) ``rho_hat`` then settled at a third of ``rho`` at
500 Hz. An estimator whose input is the period's own held value
(``smooth_input = False``, e.g. :class:`MeasuredRates`) keeps it held while
the state ramps. The law itself acts on the newest sample.

Command rate
------------
The law compares the estimated rates with the command's rate ``dr``. A rate
filter reports the arm's rate late (about ``dphi(t - tau)``), so against the
exact ``dr(t)`` the tracking error obeys ``e'' + K_d e'(t - tau) + K_p e =
K_d (dr(t) - dr(t - tau))``: a forcing of about ``K_d tau ddr`` that a
time-varying command keeps up (0.005 rad RMS in the pitch of the paper's
harmonic on the Aero 2 at 500 Hz without effects, where exact rates give
1e-5; 0.00014 with this option). With
``command_rate="filtered"`` the command's angles pass through a second
instance of the same rate estimator, started at rest like the first, and the
law is given its rate ``dr_f``, as late as the measured one: the forcing
goes, and the feedback path, so the loop's poles, are unchanged. It applies
to commands that are not ``constant`` (a step's or a piecewise-constant
command's jumps would come out of the filter as spikes of rate, and their
``dr`` is 0) and to estimators that report a delayed rate
(:meth:`RateEstimator.delay` > 0); the state update and the identification
are not affected.

A time that does not increase is a :class:`~drrs.errors.ConfigError`, and so
is an interval longer than :data:`MAX_INTERVAL_PERIODS` periods
(``max_interval``): over such a gap the arm moved far from the held
estimate, and the controller's state can no longer be trusted; a loop that
stalls that long must stop (:func:`drrs.rig.run_realtime` trips on it).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from drrs.checks import check_positive
from drrs.commands import Command
from drrs.control.base import Controller
from drrs.errors import ConfigError
from drrs.integrators import ETDRK4Coefficients, direct_coefficients, etdrk4_step
from drrs.model import p, rotor_speed
from drrs.sampled.rates import FilteredDifferentiator, RateEstimator
from drrs.sampled.state import SampledState as SampledState

if TYPE_CHECKING:
    from drrs.fast.sampled_step import FastState, _CompiledStep

FloatArray = NDArray[np.float64]

#: Default sample rate of a rig loop [Hz] (Quanser examples).
DEFAULT_RATE = 500.0

#: An interval within this fraction of the period is the period (2 ns at 500 Hz).
INTERVAL_TOLERANCE = 1e-6

#: Longest interval between samples a :class:`SampledController` bridges [periods].
MAX_INTERVAL_PERIODS = 50


#: Engines of :class:`SampledController`'s step.
ENGINES = ("auto", "compiled", "reference")
#: What the law is given as the command's rate (see the module's Command rate).
COMMAND_RATES = ("exact", "filtered")


class _FilteredRate:
    """``command`` with its rate at ``t`` replaced by ``dr_f`` (the law's view of it)."""

    def __init__(self, command: Command, t: float, dr_f: FloatArray) -> None:
        self._command, self._t, self._dr_f = command, t, dr_f

    def dr(self, t: float) -> FloatArray:
        return self._dr_f.copy() if t == self._t else self._command.dr(t)

    def __getattr__(self, name: str) -> object:
        return getattr(self._command, name)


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
        Limit of the rotor speed command [rad/s] (``inf``: none). A command
        past it is scaled down as a whole (both speeds by ``limit / peak``,
        so ``Omega`` keeps its direction and the moments their balance), not
        clipped rotor by rotor: on a plant whose pitch responds far more than
        its yaw, clipping one rotor of a yaw command leaves a pitch moment
        that throws the arm to the pitch limit.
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
    command_rate : {"exact", "filtered"}
        The command's rate the law compares the estimated rates with:
        ``"exact"`` (default) the command's own ``dr``, ``"filtered"`` the
        command's angles through the same rate estimator, as late as the
        measured rates (see the module's Command rate).
    engine : {"auto", "compiled", "reference"}
        ``"compiled"``: the numba step of :mod:`drrs.fast.sampled_kernels`,
        for the loops :func:`compiled_step_supported` covers (else a
        :class:`~drrs.errors.ConfigError`); ``"reference"``: the Python step;
        ``"auto"`` (default): compiled where covered. The two are tested
        equal; the chosen one is :attr:`engine`.

    Notes
    -----
    ``init(y0) -> state``; ``step(t, y, state) -> (w_cmd, state)`` with ``t``
    the measured time of the sample [s] and ``w_cmd`` the rotor speed command
    (2,) [rad/s], to be held until the next sample (see the module's Measured
    intervals; ``max_interval`` is the longest interval bridged [s]). A
    non-finite ``Omega`` (singular estimate) is returned as a non-finite
    command, for the caller's supervisor to act on.

    The controller is replaced by what its ``for_sampled_loop(*, rate_noise,
    actuator_lag, latency, rotor_limit)`` returns (by default itself): its
    settings for a loop whose rate estimates carry errors of size
    ``rate_noise`` [rad/s] (the rate estimator's
    :meth:`RateEstimator.rate_noise` of ``angle_error``), whose rotors lag by
    ``actuator_lag`` [s], which answers a change of the arm's motion after
    ``latency = (input_delay + 1) h + delay + actuator_lag`` [s] (``delay``
    being the rate estimator's :meth:`RateEstimator.delay`; the rotors reach
    a new speed ``actuator_lag`` late), and whose commands are clipped at
    ``rotor_limit``. ``robust`` uses it to set its identification above the
    noise, within the rotors' bandwidth and limit; ``robust`` and ``oracle``
    put the lag in their law.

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
        command_rate: str = "exact",
        engine: str = "auto",
    ) -> None:
        if engine not in ENGINES:
            raise ConfigError(f"engine={engine!r} must be one of {', '.join(ENGINES)}")
        if command_rate not in COMMAND_RATES:
            raise ConfigError(
                f"command_rate={command_rate!r} must be one of {', '.join(COMMAND_RATES)}"
            )
        self.command_rate = command_rate
        self.command = command
        self.rate = check_positive("rate", rate, "Hz")
        self.h = 1.0 / self.rate
        self.max_interval = MAX_INTERVAL_PERIODS * self.h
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
            latency=(self.input_delay + 1) * self.h
            + float(self.estimator.delay())
            + float(actuator_lag),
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
        #: Whether the law is given the filtered command rate (see the module's Command rate).
        self.filters_command = (
            command_rate == "filtered"
            and not command.constant
            and float(self.estimator.delay()) > 0.0
        )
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
        # the command filter starts at the first sample (step); its state's place is kept
        command_est = self.estimator.init(np.zeros(2), self.h) if self.filters_command else None
        return SampledState(
            command_est=command_est,
            est=self.estimator.init(y0, self.h),
            z=z0,
            x_hat=x0,
            omega=np.zeros(2),
            saturated=False,
            k=0,
            pending=tuple(np.zeros(2) for _ in range(self.input_delay)),
            z_start=z0.copy(),
            x_from=x0.copy(),
        )

    def interval(self, t: float, t_prev: float | None, k: int) -> float | None:
        """The interval [s] a sample at ``t`` is integrated over (``None``: the first).

        ``t_prev`` and ``k`` are those of the state it is taken in. An
        interval within :data:`INTERVAL_TOLERANCE` of the period is the period
        itself; a state that has taken samples but knows no time is on time.

        Raises
        ------
        ConfigError
            If ``t`` is not finite, not after ``t_prev``, or more than
            ``max_interval`` after it.

        """
        t = float(t)
        if not math.isfinite(t):
            raise ConfigError(f"sample time t={t!r} must be a finite number of seconds")
        if k == 0:
            return None
        if t_prev is None:
            return self.h
        dt = t - t_prev
        if not dt > 0.0:
            raise ConfigError(
                f"sample time t={t!r} s does not come after the previous sample's "
                f"t={t_prev!r} s: sample times must increase"
            )
        if dt > self.max_interval:
            raise ConfigError(
                f"{1e3 * dt:.1f} ms since the previous sample (t={t_prev!r} s), more than "
                f"{MAX_INTERVAL_PERIODS} periods ({1e3 * self.max_interval:g} ms): the "
                "controller cannot bridge such a gap; stop the loop and start again"
            )
        if abs(dt - self.h) <= INTERVAL_TOLERANCE * self.h:
            return self.h
        return dt

    def _advance(
        self,
        t0: float,
        dt: float,
        z: FloatArray,
        x_from: FloatArray,
        x_hat: FloatArray,
        w0: FloatArray,
        w_act: FloatArray,
        freeze: slice | None,
        seen_from: FloatArray,
        seen: FloatArray,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``z`` and the lag model from ``t0`` over ``dt``, the command ``w_act`` held.

        The state update is given ``x_hat`` and ``seen`` (the last period's
        input through the rates' low-pass) held, and for its data the state
        going from ``x_from`` to ``x_hat`` and the input from ``seen_from``
        to ``seen``, linearly over the interval
        (:meth:`~drrs.control.base.Controller.sampled_derivative`, the
        module's Hold). In ``max(1, round(dt / h))`` equal
        steps; returns ``(z, w_model, omega_c)`` at ``t0 + dt``, ``omega_c``
        being the mean ``Omega`` the rotors gave over the whole interval.
        """
        ctrl, cmd, rates = self.controller, self.command, self._rates
        m = max(1, round(dt / self.h))
        hs = dt / m
        co = self._co if hs == self.h else direct_coefficients(rates, hs)
        if self.actuator_lag > 0:
            # tau dw = w_act - w over the interval, exactly: end value and mean.
            decay = math.exp(-dt / self.actuator_lag)
            gap = w0 - w_act
            w_model = w_act + gap * decay
            omega_c = p(w_act + gap * (self.actuator_lag / dt) * (1.0 - decay))
        else:
            w_model = w_act
            omega_c = p(w_act)
        if not z.size:
            return z, w_model, omega_c

        dx = x_hat - x_from
        du = seen - seen_from

        def nonlinear(tt: float, zz: FloatArray) -> FloatArray:
            a = (tt - t0) / dt
            x, u = x_from + a * dx, seen_from + a * du
            dz = np.asarray(ctrl.sampled_derivative(tt, x_hat, zz, seen, cmd, x, u), dtype=float)
            dz -= rates * zz
            if freeze is not None:
                dz[freeze] = 0.0
            return dz

        for j in range(m):
            z = etdrk4_step(nonlinear, t0 + j * hs, z, hs, co)[0]
        return z, w_model, omega_c

    def step(self, t: float, y: FloatArray, state: SampledState) -> tuple[FloatArray, SampledState]:
        """One sample: bring ``z`` to ``t``, estimate, command, and advance ``z`` to ``t + h``.

        Parameters
        ----------
        t : float
            Measured time of the sample [s]; the interval since the previous
            sample is the one integrated over (the module's Measured intervals).
        y : array (2,)
            Measured angles [rad] ((4,) state for :class:`MeasuredRates`).
        state : SampledState
            From :meth:`init` or the previous :meth:`step`.

        Returns
        -------
        (w_cmd (2,) [rad/s], state)

        Raises
        ------
        ConfigError
            For a time that does not increase or a gap longer than
            ``max_interval`` (:meth:`interval`).

        """
        dt = self.interval(t, state.t_prev, state.k)
        t = float(t)
        if self._kernel is not None:
            return self._kernel.step(t, dt, y, state)
        ctrl, cmd = self.controller, self.command
        z, w_model = state.z, state.w_model
        if dt is None:
            # The first sample starts the estimator (plant assumed at rest).
            y = np.asarray(y, dtype=float)
            est = self.estimator.init(y, self.h)
            x_hat = y.copy() if self.estimator.measures_rates else np.array([y[0], y[1], 0.0, 0.0])
            omega_seen = np.zeros(2)  # the rotors were at rest
            x_from, seen_from = x_hat, omega_seen
        else:
            x_from, seen_from = state.x_hat, state.omega_seen
            omega_last = state.omega
            if dt != self.h and state.t_prev is not None:
                # Not on time: redo the last advance over the measured interval.
                held = self.servo_slice if (state.saturated and self.anti_windup) else None
                z, w_model, omega_last = self._advance(
                    state.t_prev,
                    dt,
                    state.z_start,
                    state.x_from,
                    state.x_hat,
                    state.w_start,
                    state.w_act,
                    held,
                    state.seen_from,
                    state.omega_seen,
                )
            x_hat, est = self.estimator.update(state.est, y, dt)
            # the input of the last period through the rates' low-pass, as the
            # estimated rates see it (the state update regresses one on the other)
            omega_seen, est = self.estimator.filter_input(est, omega_last, dt)
            if not self.estimator.smooth_input:
                seen_from = omega_seen  # the period's own input, held (the module's Hold)
        x_law = np.concatenate([x_hat, p(w_model)]) if ctrl.uses_rotor_state else x_hat
        command_est = state.command_est
        law_cmd: Command = cmd
        if self.filters_command:
            r_now = np.asarray(cmd.r(t), dtype=float)
            if dt is None or command_est is None:  # started at rest, as the arm's rates
                command_est = self.estimator.init(r_now, self.h)
                dr_f = np.zeros(2)
            else:
                r_hat, command_est = self.estimator.update(command_est, r_now, dt)
                dr_f = np.asarray(r_hat[2:4], dtype=float)
            law_cmd = _FilteredRate(cmd, t, dr_f)  # type: ignore[assignment]
        omega = np.asarray(ctrl.control(t, x_law, z, law_cmd), dtype=float)
        if not np.all(np.isfinite(omega)):
            bad = np.full(2, math.nan)
            return bad, dataclasses.replace(
                state,
                command_est=command_est,
                est=est,
                x_hat=x_hat,
                k=state.k + 1,
                z=z,
                z_start=z,
                w_model=w_model,
                w_start=w_model,
                x_from=x_from,
                t_prev=t,
            )
        w_unsat = rotor_speed(omega)
        peak = float(np.max(np.abs(w_unsat)))
        saturated = peak > self.rotor_limit
        # past the limit both speeds are scaled by limit / peak: Omega keeps its
        # direction, so the law's balance of pitch and yaw moments is kept
        w_cmd = w_unsat * (self.rotor_limit / peak) if saturated else w_unsat
        if state.pending:
            w_act, pending = state.pending[0], (*state.pending[1:], w_cmd)
        else:
            w_act, pending = w_cmd, ()
        freeze = self.servo_slice if (saturated and self.anti_windup) else None
        z_new, w_next, omega_c = self._advance(
            t, self.h, z, x_from, x_hat, w_model, w_act, freeze, seen_from, omega_seen
        )
        return w_cmd, SampledState(
            est=est,
            z=z_new,
            x_hat=x_hat,
            omega=omega_c,
            saturated=saturated,
            k=state.k + 1,
            w_model=w_next,
            pending=pending,
            t_prev=t,
            z_start=z,
            w_start=w_model,
            w_act=w_act,
            omega_seen=omega_seen,
            x_from=x_from,
            seen_from=seen_from,
            command_est=command_est,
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
        dt = self.interval(t, fs.t_prev, fs.k)
        return self._kernel.step_fast(float(t), dt, y, fs)

    def theta_hat(self, state: SampledState) -> FloatArray:
        """The ``Theta`` (6,) the law is using in ``state``."""
        return np.asarray(self.controller.theta_hat(state.z), dtype=float)
