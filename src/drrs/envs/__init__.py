"""Gymnasium environments of drrs (``pip install drrs[gym]``).

Importing this module registers:

* ``drrs/DRRS-Paper-v1``: the paper's Table 1 plant, ideal (no rig effects);
* ``drrs/DRRS-Aero2-v1``: the Quanser Aero 2 with its rig effects;
* ``drrs/DRRS-Random-v1``: a plant drawn at every reset from the Monte-Carlo
  distribution (:func:`drrs.montecarlo.sample_plant`), ideal;
* ``drrs/DRRS-v0``: the first version (:class:`DRRSEnv`), kept as it was.

The ``-v1`` environments are :class:`DRRSEnvV1` (the tracking task: float32
spaces, tracking errors observed, a bounded reward per unit time,
termination on runaway) with a new step command drawn at every reset, at
100 Hz for 20 s (``max_episode_steps=2000``). Gymnasium 1.x finds a package's
environments through the module part of the id, so without importing
anything first::

    import gymnasium
    env = gymnasium.make("drrs.envs:drrs/DRRS-Aero2-v1")

and after ``import drrs.envs`` plain ``gymnasium.make("drrs/DRRS-Aero2-v1")``
works. :class:`SampledControllerPolicy` lets a drrs controller drive the
environments.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from drrs.envs.drrs_env import (
    DEFAULT_ACCELERATION_AUTHORITY,
    DEFAULT_ENV_RATE,
    DEFAULT_TIME_LIMIT,
    DRRSEnv,
    default_rotor_limit,
)
from drrs.envs.drrs_env_v1 import (
    DEFAULT_COST_MAX,
    DEFAULT_MAX_EPISODE_STEPS,
    DEFAULT_RATE_LIMIT,
    DRRSEnvV1,
    wrap_angle,
)
from drrs.envs.policy import SampledControllerPolicy

#: The id of the first environment.
ENV_ID = "drrs/DRRS-v0"

#: The ``-v1`` ids and the keyword arguments of :class:`DRRSEnvV1` each stands for.
V1_ENVS: dict[str, dict[str, Any]] = {
    "drrs/DRRS-Paper-v1": {"params": "paper"},
    "drrs/DRRS-Aero2-v1": {"params": "quanser_aero2", "effects": "quanser_aero2"},
    "drrs/DRRS-Random-v1": {"randomize": True},
}

__all__ = [
    "DEFAULT_ACCELERATION_AUTHORITY",
    "DEFAULT_COST_MAX",
    "DEFAULT_ENV_RATE",
    "DEFAULT_MAX_EPISODE_STEPS",
    "DEFAULT_RATE_LIMIT",
    "DEFAULT_TIME_LIMIT",
    "ENV_ID",
    "V1_ENVS",
    "DRRSEnv",
    "DRRSEnvV1",
    "SampledControllerPolicy",
    "default_rotor_limit",
    "register",
    "wrap_angle",
]


def register() -> None:
    """Register the environments with Gymnasium (done on import; idempotent)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="drrs.envs.drrs_env:DRRSEnv")
    for env_id, kwargs in V1_ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="drrs.envs.drrs_env_v1:DRRSEnvV1",
                kwargs=dict(kwargs),
                max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
            )


register()
