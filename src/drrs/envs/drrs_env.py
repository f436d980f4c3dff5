"""The sampled loop of a DRRS rig as a Gymnasium environment (``drrs/DRRS-v0``).

One :meth:`DRRSEnv.step` is one sample period ``h = 1/rate`` of a rig: the
action is the rotor speed command, held over the period (zero-order hold);
the plant with its rig effects is advanced by
:class:`drrs.sampled.PlantIntegrator` (rotor saturation and lag, gravity,
friction, disturbances); the encoders are read at the end of the period
through :func:`drrs.effects.measure` (noise, then quantization). An input
delay of ``effects.input_delay`` samples is the environment's own queue of
commands, the rotors being at rest before the first command arrives.

Spaces
------
action
    ``Box(-1, 1, (2,), float64)``: the rotor speed commands of rotors ``a``
    and ``b`` as fractions of the rotor limit, ``w_cmd = action * rotor_limit``
    [rad/s] (clipped to ``[-1, 1]``). The limit is ``effects.rotor_limit``;
    when the effects have none, the speed at which every direction of angular
    acceleration up to ``acceleration_authority`` (default 50 rad/s^2) is
    reachable at hover, ``sqrt(acceleration_authority / sigma_min(Theta2))``.
observation
    ``Box((4,) or (6,), float64)``: the measured angles ``[phi_v, phi_h]``
    [rad], with ``observe_rates=True`` the true rates ``[dphi_v, dphi_h]``
    [rad/s] (a rig estimates them; without this option the agent must), then
    the reference ``r(t)`` [rad] at the time of the measurement. Bounds:
    pitch angles ``+-pi/2``, yaw angles ``+-100 rad``, rates ``+-100 rad/s``;
    values beyond are clipped to them (like an encoder counter's range).

Reward
------
``-(tracking_weight |r(t) - phi(t)|^2 + effort_weight |action|^2)`` per step,
``phi`` the true angles at the end of the period, ``action`` the clipped
normalized command over it (defaults 1 and 0.01).

Episode end
-----------
``terminated`` when ``|phi_v|`` reaches ``pitch_limit`` (default 80 deg) or the
state stops being finite; ``truncated`` at ``time_limit`` (default 20 s of
simulated time, ``round(time_limit * rate)`` steps).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from drrs.checks import check_positive as _check_positive
from drrs.commands import Command, Step
from drrs.effects import RigEffects, applied_rotor_speed, measure, preset_effects
from drrs.effects.plant import PlantIntegrator
from drrs.errors import ConfigError
from drrs.model import check_plant, theta2, theta_true
from drrs.montecarlo import sample_plant
from drrs.params import PlantParams, preset
from drrs.simulation import DEFAULT_PHI_V_LIMIT, check_start

FloatArray = NDArray[np.float64]

#: Bound of the observed pitch angles [rad].
PITCH_RANGE = math.pi / 2
#: Bound of the observed yaw angles [rad].
YAW_RANGE = 100.0
#: Bound of the observed rates [rad/s].
RATE_RANGE = 100.0
#: Default sample rate of the environment [Hz].
DEFAULT_ENV_RATE = 100.0
#: Default episode length [s of simulated time].
DEFAULT_TIME_LIMIT = 20.0
#: Angular acceleration every direction of which the default rotor limit reaches [rad/s^2].
DEFAULT_ACCELERATION_AUTHORITY = 50.0
#: ``command="random_step"``: ``r_v`` uniform on +-this [rad] (the Monte-Carlo study's).
RANDOM_STEP_PITCH = math.pi / 4
#: ``command="random_step"``: ``r_h`` uniform on +-this [rad].
RANDOM_STEP_YAW = math.pi / 2


def default_rotor_limit(
    params: PlantParams, acceleration_authority: float = DEFAULT_ACCELERATION_AUTHORITY
) -> float:
    """``sqrt(a / sigma_min(Theta2))`` [rad/s]: reaches any acceleration ``|v| <= a`` at hover.

    With ``Omega = Theta2^-1 v``, ``|Omega_i| <= |v| / sigma_min`` and ``|w_i| = sqrt(|Omega_i|)``.
    """
    smin = float(np.linalg.svd(theta2(params), compute_uv=False)[-1])
    return math.sqrt(float(acceleration_authority) / smin)


def _weight(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v >= 0):
        raise ConfigError(f"{name}={value!r} must be a finite number >= 0")
    return v


class DRRSEnv(gymnasium.Env[FloatArray, FloatArray]):
    """The DRRS rig's sampled loop (see the module notes for spaces, reward and ending).

    Parameters
    ----------
    params : PlantParams or str
        The plant or a preset name (:func:`drrs.preset`; default ``"paper"``).
    plant : {"gimbal", "paper"}
        The physical gimbal model (default) or the paper's printed equations.
    effects : RigEffects or str, optional
        Rig effects or an effects preset name (:func:`drrs.effects.preset_effects`);
        default none (the ideal plant).
    rate : float
        Sample rate [Hz], default 100.
    command : Command or "random_step", optional
        The reference; default :class:`drrs.Step` (the paper's). ``"random_step"``
        draws a step at every reset: ``r_v`` uniform on ``[-pi/4, pi/4]``,
        ``r_h`` on ``[-pi/2, pi/2]``.
    randomize : bool
        Draw the plant at every reset from the Monte-Carlo distribution
        (:func:`drrs.montecarlo.sample_plant`); the effects are kept.
    observe_rates : bool
        Put the true rates in the observation.
    tracking_weight, effort_weight : float
        Weights of the reward.
    pitch_limit : float
        ``|phi_v|`` that ends an episode [rad], in ``(0, pi/2)``; default 80 deg.
    time_limit : float
        Episode length [s].
    acceleration_authority : float
        Sets the rotor limit when the effects have none (see :func:`default_rotor_limit`).
    max_substep : float
        Largest RK4 substep of the plant between samples [s].
    render_mode : {"rgb_array"}, optional
        ``render()`` returns an image (height, width, 3) of the arm.

    Notes
    -----
    Randomness comes from ``reset(seed=...)``: the measurement noise from the
    environment's ``np_random`` (the same stream as
    ``numpy.random.default_rng(seed)``, as in :func:`drrs.sampled.simulate_sampled`),
    the plant and command draws from a generator spawned from it.
    ``reset(options={"x0": [...]})`` starts from another state (default at
    rest at zero).

    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}  # noqa: RUF012

    def __init__(
        self,
        params: PlantParams | str = "paper",
        *,
        plant: str = "gimbal",
        effects: RigEffects | str | None = None,
        rate: float = DEFAULT_ENV_RATE,
        command: Command | str | None = None,
        randomize: bool = False,
        observe_rates: bool = False,
        tracking_weight: float = 1.0,
        effort_weight: float = 0.01,
        pitch_limit: float = DEFAULT_PHI_V_LIMIT,
        time_limit: float = DEFAULT_TIME_LIMIT,
        acceleration_authority: float = DEFAULT_ACCELERATION_AUTHORITY,
        max_substep: float = 1e-3,
        render_mode: str | None = None,
    ) -> None:
        self.nominal_params = preset(params) if isinstance(params, str) else params
        if not isinstance(self.nominal_params, PlantParams):
            raise ConfigError("params must be a drrs.PlantParams or a preset name")
        self.plant = check_plant(plant)
        if effects is None:
            effects = RigEffects()
        elif isinstance(effects, str):
            effects = preset_effects(effects)
        if not isinstance(effects, RigEffects):
            raise ConfigError("effects must be a drrs.effects.RigEffects, a preset name or None")
        self.base_effects = effects
        self.rate = _check_positive("rate", rate, "Hz")
        self.h = 1.0 / self.rate
        if isinstance(command, str) and command != "random_step":
            raise ConfigError(f"command={command!r}: give a drrs Command or 'random_step'")
        if command is not None and not isinstance(command, (Command, str)):
            raise ConfigError("command must be a drrs Command, 'random_step' or None")
        self.command_option: Command | str = Step() if command is None else command
        self.randomize = bool(randomize)
        self.observe_rates = bool(observe_rates)
        self.tracking_weight = _weight("tracking_weight", tracking_weight)
        self.effort_weight = _weight("effort_weight", effort_weight)
        if not (0 < pitch_limit < math.pi / 2):
            raise ConfigError(f"pitch_limit={pitch_limit!r} rad must lie in (0, pi/2)")
        self.pitch_limit = float(pitch_limit)
        self.time_limit = _check_positive("time_limit", time_limit, "seconds")
        self.max_steps = max(1, round(self.time_limit * self.rate))
        self.acceleration_authority = _check_positive(
            "acceleration_authority", acceleration_authority, "rad/s^2"
        )
        self.max_substep = _check_positive("max_substep", max_substep, "seconds")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode={render_mode!r}: only 'rgb_array' is supported")
        self.render_mode = render_mode

        n_obs = 6 if self.observe_rates else 4
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        angles = [PITCH_RANGE, YAW_RANGE]
        bound = np.array(angles + ([RATE_RANGE, RATE_RANGE] if self.observe_rates else []) + angles)
        self.observation_space = spaces.Box(-bound, bound, shape=(n_obs,), dtype=np.float64)
        self._bound = bound

        self._draw_rng: np.random.Generator | None = None
        self._configure(self.nominal_params, self._fixed_command())
        self._s = np.zeros(6)
        self._k = 0
        self._pending: deque[FloatArray] = deque()
        self._w_applied = np.zeros(2)
        self._ended = True

    # -- episode set-up -------------------------------------------------

    def _fixed_command(self) -> Command:
        c = self.command_option
        return c if isinstance(c, Command) else Step([0.0, 0.0])

    def _configure(self, params: PlantParams, command: Command) -> None:
        self.params = params
        self.command = command
        self.theta = theta_true(params, self.plant)
        if math.isinf(self.base_effects.rotor_limit):
            limit = default_rotor_limit(params, self.acceleration_authority)
            self.effects = dataclasses.replace(self.base_effects, rotor_limit=limit)
        else:
            self.effects = self.base_effects
        self.rotor_limit = float(self.effects.rotor_limit)
        self._integrator = PlantIntegrator(
            params, self.effects, theta=self.theta, plant=self.plant, max_step=self.max_substep
        )

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Start an episode; ``options={"x0": (4,)}`` sets the initial state."""
        super().reset(seed=seed)
        if seed is not None or self._draw_rng is None:
            self._draw_rng = self.np_random.spawn(1)[0]
        rng = self._draw_rng
        params = sample_plant(rng) if self.randomize else self.nominal_params
        if self.command_option == "random_step":
            command: Command = Step(
                [
                    float(rng.uniform(-RANDOM_STEP_PITCH, RANDOM_STEP_PITCH)),
                    float(rng.uniform(-RANDOM_STEP_YAW, RANDOM_STEP_YAW)),
                ]
            )
        else:
            command = self._fixed_command()
        self._configure(params, command)
        x0 = None if options is None else options.get("x0")
        x = check_start(
            None if x0 is None else np.asarray(x0, dtype=float),
            command,
            self.time_limit,
            self.pitch_limit,
        )
        self._s = np.concatenate([x, np.zeros(2)])
        self._k = 0
        self._pending = deque(np.zeros(2) for _ in range(self.effects.input_delay))
        self._w_applied = np.zeros(2)
        self._ended = False
        y = measure(self._s, self.effects, self.np_random)
        return self._observation(y, 0.0), self._info(0.0, np.zeros(2), "ok")

    # -- one sample period ----------------------------------------------

    @property
    def t(self) -> float:
        """Simulated time of the last measurement [s]."""
        return self._k * self.h

    @property
    def state(self) -> FloatArray:
        """The extended plant state ``[phi_v, phi_h, dphi_v, dphi_h, w_a, w_b]`` (a copy)."""
        return self._s.copy()

    def _advance(self, action: Any) -> tuple[FloatArray, FloatArray, str]:
        """Hold the clipped ``action`` for one period: ``(action, w_cmd, status)``.

        ``status`` is ``"nonfinite"`` when the integration left the finite
        numbers (the state is then kept at its last finite value), else ``"ok"``.
        """
        if self._ended:
            raise ConfigError("the episode has ended (or not started): call reset() first")
        a = np.asarray(action, dtype=float).reshape(2)
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"action {a.tolist()} is not finite")
        a = np.clip(a, -1.0, 1.0)
        w_cmd = a * self.rotor_limit
        if self._pending:
            self._pending.append(w_cmd)
            w_applied = self._pending.popleft()
        else:
            w_applied = w_cmd
        s_new = self._integrator.advance(self._s, w_applied, self.h)
        self._k += 1
        status = "ok"
        if np.all(np.isfinite(s_new)):
            self._s = s_new
        else:
            status = "nonfinite"
        self._w_applied = applied_rotor_speed(self._s, w_applied, self.effects)
        return a, w_cmd, status

    def step(
        self, action: FloatArray
    ) -> tuple[FloatArray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Hold ``action * rotor_limit`` for one period; measure; score."""
        a, w_cmd, status = self._advance(action)
        t = self.t
        terminated = status != "ok"
        if not terminated and abs(self._s[0]) >= self.pitch_limit:
            status = "phi_v_limit"
            terminated = True
        truncated = not terminated and self._k >= self.max_steps
        self._ended = terminated or truncated
        y = measure(self._s, self.effects, self.np_random)
        e = self.command.r(t) - self._s[:2]
        reward = -(self.tracking_weight * float(e @ e) + self.effort_weight * float(a @ a))
        return self._observation(y, t), reward, terminated, truncated, self._info(t, w_cmd, status)

    def _observation(self, y: FloatArray, t: float) -> FloatArray:
        parts = [np.asarray(y[:2], dtype=float)]
        if self.observe_rates:
            parts.append(self._s[2:4])
        parts.append(self.command.r(t))
        return np.clip(np.concatenate(parts), -self._bound, self._bound)

    def _info(self, t: float, w_cmd: FloatArray, status: str) -> dict[str, Any]:
        return {
            "t": t,
            "x": self._s[:4].copy(),
            "rotor_speed": self._w_applied.copy(),
            "w_cmd": np.array(w_cmd, dtype=float),
            "status": status,
        }

    # -- rendering -------------------------------------------------------

    def render(self) -> Any:  # noqa: D102
        if self.render_mode != "rgb_array":
            return None
        from drrs.envs.render import render_arm

        r = self.command.r(self.t)
        s = self._s
        label = (
            f"t = {self.t:6.2f} s\n"
            f"phi_v = {math.degrees(s[0]):7.2f} deg (r {math.degrees(r[0]):7.2f})\n"
            f"phi_h = {math.degrees(s[1]):7.2f} deg (r {math.degrees(r[1]):7.2f})"
        )
        return render_arm(
            float(s[0]),
            float(s[1]),
            self.params.beta_a,
            self.params.beta_b,
            reference=(float(r[0]), float(r[1])),
            label=label,
        )
