"""The tracking task of a DRRS rig for reinforcement learning (the ``-v1`` environments).

:class:`DRRSEnvV1` runs the same sampled loop as :class:`~drrs.envs.DRRSEnv`
(one step is one sample period ``h = 1/rate``: the action held over it, the
plant and its rig effects integrated, the encoders read at its end) and
defines the task for an agent: float32 spaces, an observation of the
tracking errors, a reward per unit of simulated time that is bounded, and
termination when the arm runs away.

Spaces
------
action
    ``Box(-1, 1, (2,), float32)``: the rotor speed commands of rotors ``a``
    and ``b`` as fractions of the rotor limit, ``w_cmd = action * rotor_limit``
    [rad/s] (clipped to ``[-1, 1]``), as in ``DRRS-v0``.
observation
    ``Box(float32)`` of, in this order,

    * ``e_v = r_v - y_v`` and ``e_h = wrap(r_h - y_h)``: the tracking errors of
      the measured angles ``y`` [rad], the yaw error wrapped to ``(-pi, pi]``;
      bounds ``+-pi``;
    * ``y_v``: the measured pitch [rad] (gravity and the gimbal's coupling
      depend on it); bound ``+-pi/2``;
    * with ``observe_rates=True`` (default) the true rates ``dphi_v, dphi_h``
      [rad/s]; bounds ``+-rate_limit``;
    * with ``observe_rotors=True`` (default) the rotor speeds acting on the arm
      as fractions of the rotor limit, ``w / rotor_limit``; bounds ``+-1``
      (with a rotor lag they are part of the state).

    The bounds are those of the termination tests below, so an observation
    is inside the box until the step that terminates; that last observation
    is clipped to the box (``info["x"]`` keeps the true state).

Reward
------
Per step, with ``phi`` the true angles at the end of the period and ``a`` the
clipped action over it::

    e      = [r_v(t) - phi_v(t),  wrap(r_h(t) - phi_h(t))]
    cost   = tracking_weight * |e|^2 + effort_weight * |a|^2
    reward = -h * min(cost, cost_max)

so the return approximates ``-integral(min(cost, cost_max) dt)`` over the
episode, whatever the rate (defaults ``tracking_weight = 1``,
``effort_weight = 0.01``, ``cost_max = 20``; with ``|e_i| <= pi`` and
``|a_i| <= 1`` the default weights give at most ``2 pi^2 + 0.02 = 19.76``).
The step that terminates also pays ``cost_max`` for the simulated time left,
``-cost_max * (time_limit - t)``: ending an episode early never scores better
than finishing it, and every return lies in ``[-cost_max * time_limit, 0]``.

Episode end
-----------
``terminated`` when ``|phi_v|`` reaches ``pitch_limit`` (default 80 deg; the
model is singular at 90), when ``|dphi_v|`` or ``|dphi_h|`` exceeds
``rate_limit`` (default 50 rad/s) or when the state stops being finite;
``info["reason"]`` is then ``"pitch_limit"``, ``"rate_limit"`` or
``"nonfinite"``. ``truncated`` after ``time_limit`` (default 20 s,
``round(time_limit * rate)`` steps; ``info["reason"] == "time_limit"``); else
``info["reason"] == "ok"``. The yaw error is wrapped, so turning the yaw
by whole turns neither costs nor terminates; the rate limit stops a spin.

Version History
---------------
* v1: float32 spaces; the observation holds the tracking errors (yaw
  wrapped), the measured pitch, the rates and the rotor speeds (the last two
  by default) inside finite bounds; the reward is per unit of simulated time
  and bounded (its return does not grow with the rate), with the quadratic
  yaw error on the wrapped angle; episodes terminate at a rate limit too,
  with ``info["reason"]``; the registered specs set ``max_episode_steps``;
  ids ``drrs/DRRS-Paper-v1``, ``drrs/DRRS-Aero2-v1``, ``drrs/DRRS-Random-v1``.
* v0: ``drrs/DRRS-v0`` (:class:`~drrs.envs.DRRSEnv`): float64 spaces, the
  measured angles and the reference in the observation, a per-step reward.
"""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from drrs.checks import check_positive as _check_positive
from drrs.commands import Command
from drrs.effects import RigEffects, measure
from drrs.envs.drrs_env import (
    DEFAULT_ACCELERATION_AUTHORITY,
    DEFAULT_ENV_RATE,
    DEFAULT_TIME_LIMIT,
    DRRSEnv,
)
from drrs.params import PlantParams
from drrs.simulation import DEFAULT_PHI_V_LIMIT

