"""The continuous-time controller contract used by the simulator.

A controller is a configured, immutable object (a frozen dataclass: its
settings, and what is derived from them once, at construction); its dynamic
state ``z`` (servo integrator, filters, estimates) is an explicit vector owned
by the caller:

* ``init(x0, command) -> z0``
* ``control(t, x, z, command) -> Omega`` (2,) [rad^2/s^2]
* ``derivative(t, x, z, Omega, command) -> dz``
* ``linear_rates() -> L``: diagonal of the stiff linear part of ``dz`` (zeros
  where there is none), used by the exponential integrator; see
  :meth:`Controller.linear_rates` for exactly what it promises;
* ``theta_hat(z) -> (6,)``: the parameter vector the IOL law is using.

Optional hooks, with defaults on :class:`Controller`:

* ``servo_slice``: the slice of ``z`` holding the servo integrator, frozen by
  the sampled loop's anti-windup (default ``None``: none);
* ``for_sampled_loop(*, rate_noise, actuator_lag, latency, rotor_limit)``: the
  controller's settings for a sampled loop on a rig (default: the controller
  unchanged);
* ``uses_rotor_state``: ``control`` is given the rotors' present input after
  the state (default ``False``);
* ``kernel()``: the description of the controller for the compiled path
  (default ``None``: the compiled path does not cover it).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command
from drrs.control.outer import (
    JERK_STEP,
    jerk_interval,
    outer_v,
    rig_gain,
    servo_gain,
    tracking_gain,
)
from drrs.layout import KernelSpec, RigLaw
from drrs.params import PlantParams

FloatArray = NDArray[np.float64]


class _DefaultServoSlice:
    """The default of ``Controller.servo_slice``; a class or instance attribute overrides it.

    ``None``, except for a controller that carries an :class:`OuterLoop` as
    ``outer`` and declares no ``servo_slice``: its integrator is ``z[0:2]``,
    where the outer loop's ``q`` is kept by convention.
    """

    def __get__(self, obj: object, owner: type | None = None) -> slice | None:
        if obj is not None and isinstance(getattr(obj, "outer", None), OuterLoop):
            return slice(0, 2)
        return None


class Controller(ABC):
    """Abstract base of continuous-time controllers.

    Subclasses define the five methods of the contract and may override the
    optional hooks :attr:`servo_slice`, :meth:`for_sampled_loop` and
    :meth:`kernel`, whose defaults suit a controller without a servo
    integrator, without settings of its own for a sampled loop, and outside
    the compiled path.

    Attributes
    ----------
    name : str
        The controller's name in results.
    servo_slice : slice or None
        The slice of ``z`` holding the servo integrator, which the sampled
        loop freezes while a command saturates (anti-windup); ``None``: none.
        Declared as a class or instance attribute. Default ``None``, except
        for a controller that carries an :class:`OuterLoop` as ``outer``: its
        integrator is ``z[0:2]``, where the outer loop keeps ``q``.
    """

    name: str = "controller"

    if TYPE_CHECKING:
        servo_slice: slice | None
    else:
        servo_slice = _DefaultServoSlice()

    @abstractmethod
    def init(self, x0: FloatArray, command: Command) -> FloatArray:
        """Initial controller state."""

    @abstractmethod
    def control(self, t: float, x: FloatArray, z: FloatArray, command: Command) -> FloatArray:
        """Rotor input ``Omega`` at time ``t``."""

    @abstractmethod
    def derivative(
        self, t: float, x: FloatArray, z: FloatArray, omega_in: FloatArray, command: Command
    ) -> FloatArray:
        """Time derivative of the controller state."""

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
        """:meth:`derivative` between the samples of a sampled loop.

        ``x`` and ``omega_in`` are the newest sample's estimated state and the
        input the rates saw, held; ``x_data`` and ``omega_data`` are the same
        signals replayed one period late through a first-order hold (see
        :mod:`drrs.sampled.controller`, Hold), so that their changes keep
        their timing: what an estimator that regresses the change of the
        rates on the input should be given. The default ignores them.
        """
        return self.derivative(t, x, z, omega_in, command)

    @abstractmethod
    def linear_rates(self) -> FloatArray:
        """Diagonal ``L`` of the stiff linear part of :meth:`derivative`.

        The exponential integrator advances ``dz = L z + N(t, x, z, Omega)``
        treating ``L z`` exactly and ``N`` explicitly, so ``L`` must be:

        * of the shape of ``z``, constant (set by the settings only), and
          ``<= 0`` (stable);
        * exact where it is not zero: ``dz_i = L_i z_i + N_i`` with ``N_i``
          not depending on ``z_i``, so ``d(dz_i)/dz_i = L_i``; or else state
          ``i`` is at rest (``dz_i = 0``, such as an estimate that is not being
          updated), when ``N_i = -L_i z_i`` exactly;
        * zero where there is no such part: ``dz_i`` may then depend on ``z_i``
          in any way.
        """

    @abstractmethod
    def theta_hat(self, z: FloatArray) -> FloatArray:
        """The ``Theta`` (6,) used by the law in state ``z``."""

    # --- optional hooks -------------------------------------------------------------------
    #: True if :meth:`control` needs the rotors' present input: the sampled
    #: loop then passes ``x`` as ``[phi_v, phi_h, dphi_v, dphi_h, Omega_a,
    #: Omega_b]``, the last two the ``Omega`` [rad^2/s^2] of its model of the
    #: lagging rotors at the sample (:meth:`derivative` still gets the 4-state).
    uses_rotor_state: bool = False

    def for_sampled_loop(
        self,
        *,
        rate_noise: float,
        actuator_lag: float,
        latency: float = 0.0,
        rotor_limit: float = math.inf,
    ) -> Controller:
        """The settings of this controller for a sampled loop on a rig.

        :class:`drrs.sampled.SampledController` replaces the controller by what
        this returns, for a loop whose rate estimates carry errors of size
        ``rate_noise`` [rad/s], whose rotors lag by ``actuator_lag`` [s],
        which answers a change of the arm's motion after ``latency`` [s], and
        whose rotor speed commands are clipped at ``rotor_limit`` [rad/s].

        Default: the controller itself, unchanged.
        """
        return self

    def check_assumption(self, params: PlantParams) -> None:
        """Refuse a true plant outside this design's documented assumption.

        A tool that knows the true plant (a Monte-Carlo study, the paper's
        comparison) calls this before running it; the controller itself never
        reads the plant. Raises a :class:`~drrs.errors.DrrsError` naming what
        the plant lacks. Default: no assumption.
        """
        return

    def kernel(self) -> KernelSpec | None:
        """The description of this controller for the compiled path (:mod:`drrs.fast`).

        Default ``None``: the compiled path does not cover this controller,
        which then runs on the reference path. The compiled path covers
        exactly the controllers whose description is not ``None``; a covered
        design describes its own class only, so a subclass (which may change
        any method) is not covered unless it describes itself.
        """
        return None


@dataclass(frozen=True, eq=False, kw_only=True)
class OuterLoop:
    """Integral LQR servo for constant commands, LQR tracking otherwise.

    Its state is the servo integrator ``q`` (2,) (unused, held at 0, while
    tracking, unless ``integral_tracking``).

    Parameters
    ----------
    q_weight, r_weight : float
        LQR weights (``Q = q I``, ``R = r I``).
    lag : float
        Time constant of the rotors [s] the law accounts for (0: none). With a
        lag the law needs ``a``, the acceleration the rotors produce at the
        moment (see :meth:`v`), and uses the gain ``K8`` of
        :func:`drrs.control.outer.rig_gain` on ``[x; a; q]`` (``x`` minus the
        desired state while tracking), with the feedforward
        ``ddr + lag dddr``.
    integral_tracking : bool
        Integrate the tracking error also under a time-varying command
        (``dq = r(t) - y``; gain ``K6``, or ``K8`` with a lag, on
        ``[x - x_d; (a - ddr); q]``), which rejects slowly varying torques the
        law does not model. ``False``: the paper's tracking law.

    Attributes
    ----------
    k6 : (2, 6) the servo gain of :func:`drrs.control.outer.servo_gain`.
    k4 : (2, 4) the tracking gain of :func:`drrs.control.outer.tracking_gain`.
    k8 : (2, 8) the gain with the lag (``None`` without one).

    """

    q_weight: float = 10.0
    r_weight: float = 1.0
    lag: float = 0.0
    integral_tracking: bool = False
    k6: FloatArray = field(init=False, repr=False)
    k4: FloatArray = field(init=False, repr=False)
    k8: FloatArray | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "k6", servo_gain(self.q_weight, self.r_weight))
        object.__setattr__(self, "k4", tracking_gain(self.q_weight, self.r_weight))
        k8 = rig_gain(self.q_weight, self.r_weight, self.lag) if self.lag > 0.0 else None
        object.__setattr__(self, "k8", k8)

    @property
    def paper(self) -> bool:
        """True for the paper's outer loops (no lag, no integral while tracking)."""
        return self.lag == 0.0 and not self.integral_tracking

    def rig_law(self, observer: float = 0.0) -> RigLaw | None:
        """The rig parts of the loop for the compiled path (``None`` for the paper's loops).

        ``observer`` is the bandwidth of the law's disturbance observer
        [rad/s] (0: none).
        """
        if self.paper and observer == 0.0:
            return None
        k8 = np.zeros((2, 8)) if self.k8 is None else np.array(self.k8)
        return RigLaw(float(self.lag), k8, bool(self.integral_tracking), float(observer))

    def v(
        self,
        t: float,
        x: FloatArray,
        q: FloatArray,
        command: Command,
        a: FloatArray | None = None,
        d_hat: FloatArray | None = None,
        dd_hat: FloatArray | None = None,
    ) -> FloatArray:
        """Desired angular acceleration ``v`` (2,) [rad/s^2] (:func:`~drrs.control.outer.outer_v`).

        ``a`` (2,) is the acceleration the rotors produce now [rad/s^2],
        needed with a ``lag`` (and ignored without one). ``d_hat`` (2,), a
        disturbance observer's estimate of the acceleration the model does
        not explain, and ``dd_hat`` (2,), its rate, are taken off ``v`` (see
        :func:`~drrs.control.iol.iol_law`).
        """
        if self.k8 is not None and a is None:
            raise ValueError("an outer loop with a rotor lag needs the rotors' acceleration a")
        constant = bool(command.constant)
        ref = np.zeros((3, 2))
        if not constant:
            ref[0] = command.r(t)
            ref[1] = command.dr(t)
            ref[2] = command.ddr(t)
        ddr_hi = ddr_lo = ref[2]
        span = 1.0
        if self.lag > 0.0 and not constant:
            hi, lo, span = jerk_interval(t, JERK_STEP)
            ddr_hi = np.asarray(command.ddr(hi), dtype=float)
            ddr_lo = np.asarray(command.ddr(lo), dtype=float)
        d = np.zeros(4)
        if d_hat is not None:
            d[0:2] = d_hat
            if dd_hat is not None:
                d[2:4] = dd_hat
        v0, v1 = outer_v(
            np.asarray(x, dtype=float),
            np.asarray(q, dtype=float),
            ref,
            constant,
            self.k6,
            self.k4,
            self.paper and d_hat is None,  # the compiled paper loop's negation (outer_v)
            float(self.lag),
            self.k6 if self.k8 is None else self.k8,
            bool(self.integral_tracking),
            ref[2] if a is None else np.asarray(a, dtype=float),
            ddr_hi,
            ddr_lo,
            span,
            d_hat is not None,
            d,
        )
        return np.array([v0, v1])

    def dq(self, t: float, x: FloatArray, command: Command) -> FloatArray:
        """``dq = r - y`` for constant commands (and while tracking with an integral), else 0."""
        if command.constant or self.integral_tracking:
            return command.r(t) - x[:2]
        return np.zeros(2)
