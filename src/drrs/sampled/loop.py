"""The sampled-data loop: the continuous plant with rig effects, a controller at a fixed rate.

:func:`simulate_sampled` closes the loop a lab runs on a rig: at each sample
the encoders are read (:func:`drrs.effects.measure`), a
:class:`~drrs.sampled.SampledController` computes the rotor speed command,
and the plant is integrated to the next sample with the command held
(:class:`~drrs.effects.plant.PlantIntegrator`). It returns the same
:class:`~drrs.simulation.Result` as :func:`drrs.simulate`.

The samples are taken at the nominal times ``k h`` unless ``sample_times``
says otherwise: :func:`stalled_sample_times` gives those of a loop on a host
that stalls the process now and then, deterministically, so that what a late
sample does to a run can be tested.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.checks import check_positive
from drrs.commands import Command, Step
from drrs.control.base import Controller
from drrs.control.designs import make_controller
from drrs.effects import RigEffects, applied_rotor_speed, measure
from drrs.effects.plant import PlantIntegrator
from drrs.errors import ConfigError
from drrs.model import DEFAULT_PLANT, check_plant, theta_true
from drrs.params import PlantParams
from drrs.result import (
    CAUSE_COMMAND,
    CAUSE_LOOP,
    CAUSE_PLANT,
    STATUS_LIMIT,
    STATUS_NONFINITE,
    STATUS_OK,
    Result,
    RunRecorder,
    finite,
    make_result,
    past_limit,
)
from drrs.sampled.controller import DEFAULT_RATE, MAX_INTERVAL_PERIODS, SampledController
from drrs.sampled.rates import RateEstimator, angle_error_bound
from drrs.simulation import DEFAULT_PHI_V_LIMIT, check_start
from drrs.validate import check_arguments, check_run_budget

FloatArray = NDArray[np.float64]

#: What :func:`simulate_sampled` tells the controller a sample's time is.
CONTROLLER_TIMES = ("measured", "nominal")


def stalled_sample_times(
    duration: float,
    rate: float = DEFAULT_RATE,
    *,
    seed: int = 0,
    every: float = 0.1,
    stall: tuple[float, float] = (0.002, 0.028),
    compute: float = 1.5e-4,
) -> FloatArray:
    """Sample times [s] of a fixed-rate loop on a host that stalls the process.

    Sample ``k`` is due at ``k h``. The process is stalled now and then: the
    stalls start ``every`` seconds apart on average (each gap drawn uniformly
    from ``[every / 2, 3 every / 2]``) and last a time drawn uniformly from
    ``stall`` [s]; the default is what was measured on a shared 2-core virtual
    machine, 2-28 ms about every 100 ms. A sample due during a stall is taken
    when it ends, and the samples that fell due meanwhile are taken back to
    back, ``compute`` seconds apart (the loop's own time per sample), until
    the loop is back on schedule: what :func:`drrs.rig.run_realtime` does
    with late samples.

    Returns the ``round(duration * rate) + 1`` times of the samples of a
    :func:`simulate_sampled` run, for its ``sample_times``; the same ``seed``
    gives the same times.

    Raises
    ------
    ConfigError
        For a non-positive duration, rate or ``every``, a ``stall`` range that
        is not ``0 <= low <= high < every / 2``, or a ``compute`` not in
        ``(0, h)``.

    """
    duration = check_positive("duration", duration, "seconds")
    rate = check_positive("rate", rate, "Hz")
    every = check_positive("every", every, "seconds")
    lo, hi = (float(v) for v in stall)
    if not (0.0 <= lo <= hi < every / 2):
        raise ConfigError(f"stall={stall!r} must be a range 0 <= low <= high < every / 2 seconds")
    h = 1.0 / rate
    if not (0.0 < compute < h):
        raise ConfigError(f"compute={compute!r} s must lie in (0, {h:g}) (one period)")
    n = round(duration * rate)
    rng = np.random.default_rng(seed)
    starts: list[float] = []
    lengths: list[float] = []
    t = 0.0
    while t <= n * h + hi + h:
        t += every * (0.5 + rng.random())
        starts.append(t)
        lengths.append(lo + (hi - lo) * rng.random())
    times = np.empty(n + 1)
    j = 0
    prev = -math.inf
    for k in range(n + 1):
        tk = max(k * h, prev + compute)
        while j < len(starts) and starts[j] + lengths[j] <= tk:
            j += 1
        if j < len(starts) and starts[j] <= tk:
            tk = starts[j] + lengths[j]  # the process was stalled: taken when it resumes
        times[k] = tk
        prev = tk
    return times


def _check_sample_times(sample_times: FloatArray | None, n: int, h: float) -> FloatArray | None:
    """``sample_times`` as a checked array of ``n + 1`` times, or ``None`` for ``k h``."""
    if sample_times is None:
        return None
    try:
        times = np.asarray(sample_times, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(
            f"sample_times must be an array of the {n + 1} times of the samples [s], "
            f"got {type(sample_times).__name__}"
        ) from None
    if times.shape != (n + 1,):
        raise ConfigError(
            f"sample_times has shape {times.shape}; it must give the {n + 1} times of the "
            f"samples of the run (round(duration * rate) + 1)"
        )
    if not np.all(np.isfinite(times)) or times[0] != 0.0:
        raise ConfigError("sample_times must be finite and start at 0")
    gaps = np.diff(times)
    if n and not np.all(gaps > 0):
        k = int(np.argmax(~(gaps > 0))) + 1
        raise ConfigError(
            f"sample_times must increase: sample {k} at {times[k]!r} s does not come after "
            f"sample {k - 1} at {times[k - 1]!r} s"
        )
    if n and np.max(gaps) > MAX_INTERVAL_PERIODS * h:
        k = int(np.argmax(gaps)) + 1
        raise ConfigError(
            f"sample_times: {1e3 * gaps[k - 1]:.1f} ms between samples {k - 1} and {k}, more "
            f"than the {MAX_INTERVAL_PERIODS} periods a controller bridges"
        )
    return times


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
    angle_error: float | None = None,
    x0: FloatArray | None = None,
    seed: int | np.random.Generator = 0,
    output_dt: float | None = None,
    max_substep: float = 1e-3,
    phi_v_limit: float = DEFAULT_PHI_V_LIMIT,
    engine: str = "auto",
    plant: str = DEFAULT_PLANT,
    sample_times: FloatArray | None = None,
    controller_times: str = "measured",
    command_rate: str = "exact",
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
    angle_error : float, optional
        Size of the angle errors the controller is told [rad] (see
        :class:`SampledController`); default :func:`angle_error_bound` of
        ``effects`` (what the encoder and noise specs say). Give another value
        to study a loop told the wrong specs.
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
    command_rate : {"exact", "filtered"}
        The command's rate the law is given (see :class:`SampledController`):
        ``"filtered"`` removes the rate filter's forcing of the tracking error
        under a moving command.
    plant : {"gimbal", "paper"}
        The plant model (:mod:`drrs.model`): the physical gimbal (default) or
        the paper's printed equations; a controller given by name is built for it.
    sample_times : array, optional
        The times [s] the ``round(duration * rate) + 1`` samples are taken at,
        increasing from 0 (e.g. :func:`stalled_sample_times`); default ``k h``.
        Between two samples the plant runs on with the last command held.
    controller_times : {"measured", "nominal"}
        The time the controller is given for each sample: its time (default,
        as :func:`drrs.rig.run_realtime` gives it), or ``k h`` whatever it was,
        to see what a controller that assumes every interval is the period
        does with late samples.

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
        a multiple of the period, ``sample_times`` of the wrong length, not
        increasing from 0 or with a gap beyond the controller's
        ``max_interval``, an unsafe initial state or command, or a run the
        command line's budget refuses (:func:`drrs.validate.check_run_budget`),
        before any work starts.

    Notes
    -----
    At sample ``k`` (``t_k = k h``, or ``sample_times[k]``) the encoders are read, the controller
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
        seed=seed,
    )
    command = Step() if command is None else command
    effects = RigEffects() if effects is None else effects
    rate = check_positive("rate", rate, "Hz")
    duration = check_positive("duration", duration, "seconds")
    max_substep = check_positive("max_substep", max_substep, "seconds")
    if not (0 < phi_v_limit < math.pi / 2):
        raise ConfigError(
            f"phi_v_limit={phi_v_limit!r} rad must lie in (0, pi/2): the model is singular at pi/2"
        )
    if output_dt is not None:
        output_dt = check_positive("output_dt", output_dt, "seconds")
    check_run_budget(
        duration=duration,
        dt=max_substep,
        output_dt=output_dt,
        rate=rate,
        engine="reference" if engine == "reference" else "fast",
    )
    h = 1.0 / rate
    n = round(duration * rate)
    if n < 1:
        raise ConfigError(f"duration={duration} s is shorter than one period at {rate:g} Hz")
    if output_dt is None:
        every = 1
    else:
        every = max(1, round(output_dt * rate))
        if abs(every * h - output_dt) > 1e-9 * max(1.0, output_dt):
            raise ConfigError(
                f"output_dt={output_dt} s is not a multiple of the sample period {h:g} s; "
                "choose a multiple"
            )
    times = _check_sample_times(sample_times, n, h)
    if controller_times not in CONTROLLER_TIMES:
        raise ConfigError(
            f"controller_times={controller_times!r} must be one of {', '.join(CONTROLLER_TIMES)}"
        )
    nominal_clock = controller_times == "nominal"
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
        angle_error=angle_error_bound(effects) if angle_error is None else angle_error,
        command_rate=command_rate,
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

    meta = {"rate": rate, "effects": dataclasses.asdict(effects)}
    stop_duration = n * h if times is None else float(times[n])
    # what the Result of either loop says of the run besides its rows
    about: dict[str, Any] = {
        "duration": stop_duration,
        "phi_v_limit": phi_v_limit,
        "command": command,
        "theta_true": theta_p,
        "controller": ctrl,
        "plant": plant,
        "rate": rate,
    }
    if sc.engine == "compiled":
        # the whole loop in compiled calls (drrs.fast.sampled_loop), tested equal to the loop below
        from drrs.fast import sampled_kernels as sk
        from drrs.fast.sampled_loop import run_compiled

        rows = run_compiled(
            sc,
            integrator,
            effects,
            x0,
            rng,
            n=n,
            times=times,
            nominal=nominal_clock,
            every=every,
            phi_v_limit=phi_v_limit,
        )
        status, cause = {
            sk.RUN_OK: (STATUS_OK, CAUSE_LOOP),
            sk.RUN_LIMIT: (STATUS_LIMIT, CAUSE_LOOP),
            sk.RUN_NONFINITE_COMMAND: (STATUS_NONFINITE, CAUSE_COMMAND),
            sk.RUN_NONFINITE_PLANT: (STATUS_NONFINITE, CAUSE_PLANT),
        }[rows.status]
        return make_result(
            rows.t,
            rows.x,
            rows.omega,
            rows.theta_hat,
            status=status,
            stop=stop_duration if status == STATUS_OK else rows.stop,
            meta={**meta, "y": rows.y, "w_cmd": rows.w_cmd},
            cause=cause,
            **about,
        )
    rec = RunRecorder(extra=("y", "w_cmd"))
    y = measurement(s)
    st = sc.init(y)
    with np.errstate(all="ignore"):
        for k in range(n + 1):
            t = k * h if times is None else float(times[k])
            if k > 0:
                y = measurement(s)
            w_cmd, st = sc.step(k * h if nominal_clock else t, y, st)
            if not finite(w_cmd):
                rec.stop(STATUS_NONFINITE, t, CAUSE_COMMAND)
                break
            if effects.input_delay:
                pending.append(w_cmd)
                w_applied = pending.popleft()
            else:
                w_applied = w_cmd
            if k % every == 0 or k == n:
                rec.add(
                    t,
                    s,
                    applied_rotor_speed(s, w_applied, effects),
                    sc.theta_hat(st),
                    y=np.asarray(y[:2], dtype=float),
                    w_cmd=w_cmd,
                )
            if k == n:
                break
            dt = h if times is None else float(times[k + 1]) - t
            s_new = integrator.advance(s, w_applied, dt)
            if not finite(s_new):
                rec.stop(STATUS_NONFINITE, t, CAUSE_PLANT)
                break
            s = s_new
            if past_limit(s, phi_v_limit):
                rec.stop(STATUS_LIMIT, t + dt)
                rec.add(
                    t + dt,
                    s,
                    applied_rotor_speed(s, w_applied, effects),
                    sc.theta_hat(st),
                    y=measure(s, effects, rng),
                    w_cmd=w_cmd,
                )
                break
    if not len(rec):
        rec.add(
            0.0,
            s,
            np.zeros(2),
            sc.theta_hat(st),
            y=np.asarray(y[:2], dtype=float),
            w_cmd=np.zeros(2),
        )
    return rec.result(meta=meta, **about)