FloatArray = NDArray[np.float64]
Float32Array = NDArray[np.float32]

#: Default bound of ``|dphi_v|`` and ``|dphi_h|`` that terminates an episode [rad/s].
DEFAULT_RATE_LIMIT = 50.0
#: Default cap of the cost [1] (above ``2 pi^2 + 0.02``, the most the default weights give).
DEFAULT_COST_MAX = 20.0
#: Default number of steps of a ``-v1`` episode (``DEFAULT_TIME_LIMIT * DEFAULT_ENV_RATE``).
DEFAULT_MAX_EPISODE_STEPS = round(DEFAULT_TIME_LIMIT * DEFAULT_ENV_RATE)
_TWO_PI = 2.0 * math.pi


def wrap_angle(x: Any) -> Any:
    """``x`` wrapped to ``(-pi, pi]`` [rad] (``pi - ((pi - x) mod 2 pi)``), elementwise."""
    w = math.pi - np.mod(math.pi - np.asarray(x, dtype=float), _TWO_PI)
    return np.where(w <= -math.pi, math.pi, w)  # (pi - x) mod 2 pi rounded up to 2 pi


def _wrap(x: float) -> float:
    """:func:`wrap_angle` of one float."""
    w = math.pi - (math.pi - x) % _TWO_PI
    return math.pi if w <= -math.pi else w


