"""Replaying a recorded run: the model against the record, the controller against it.

* :func:`replay_model` drives the plant model with the recorded commands, held
  between the recorded write times, and compares the angles it predicts with
  the recorded measurements: on hardware the residual measures model error;
  on a :class:`~drrs.rig.simulated.SimulatedRig` without noise it is zero up
  to the encoder grid.
* :func:`replay_controller` feeds the recorded measurements to a controller
  and compares its commands with the recorded ones: a deterministic controller
  reproduces them exactly.
"""

from __future__ import annotations

import inspect
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.effects import RigEffects, quantize
from drrs.effects.plant import PlantIntegrator
from drrs.errors import ConfigError
from drrs.params import PlantParams
from drrs.rig.recorder import Recording
from drrs.sampled import SampledController
from drrs.validate import check_arguments

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ModelReplay:
    """The model's prediction of a recorded run.

    Attributes
    ----------
    t : (n,) read times [s]
    measured : (n, 2) recorded angles [rad]
    predicted : (n, 2) model angles at the read times [rad]
    predicted_encoder : (n, 2) the same on the encoder grid [rad]
    residual_rms, residual_max : (2,) of ``measured - predicted`` [rad]

    """

    t: FloatArray
    measured: FloatArray
    predicted: FloatArray
    predicted_encoder: FloatArray
    residual_rms: FloatArray
    residual_max: FloatArray


@dataclass(frozen=True)
class ControllerReplay:
    """A controller's commands on a recorded run's measurements.

    Attributes
    ----------
    w_cmd : (n, 2) recomputed commands [rad/s]
    recorded : (n, 2) recorded commands [rad/s]
    max_difference : largest ``|w_cmd - recorded|`` [rad/s]

    """

    w_cmd: FloatArray
    recorded: FloatArray
    max_difference: float


def _require(rec: Recording) -> None:
    if rec.data.shape[0] == 0:
        raise ConfigError("the recording holds no samples; nothing to replay")


def replay_model(
    rec: Recording,
    params: PlantParams,
    effects: RigEffects | None = None,
    *,
    x0: FloatArray | None = None,
    max_substep: float = 1e-3,
    plant: str = "gimbal",
) -> ModelReplay:
    """Drive the plant model with a recording's commands.

    Parameters
    ----------
    rec : Recording
        From :func:`~drrs.rig.recorder.read_recording`.
    params, effects
        The model; ``effects.input_delay`` counts writes, as on
        :class:`~drrs.rig.simulated.SimulatedRig`. Noise is not simulated.
    x0 : (4,), optional
        Initial state; default at rest at the first recorded angles.
    max_substep : float
        Largest RK4 substep [s].
    plant : {"gimbal", "paper"}
        The plant model: the physical gimbal (default) or the paper's printed
        equations, as for :class:`~drrs.sampled.PlantIntegrator`.

    Notes
    -----
    Each command is held from its write time (the read time if the rig did
    not report one) to the next write.

    """
    check_arguments(params=params, effects=effects, x0=x0, max_substep=max_substep, plant=plant)
    _require(rec)
    effects = RigEffects() if effects is None else effects
    t = rec.column("t")
    tw = rec.column("t_write")
    y = np.column_stack([rec.column("phi_v"), rec.column("phi_h")])
    w_rec = np.column_stack([rec.column("w_cmd_a"), rec.column("w_cmd_b")])
    x0 = np.array([y[0, 0], y[0, 1], 0.0, 0.0]) if x0 is None else np.asarray(x0, dtype=float)
    s = np.concatenate([x0, np.zeros(2)])
    kw: dict[str, Any] = (
        {"plant": plant} if "plant" in inspect.signature(PlantIntegrator).parameters else {}
    )
    if not kw and plant != "gimbal":
        raise ConfigError(f"plant={plant!r}: this version of drrs has only the gimbal plant")
    integ = PlantIntegrator(params, effects, max_step=max_substep, **kw)
    pending: deque[FloatArray] = deque(np.zeros(2) for _ in range(effects.input_delay))
    applied = np.zeros(2)
    t_prev = float(t[0])
    pred = np.empty_like(y)

    def go(to: float) -> None:
        nonlocal s, t_prev
        if to > t_prev:
            s = integ.advance(s, applied, to - t_prev)
            t_prev = to

    for i in range(len(t)):
        go(float(t[i]))
        pred[i] = s[:2]
        go(float(tw[i]) if math.isfinite(tw[i]) else float(t[i]))
        w = w_rec[i].copy()
        if pending:
            pending.append(w)
            w = pending.popleft()
        applied = w
    res = y - pred
    return ModelReplay(
        t=t,
        measured=y,
        predicted=pred,
        predicted_encoder=quantize(pred, effects),
        residual_rms=np.sqrt(np.mean(res**2, axis=0)),
        residual_max=np.max(np.abs(res), axis=0),
    )


def replay_controller(rec: Recording, controller: SampledController) -> ControllerReplay:
    """Recompute a recording's commands from its measurements.

    The controller is stepped at the times the real-time loop gave it: the
    recorded reading times ``t`` (a recording whose metadata says
    ``"sample_times": "measured"``), or else, for a recording made before the
    loop measured them, the nominal times ``k h`` of its sample numbers.

    Raises
    ------
    ConfigError
        If the recording is empty or its rate differs from the controller's.

    """
    _require(rec)
    rate = rec.meta.get("rate")
    if isinstance(rate, (int, float)) and abs(float(rate) - controller.rate) > 1e-9 * rate:
        raise ConfigError(
            f"the recording ran at {rate:g} Hz but the controller at {controller.rate:g} Hz; "
            "replay at the recorded rate"
        )
    ks = rec.column("k")
    y = np.column_stack([rec.column("phi_v"), rec.column("phi_h")])
    w_rec = np.column_stack([rec.column("w_cmd_a"), rec.column("w_cmd_b")])
    measured = rec.meta.get("sample_times") == "measured"
    times = rec.column("t") if measured else ks * controller.h
    out = np.empty_like(w_rec)
    state = controller.init(y[0])
    for i in range(len(ks)):
        out[i], state = controller.step(float(times[i]), y[i], state)
    return ControllerReplay(
        w_cmd=out, recorded=w_rec, max_difference=float(np.max(np.abs(out - w_rec)))
    )
