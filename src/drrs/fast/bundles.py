"""Argument bundles of the compiled kernels.

The kernels of :mod:`drrs.fast.kernels` take a closed loop's settings as two
named tuples instead of two dozen positional arguments, so a call names what
it passes and a misplaced argument cannot compile silently. numba compiles a
:class:`~typing.NamedTuple` argument as a record of its typed fields; the
engine builds them with :func:`drrs.fast.engine.closed_loop` and
:func:`drrs.fast.engine.step_control`, always with the same field types (one
compilation).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class ClosedLoop(NamedTuple):
    """The closed loop the kernels integrate; each compiled controller kind is a subclass.

    The subclass's type selects the controller's implementations of the
    operations the loops ask of it (:mod:`drrs.fast.kinds`). ``law``: the
    structure its IOL law inverts and ``plant``: the plant model
    (:data:`drrs.layout.STRUCTURE_CODES`); ``theta_p``: the plant's true
    ``Theta``; ``theta_c``: the law's fixed ``Theta`` (oracle, paper's
    ``Theta_hat(0)``); ``k6``, ``k4``: the outer loop's gains (servo, tracking);
    ``cmd``: the encoded command; ``gains``: the controller's packed settings
    (:data:`drrs.layout.PAPER_GAINS`, :data:`drrs.layout.ROBUST_GAINS`);
    ``rates``: the diagonal linear part ``L`` of the joint state.
    """

    law: int
    plant: int
    theta_p: FloatArray
    theta_c: FloatArray
    k6: FloatArray
    k4: FloatArray
    cmd: FloatArray
    gains: FloatArray
    rates: FloatArray


class StepControl(NamedTuple):
    """How :func:`drrs.fast.kernels.run` steps and records.

    ``co``: the step's coefficients of every halving level (10, depth + 1, n;
    :data:`drrs.integrators.HO_FIELDS`);
    ``dt``: the base step; ``every``: base steps per recorded row;
    ``phi_lim``: the pitch limit; ``atol``, ``rtol``: the step-halving
    tolerances on the ``check`` components; ``max_depth``: the deepest halving;
    ``stop_unresolved``: end the run (status ``UNRESOLVED``) after a base
    interval in which a step at ``max_depth`` still missed the tolerance.
    """

    co: FloatArray
    dt: float
    every: int
    phi_lim: float
    atol: float
    rtol: float
    max_depth: int
    check: IntArray
    stop_unresolved: bool
