"""Closed-loop simulation of plant and continuous-time controller.

The joint state ``y = [x (4), z (controller)]`` is advanced by the fixed-step
ETDRK4 scheme of :mod:`drrs.integrators`, which integrates the stiff linear
filters of the estimator exactly. The run stops early, with a clear
``status``, when ``|phi_v|`` reaches ``phi_v_limit`` (the Euler-angle model is
singular at 90 deg) or when any value stops being finite; rows after the stop
are never produced, so a :class:`Result` holds no NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from drrs.atomic import atomic_write
from drrs.commands import Command, Step
from drrs.control.base import Controller
from drrs.control.designs import make_controller
from drrs.errors import CommandError, ConfigError
from drrs.integrators import DyadicETDRK4
from drrs.model import DEFAULT_PLANT, accelerations, check_plant, rotor_speed, theta_true
from drrs.params import PlantParams
from drrs.validate import check_arguments

FloatArray = NDArray[np.float64]

DEFAULT_PHI_V_LIMIT = math.radians(80.0)
#: Default step-halving tolerances on the plant state (absolute, relative).
STEP_ATOL, STEP_RTOL = 1e-7, 1e-5
CSV_HEADER = "t,phi_v,phi_h,dphi_v,dphi_h,omega_a,omega_b," + ",".join(
    f"theta_hat_{i}" for i in range(1, 7)
)

#: Values of :attr:`Result.status`.
STATUS_OK = "ok"
STATUS_LIMIT = "phi_v_limit"
STATUS_NONFINITE = "nonfinite"


@dataclass(frozen=True)
class Result:
    """A sampled closed-loop trajectory.

    Attributes
    ----------
    t : (n,) time [s]
    x : (n, 4) state ``[phi_v, phi_h, dphi_v, dphi_h]`` [rad, rad/s]
    omega : (n, 2) rotor speeds ``[w_a, w_b]`` [rad/s]
    theta_hat : (n, 6) parameter vector used by the controller
    r : (n, 2) commanded angles [rad]
    status : ``"ok"``, ``"phi_v_limit"`` or ``"nonfinite"``
    message : human-readable account of ``status``
    theta_true : (6,) the plant's true ``Theta`` (in the parameters of ``plant``)
    controller, command : labels
    plant : the plant model that ran, ``"gimbal"`` or ``"paper"``

    """

    t: FloatArray
    x: FloatArray
    omega: FloatArray
    theta_hat: FloatArray
    r: FloatArray
    status: str
    message: str
    theta_true: FloatArray
    controller: str = ""
    command: str = ""
    meta: dict[str, object] = field(default_factory=dict)
    plant: str = DEFAULT_PLANT

    @property
    def ok(self) -> bool:
        """True if the run reached its full duration."""
        return self.status == STATUS_OK

    def table(self) -> FloatArray:
        """The columns of :data:`CSV_HEADER` as an (n, 13) array."""
        return np.column_stack([self.t, self.x, self.omega, self.theta_hat])

    def to_csv(self, path: str | Path, *, metadata: bool = True) -> None:
        """Write the CSV of :data:`CSV_HEADER` atomically (no partial file on failure).

        With ``metadata`` (default) the run's description is written next to it,
        as JSON in ``<path>.json`` (:meth:`metadata`): the CSV keeps its plain
        header for every reader, and the plant model, controller, command and
        status that produced it travel with it.
        """
        write_csv_atomic(path, CSV_HEADER, self.table())
        if metadata:
            from drrs.atomic import write_json

            write_json(metadata_path(path), self.metadata())

    def metadata(self) -> dict[str, object]:
        """JSON-ready description of the run: plant model, controller, command, status."""
        import drrs

        return {
            "drrs": drrs.__version__,
            "plant": self.plant,
            "controller": self.controller,
            "command": self.command,
            "status": self.status,
            "message": self.message,
            "theta_true": [float(v) for v in self.theta_true],
            "columns": CSV_HEADER.split(","),
            **{
                k: v
                for k, v in self.meta.items()
                if isinstance(v, (int, float, str)) and not isinstance(v, bool)
            },
        }


def metadata_path(csv_path: str | Path) -> Path:
    """Where :meth:`Result.to_csv` writes the run's metadata: ``<csv_path>.json``."""
    return Path(f"{csv_path}.json")


def write_csv_atomic(path: str | Path, header: str, data: FloatArray) -> None:
    """Write ``data`` under ``header`` to ``path`` via a temporary file and rename."""
    atomic_write(
        path,
        lambda tmp: np.savetxt(tmp, data, delimiter=",", header=header, comments="", fmt="%.10g"),
    )