class DRRSEnvV1(DRRSEnv):
    """The tracking task of the DRRS rig (see the module notes for spaces, reward and ending).

    Parameters
    ----------
    params, plant, effects, rate, command, randomize, pitch_limit, time_limit,
    acceleration_authority, max_substep, render_mode
        As for :class:`~drrs.envs.DRRSEnv`. ``command`` defaults to
        ``"random_step"``: a new step at every reset, ``r_v`` uniform on
        ``[-pi/4, pi/4]``, ``r_h`` on ``[-pi/2, pi/2]``.
    observe_rates : bool
        Put the true rates in the observation (default on).
    observe_rotors : bool
        Put the rotor speeds acting on the arm, ``w / rotor_limit``, in the
        observation (default on).
    tracking_weight, effort_weight : float
        Weights of the cost (defaults 1 and 0.01).
    cost_max : float
        Cap of the cost of a step (default 20).
    rate_limit : float
        ``|dphi_v|`` or ``|dphi_h|`` that ends an episode [rad/s] (default 50).

    Notes
    -----
    Seeding is that of :class:`~drrs.envs.DRRSEnv`: ``reset(seed=s)`` makes the
    measurement noise, the plant draw (``randomize=True``, from
    :func:`drrs.montecarlo.sample_plant`) and the command draw reproducible;
    later resets without a seed continue the same streams.

    ``gymnasium.make`` wraps the environment in a ``TimeLimit`` of the spec's
    ``max_episode_steps`` (2000: 20 s at 100 Hz). When another ``rate`` or
    ``time_limit`` is given, pass ``max_episode_steps=round(time_limit *
    rate)`` too, else the wrapper truncates at step 2000 whatever the rate.

    """

    def __init__(
        self,
        params: PlantParams | str = "paper",
        *,
        plant: str = "gimbal",
        effects: RigEffects | str | None = None,
        rate: float = DEFAULT_ENV_RATE,
        command: Command | str | None = "random_step",
        randomize: bool = False,
        observe_rates: bool = True,
        observe_rotors: bool = True,
        tracking_weight: float = 1.0,
        effort_weight: float = 0.01,
        cost_max: float = DEFAULT_COST_MAX,
        rate_limit: float = DEFAULT_RATE_LIMIT,
        pitch_limit: float = DEFAULT_PHI_V_LIMIT,
        time_limit: float = DEFAULT_TIME_LIMIT,
        acceleration_authority: float = DEFAULT_ACCELERATION_AUTHORITY,
        max_substep: float = 1e-3,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(
            params,
            plant=plant,
            effects=effects,
            rate=rate,
            command=command,
            randomize=randomize,
            observe_rates=observe_rates,
            tracking_weight=tracking_weight,
            effort_weight=effort_weight,
            pitch_limit=pitch_limit,
            time_limit=time_limit,
            acceleration_authority=acceleration_authority,
            max_substep=max_substep,
            render_mode=render_mode,
        )
        self.observe_rotors = bool(observe_rotors)
        self.cost_max = _check_positive("cost_max", cost_max, "")
        self.rate_limit = _check_positive("rate_limit", rate_limit, "rad/s")
        bound = [math.pi, math.pi, math.pi / 2]
        if self.observe_rates:
            bound += [self.rate_limit, self.rate_limit]
        if self.observe_rotors:
            bound += [1.0, 1.0]
        high = np.array(bound, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)  # type: ignore[assignment]
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)  # type: ignore[assignment]
        self._high = high

    def errors(self, t: float | None = None) -> FloatArray:
        """The true tracking errors ``[r_v - phi_v, wrap(r_h - phi_h)]`` at ``t`` (default now)."""
        r = self.command.r(self.t if t is None else t)
        return np.array([r[0] - self._s[0], _wrap(r[1] - self._s[1])])

    def cost(self, action: FloatArray) -> float:
        """``tracking_weight |e|^2 + effort_weight |action|^2`` (uncapped) now."""
        e = self.errors()
        a = np.asarray(action, dtype=float)
        return self.tracking_weight * float(e @ e) + self.effort_weight * float(a @ a)

    def step(self, action: Any) -> tuple[Float32Array, SupportsFloat, bool, bool, dict[str, Any]]:  # type: ignore[override]
        """Hold ``action * rotor_limit`` for one period; measure; score (see the module notes)."""
        a, w_cmd, reason = self._advance(action)
        t = self.t
        s = self._s
        if reason == "ok" and abs(s[0]) >= self.pitch_limit:
            reason = "pitch_limit"
        elif reason == "ok" and max(abs(s[2]), abs(s[3])) > self.rate_limit:
            reason = "rate_limit"
        terminated = reason != "ok"
        truncated = not terminated and self._k >= self.max_steps
        if truncated:
            reason = "time_limit"
        self._ended = terminated or truncated
        y = measure(s, self.effects, self.np_random)
        r = self.command.r(t)
        e_v, e_h = r[0] - s[0], _wrap(r[1] - s[1])
        a0, a1 = float(a[0]), float(a[1])
        cost = self.tracking_weight * (e_v * e_v + e_h * e_h) + self.effort_weight * (
            a0 * a0 + a1 * a1
        )
        reward = -self.h * min(cost, self.cost_max)
        if terminated:
            reward -= self.cost_max * max(self.time_limit - t, 0.0)
        info = self._info(t, w_cmd, reason)
        info["cost"] = float(cost)
        return self._observe(y, r), float(reward), terminated, truncated, info

    def _observation(self, y: FloatArray, t: float) -> Float32Array:  # type: ignore[override]
        return self._observe(y, self.command.r(t))

    def _observe(self, y: FloatArray, r: FloatArray) -> Float32Array:
        """The observation for the measured angles ``y`` and the reference ``r``."""
        s = self._s
        parts = [r[0] - y[0], _wrap(r[1] - y[1]), y[0]]
        if self.observe_rates:
            parts += [s[2], s[3]]
        if self.observe_rotors:
            w = self._w_applied
            parts += [w[0] / self.rotor_limit, w[1] / self.rotor_limit]
        obs = np.array(parts, dtype=np.float32)
        return np.minimum(np.maximum(obs, -self._high, out=obs), self._high, out=obs)

    def _info(self, t: float, w_cmd: FloatArray, status: str) -> dict[str, Any]:
        return {
            "t": t,
            "x": self._s[:4].copy(),
            "rotor_speed": self._w_applied.copy(),
            "w_cmd": np.array(w_cmd, dtype=float),
            "reason": status,
        }
