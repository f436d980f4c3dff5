"""State layouts and packed parameter vectors, defined once.

The readable controllers and estimators keep their state in flat vectors, and
the compiled kernels (:mod:`drrs.fast`) take their settings as flat float64
arrays. Every offset into those vectors is derived here, from an ordered list
of named fields, and nowhere else: the Python classes slice their states with
:meth:`Layout.slice`, the kernels read module-level integer offsets computed
from the same layouts at import time (numba freezes them as constants), and
the engine packs settings with :meth:`Layout.pack`, which refuses a missing or
unknown name. Tests index states by name too.

Layouts
-------
``FINITE_TIME``
    the paper's finite-time estimator (:mod:`drrs.estimation.finite_time`);
``LEAST_SQUARES``
    the normalized least-squares estimator of ``robust``
    (:mod:`drrs.estimation.least_squares`), and ``TORQUE_REGRESSION``, the
    state it adds when it takes a rig's torques as known structure;
``ORACLE_Z``, ``PAPER_Z``, ``ROBUST_Z``
    the controllers' states ``z``;
``ORACLE_Y``, ``PAPER_Y``, ``ROBUST_Y``
    the closed loop's joint state ``y = [x, z]`` of the compiled path;
``PAPER_GAINS``, ``ROBUST_GAINS``
    the packed settings of the controllers' kernels (the rig effects' packed
    vector, :data:`drrs.effects.EFFECTS`, is defined with the effects, so that
    an effect is added in two places: :mod:`drrs.effects` and its kernel).

A field may itself be a layout; its sub-fields are then named with a dot:
``ROBUST_Y.start("est.theta")`` is where ``Theta_hat`` sits in the joint
state of ``robust``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple, Union

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

FieldSize = Union[int, "Layout"]


class Layout:
    """An ordered list of named fields of a flat vector.

    Parameters
    ----------
    *fields : (name, size or Layout)
        In vector order; a :class:`Layout` as the size nests its fields under
        ``name.``.

    """

    def __init__(self, *fields: tuple[str, FieldSize]) -> None:
        self._fields: dict[str, tuple[int, int]] = {}
        self._order: list[str] = []
        self._sizes: dict[str, FieldSize] = {}
        self.size: int = 0
        offset = 0
        for name, size in fields:
            if name in self._fields or "." in name:
                raise ValueError(f"field name {name!r} repeated or dotted")
            n = size.size if isinstance(size, Layout) else int(size)
            if n < 1:
                raise ValueError(f"field {name!r} has size {n}; sizes are >= 1")
            self._fields[name] = (offset, n)
            self._order.append(name)
            self._sizes[name] = size
            if isinstance(size, Layout):
                for sub in size.names(nested=True):
                    s, m = size._fields[sub]
                    self._fields[f"{name}.{sub}"] = (offset + s, m)
            offset += n
        self.size = offset

    def names(self, *, nested: bool = False) -> list[str]:
        """The top-level field names in order (all names, dotted ones too, if ``nested``)."""
        return list(self._fields) if nested else list(self._order)

    def fields(self) -> list[tuple[str, FieldSize]]:
        """The top-level ``(name, size or Layout)`` pairs, as given."""
        return [(name, self._sizes[name]) for name in self._order]

    def _lookup(self, name: str) -> tuple[int, int]:
        try:
            return self._fields[name]
        except KeyError:
            raise KeyError(f"no field {name!r}; fields: {', '.join(self._fields)}") from None

    def start(self, name: str) -> int:
        """Offset of the field's first element."""
        return self._lookup(name)[0]

    def stop(self, name: str) -> int:
        """Offset just past the field's last element."""
        s, n = self._lookup(name)
        return s + n

    def slice(self, name: str) -> slice:
        """The field as a slice of the vector."""
        s, n = self._lookup(name)
        return slice(s, s + n)

    def pack(self, values: Mapping[str, float | FloatArray]) -> FloatArray:
        """A vector with every field set from ``values`` (each name exactly once).

        A scalar fills its field; an array must have the field's size (it is
        flattened row-major).
        """
        missing = [k for k in self._order if k not in values]
        unknown = [k for k in values if k not in self._order]
        if missing or unknown:
            raise KeyError(f"pack: missing fields {missing}, unknown fields {unknown}")
        out = np.empty(self.size)
        for name in self._order:
            value = values[name]
            if type(value) is float or type(value) is int:  # the common case, without numpy
                s, n = self._fields[name]
                out[s : s + n] = value
                continue
            v = np.ravel(np.asarray(value, dtype=float))
            sl = self.slice(name)
            if v.size not in (1, sl.stop - sl.start):
                raise ValueError(
                    f"pack: field {name!r} takes {sl.stop - sl.start} values, got {v.size}"
                )
            out[sl] = v
        return out

    def unpack(self, vector: FloatArray) -> dict[str, FloatArray]:
        """The top-level fields of ``vector`` by name (views)."""
        v = np.asarray(vector)
        if v.shape[-1] != self.size:
            raise ValueError(f"vector of length {v.shape[-1]}; the layout has {self.size}")
        return {name: v[..., self.slice(name)] for name in self._order}

    def __repr__(self) -> str:
        parts = ", ".join(f"{k}[{self.start(k)}:{self.stop(k)}]" for k in self._order)
        return f"Layout({parts})"


