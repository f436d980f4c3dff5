"""Scale-invariant least-squares estimator on the paper's filtered data matrices.

The regression, its filters and data matrices are those of
:mod:`drrs.estimation.regression` (the rows, the normalization of the
gimbal's yaw row, the forgetting and the rig's torques are described
there).

Instead of the paper's gradient-type finite-time update, whose speed depends on
the size of ``Phibar`` (docs/model.md), the estimate follows the
least-squares solution of the same data, which does not depend on the scale of
the rotor coefficients or inertias.

Notes
-----
*Least squares on the data matrices.* The rows are solved separately, after
Jacobi scaling (the columns differ by many decades). Two solutions are kept:

* the *anchor* ``Theta_A`` solves ``(Phibar_k + D_k) theta_k = xibar_k`` with
  ``D_k = diag(eps1 E_k, mu Phibar_k[1,1], mu Phibar_k[2,2])``, and is updated
  only while the input data are informative (normalized determinant of the
  input block of ``Phibar_k`` at least ``info_min``, i.e. the two rotor inputs
  not collinear over the forgetting window). The ridge on ``Theta1`` is
  measured in the row's own output energy, so ``Theta1_k`` leaves its prior 0
  only when its regressor explains more than a fraction ``eps1`` of the
  measured acceleration energy. Once the input block is invertible the
  solution is exact (noise-free data): the finite-time identification of
  Adetola and Guay (2008) on the same data matrices.
* the *estimate's target* solves ``(Phibar_k + R_k) theta_k = xibar_k + R_k
  Theta_A`` with ``R_k = delta diag(Phibar_k) + diag(eps1 E_k, 0, 0)``: least
  squares pulled towards the anchor. Directions the recent data excite well
  (normalized information above ``delta``) are learnt from the data; the
  others stay at the last well-conditioned estimate. This matters in closed
  loop, where the rotor inputs are functions of the state and can be nearly
  collinear with the ``Theta1`` regressor (the classical closed-loop
  identifiability problem; Ljung, *System Identification*, 2nd ed., 1999,
  ch. 13), and it is the Levenberg-Marquardt / prior-weighted form of least
  squares (Ioannou and Sun, 1996, sec. 4.3).

All weights are relative to the data's own size, so the estimate is invariant
under any rescaling of the inputs, outputs, inertias or rotor coefficients.

*Projection.* ``|Theta1_i| <= 1`` follows from the rigid-body triangle
inequalities (``|J1 - J3| <= J2``, ``|J2 - J1| <= J3``), and the gimbal's
``rho = J1/J3 >= 0``; a solution outside is projected onto that box
(``[-1, 1]`` for the paper's ``Theta1_i`` and ``theta_v``, ``[0, inf)`` for
``rho``), and ``Theta2`` re-solved with the first entry fixed.


*The ridge on the gimbal's rho.* ``rho`` is not bounded by 1 (it reaches
about 1000 on the Monte-Carlo plants), and when ``rho s^2`` dominates, the
output energy is about ``rho^2`` times the information of its regressor, so
the ridge ``eps1 E`` would shrink ``rho`` by ``1 / (1 + eps1 rho^2)``. Its
weight is ``RHO_RIDGE eps1 E`` instead (``RHO_RIDGE = 1e-4``): the bias stays
below 1 % for ``rho <= 1000``, and an unexcited ``rho`` still stays at 0. A
solution whose ``Theta2`` has a reciprocal condition number below
``rcond_min`` is not accepted, and the estimate stays where it is, so the
estimated input matrix stays invertible and well conditioned (a gated form of
the parameter projection of Ioannou and Sun, 1996, sec. 4.4 and 8.5; the
admissible set is not convex, hence the gate).


*Estimate dynamics.* ``dTheta_A = kappa (anchor solution - Theta_A)`` and
``dTheta_hat = kappa (target - Theta_hat)`` while the respective solution is
accepted, ``0`` otherwise: smooth, exponentially convergent (rate ``kappa``)
followers of the least-squares solutions. With informative noise-free data
from ``t_i`` on, ``|Theta_hat(t) - Theta| <= (1 + kappa (t - t_i))
e^{-kappa (t - t_i)} |Theta_hat(t_i) - Theta|`` (two first-order stages in
series).

The laws are compiled kernels on the joint state of the closed loop
(:data:`drrs.layout.ROBUST_Y`) and the gains of
:data:`drrs.layout.ROBUST_GAINS`: :func:`estimator_derivative`, and the
solves it calls (:func:`solve_row`, :func:`solve`); the methods of
:class:`LeastSquaresEstimator` pack an estimator's state into that layout and
call them.

References
----------
V. Adetola and M. Guay, "Finite-time parameter estimation in adaptive control
of nonlinear systems", IEEE Trans. Autom. Control 53(3), 2008, 807-811.
P. A. Ioannou and J. Sun, *Robust Adaptive Control*, Prentice Hall, 1996
(least squares with forgetting, ch. 4; projection, sec. 4.4, 8.5).
L. Ljung, *System Identification: Theory for the User*, 2nd ed., Prentice
Hall, 1999.

"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from drrs.errors import ConfigError
from drrs.estimation.regression import (
    ANCHOR,
    ENERGY,
    EST,
    G_STRUCTURE,
    GIMBAL,
    THETA,
    TORQUE_REGRESSORS,
    data_derivative,
    row_data,
)
from drrs.fast.jit import inline_kernel
from drrs.layout import (
    LEAST_SQUARES,
    LEAST_SQUARES_GAINS,
    ROBUST_GAINS,
    ROBUST_Y,
    STRUCTURE_CODES,
    TORQUE_REGRESSION,
)

FloatArray = NDArray[np.float64]

# Layout of the estimator state vector (drrs.layout.LEAST_SQUARES): the
# filter helpers s/(s+gamma) xi2 and 1/(s+gamma) F1 (the paper's structure;
# 0 for the gimbal); filtered regressors, row v (3) then row h (3); xibar and
# Phibar (3x3) per row; the rows' energies E; Theta_hat in the paper's order;
# the last estimate from well-conditioned data.
_Z1 = LEAST_SQUARES.slice("z1")
_Z2 = LEAST_SQUARES.slice("z2")
_PHIF = LEAST_SQUARES.slice("phif")
_ENERGY = LEAST_SQUARES.slice("energy")
_THETA = LEAST_SQUARES.slice("theta")
_ANCHOR = LEAST_SQUARES.slice("anchor")
N_STATES = LEAST_SQUARES.size
# the torque regression's state follows (drrs.layout.TORQUE_REGRESSION), offset by N_STATES
_T = {name: N_STATES + TORQUE_REGRESSION.start(name) for name in TORQUE_REGRESSION.names()}

#: Plant structures the estimator's yaw row can assume (see the module notes).
STRUCTURES = ("gimbal", "paper")
#: Relative weight of the ridge on the gimbal's ``rho`` (see *The ridge on the gimbal's rho*).
RHO_RIDGE = 1e-4

# the closed loop's clock of robust (the estimate's dead zone), drrs.layout.ROBUST_Y
RUN = ROBUST_Y.start("run")
# the estimator's gains, drrs.layout.ROBUST_GAINS
G_KAPPA = ROBUST_GAINS.start("kappa")
G_EPS1 = ROBUST_GAINS.start("eps1")
G_MU = ROBUST_GAINS.start("mu")
G_INFO_MIN = ROBUST_GAINS.start("info_min")
G_DELTA = ROBUST_GAINS.start("delta")
G_RCOND_MIN = ROBUST_GAINS.start("rcond_min")
G_NOISE_ENERGY = ROBUST_GAINS.start("noise_energy")
G_RHO_RIDGE = ROBUST_GAINS.start("rho_ridge")


def reciprocal_condition_2x2(m: FloatArray) -> float:
    """``sigma_min / sigma_max`` of a 2x2 matrix (0 for the zero matrix): :func:`rcond2`."""
    return float(rcond2(float(m[0, 0]), float(m[0, 1]), float(m[1, 0]), float(m[1, 1])))


@inline_kernel
def rcond2(m00: float, m01: float, m10: float, m11: float) -> float:  # pragma: no cover
    """``sigma_min / sigma_max`` of the 2x2 matrix ``[[m00, m01], [m10, m11]]`` (0 for zero).

    Uses ``sigma_max^2 + sigma_min^2 = |M|_F^2`` and ``sigma_max sigma_min = |det M|``.
    """
    f = m00 * m00 + m01 * m01 + m10 * m10 + m11 * m11
    d = abs(m00 * m11 - m01 * m10)
    if f == 0.0:
        return 0.0
    smax2 = 0.5 * (f + math.sqrt(max(f * f - 4.0 * d * d, 0.0)))
    return d / smax2


@inline_kernel
def informative(
    dv: tuple[float, ...], dh: tuple[float, ...], g: FloatArray
) -> bool:  # pragma: no cover - compiled
    """Both rows' input data informative: ``det P / (P11 P22) >= info_min`` of each input block.

    ``P`` is the block of the rotor inputs (entries ``[1:3, 1:3]``) of a row's
    ``Phibar``; ``dv``, ``dh``: the rows' data as
    :func:`~drrs.estimation.regression.row_data` returns them.
    """
    for row in range(2):
        d = dv if row == 0 else dh
        p11 = d[4]
        p22 = d[8]
        p12 = d[5]
        if not (p11 > 0.0 and p22 > 0.0):
            return False
        if (p11 * p22 - p12 * p12) < g[G_INFO_MIN] * p11 * p22:
            return False
    return True


@inline_kernel
def solve_row(
    d: tuple[float, ...], row: int, g: FloatArray, use_anchor: bool, a0: float, a1: float, a2: float
) -> tuple[bool, float, float, float]:  # pragma: no cover - compiled
    """Regularized, projected least squares ``(ok, Theta1_k, Theta2_k1, Theta2_k2)`` of row ``row``.

    Solves ``(Phibar + D) theta = xibar + D a`` on the row's data ``d``
    (:func:`~drrs.estimation.regression.row_data`). Without ``use_anchor``
    ``D = diag(eps1 E, mu Phibar_11, mu Phibar_22)`` and ``a = 0`` (the ridge
    pulls ``Theta1_k`` to 0, the input columns by the relative ``mu``); with
    it ``D = delta diag(Phibar) + diag(eps1 E, 0, 0)`` and ``a = (a0, a1,
    a2)``, the anchor. ``eps1`` is ``eps1 rho_ridge`` on the gimbal's yaw row
    (``rho``). The system is Jacobi-scaled (``k_i = 1 / sqrt(h_ii)``, the
    columns differ by many decades) and solved by Cramer's rule. A first
    entry outside its interval (``[-1, 1]``, the gimbal's ``rho`` ``[0,
    inf)``, see *Projection*) is projected onto it and the other two
    re-solved with it fixed. ``ok`` is False where the system is singular or
    the solution not finite.
    """
    e = d[12]
    # interval and ridge weight of the first parameter (see *Projection*, *The ridge on rho*)
    lo = -1.0
    hi = 1.0
    eps1 = g[G_EPS1]
    if row == 1 and g[G_STRUCTURE] == GIMBAL:
        lo = 0.0  # the gimbal's rho = J1/J3
        hi = math.inf
        eps1 = eps1 * g[G_RHO_RIDGE]
    h00 = d[0]
    h01 = d[1]
    h02 = d[2]
    h10 = d[3]
    h11 = d[4]
    h12 = d[5]
    h20 = d[6]
    h21 = d[7]
    h22 = d[8]
    r0 = d[9]
    r1 = d[10]
    r2 = d[11]
    if use_anchor:
        g0 = g[G_DELTA] * h00 + eps1 * e
        g1 = g[G_DELTA] * h11
        g2 = g[G_DELTA] * h22
        r0 = r0 + g0 * a0
        r1 = r1 + g1 * a1
        r2 = r2 + g2 * a2
    else:
        g0 = eps1 * e
        g1 = g[G_MU] * h11
        g2 = g[G_MU] * h22
    h00 += g0
    h11 += g1
    h22 += g2
    if not (h00 > 0.0 and h11 > 0.0 and h22 > 0.0):
        return False, 0.0, 0.0, 0.0
    # Jacobi scaling, by the reciprocals k_i = 1 / sqrt(h_ii) (multiplications only)
    k0 = 1.0 / math.sqrt(h00)
    k1 = 1.0 / math.sqrt(h11)
    k2 = 1.0 / math.sqrt(h22)
    m00 = h00 * k0 * k0
    m01 = h01 * k0 * k1
    m02 = h02 * k0 * k2
    m10 = h10 * k1 * k0
    m11 = h11 * k1 * k1
    m12 = h12 * k1 * k2
    m20 = h20 * k2 * k0
    m21 = h21 * k2 * k1
    m22 = h22 * k2 * k2
    b0 = r0 * k0
    b1 = r1 * k1
    b2 = r2 * k2
    # Cramer's rule on the scaled system
    c00 = m11 * m22 - m12 * m21
    c01 = m12 * m20 - m10 * m22
    c02 = m10 * m21 - m11 * m20
    det = m00 * c00 + m01 * c01 + m02 * c02
    if det == 0.0 or not math.isfinite(det):
        return False, 0.0, 0.0, 0.0
    c10 = m02 * m21 - m01 * m22
    c11 = m00 * m22 - m02 * m20
    c12 = m01 * m20 - m00 * m21
    c20 = m01 * m12 - m02 * m11
    c21 = m02 * m10 - m00 * m12
    c22 = m00 * m11 - m01 * m10
    inv = 1.0 / det
    s0 = (c00 * b0 + c10 * b1 + c20 * b2) * inv * k0
    s1 = (c01 * b0 + c11 * b1 + c21 * b2) * inv * k1
    s2 = (c02 * b0 + c12 * b1 + c22 * b2) * inv * k2
    # projection onto the first parameter's interval, Theta2 re-solved
    if s0 < lo or s0 > hi:
        t1 = min(max(s0, lo), hi)
        d0 = math.sqrt(h00)
        p1 = b1 - m10 * t1 * d0
        p2 = b2 - m20 * t1 * d0
        det2 = m11 * m22 - m12 * m21
        if det2 == 0.0:
            return False, 0.0, 0.0, 0.0
        inv2 = 1.0 / det2
        s0 = t1
        s1 = (m22 * p1 - m12 * p2) * inv2 * k1
        s2 = (m11 * p2 - m21 * p1) * inv2 * k2
    if not (math.isfinite(s0) and math.isfinite(s1) and math.isfinite(s2)):
        return False, 0.0, 0.0, 0.0
    return True, s0, s1, s2


@inline_kernel
def solve(
    dv: tuple[float, ...], dh: tuple[float, ...], y: FloatArray, g: FloatArray, use_anchor: bool
) -> tuple[bool, tuple[float, ...]]:  # pragma: no cover - compiled
    """Both rows (:func:`solve_row`), gated on ``Theta2``'s conditioning.

    ``dv``, ``dh``: the rows' data; the anchor is ``y[ANCHOR:]`` if
    ``use_anchor``. Returns ``(ok, Theta (6, in the paper's order))``; ``ok``
    is False where a row fails or ``sigma_min / sigma_max`` of the solution's
    ``Theta2`` is below ``rcond_min``.
    """
    a = ANCHOR
    okv, v0, v1, v2 = solve_row(dv, 0, g, use_anchor, y[a], y[a + 2], y[a + 3])
    okh, h0, h1, h2 = solve_row(dh, 1, g, use_anchor, y[a + 1], y[a + 4], y[a + 5])
    if not (okv and okh):
        return False, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if rcond2(v1, v2, h1, h2) < g[G_RCOND_MIN]:
        return False, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return True, (v0, h0, v1, v2, h1, h2)


@inline_kernel
def _follow(
    out: FloatArray, y: FloatArray, at: int, ok: bool, sol: tuple[float, ...], kappa: float
) -> None:  # pragma: no cover - compiled
    """``d/dt y[at:at+6] = kappa (sol - y)`` where ``ok`` (a follower), else at rest."""
    for i in range(6):
        out[at + i] = kappa * (sol[i] - y[at + i]) if ok else 0.0


@inline_kernel
def estimator_derivative(
    y: FloatArray, om: FloatArray, g: FloatArray, out: FloatArray, s: float, c: float
) -> tuple[bool, tuple[float, ...]]:  # pragma: no cover - compiled
    """``dz/dt`` of the estimator into ``out`` (its fields of the joint state), and its target.

    ``y`` is the joint state (:data:`drrs.layout.ROBUST_Y`, plant ``x`` in
    ``y[0:4]``), ``om`` the ``Omega`` acting on the plant, ``g`` the gains
    (:data:`drrs.layout.ROBUST_GAINS`), ``s, c = sin, cos`` of the pitch.
    The data's rates are :func:`~drrs.estimation.regression.data_derivative`'s;
    the anchor and the estimate follow their solutions (see *Estimate
    dynamics*)::

        dTheta_A   = kappa (anchor solution - Theta_A)   while the data are informative
        dTheta_hat = kappa (target - Theta_hat)          while the target is accepted

    (0 otherwise). The target is not solved while the anchor's ``Theta2`` is
    below ``rcond_min``. Returns ``(has_target, target (6))``. In closed loop
    (``y[RUN] > 0``) with both rows below ``noise_energy`` the supervisor
    holds every entry of the estimate and the anchor
    (:func:`drrs.control.supervisor.derivative_sc`): their solves are skipped.
    """
    data_derivative(y, om, g, out, s, c)
    kappa = g[G_KAPPA]
    ne = g[G_NOISE_ENERGY]
    has_target = False
    sol: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if y[RUN] > 0.0 and ne > 0.0 and y[ENERGY] < ne and y[ENERGY + 1] < ne:
        # closed loop with both rows quiet: the head below holds every entry of
        # Theta_hat and the anchor, so their solves are skipped (same result)
        _follow(out, y, ANCHOR, False, sol, kappa)
        _follow(out, y, THETA, False, sol, kappa)
    else:
        # anchor (anchor_target)
        dv = row_data(y, 0, g)
        dh = row_data(y, 1, g)
        has_anchor = False
        if informative(dv, dh, g):
            has_anchor, sol = solve(dv, dh, y, g, False)
        _follow(out, y, ANCHOR, has_anchor, sol, kappa)
        # target
        a = ANCHOR
        if not (rcond2(y[a + 2], y[a + 3], y[a + 4], y[a + 5]) < g[G_RCOND_MIN]):
            has_target, sol = solve(dv, dh, y, g, True)
        _follow(out, y, THETA, has_target, sol, kappa)
    return has_target, sol


@dataclass(frozen=True)
class LeastSquaresEstimator:
    """Gains of the least-squares estimator; the state is an explicit vector.

    Parameters
    ----------
    gamma : float
        Filter pole of ``R(s) = 1/(s + gamma)`` [1/s]. Slow against the
        integration step (``gamma dt << 1``), so steps of a few ms are accurate.
    lam : float
        Forgetting rate of the data under excitation [1/s].
    kappa : float
        Rate at which ``Theta_hat`` follows the least-squares solution [1/s].
    eps1 : float
        Fraction of the output energy below which ``Theta1`` stays at 0 [-].
    mu : float
        Relative ridge on the input columns [-] (numerical safety only).
    info_min : float
        Smallest normalized determinant ``det / (P11 P22)`` of the input block
        of each row's data for the anchor to be updated [-] (1 - correlation^2).
    delta : float
        Relative weight of the pull towards the anchor [-]: directions whose
        normalized information is below it stay near the anchor.
    rcond_min : float
        Smallest ``sigma_min / sigma_max`` of an accepted ``Theta2`` [-].
    renew_min : float
        Relative information rate below which forgetting slows down [-].
    structure : {"gimbal", "paper"}
        The plant model of the yaw row (see the module notes).
    torques : bool
        Take a rig's gravity, friction and constant torques as known
        structure (see *The rig's torques*); adds
        :data:`~drrs.layout.TORQUE_REGRESSION` to the state.

    """

    gamma: float = 50.0
    lam: float = 1.0
    kappa: float = 400.0
    eps1: float = 1e-4
    mu: float = 1e-9
    info_min: float = 1e-2
    delta: float = 1e-3
    rcond_min: float = 1e-6
    renew_min: float = 1e-3
    structure: str = "gimbal"
    torques: bool = False

    def __post_init__(self) -> None:
        if self.structure not in STRUCTURES:
            raise ConfigError(f"estimator structure={self.structure!r}: choose 'gimbal' or 'paper'")
        for name in LEAST_SQUARES_GAINS:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"estimator gain {name}={v!r} must be positive and finite")
        if self.info_min >= 1.0 or self.rcond_min >= 1.0:
            raise ConfigError("info_min and rcond_min are fractions and must be below 1")
        if not isinstance(self.torques, bool):
            raise ConfigError(f"estimator torques={self.torques!r} must be True or False")

    @property
    def n_states(self) -> int:
        """Size of the estimator's state."""
        return N_STATES + (TORQUE_REGRESSION.size if self.torques else 0)

    @property
    def gimbal(self) -> bool:
        """True when the yaw row is the gimbal's momentum balance."""
        return self.structure == "gimbal"

    def init(self, theta0: FloatArray, xi2_0: FloatArray, phi_v0: float = 0.0) -> FloatArray:
        """Initial state: filters at rest (``xi_f(0) = 0``), no data, ``Theta_hat(0) = theta0``.

        ``xi2_0`` are the initial rates [rad/s], ``phi_v0`` the initial pitch [rad].
        """
        z = np.zeros(self.n_states)
        rates = np.asarray(xi2_0, dtype=float)
        z[_Z1] = rates / self.gamma
        if self.gimbal:
            s, c = math.sin(phi_v0), math.cos(phi_v0)
            z[_Z1.start + 1] = c * c * rates[1] / self.gamma
            z[_PHIF.start + 3] = s * s * rates[1] / self.gamma
        z[_THETA] = theta0
        z[_ANCHOR] = theta0
        return z

    def linear_rates(self) -> FloatArray:
        """Diagonal of the stiff linear part of :meth:`derivative` (filters, followers)."""
        rates = np.zeros(self.n_states)
        rates[_Z1] = rates[_Z2] = rates[_PHIF] = -self.gamma
        if self.torques:
            rates[_T["nf"] : _T["nf"] + sum(TORQUE_REGRESSORS)] = -self.gamma
        # The followers are linear (rate kappa) while their solution is accepted
        # and at rest otherwise; treating -kappa exactly keeps them stable at any step.
        rates[_THETA] = rates[_ANCHOR] = -self.kappa
        return rates

    @staticmethod
    def energy(z: FloatArray) -> tuple[float, float]:
        """Energies ``E`` of the two rows' filtered outputs (pitch, yaw)."""
        return float(z[_ENERGY][0]), float(z[_ENERGY][1])

    @staticmethod
    def theta(z: FloatArray) -> FloatArray:
        """``Theta_hat`` (6,) held in ``z``: the paper's or the gimbal's parameters."""
        return z[_THETA]

    @cached_property
    def gains(self) -> FloatArray:
        """The estimator's gains in the kernels' layout :data:`~drrs.layout.ROBUST_GAINS`.

        The identification phase's entries (not read by the estimator) are 0.
        """
        values: dict[str, float] = dict.fromkeys(ROBUST_GAINS.names(), 0.0)
        values.update({name: float(getattr(self, name)) for name in LEAST_SQUARES_GAINS})
        values["structure"] = float(STRUCTURE_CODES[self.structure])
        values["rho_ridge"] = RHO_RIDGE
        values["torques"] = float(self.torques)
        return ROBUST_GAINS.pack(values)

    def joint(self, z: FloatArray, x: FloatArray | None = None) -> FloatArray:
        """The joint state :data:`~drrs.layout.ROBUST_Y` the kernels read.

        Plant ``x`` (0 if not given), ``robust``'s head at 0, then the
        estimator's state ``z``.
        """
        y = np.zeros(EST + self.n_states)
        if x is not None:
            y[:4] = x[:4]
        y[EST:] = z[: self.n_states]
        return y

    def data(self, z: FloatArray, row: int) -> tuple[FloatArray, FloatArray, float]:
        """``(Phibar (3, 3), xibar (3,), E)`` of row ``row`` (0: pitch, 1: yaw) as solved.

        With ``torques``, the data with the torque regressors partialled out
        (see *The rig's torques* of :mod:`drrs.estimation.regression`).
        """
        d = row_data(self.joint(z), row, self.gains)
        return np.array(d[:9]).reshape(3, 3), np.array(d[9:12]), float(d[12])

    def informative(self, z: FloatArray) -> bool:
        """True when both rows have informative input data (see ``info_min``)."""
        y = self.joint(z)
        g = self.gains
        return bool(informative(row_data(y, 0, g), row_data(y, 1, g), g))

    def derivative(
        self, z: FloatArray, x: FloatArray, omega_in: FloatArray
    ) -> tuple[FloatArray, FloatArray | None]:
        """``dz/dt`` and the accepted target, given the plant state ``x`` and input ``Omega``.

        The kernel :func:`estimator_derivative`.
        """
        y = self.joint(z, x)
        out = np.zeros(y.size)
        om = np.array([float(omega_in[0]), float(omega_in[1])])
        s, c = math.sin(y[0]), math.cos(y[0])
        has_target, target = estimator_derivative(y, om, self.gains, out, s, c)
        return out[EST:], (np.array(target) if has_target else None)
