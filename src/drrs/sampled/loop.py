"""The sampled-data loop: the continuous plant with rig effects, a controller at a fixed rate.

:func:`simulate_sampled` closes the loop a lab runs on a rig: at each sample
the encoders are read (:func:`drrs.effects.measure`), a
:class:`~drrs.sampled.SampledController` computes the rotor speed command,
and the plant is integrated to the next sample with the command held
(:class:`~drrs.effects.plant.PlantIntegrator`). It returns the same
:class:`~drrs.simulation.Result` as :func:`drrs.simulate`.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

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
    CAUSE_PLANT,
    STATUS_LIMIT,
    STATUS_NONFINITE,
    Result,
    RunRecorder,
    finite,
    past_limit,
)
from drrs.sampled.controller import DEFAULT_RATE, SampledController
from drrs.sampled.rates import RateEstimator, angle_error_bound
from drrs.simulation import DEFAULT_PHI_V_LIMIT, check_start
from drrs.validate import check_arguments

FloatArray = NDArray[np.float64]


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
    rate = check_positive("rate", rate, "Hz")
    duration = check_positive("duration", duration, "seconds")
    max_substep = check_positive("max_substep", max_substep, "seconds")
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
        output_dt = check_positive("output_dt", output_dt, "seconds")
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
        angle_error=angle_error_bound(effects) if angle_error is None else angle_error,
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

    rec = RunRecorder(extra=("y", "w_cmd"))
    y = measurement(s)
    st = sc.init(y)
    with np.errstate(all="ignore"):
        for k in range(n + 1):
            t = k * h
            if k > 0:
                y = measurement(s)
            w_cmd, st = sc.step(t, y, st)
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
            s_new = integrator.advance(s, w_applied, h)
            if not finite(s_new):
                rec.stop(STATUS_NONFINITE, t, CAUSE_PLANT)
                break
            s = s_new
            if past_limit(s, phi_v_limit):
                rec.stop(STATUS_LIMIT, t + h)
                rec.add(
                    t + h,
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
    return rec.result(
        duration=n * h,
        phi_v_limit=phi_v_limit,
        command=command,
        theta_true=theta_p,
        controller=ctrl,
        plant=plant,
        meta={"rate": rate, "effects": dataclasses.asdict(effects)},
        rate=rate,
    )