#: Plant state ``x = [phi_v, phi_h, dphi_v, dphi_h]``.
PLANT = Layout(("phi", 2), ("rate", 2))

# --- estimators --------------------------------------------------------------

#: The paper's finite-time estimator: filter helpers, filtered regressor
#: ``Phi_f`` (2 x 6, row-major), ``xibar`` (6), ``Phibar`` (6 x 6), ``Theta_hat``.
FINITE_TIME = Layout(("z1", 2), ("z2", 2), ("phif", 12), ("xibar", 6), ("phibar", 36), ("theta", 6))

#: ``robust``'s estimator: filter helpers, filtered regressors row v (3) then
#: row h (3), ``xibar`` per row (3 + 3), ``Phibar`` per row (3x3 + 3x3), the
#: rows' energies, ``Theta_hat`` (the paper's order) and the anchor (the last
#: estimate from well-conditioned data).
LEAST_SQUARES = Layout(
    ("z1", 2),
    ("z2", 2),
    ("phif", 6),
    ("xibar", 6),
    ("phibar", 18),
    ("energy", 2),
    ("theta", 6),
    ("anchor", 6),
)

#: The rig's torques as known structure of ``robust``'s estimator
#: (``LeastSquaresEstimator(torques=True)``), after its state: the filtered
#: torque regressors, pitch (3: ``sin phi_v``, ``cos phi_v``, ``dphi_v``) then
#: yaw (2: ``1``, ``dphi_h``); per row their information ``P_nn`` (3x3, 2x2),
#: its cross term with the row's own regressors ``P_n`` (3x3, 2x3) and their
#: products with the output ``x_n`` (3, 2).
TORQUE_REGRESSION = Layout(
    ("nf", 5),
    ("pnn_v", 9),
    ("pnn_h", 4),
    ("pn_v", 9),
    ("pn_h", 6),
    ("xn_v", 3),
    ("xn_h", 2),
)

# --- controller states z ---------------------------------------------------------

#: The oracle: the servo's integral ``q``.
ORACLE_Z = Layout(("q", 2))
#: The paper's design: servo, then the finite-time estimator.
PAPER_Z = Layout(("q", 2), ("est", FINITE_TIME))
#: ``robust``: servo, closed-loop clock, measurable clock, log excitation
#: amplitude, the state at the start (4), the identification's clock, the
#: baseline of a moving start (4), then its estimator.
ROBUST_Z = Layout(
    ("q", 2),
    ("run", 1),
    ("meas", 1),
    ("loga", 1),
    ("pose", 4),
    ("age", 1),
    ("base", 4),
    ("est", LEAST_SQUARES),
)

# --- joint states of the compiled closed loop ---------------------------------------


def joint(z: Layout) -> Layout:
    """The closed loop's state ``[x, z]`` for a controller state ``z``."""
    return Layout(("x", PLANT), *z.fields())


ORACLE_Y = joint(ORACLE_Z)
PAPER_Y = joint(PAPER_Z)
ROBUST_Y = joint(ROBUST_Z)

