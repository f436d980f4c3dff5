"""Gymnasium environments of drrs (``pip install drrs[gym]``).

Importing this module registers ``drrs/DRRS-v0`` (:class:`DRRSEnv`). Gymnasium
1.x finds a package's environments through the module part of the id, so
without importing anything first::

    import gymnasium
    env = gymnasium.make("drrs.envs:drrs/DRRS-v0", effects="quanser_aero2")

and after ``import drrs.envs`` plain ``gymnasium.make("drrs/DRRS-v0")`` works.
:class:`SampledControllerPolicy` lets a drrs controller drive the environment.
"""

from __future__ import annotations

import gymnasium

from drrs.envs.drrs_env import (
    DEFAULT_ACCELERATION_AUTHORITY,
    DEFAULT_ENV_RATE,
    DEFAULT_TIME_LIMIT,
    DRRSEnv,
    default_rotor_limit,
)
from drrs.envs.policy import SampledControllerPolicy

#: The id of the environment.
ENV_ID = "drrs/DRRS-v0"

__all__ = [
    "DEFAULT_ACCELERATION_AUTHORITY",
    "DEFAULT_ENV_RATE",
    "DEFAULT_TIME_LIMIT",
    "ENV_ID",
    "DRRSEnv",
    "SampledControllerPolicy",
    "default_rotor_limit",
    "register",
]


def register() -> None:
    """Register ``drrs/DRRS-v0`` with Gymnasium (done on import; idempotent)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="drrs.envs.drrs_env:DRRSEnv")


register()
