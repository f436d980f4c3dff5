"""Closed-loop simulation of plant and continuous-time controller.

The joint state ``y = [x (4), z (controller)]`` is advanced by the exponential
Runge-Kutta scheme of :mod:`drrs.integrators` (Hochbruck and Ostermann's
fourth-order scheme), which integrates the stiff linear filters of the
estimator exactly, over base intervals ``dt`` whose steps are halved where the
embedded error estimate on the plant state misses its tolerance. The run stops early, with a clear
``status``, when ``|phi_v|`` reaches ``phi_v_limit`` (the Euler-angle model is
singular at 90 deg) or when any value stops being finite; rows after the stop
are never produced, so a :class:`Result` holds no NaN.

The recording, the status rules and :class:`Result` are shared with the
sampled loop (:mod:`drrs.result`, which also writes a run's CSV; the files are
read back by :mod:`drrs.runio`). Both are re-exported here under their former names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from drrs.atomic import write_csv_atomic as write_csv_atomic
from drrs.commands import Command, Step
from drrs.control.base import Controller
from drrs.control.designs import make_controller
from drrs.errors import CommandError, ConfigError
from drrs.integrators import DyadicETDRK4
from drrs.model import DEFAULT_PLANT, accelerations, check_plant, rotor_speed, theta_true
from drrs.params import PlantParams
from drrs.result import CSV_HEADER as CSV_HEADER
from drrs.result import (
    STATUS_LIMIT,
    STATUS_NONFINITE,
    STATUS_UNRESOLVED,
    RunRecorder,
    finite,
    make_result,
    past_limit,
)
from drrs.result import STATUS_OK as STATUS_OK
from drrs.result import Result as Result
from drrs.result import metadata_path as metadata_path
from drrs.result import status_message as status_message
from drrs.validate import check_arguments, check_run_budget

# The "name as name" imports are re-exports from the names' former home: Result,
# the status rules and the CSV of a run are in drrs.result, the atomic CSV writer
# in drrs.atomic.

FloatArray = NDArray[np.float64]

DEFAULT_PHI_V_LIMIT = math.radians(80.0)
#: Default step-halving tolerances on the plant state (absolute, relative): a
#: step is accepted when its embedded error estimate is at most
#: ``STEP_ATOL + STEP_RTOL |x|`` on each of ``phi_v, phi_h`` [rad] and
#: ``dphi_v, dphi_h`` [rad/s].
STEP_ATOL, STEP_RTOL = 1e-7, 1e-5
#: Largest default base step [s]: ``dt`` defaults to the largest step of at most
#: this that divides ``output_dt`` (:func:`default_dt`). On the paper's 20 s
#: step it holds the angles within 2e-8 rad of LSODA at ``rtol = 1e-8``.
DEFAULT_DT = 0.01


def default_dt(output_dt: float) -> float:
    """The default base step for ``output_dt``: ``output_dt / ceil(output_dt / DEFAULT_DT)``."""
    return output_dt / max(1, math.ceil(output_dt / DEFAULT_DT - 1e-9))


@dataclass(frozen=True)
class PlantChange:
    """A change of the plant during a run (e.g. a damaged rotor).

    From ``t`` on, the plant is ``params`` (default: the run's plant) with the
    reaction and thrust of each rotor scaled by ``rotor_gain``: column ``j`` of
    the allocation matrix ``C``, hence of ``Theta2``, is multiplied by
    ``rotor_gain[j]``.

    Parameters
    ----------
    t : float
        Time of the change [s], non-negative.
    params : PlantParams, optional
        The plant after the change; default the run's plant.
    rotor_gain : (2,)
        Factor on rotor ``a``'s and rotor ``b``'s coefficients ``kf, ktau`` [-],
        positive; ``(0.5, 1.0)`` halves rotor ``a``.

    """

    t: float
    params: PlantParams | None = None
    rotor_gain: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.t) and self.t >= 0):
            raise ConfigError(f"plant change time t={self.t!r} must be a non-negative number")
        g = tuple(float(v) for v in self.rotor_gain)
        if len(g) != 2 or not all(math.isfinite(v) and v > 0 for v in g):
            raise ConfigError(f"rotor_gain={self.rotor_gain!r} must be two positive numbers")
        object.__setattr__(self, "rotor_gain", g)

    def theta(self, params: PlantParams, plant: str = DEFAULT_PLANT) -> FloatArray:
        """``Theta`` (6,) of the plant after the change (``params``: the run's plant)."""
        th = theta_true(self.params if self.params is not None else params, plant).copy()
        th[2:] = (th[2:].reshape(2, 2) * np.asarray(self.rotor_gain)[None, :]).ravel()
        return th


def check_start(
    x0: FloatArray | None, command: Command, duration: float, phi_v_limit: float
) -> FloatArray:
    """Validate the initial state (default: at rest at zero) and the command; return ``x0``.

    Raises
    ------
    ConfigError, CommandError
        For a malformed or unsafe initial state, or a command past the pitch limit.
    """
    x = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float)
    if x.shape != (4,) or not np.all(np.isfinite(x)):
        raise ConfigError("x0 must be four finite numbers [phi_v, phi_h, dphi_v, dphi_h]")
    if abs(x[0]) >= phi_v_limit:
        raise ConfigError(
            f"initial pitch x0[0] = {x[0]:g} rad ({math.degrees(x[0]):.1f} deg) is at or past "
            f"the phi_v limit of {math.degrees(phi_v_limit):.1f} deg; start with a smaller "
            "|phi_v|"
        )
    check_command(command, duration, phi_v_limit)
    return x


def check_command(command: Command, duration: float, phi_v_limit: float) -> None:
    """Refuse a command whose pitch reaches the ``phi_v`` limit within the run.

    Raises
    ------
    CommandError
        If ``|r_v(t)| >= phi_v_limit`` for some ``t`` in ``[0, duration]``: the exact
        peak for commands that know it (:meth:`Command.pitch_peak`: steps and
        harmonics), else the largest of 2001 evenly spaced samples.

    """
    peak = command.pitch_peak(duration)
    if peak is None:
        ts = np.array([0.0]) if command.constant else np.linspace(0.0, duration, 2001)
        rs = command.r_many(ts)
        bad = ~np.all(np.isfinite(rs), axis=1)
        if np.any(bad):
            raise CommandError(f"command is not finite at t={ts[np.argmax(bad)]:g} s")
        i = int(np.argmax(np.abs(rs[:, 0])))
        peak = (float(ts[i]), float(rs[i, 0]))
    t, rv = peak
    if abs(rv) >= phi_v_limit:
        raise CommandError(
            f"command pitch {math.degrees(rv):.1f} deg at t={t:g} s reaches the "
            f"phi_v limit of {math.degrees(phi_v_limit):.1f} deg (the Euler-angle model "
            "is singular at 90 deg); command a smaller pitch"
        )


def simulate(
    params: PlantParams,
    *,
    controller: str | Controller = "paper",
    command: Command | None = None,
    duration: float = 20.0,
    x0: FloatArray | None = None,
    dt: float | None = None,
    output_dt: float = 0.01,
    phi_v_limit: float = DEFAULT_PHI_V_LIMIT,
    engine: str = "auto",
    plant_change: PlantChange | None = None,
    atol: float = STEP_ATOL,
    rtol: float = STEP_RTOL,
    plant: str = DEFAULT_PLANT,
    stop_unresolved: bool = False,
) -> Result:
    """Simulate the closed loop of ``params`` under ``controller``.

    Parameters
    ----------
    params : PlantParams
        The plant.
    controller : str or Controller
        ``"paper"``, ``"oracle"`` or another registered name, or an instance.
    command : Command, optional
        Reference; default the paper's step :class:`~drrs.commands.Step`
        ``[pi/4, -pi/3]``, as on the command line and in the sampled loop.
    duration : float
        Length of the run [s], positive.
    x0 : (4,), optional
        Initial state; default at rest at zero (the paper's).
    dt : float, optional
        Base step [s]. Each interval ``dt`` is one step of Hochbruck and
        Ostermann's exponential RK4, or, where its error estimate on the plant
        state misses ``atol + rtol |x|``, steps halved as far as needed, down
        to ``dt / 2^14`` (:class:`~drrs.integrators.DyadicETDRK4`). Default:
        the largest step of at most :data:`DEFAULT_DT` (10 ms) that divides
        ``output_dt``, so 10 ms for the default ``output_dt``: the paper's
        20 s step then ends within 2e-8 rad of LSODA at ``rtol = 1e-8``.
    output_dt : float
        Spacing of the returned samples [s], a multiple of ``dt``.
    phi_v_limit : float
        The run stops when ``|phi_v|`` reaches this [rad], in ``(0, pi/2)``.
    engine : {"auto", "fast", "reference"}
        ``"reference"``: the readable Python path. ``"fast"``: the compiled
        kernels of :mod:`drrs.fast` (same equations and integrator, tested
        equal). ``"auto"`` (default) takes the fast path where it covers the
        controller and command, else the reference.
    plant_change : PlantChange, optional
        A change of the plant during the run; ``Result.theta_true`` stays the
        initial plant's, ``Result.meta["theta_true_after_change"]`` holds the new.
    atol, rtol : float
        Step halving: a step is accepted when its error estimate on each
        component of the plant state is at most ``atol + rtol |x|`` (default
        ``1e-7``, ``1e-5``; rad and rad/s). The estimate is the difference
        from an embedded third-order solution
        (:func:`~drrs.integrators.hochbruck_ostermann_step`), of order
        ``h^4``: it bounds the step's own local error, of order ``h^5``. The
        tolerance holds for each step; the run's accumulated error depends on
        how the loop propagates the errors of its steps.
    plant : {"gimbal", "paper"}
        The plant model: the physical gimbal (default) or the paper's printed
        equations (:mod:`drrs.model`). A controller given by name is built for
        it (the ``oracle`` inverts that model).
    stop_unresolved : bool
        End the run, with status ``"unresolved"``, after the first base step in
        which a step at the smallest size (``dt / 2^14``) still missed the
        tolerance: past that point the trajectory no longer solves the
        equations to ``atol + rtol |x|``. Such runs are mostly violent ones on
        their way to the pitch limit, whose halved steps then cost most of
        the run; but the stop is not a certain verdict: a run may recover (see
        :data:`drrs.montecarlo.STOP_UNRESOLVED`). Default False: the step is
        accepted and the run goes on.

    Returns
    -------
    Result

    Raises
    ------
    ConfigError, CommandError
        For a non-positive duration or step, a limit outside ``(0, pi/2)``, an
        unsafe initial state, a command that reaches the pitch limit, or a run
        the command line's budget refuses (too many steps, more memory than
        is available, more than a day: :func:`drrs.validate.check_run_budget`),
        before any work starts.

    """
    check_arguments(
        params=params,
        controller=controller,
        command=command,
        duration=duration,
        x0=x0,
        **({} if dt is None else {"dt": dt}),
        output_dt=output_dt,
        phi_v_limit=phi_v_limit,
        engine=engine,
        atol=atol,
        rtol=rtol,
        plant=plant,
        stop_unresolved=stop_unresolved,
    )
    command = Step() if command is None else command
    for name, value in (("duration", duration), ("dt", dt), ("output_dt", output_dt)):
        if name == "dt" and value is None:
            continue
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f"{name}={value!r} must be a positive number of seconds")
    if dt is None:
        dt = default_dt(output_dt)
    if not (0 < phi_v_limit < math.pi / 2):
        raise ConfigError(
            f"phi_v_limit={phi_v_limit!r} rad must lie in (0, pi/2): the model is singular at pi/2"
        )
    if output_dt < dt:
        raise ConfigError(f"output_dt={output_dt} must not be smaller than dt={dt}")
    for name, value in (("atol", atol), ("rtol", rtol)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f"{name}={value!r} must be a positive tolerance")
    check_plant(plant)
    check_run_budget(duration=duration, dt=dt, output_dt=output_dt, engine=engine)
    ctrl = make_controller(controller, params, plant=plant)
    x0 = check_start(x0, command, duration, phi_v_limit)
    if engine not in ("auto", "fast", "reference"):
        raise ConfigError(f"engine={engine!r}: choose auto, fast or reference")
    if engine != "reference":
        from drrs.fast.engine import fast_supported

        if plant_change is None and fast_supported(ctrl, command):
            return _simulate_fast(
                params,
                ctrl,
                command,
                duration,
                x0,
                dt,
                output_dt,
                phi_v_limit,
                atol,
                rtol,
                plant,
                stop_unresolved,
            )
        if engine == "fast":
            raise ConfigError(
                f"the fast path does not cover controller {ctrl.name!r} with "
                f"{type(command).__name__}"
                f"{' and a plant change' if plant_change is not None else ''}; "
                "use engine='reference'"
            )

    theta_p = theta_true(params, plant)
    theta_after = theta_p if plant_change is None else plant_change.theta(params, plant)
    t_change = math.inf if plant_change is None else plant_change.t
    z0 = ctrl.init(x0, command)
    y = np.concatenate([x0, z0])
    rates = np.concatenate([np.zeros(4), ctrl.linear_rates()])
    nx = 4

    def nonlinear(t: float, yy: FloatArray) -> FloatArray:
        x, z = yy[:nx], yy[nx:]
        om = ctrl.control(t, x, z, command)
        dd = accelerations(x, om, theta_p if t < t_change else theta_after, plant)
        out = np.empty_like(yy)
        out[0], out[1], out[2], out[3] = x[2], x[3], dd[0], dd[1]
        out[nx:] = ctrl.derivative(t, x, z, om, command)
        out -= rates * yy
        return out

    # Step control watches the plant state: controller states may switch by
    # design (phases, gates), which says nothing about the plant's accuracy.
    stepper = DyadicETDRK4(nonlinear, rates, dt, check=np.arange(nx), atol=atol, rtol=rtol)
    n_steps = round(duration / dt)
    every = max(1, round(output_dt / dt))
    rec = RunRecorder()

    def record(t: float, yy: FloatArray) -> bool:
        om = ctrl.control(t, yy[:nx], yy[nx:], command)
        if not finite(om):
            return False
        rec.add(t, yy[:nx], rotor_speed(om), np.asarray(ctrl.theta_hat(yy[nx:]), dtype=float))
        return True

    if not record(0.0, y):
        rec.stop(STATUS_NONFINITE, 0.0)
    else:
        with np.errstate(all="ignore"):
            for i in range(n_steps):
                t = i * dt
                y_new = stepper.advance(t, y)
                t_new = (i + 1) * dt
                if not finite(y_new):
                    rec.stop(STATUS_NONFINITE, t)
                    if rec.last_t != t:
                        record(t, y)
                    break
                y = y_new
                if past_limit(y, phi_v_limit):
                    rec.stop(STATUS_LIMIT, t_new)
                    record(t_new, y)
                    break
                if stop_unresolved and stepper.unresolved:
                    rec.stop(STATUS_UNRESOLVED, t_new)
                    record(t_new, y)
                    break
                if (i + 1) % every == 0 and not record(t_new, y):
                    rec.stop(STATUS_NONFINITE, t_new)
                    break

    return rec.result(
        duration=duration,
        phi_v_limit=phi_v_limit,
        command=command,
        theta_true=theta_p,
        controller=ctrl,
        plant=plant,
        meta={
            "dt": dt,
            "smallest_step": dt / 2**stepper.finest_level,
            "atol": atol,
            "rtol": rtol,
            "engine": "reference",
            **({} if plant_change is None else {"theta_true_after_change": theta_after}),
        },
    )


def _simulate_fast(
    params: PlantParams,
    ctrl: Controller,
    command: Command,
    duration: float,
    x0: FloatArray,
    dt: float,
    output_dt: float,
    phi_v_limit: float,
    atol: float,
    rtol: float,
    plant: str,
    stop_unresolved: bool,
) -> Result:
    from drrs.fast.engine import simulate_fast

    t, x, omega, theta_hat, status, stop, finest = simulate_fast(
        params,
        ctrl,
        command,
        duration=duration,
        x0=x0,
        dt=dt,
        output_dt=output_dt,
        phi_v_limit=phi_v_limit,
        atol=atol,
        rtol=rtol,
        plant=plant,
        stop_unresolved=stop_unresolved,
    )
    return make_result(
        t,
        x,
        omega,
        theta_hat,
        status=status,
        stop=stop,
        duration=duration,
        phi_v_limit=phi_v_limit,
        command=command,
        theta_true=theta_true(params, plant),
        controller=ctrl,
        plant=plant,
        meta={
            "dt": dt,
            "smallest_step": dt / 2**finest,
            "atol": atol,
            "rtol": rtol,
            "engine": "fast",
        },
    )
