"""The compiled ``robust``: its bundle and its answers to the compiled loops.

The operations are those of :mod:`drrs.fast.kinds`.

``robust`` identifies the plant before it closes the loop (the supervisor's
:func:`~drrs.control.supervisor.excitation` while its closed-loop clock has
not started), inverts its least-squares estimate of ``Theta`` (in the joint
state), and integrates the estimator and the supervisor
(:func:`~drrs.control.supervisor.derivative_sc`). With a rig's torques as
known structure its state adds the torque regression
(:data:`~drrs.layout.TORQUE_REGRESSION`), before a rig law's disturbance
observer.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.control.iol import iol
from drrs.control.supervisor import RUN, derivative_sc, excitation
from drrs.estimation.regression import G_TORQUES, N_ROBUST, N_TORQUE, THETA
from drrs.fast.bundles import ClosedLoop
from drrs.fast.kinds import (
    identifying,
    implements,
    invert,
    law_theta,
    observer_start,
    register_kind,
    state_derivative,
)
from drrs.layout import ROBUST_Y

FloatArray = NDArray[np.float64]


class RobustLoop(ClosedLoop):
    """The compiled ``robust``'s bundle: ``gains`` packs its settings (``ROBUST_GAINS``)."""

    __slots__ = ()


def joint_size(gains: FloatArray) -> int:
    """The joint state's size: :data:`~drrs.layout.ROBUST_Y`, and the torque regression if used."""
    return N_ROBUST + (N_TORQUE if gains[G_TORQUES] != 0.0 else 0)


ROBUST_KIND = register_kind("robust", RobustLoop, ROBUST_Y, size=joint_size)


@implements(identifying, RobustLoop)
def _identifying(
    t: float, y: FloatArray, lp: RobustLoop, om: FloatArray
) -> bool:  # pragma: no cover
    if not (y[RUN] > 0.0):  # the closed loop's clock has not started
        excitation(t, y, lp.gains, om)
        return True
    return False


@implements(law_theta, RobustLoop)
def _theta(lp: RobustLoop, y: FloatArray, th: FloatArray) -> None:  # pragma: no cover - compiled
    for i in range(6):
        th[i] = y[THETA + i]


@implements(invert, RobustLoop)
def _invert(
    y: FloatArray, lp: RobustLoop, v0: float, v1: float, om: FloatArray, s: float, c: float
) -> None:  # pragma: no cover - compiled
    iol(y, y[THETA : THETA + 6], v0, v1, om, lp.law, s, c)


@implements(state_derivative, RobustLoop)
def _derivative(
    y: FloatArray, om: FloatArray, lp: RobustLoop, out: FloatArray, s: float, c: float
) -> None:  # pragma: no cover - compiled
    derivative_sc(y, om, lp.gains, out, s, c)


@implements(observer_start, RobustLoop)
def _observer_start(lp: Any) -> int:  # pragma: no cover - compiled
    return N_ROBUST + (N_TORQUE if lp.gains[G_TORQUES] != 0.0 else 0)
