"""A drrs controller as a policy of :class:`~drrs.envs.DRRSEnv`.

:class:`SampledControllerPolicy` builds the :class:`drrs.sampled.SampledController`
that :func:`drrs.sampled.simulate_sampled` would build for the environment's
episode (its plant, command, rate and effects) and turns each observation into
an action: the measured angles go to the controller, its rotor speed command
is divided by the environment's rotor limit. On a ``-v1`` environment
(:class:`~drrs.envs.DRRSEnvV1`, whose observation holds the tracking errors)
the measured angles are recovered from it: ``y_v`` is observed, ``y_h =
r_h(t) - e_h + 2 pi n`` with the whole number of turns ``n`` that puts it
nearest the last one (at reset, nearest zero). The controller so sees the
measured angles, to the float32 precision of the observation (about 1e-7
rad), whenever the episode starts with ``|phi_h| < pi`` (the default start
is at zero), and tracks the yaw reference itself, not its wrapped error.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command
from drrs.control.base import Controller
from drrs.control.designs import make_controller
from drrs.errors import ConfigError
from drrs.params import PlantParams
from drrs.sampled import RateEstimator, SampledController, SampledState, angle_error_bound

FloatArray = NDArray[np.float64]


class SampledControllerPolicy:
    """Drive a :class:`~drrs.envs.DRRSEnv` with a drrs controller, as a rig runs it.

    Parameters
    ----------
    controller : str or Controller
        A registered name (built for each episode's plant) or an instance.
    controller_params : PlantParams, optional
        What the controller believes the plant is; default the episode's plant.
    estimator : RateEstimator, optional
        Rate estimator; default the filtered differentiator.
    anti_windup : bool
        Conditional integration while a command saturates.
    actuator_lag : float, optional
        Rotor time constant the controller is told [s]; default the effects'.
    engine : {"auto", "compiled", "reference"}
        The controller's step.

    Notes
    -----
    Call :meth:`reset` with the environment and the observation of its
    ``reset()``, then ``action = policy(obs)`` at every step.

    """

    def __init__(
        self,
        controller: str | Controller = "robust",
        *,
        controller_params: PlantParams | None = None,
        estimator: RateEstimator | None = None,
        anti_windup: bool = True,
        actuator_lag: float | None = None,
        engine: str = "auto",
    ) -> None:
        self.controller = controller
        self.controller_params = controller_params
        self.estimator = estimator
        self.anti_windup = anti_windup
        self.actuator_lag = actuator_lag
        self.engine = engine
        self.sampled: SampledController | None = None
        self._state: SampledState | None = None
        self._k = 0
        self._limit = 1.0
        self._errors_observed = False
        self._command: Command | None = None
        self._y_h = 0.0

    def reset(self, env: Any, observation: FloatArray) -> None:
        """Build the sampled controller for ``env``'s episode; ``observation`` from its reset."""
        e = getattr(env, "unwrapped", env)
        params = e.params if self.controller_params is None else self.controller_params
        ctrl = make_controller(self.controller, params, plant=e.plant)
        eff = e.effects
        self.sampled = SampledController(
            ctrl,
            e.command,
            rate=e.rate,
            estimator=self.estimator,
            rotor_limit=eff.rotor_limit,
            anti_windup=self.anti_windup,
            actuator_lag=eff.rotor_lag if self.actuator_lag is None else self.actuator_lag,
            input_delay=eff.input_delay,
            angle_error=angle_error_bound(eff),
            engine=self.engine,
        )
        self._limit = float(e.rotor_limit)
        self._k = 0
        from drrs.envs.drrs_env_v1 import DRRSEnvV1

        self._errors_observed = isinstance(e, DRRSEnvV1)
        self._command = e.command
        self._y_h = 0.0
        self._state = self.sampled.init(self._angles(observation))

    def _angles(self, observation: FloatArray) -> FloatArray:
        """The measured angles ``[y_v, y_h]`` in ``observation`` (at step ``self._k``)."""
        if not self._errors_observed or self._command is None or self.sampled is None:
            return np.asarray(observation[:2], dtype=float)
        r_h = float(self._command.r(self._k * self.sampled.h)[1])
        y_h = r_h - float(observation[1])
        y_h += 2.0 * np.pi * round((self._y_h - y_h) / (2.0 * np.pi))
        self._y_h = y_h
        return np.array([float(observation[2]), y_h])

    def __call__(self, observation: FloatArray) -> FloatArray:
        """The action for ``observation`` (the rotor speed command / the rotor limit)."""
        if self.sampled is None or self._state is None:
            raise ConfigError("call reset(env, observation) before asking for an action")
        sc = self.sampled
        w_cmd, self._state = sc.step(self._k * sc.h, self._angles(observation), self._state)
        self._k += 1
        return np.asarray(w_cmd, dtype=float) / self._limit

    def theta_hat(self) -> FloatArray:
        """The ``Theta`` the controller's law is using now."""
        if self.sampled is None or self._state is None:
            raise ConfigError("call reset(env, observation) first")
        return self.sampled.theta_hat(self._state)
