"""A rig simulated in wall-clock time, so the whole real-time loop runs without hardware."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from drrs.effects import RigEffects, applied_rotor_speed, measure
from drrs.effects.plant import PlantIntegrator
from drrs.errors import ConfigError
from drrs.params import PlantParams
from drrs.rig.interface import Measurement, Rig, RigError
from drrs.validate import check_arguments

FloatArray = NDArray[np.float64]

#: Longest time one reading or write of a :class:`SimulatedRig` may advance
#: the plant [s]: a second, hundreds of sample periods of any loop. A clock
#: that jumps further (a process suspended, a clock that is not monotonic) is
#: refused with a :class:`~drrs.rig.interface.RigError` naming the jump,
#: rather than integrated, which at 1 ms substeps would take a million
#: substeps for each 1000 s of the jump.
MAX_ADVANCE = 1.0


class SimulatedRig(Rig):
    """The plant with its effects, advanced to the clock's time at every read.

    Parameters
    ----------
    params : PlantParams
        The plant.
    effects : RigEffects, optional
        Its effects; default none. ``input_delay`` counts writes: a command
        reaches the rotors ``input_delay`` writes after it is written.
    x0 : (4,), optional
        Initial state, default at rest at zero; the rotors start at rest.
    seed : int
        Seed of the measurement noise.
    clock : callable
        Monotonic clock [s]; default :func:`time.monotonic`. A test can pass
        a fake clock to run the rig deterministically.
    max_substep : float
        Largest RK4 substep of the plant [s].
    plant : {"gimbal", "paper"}
        The plant model: the physical gimbal (default) or the paper's printed
        equations (:class:`~drrs.sampled.PlantIntegrator`).

    Raises
    ------
    RigError
        From :meth:`read` and :meth:`write`, when the clock has moved more than
        :data:`MAX_ADVANCE` since the last reading or write (the message gives
        the jump, how late the loop is); :meth:`stop_motors` then still stops
        the motors, leaving the plant where it was.

    Notes
    -----
    A command takes effect at the time of its write (returned by
    :meth:`write`) and is held until the next (zero-order hold), as
    :func:`drrs.sampled.simulate_sampled` holds it; with the read and write
    times recorded, a run can be replayed through the model exactly
    (:mod:`drrs.rig.replay`).

    """

    def __init__(
        self,
        params: PlantParams,
        effects: RigEffects | None = None,
        *,
        x0: FloatArray | None = None,
        seed: int = 0,
        clock: Callable[[], float] = time.monotonic,
        max_substep: float = 1e-3,
        plant: str = "gimbal",
    ) -> None:
        check_arguments(
            params=params, effects=effects, x0=x0, seed=seed, max_substep=max_substep, plant=plant
        )
        self.params = params
        self.effects = RigEffects() if effects is None else effects
        x0 = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float)
        if x0.shape != (4,) or not np.all(np.isfinite(x0)):
            raise ConfigError("x0 must be four finite numbers [phi_v, phi_h, dphi_v, dphi_h]")
        self._s = np.concatenate([x0, np.zeros(2)])
        self._rng = np.random.default_rng(seed)
        self._clock = clock
        self._t0: float | None = None
        self._t_last = 0.0
        self._applied = np.zeros(2)
        self._pending: deque[FloatArray] = deque(
            np.zeros(2) for _ in range(self.effects.input_delay)
        )
        self._seq = 0
        self.stopped = False
        self.plant = plant
        self._plant = PlantIntegrator(self.params, self.effects, max_step=max_substep, plant=plant)
        # Load the compiled plant now, not inside the first period of a loop.
        self._plant.advance(self._s, self._applied, 1e-6)

    @property
    def state(self) -> FloatArray:
        """The true extended state ``[phi_v, phi_h, dphi_v, dphi_h, w_a, w_b]`` (a copy)."""
        return self._s.copy()

    def _advance_to_now(self, *, stopping: bool = False) -> float:
        now = self._clock()
        if self._t0 is None:
            self._t0 = now
            self._t_last = now
        elif now > self._t_last:
            jump = now - self._t_last
            if not jump <= MAX_ADVANCE:
                if stopping:
                    # The motors stop whatever the clock did; the plant is left
                    # where it was rather than run through the jump.
                    self._t_last = now
                    return self._t_last - self._t0
                raise RigError(
                    f"the simulated rig's clock jumped {jump:.6g} s since its last reading, "
                    f"more than the {MAX_ADVANCE:g} s one reading may advance the plant: the "
                    f"loop is {jump:.6g} s late (a suspended process or a clock that is not "
                    "monotonic?)"
                )
            self._s = self._plant.advance(self._s, self._applied, jump)
            self._t_last = now
        return self._t_last - self._t0

    def read(self) -> Measurement:  # noqa: D102
        t = self._advance_to_now()
        self._seq += 1
        return Measurement(
            t=t,
            angles=measure(self._s, self.effects, self._rng),
            rotor_speed=applied_rotor_speed(self._s, self._applied, self.effects),
            seq=self._seq,
        )

    def write(self, w_cmd: FloatArray) -> float | None:  # noqa: D102
        if self.stopped:
            return None
        t = self._advance_to_now()
        w = np.array(w_cmd, dtype=float)
        if self._pending:
            self._pending.append(w)
            w = self._pending.popleft()
        self._applied = w
        return t

    def stop_motors(self) -> None:  # noqa: D102
        if self._t0 is not None:
            self._advance_to_now(stopping=True)
        self._applied = np.zeros(2)
        self._pending = deque(np.zeros(2) for _ in range(len(self._pending)))
        self.stopped = True