def status_message(status: str, stop: float, duration: float, phi_v_limit: float) -> str:
    """Human-readable account of a run's ``status`` (``stop``: when it ended [s])."""
    if status == STATUS_OK:
        return f"completed {duration:g} s"
    if status == STATUS_LIMIT:
        return f"|phi_v| reached the limit of {math.degrees(phi_v_limit):.1f} deg at t={stop:.3f} s"
    if stop == 0.0:
        return (
            "rotor input is not finite at t=0 (a singular Theta2_hat, or an initial state "
            "too large for the law: check x0)"
        )
    return (
        f"the loop stopped being finite after t={stop:.4f} s "
        "(rotor input unbounded: the estimated input matrix may be singular)"
    )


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
        raise ConfigError(f"initial pitch {x[0]:g} rad is at or past the phi_v limit")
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
    dt: float = 1e-3,
    output_dt: float = 0.01,
    phi_v_limit: float = DEFAULT_PHI_V_LIMIT,
    engine: str = "auto",
    plant_change: PlantChange | None = None,
    atol: float = STEP_ATOL,
    rtol: float = STEP_RTOL,
    plant: str = DEFAULT_PLANT,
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
    dt : float
        Base integration step [s]: ETDRK4, halved where the closed loop is stiff
        (:class:`~drrs.integrators.DyadicETDRK4`); 1 ms is accurate for ``gamma = 1e3``.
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
        Step halving: a step is accepted when its error estimate on the plant
        state is at most ``atol + rtol |x|`` (default ``1e-7``, ``1e-5``).
    plant : {"gimbal", "paper"}
        The plant model: the physical gimbal (default) or the paper's printed
        equations (:mod:`drrs.model`). A controller given by name is built for
        it (the ``oracle`` inverts that model).

    Returns
    -------
    Result

    Raises
    ------
    ConfigError, CommandError
        For a non-positive duration or step, a limit outside ``(0, pi/2)``, an
        unsafe initial state, or a command that reaches the pitch limit.

    """
    check_arguments(
        params=params,
        controller=controller,
        command=command,
        duration=duration,
        x0=x0,
        dt=dt,
        output_dt=output_dt,
        phi_v_limit=phi_v_limit,
        engine=engine,
        atol=atol,
        rtol=rtol,
        plant=plant,
    )
    command = Step() if command is None else command
    for name, value in (("duration", duration), ("dt", dt), ("output_dt", output_dt)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f"{name}={value!r} must be a positive number of seconds")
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
    ctrl = make_controller(controller, params, plant=plant)
    x0 = check_start(x0, command, duration, phi_v_limit)
    if engine not in ("auto", "fast", "reference"):
        raise ConfigError(f"engine={engine!r}: choose auto, fast or reference")
    if engine != "reference":
        from drrs.fast import fast_supported

        if plant_change is None and fast_supported(ctrl, command):
            return _simulate_fast(
                params, ctrl, command, duration, x0, dt, output_dt, phi_v_limit, atol, rtol, plant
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
    rows_t: list[float] = []
    rows_y: list[FloatArray] = []
    rows_om: list[FloatArray] = []

    def record(t: float, yy: FloatArray) -> bool:
        om = ctrl.control(t, yy[:nx], yy[nx:], command)
        if not np.all(np.isfinite(om)):
            return False
        rows_t.append(t)
        rows_y.append(yy.copy())
        rows_om.append(om)
        return True

    status, stop = STATUS_OK, duration
    if not record(0.0, y):
        status, stop = STATUS_NONFINITE, 0.0
    else:
        with np.errstate(all="ignore"):
            for i in range(n_steps):
                t = i * dt
                y_new = stepper.advance(t, y)
                t_new = (i + 1) * dt
                if not np.all(np.isfinite(y_new)):
                    status, stop = STATUS_NONFINITE, t
                    if rows_t[-1] != t:
                        record(t, y)
                    break
                y = y_new
                if abs(y[0]) >= phi_v_limit:
                    status, stop = STATUS_LIMIT, t_new
                    record(t_new, y)
                    break
                if (i + 1) % every == 0 and not record(t_new, y):
                    status, stop = STATUS_NONFINITE, t_new
                    break

    ys = np.array(rows_y).reshape(-1, y.size)
    tt = np.array(rows_t)
    return Result(
        t=tt,
        x=ys[:, :nx],
        omega=rotor_speed(np.array(rows_om).reshape(-1, 2)),
        theta_hat=np.array([ctrl.theta_hat(yy[nx:]) for yy in rows_y]).reshape(-1, 6),
        r=command.r_many(tt),
        status=status,
        message=status_message(status, stop, duration, phi_v_limit),
        theta_true=theta_p,
        controller=getattr(ctrl, "name", type(ctrl).__name__),
        command=command.describe(),
        meta={
            "dt": dt,
            "smallest_step": dt / 2**stepper.finest_level,
            "atol": atol,
            "rtol": rtol,
            "engine": "reference",
            **({} if plant_change is None else {"theta_true_after_change": theta_after}),
        },
        plant=plant,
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
    )
    return Result(
        t=t,
        x=x,
        omega=omega,
        theta_hat=theta_hat,
        r=command.r_many(t),
        status=status,
        message=status_message(status, stop, duration, phi_v_limit),
        theta_true=theta_true(params, plant),
        controller=ctrl.name,
        command=command.describe(),
        meta={
            "dt": dt,
            "smallest_step": dt / 2**finest,
            "atol": atol,
            "rtol": rtol,
            "engine": "fast",
        },
        plant=plant,
    )