# --- packed settings of the kernels -----------------------------------------------


def _scalars(*names: str) -> Layout:
    return Layout(*((n, 1) for n in names))


#: The paper estimator's gains.
PAPER_GAINS = _scalars("gamma", "lam", "c1", "c2", "a1", "a2")

#: The gains of ``robust``'s estimator (fields of
#: :class:`~drrs.estimation.least_squares.LeastSquaresEstimator`, same names).
LEAST_SQUARES_GAINS = (
    "gamma",
    "lam",
    "kappa",
    "eps1",
    "mu",
    "info_min",
    "delta",
    "rcond_min",
    "renew_min",
)

#: ``robust``'s settings: the estimator's, then the identification phase's.
ROBUST_GAINS = _scalars(
    *LEAST_SQUARES_GAINS,
    "log_a_max",
    "rho",
    "frequency",
    "rate_measurable",
    "angle_safe",
    "yaw_safe",
    "yaw_rate_safe",  # RobustController.yaw_rate_safe (inf: no bound)
    "measure_pitch",  # 1.0: RobustController.measure == "pitch"
    "t_hold",
    "settle_tol",
    "noise_energy",
    "structure",  # law structure code: 0 gimbal, 1 paper (STRUCTURE_CODES)
    "rho_ridge",
    "torques",  # 1.0: the torque regression follows the estimator (TORQUE_REGRESSION)
    "pulse_ratio",  # RobustController.pulse_ratio (inf: no pulse)
    "pulse_gain",
    "pulse_hold",
    "t_warm",
    "moving_rate",  # RobustController.moving_rate (inf: never a moving start)
    "moving_bandwidth",
    "pulse_quiet",
)

#: A linear law ``Omega = -Kx (x - [r, dr]) + Kq q + M ddr`` with the servo
#: ``dq = r - phi`` (the ``pid`` and ``lqr`` baselines): ``Kx`` (2 x 4),
#: ``Kq`` (2 x 2) and ``M`` (2 x 2), row-major.
LINEAR_GAINS = Layout(("kx", 8), ("kq", 4), ("m", 4))

#: Codes of the plant models and law structures in packed vectors.
STRUCTURE_CODES = {"gimbal": 0, "paper": 1}


class RigLaw(NamedTuple):
    """The parts a rig adds to a law (:class:`~drrs.control.base.OuterLoop`).

    ``lag``: the rotors' time constant the law accounts for [s] (0: none);
    ``k8`` (2, 8): the outer loop's gain on ``[x; a; q]`` with that lag
    (:func:`~drrs.control.outer.rig_gain`; zeros without a lag);
    ``integral_tracking``: the servo integrates also under a time-varying
    command; ``observer``: the bandwidth of the disturbance observer
    [rad/s] (0: none), whose state (6) follows the controller's own in ``z``.
    Only the compiled sampled step (:mod:`drrs.fast.sampled_kernels`) runs
    these laws: they need the rotors' present input, which only a sampled
    loop's model of the rotors gives.
    """

    lag: float
    k8: FloatArray
    integral_tracking: bool
    observer: float


class KernelSpec(NamedTuple):
    """What a controller tells the compiled path (:meth:`Controller.kernel`).

    ``kind`` names the compiled controller (a kind registered in
    :mod:`drrs.fast.kinds`, whose joint state the controller's must have),
    ``law`` the plant
    structure its IOL law inverts, ``gains`` its packed settings
    (:data:`PAPER_GAINS`, :data:`ROBUST_GAINS`, :data:`LINEAR_GAINS`; empty
    for the oracle),
    ``theta`` the fixed ``Theta`` of its law (unused where the law reads the
    estimate from the state), ``k6`` (2, 6) and ``k4`` (2, 4) the outer
    loop's gains for servo commands and for tracking; ``rig`` the parts a
    rig adds to the law (:class:`RigLaw`), ``None`` for the paper's outer
    loops.
    """

    kind: str
    law: str
    gains: FloatArray
    theta: FloatArray
    k6: FloatArray
    k4: FloatArray
    rig: RigLaw | None = None
