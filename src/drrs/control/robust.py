"""An adaptive IOL controller that needs neither the geometry nor the scale.

The paper's structure is kept: the IOL law of :mod:`drrs.control.iol`, fed
with an online estimate of ``Theta`` from the paper's filtered data matrices,
closed by the paper's LQR outer loops. Three things change, because the
literal design only works near its own Table 1 (docs/model.md, "What the
paper's own design does"):

1. **Identification phase.** The sign, rotation and scale of ``Theta2`` are
   unknown over decades, so no fixed ``Theta_hat(0)`` can start the IOL law
   safely. The controller first applies a rotating excitation
   ``Omega = A [cos(w t), sin(w t)]`` whose amplitude starts tiny, ``A(0) =
   a_start``, and grows exponentially, ``dA/dt = rho A``, until the measured
   angular rate reaches ``rate_measurable`` (then ``A`` is held), never beyond
   ``a_max``, and shrinks again if an angle leaves ``angle_safe``. The closed
   loop starts once the response has been measurable for ``t_hold`` and the
   estimate has settled on an accepted least-squares solution. On a rig a
   yaw much weaker than the pitch is first made to answer by a pulse
   across the pitch's row (``pulse_ratio``).
2. **Least squares instead of the gradient update.** The estimate follows the
   regularized least-squares solution of the same data matrices
   (:mod:`drrs.estimation.least_squares`), which is invariant under the scale
   of the rotor coefficients and inertias, projected so that ``|Theta1| <= 1``
   and ``Theta2_hat`` stays invertible and well conditioned. It keeps learning
   after the switch, and its forgetting lets it follow a plant that changes
   during the run.
3. **No windup before the switch.** The servo integrator starts only with the
   closed loop.

The law and the regression follow the structure of the plant model it runs
on (``estimator.structure``): by default the physical gimbal, whose
parameters are ``[theta_v, rho, Theta2]`` and whose yaw row is a momentum
balance identified without accelerations (:mod:`drrs.control.iol`,
:mod:`drrs.estimation.least_squares`); or the paper's printed model. The
structure is physics, the same for every rig of the kind; no parameter of the
plant is known.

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
* The run starts at (or near) rest, as all the paper's runs do, at any pose:
  the identification's excursion is bounded about the starting angles, and
  the response is measured as the change of the rates from their starting
  values. On a rig (:meth:`RobustController.for_sampled_loop`) the start may
  be moving: after a warm-up (``t_warm``) a start whose rates are above the
  noise is measured from a baseline of the arm's own motion
  (``moving_rate``).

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

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command
from drrs.control.base import Controller, OuterLoop
from drrs.control.disturbance import DisturbanceObserver
from drrs.control.iol import iol_law
from drrs.control.robust_kind import ROBUST_KIND
from drrs.control.robust_rig import rig_settings
from drrs.control.supervisor import derivative_sc, excitation
from drrs.errors import ConfigError
from drrs.estimation.least_squares import RHO_RIDGE, LeastSquaresEstimator, reciprocal_condition_2x2
from drrs.layout import (
    LEAST_SQUARES_GAINS,
    PLANT,
    ROBUST_GAINS,
    ROBUST_Y,
    ROBUST_Z,
    STRUCTURE_CODES,
    KernelSpec,
)
from drrs.model import accelerations, theta2
from drrs.params import PlantParams

FloatArray = NDArray[np.float64]

#: The registry's entries: ``name -> factory`` of this module.
CONTROLLERS = {"robust": "make_robust"}

# Layout of the controller state: servo q (2), closed-loop clock (1),
# measurable clock (1), log amplitude (1), the state at the start (4), the
# identification's clock (1), the baseline of a moving start (4), then the
# estimator.
# (drrs.layout.ROBUST_Z)
_Q = ROBUST_Z.slice("q")
_RUN = ROBUST_Z.start("run")
_EST = ROBUST_Z.start("est")
_X = PLANT.size  # the plant's state before z in the joint state
_QY = ROBUST_Y.slice("q")
# the estimator's state may be longer than ROBUST_Z's (a rig's torque
# regression); a disturbance observer's state, if any, follows it: see _end


#: The choices of :attr:`RobustController.measure`.
MEASURES = ("combined", "pitch")


def check_geometry(params: PlantParams, *, rcond_min: float = 1e-6) -> None:
    """Refuse a plant whose input matrix is too close to singular for ``robust``.

    Raises
    ------
    ConfigError
        If ``sigma_min / sigma_max`` of ``Theta2`` is below ``rcond_min``.

    Notes
    -----
    This checks the assumption of :class:`RobustController` on a given plant,
    for tools that know the plant (the Monte-Carlo study checks its draws);
    the controller and its factory never read the plant.

    """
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
        Change of the angular rates from their values at the start at which
        the response counts as measurable [rad/s].
    angle_safe : float
        Largest excursion of either angle from its value at the start allowed
        while learning [rad] (the identification works about any starting pose).
    yaw_safe : float or None
        Largest excursion of the yaw while learning [rad], where it differs
        from the pitch's (``None``: ``angle_safe``). The yaw turns freely; only
        the pitch has a stop.
    yaw_rate_safe : float
        With ``measure="pitch"``, the change of the yaw's rate at which the
        response counts as measured as well [rad/s] (the excitation stops
        growing). Where the pitch is much the weaker angle, the excitation
        otherwise grows until the pitch answers while the yaw spins, and the
        gimbal's centrifugal term ``theta_v s c dphi_h^2`` throws the pitch.
        ``inf`` (the default): no such bound; set by :meth:`for_sampled_loop`.
    measure : {"combined", "pitch"}
        Which rate tells that the response is measurable: ``"combined"``,
        the combined change of both angles' rates reaching
        ``rate_measurable``; ``"pitch"``, the pitch's alone, or an angle
        reaching its bound, or the excitation its largest amplitude. When the
        pitch's row of ``Theta2`` is much weaker than the yaw's, the combined
        rate is the yaw's, and the pitch's answer stays below the noise;
        with ``"pitch"`` the excitation goes on growing, the yaw (which turns
        freely) swinging up to ``yaw_safe``, until the pitch answers. Where
        the pitch is the stronger angle it answers first, as before. Set to
        ``"pitch"`` by :meth:`for_sampled_loop` on a rig. With
        ``"pitch"``, from a start at rest (after the warm-up), an angle also
        answers when the amplitude of its swing at the excitation's frequency
        ``w``, ``hypot(dphi - dphi_b, w (phi - phi_b))`` about a baseline
        ``phi_b`` that follows the arm at ``moving_bandwidth``, reaches the
        angle's measurable rate (the yaw's: ``yaw_rate_safe``). The rate of a
        swing passes its threshold only at its peaks, twice a turn, while the
        excitation grows by ``exp(rho pi / w)`` between two (about 9 times on
        the Aero 2 at 500 Hz); its amplitude passes it at once.
    t_hold : float
        Time the response must have been measurable before the loop closes [s].
    pulse_ratio : float
        Where the pitch's row of ``Theta2_hat`` is at least this many times
        the yaw's (by norm) once the response has been measurable for
        ``t_hold``, the identification ends with a pulse across the pitch's
        row: ``Omega = a_p sin(w tau) n``, ``tau`` the time since ``t_hold``,
        ``n`` the unit vector normal to the pitch's row (which, by the
        estimate, leaves the pitch alone) and ``a_p = min(a_max, pulse_gain
        ratio a)``, until the loop closes, which is then no earlier than half
        a turn (``pi / w``) after ``t_hold`` (and ``pulse_quiet``). A yaw that
        weak barely answers the rotating input, whose growth the pitch stops,
        and its row is left in the noise; the pulse makes it answer, and what
        it moves of the pitch corrects the pitch's row. Where there is no
        estimate yet once ``t_hold`` has passed (the yaw's answer below the
        noise leaves no solution with an invertible ``Theta2``), the pulse
        goes across the pitch row's own least-squares solution, with the
        ratio ``pulse_ratio`` (:func:`drrs.control.supervisor.pitch_row`).
        ``inf`` (the default): no pulse; set by :meth:`for_sampled_loop` on a
        rig.
        (A pulse across the yaw's row, where the pitch is the weak angle, was
        measured worse.)
    pulse_gain : float
        Amplitude of the pulse per unit of the row ratio and of the rotating
        input's amplitude ``a`` [-]. Where there is an estimate, the pulse is
        also at most ``yaw_rate_safe w / |h|`` (``h`` the yaw's row of
        ``Theta2_hat``), which by the estimate swings the yaw at its rate
        bound.
    pulse_hold : float
        Bandwidth ``w_c`` [rad/s] of a hold of the pitch during the pulse: the
        input ``p_hat v_p / |p_hat|^2`` along the estimated pitch row, ``v_p =
        -w_c^2 (phi_v - phi_v0) - 2 w_c dphi_v`` (``phi_v0`` the starting pitch),
        is added to the pulse. The rotors do not keep the pulse's direction
        exactly, and a pitch hundreds of times the stronger angle feels what
        leaks into its row. 0 (the default): none; set by
        :meth:`for_sampled_loop`.
    pulse_quiet : float
        Quiet start of the pulse [s]: for this long after ``t_hold`` the pulse
        is 0 (the pitch's hold, if any, acting alone), then ``Omega = a_p
        sin(w (tau - pulse_quiet)) n``, and the loop closes no earlier than
        ``pulse_quiet + pi / w`` after ``t_hold``. Lagging rotors keep the
        direction of a pulse whose speeds all follow one time function from
        rest, ``w_i = c_i f(t)``, exactly; spinning at the rotating input's
        speeds when it starts, they add to it, for a few time constants, an
        input along the pitch's row that a pitch hundreds of times the
        stronger angle feels. 0 (the default): none; set by
        :meth:`for_sampled_loop`.
    t_warm : float
        Warm-up [s]: for this long after the start no response and no bound
        counts, and the starting state follows the measured one (at
        ``WARM_TRACKING / t_warm``,
        :data:`drrs.control.supervisor.WARM_TRACKING`), so that it is the state the rate
        estimates have settled on, not the first sample's. 0 (the default):
        the state at the start itself, exact in continuous time. Set by
        :meth:`for_sampled_loop` to the loop's latency, whose rate filter
        starts from zero.
    moving_rate : float
        A start is *moving* when either rate of the starting state (after
        the warm-up) is at least this [rad/s]; the response and the
        excursion are then measured from a baseline that follows the arm's
        own motion (``moving_bandwidth``) instead of the starting state.
        ``inf`` (the default): never. Set by :meth:`for_sampled_loop` to the
        rate estimates' noise (at least its floor,
        :data:`drrs.control.robust_rig.RIG_RATE_NOISE_FLOOR`).
    moving_bandwidth : float
        Bandwidth [rad/s] of a moving start's baseline, a first-order
        low-pass of the state: the arm's own swing (gravity, the start's
        rates), slower than the excitation, is left out of the response.
    settle_tol : float
        Relative distance of ``Theta2_hat`` from the least-squares solution
        below which the loop may close [-].
    q_weight, r_weight : float
        LQR weights of the outer loop.
    noise_energy : float
        Dead zone of closed-loop learning [(rad/s)^2 s]: after the loop
        closes, each row of the estimate (pitch, yaw) moves only while the
        energy ``E`` of that row's filtered output is at least this. With noise-free data (0, the
        default) it always learns, which lets the estimate follow a plant that
        changes; with noisy measurements the closed-loop data are correlated
        with the noise through the feedback, which biases least squares
        (Ljung, 1999, ch. 13), so learning pauses while the signals are not
        well above the noise (the dead zone of Ioannou and Sun, 1996,
        ch. 8). Set by :meth:`for_sampled_loop`.
    lag : float
        Time constant of the rotors the closed-loop law accounts for [s]
        (:class:`~drrs.control.base.OuterLoop`); set by :meth:`for_sampled_loop`.
    integral_tracking : bool
        Integral action also under a time-varying command; set by
        :meth:`for_sampled_loop`.
    disturbance_bandwidth : float
        Bandwidth [rad/s] of a
        :class:`~drrs.control.disturbance.DisturbanceObserver` on the estimated
        model (0: none), whose state follows the estimator's in ``z``; set by
        :meth:`for_sampled_loop`.

    """

    estimator: LeastSquaresEstimator = field(default_factory=LeastSquaresEstimator)
    a_start: float = 1e-2
    a_max: float = 1e9
    rho: float = 6.0 * math.log(10.0) / 0.1
    frequency: float = 40.0
    rate_measurable: float = 4e-3
    angle_safe: float = 0.1
    yaw_safe: float | None = None
    yaw_rate_safe: float = math.inf
    measure: str = "combined"
    t_hold: float = 0.02
    pulse_ratio: float = math.inf
    pulse_gain: float = 16.0
    pulse_hold: float = 0.0
    pulse_quiet: float = 0.0
    t_warm: float = 0.0
    moving_rate: float = math.inf
    moving_bandwidth: float = 2.5
    settle_tol: float = 1e-2
    q_weight: float = 10.0
    r_weight: float = 1.0
    noise_energy: float = 0.0
    lag: float = 0.0
    integral_tracking: bool = False
    disturbance_bandwidth: float = 0.0
    name: str = field(default="robust", init=False)
    outer: OuterLoop = field(init=False, repr=False, compare=False)
    observer: DisturbanceObserver | None = field(init=False, repr=False, compare=False)

    servo_slice = slice(0, 2)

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
            "pulse_gain",
        ):
            v = getattr(self, fname)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{fname}={v!r} must be positive and finite")
        ys = self.yaw_safe
        if ys is not None and not (isinstance(ys, (int, float)) and math.isfinite(ys) and ys > 0):
            raise ConfigError(f"yaw_safe={ys!r} must be positive and finite, or None")
        pr = self.pulse_ratio
        if not (isinstance(pr, (int, float)) and not math.isnan(pr) and pr > 1):
            raise ConfigError(f"pulse_ratio={pr!r} must exceed 1 (inf: no pulse)")
        for fname in ("t_warm", "moving_bandwidth", "pulse_hold", "pulse_quiet"):
            v = getattr(self, fname)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"{fname}={v!r} must be >= 0 and finite")
        for fname, off in (("yaw_rate_safe", "no bound"), ("moving_rate", "never a moving start")):
            v = getattr(self, fname)
            if not (isinstance(v, (int, float)) and not math.isnan(v) and v > 0):
                raise ConfigError(f"{fname}={v!r} must be positive (inf: {off})")
        if math.isfinite(self.moving_rate) and not self.moving_bandwidth > 0:
            raise ConfigError(
                "moving_bandwidth must be positive where moving_rate is finite "
                "(the baseline of a moving start follows the arm at it)"
            )
        if self.measure not in MEASURES:
            raise ConfigError(f"measure={self.measure!r} must be one of {', '.join(MEASURES)}")
        if not (math.isfinite(self.noise_energy) and self.noise_energy >= 0):
            raise ConfigError(f"noise_energy={self.noise_energy!r} must be >= 0 and finite")
        if self.a_max <= self.a_start:
            raise ConfigError("a_max must exceed a_start")
        if not (math.isfinite(self.lag) and self.lag >= 0):
            raise ConfigError(f"lag={self.lag!r} must be >= 0 seconds and finite")
        bw = self.disturbance_bandwidth
        observer = DisturbanceObserver(bw) if bw > 0.0 else None
        object.__setattr__(self, "observer", observer)

        object.__setattr__(
            self,
            "outer",
            OuterLoop(
                q_weight=self.q_weight,
                r_weight=self.r_weight,
                lag=self.lag,
                integral_tracking=self.integral_tracking,
            ),
        )

    @property
    def yaw_bound(self) -> float:
        """The yaw's bound while learning [rad]: ``yaw_safe``, or ``angle_safe``."""
        return self.angle_safe if self.yaw_safe is None else float(self.yaw_safe)

    @property
    def uses_rotor_state(self) -> bool:  # type: ignore[override]
        """With a rotor ``lag`` the closed-loop law needs the rotors' present input."""
        return self.lag > 0.0

    @property
    def _end(self) -> int:
        """End of the estimator's state in ``z``."""
        return _EST + self.estimator.n_states

    @property
    def structure(self) -> str:
        """The plant model the law and the estimator assume (``estimator.structure``)."""
        return self.estimator.structure

    def for_sampled_loop(
        self,
        *,
        rate_noise: float,
        actuator_lag: float,
        latency: float = 0.0,
        rotor_limit: float = math.inf,
    ) -> RobustController:
        """The settings of this controller for a sampled loop on a rig.

        The rig's rules, and why each is what it is, are
        :func:`drrs.control.robust_rig.rig_settings`; unchanged for exact
        measurements, rotors without lag and no latency (a continuous loop).
        """
        changes = rig_settings(
            self,
            rate_noise=rate_noise,
            actuator_lag=actuator_lag,
            latency=latency,
            rotor_limit=rotor_limit,
        )
        return dataclasses.replace(self, **changes) if changes else self  # type: ignore[arg-type]

    # --- contract -----------------------------------------------------------------------
    def init(self, x0: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        head = np.array([0.0, 0.0, 0.0, 0.0, math.log(self.a_start), *x0[:4], 0.0, *x0[:4]])
        parts = [head, self.estimator.init(np.zeros(6), x0[2:4], float(x0[0]))]
        if self.observer is not None:
            parts.append(self.observer.init(x0))
        return np.concatenate(parts)

    @staticmethod
    def closed(z: FloatArray) -> bool:
        """True once the identification phase is over."""
        return bool(z[_RUN] > 0.0)

    def control(self, t: float, x: FloatArray, z: FloatArray, command: Command) -> FloatArray:  # noqa: D102
        if z[_RUN] > 0.0:
            theta = self.estimator.theta(z[_EST : self._end])
            if self.observer is None:
                return iol_law(self.outer, t, x, z[_Q], command, theta, self.structure)
            d_hat, dd_hat = self.observer.estimate(z[self._end : self._end + self.observer.size])
            return iol_law(self.outer, t, x, z[_Q], command, theta, self.structure, d_hat, dd_hat)
        return self.excitation(t, z, x)

    def excitation(self, t: float, z: FloatArray, x: FloatArray | None = None) -> FloatArray:
        """Rotor input ``Omega`` of the identification phase at ``t`` in state ``z``.

        A rotating input ``a [cos wt, sin wt]`` of the amplitude ``a`` set by the
        state's log amplitude, capped at ``a_max``, or the pulse across the
        pitch's row (``pulse_ratio``) with the pitch's hold (``pulse_hold``) at
        the plant state ``x`` (at rest at 0 if not given): the kernel
        :func:`drrs.control.supervisor.excitation`.
        """
        om = np.empty(2)
        excitation(float(t), self._joint(z, np.zeros(4) if x is None else x), self.gains, om)
        return om

    def derivative(  # noqa: D102
        self, t: float, x: FloatArray, z: FloatArray, omega_in: FloatArray, command: Command
    ) -> FloatArray:
        return self.sampled_derivative(t, x, z, omega_in, command, x, omega_in)

    def sampled_derivative(
        self,
        t: float,
        x: FloatArray,
        z: FloatArray,
        omega_in: FloatArray,
        command: Command,
        x_data: FloatArray,
        omega_data: FloatArray,
    ) -> FloatArray:
        """``dz/dt`` by the kernel :func:`drrs.control.supervisor.derivative_sc`.

        The servo and the observer on the newest sample ``x``, ``omega_in``;
        the estimator and the identification's measurements on the replayed
        hold ``x_data``, ``omega_data`` (:meth:`Controller.sampled_derivative`).
        """
        y = self._joint(z, x_data)
        out = np.zeros(y.size)
        out[_QY] = self.outer.dq(t, x, command)  # zeroed by the kernel while the loop is open
        om = np.array([float(omega_data[0]), float(omega_data[1])])
        derivative_sc(y, om, self.gains, out, math.sin(y[0]), math.cos(y[0]))
        dz = out[_X:]
        if self.observer is not None:
            est = z[_EST : self._end]
            a = accelerations(x, omega_in, self.estimator.theta(est), self.structure)
            ob = z[self._end : self._end + self.observer.size]
            dz[self._end : self._end + self.observer.size] = self.observer.derivative(x, ob, a)
        return dz

    def _joint(self, z: FloatArray, x: FloatArray) -> FloatArray:
        """The joint state ``[x, z]`` the kernels read (:data:`~drrs.layout.ROBUST_Y`)."""
        y = np.empty(_X + z.size)
        y[:_X] = x[:_X]
        y[_X:] = z
        return y

    @cached_property
    def gains(self) -> FloatArray:
        """The settings in the kernels' layout :data:`~drrs.layout.ROBUST_GAINS`."""
        e = self.estimator
        return ROBUST_GAINS.pack(
            {
                **{name: getattr(e, name) for name in LEAST_SQUARES_GAINS},
                "log_a_max": math.log(self.a_max),
                "rho": self.rho,
                "frequency": self.frequency,
                "rate_measurable": self.rate_measurable,
                "angle_safe": self.angle_safe,
                "yaw_safe": self.yaw_bound,
                "yaw_rate_safe": float(self.yaw_rate_safe),
                "measure_pitch": float(self.measure == "pitch"),
                "t_hold": self.t_hold,
                "settle_tol": self.settle_tol,
                "noise_energy": self.noise_energy,
                "structure": STRUCTURE_CODES[self.structure],
                "rho_ridge": RHO_RIDGE,
                "torques": float(e.torques),
                "pulse_ratio": float(self.pulse_ratio),
                "pulse_gain": self.pulse_gain,
                "pulse_hold": self.pulse_hold,
                "pulse_quiet": self.pulse_quiet,
                "t_warm": self.t_warm,
                "moving_rate": float(self.moving_rate),
                "moving_bandwidth": self.moving_bandwidth,
            }
        )

    def linear_rates(self) -> FloatArray:  # noqa: D102
        rates = [np.zeros(_EST), self.estimator.linear_rates()]
        if self.observer is not None:
            rates.append(self.observer.linear_rates())
        return np.concatenate(rates)

    def theta_hat(self, z: FloatArray) -> FloatArray:  # noqa: D102
        return self.estimator.theta(z[_EST : self._end])

    def check_assumption(self, params: PlantParams) -> None:
        """A non-degenerate rotor geometry (:func:`check_geometry` at its ``rcond_min``)."""
        check_geometry(params, rcond_min=self.estimator.rcond_min)

    def kernel(self) -> KernelSpec | None:
        """The compiled ``robust`` (this class only: a subclass describes itself).

        Its rig law (a rotor lag, integral tracking, a disturbance observer)
        runs in the compiled sampled step only.
        """
        if type(self) is not RobustController:
            return None
        gains = self.gains.copy()
        o = self.outer
        rig = o.rig_law(self.disturbance_bandwidth)
        return KernelSpec(ROBUST_KIND.name, self.structure, gains, np.zeros(6), o.k6, o.k4, rig)


def make_robust(params: PlantParams, plant: str = "gimbal") -> RobustController:
    """Registry factory for a run on ``plant`` (the model's structure, not its parameters).

    Neither the controller nor its factory reads the plant's parameters;
    whether a plant lies within the controller's assumption is for a tool that
    knows the plant to check (:func:`check_geometry`).
    """
    return RobustController(estimator=LeastSquaresEstimator(structure=plant))
