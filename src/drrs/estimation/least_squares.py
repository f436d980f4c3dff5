"""Scale-invariant least-squares estimator on the paper's filtered data matrices.

The regression of paper sec. 3.2, ``xi_f = Phi_f Theta``, splits into two
independent rows, one per angle::

    row v:  xi_f,v = Phi_f,v [Theta_1, Theta2_11, Theta2_12]
    row h:  xi_f,h = Phi_f,h [Theta_2, Theta2_21, Theta2_22]

The pitch row is the same on both plant models of :mod:`drrs.model`:
``Phi_v = [s c dphi_h^2, Omega_1, Omega_2]`` filtered by ``R(s) = 1/(s +
gamma)``, output ``xi_f,v = s/(s + gamma) dphi_v``. The yaw row depends on the
model (``structure``):

* ``"paper"``: the paper's ``Phi_h = [tan(phi_v) dphi_v dphi_h, Omega_1
  sec(phi_v), Omega_2 sec(phi_v)]`` filtered by ``R(s)``, output
  ``s/(s + gamma) dphi_h - R(s) F1`` (``Theta_2 = Theta1_2``), exactly as in
  the paper;
* ``"gimbal"`` (default): the yaw momentum balance of the physical plant,
  ``d/dt[(J1 s^2 + J3 c^2) dphi_h] = c M_h``, divided by ``J3``::

      d/dt(c^2 dphi_h) = -rho d/dt(s^2 dphi_h) + c Theta2[1] Omega,   rho = J1/J3

  exact and linear in ``[rho, Theta2_21, Theta2_22]``, with no acceleration
  measured: output ``s/(s + gamma) [c^2 dphi_h]``, regressor ``[-s/(s +
  gamma)[s^2 dphi_h], R(s)[c Omega_1], R(s)[c Omega_2]]``. Each filter
  starts so that its output is 0 at ``t = 0``, where the filtered regression
  then holds exactly. Near ``phi_v = 0`` the ``rho`` regressor vanishes
  (``s^2``), so the identification phase pins ``Theta2`` and ``rho`` is
  learnt as the pitch grows. (Dividing by ``(J1 + J3)/2`` instead gives a
  bounded ``mu = (J1 - J3)/(J1 + J3)``, but its regressor ``s/(s + gamma)
  [cos(2 phi_v) dphi_h]`` equals the output at ``phi_v = 0``, and in closed
  loop, where the filtered inputs follow the filtered output, ``mu`` and
  ``Theta2`` are then not identifiable apart.)

Each row keeps
its own data matrices, the paper's ``Phibar``, ``xibar``, and in addition the
energy ``E`` of its filtered output::

    dPhibar_k = -lam_k Phibar_k + phi_k phi_k^T
    dxibar_k  = -lam_k xibar_k  + phi_k xi_f,k
    dE_k      = -lam_k E_k      + xi_f,k^2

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

*Normalization of the gimbal's yaw row.* When ``rho s^2 >> c^2`` the yaw
row fixes only the ratio of ``rho`` to ``Theta2[1]``: the terms ``rho
d/dt(s^2 dphi_h)`` and ``c Theta2[1] Omega`` nearly cancel, and their scale is
seen only in the small ``d/dt(c^2 dphi_h)``, which data near ``phi_v = 0``
measure well. Unweighted, the large-pitch samples (``rho^2`` times larger)
would dominate that direction with their integration and measurement errors.
The yaw row's filtered signals are therefore divided by the current estimate
of the inertia factor ``c^2 + rho_hat s^2`` before they enter the data
matrices (normalized least squares, Ioannou and Sun, 1996, sec. 4.3.2): each
sample still satisfies its regression exactly, and every sample now counts
with its own size, whatever the pitch.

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

*Forgetting.* ``lam_k = lam min(1, q_k / (renew_min lam tr Phibar_k))`` with
``q_k = |phi_k|^2``: old data are forgotten at rate ``lam`` while new
information keeps arriving at a rate of at least ``renew_min`` of what is
stored, and more slowly when it does not (the stored information then never
falls below ``q_k / (renew_min lam)``). Without excitation (a step at rest
needs no rotor input, so ``Phi -> 0``) the data are kept, not forgotten to
nothing, while a plant change under excitation is forgotten at rate ``lam``
(forgetting only the part of the information that is renewed: Kulhavy and
Zarrop, 1993; Ljung and Soderstrom, 1983, ch. 5).

*Estimate dynamics.* ``dTheta_A = kappa (anchor solution - Theta_A)`` and
``dTheta_hat = kappa (target - Theta_hat)`` while the respective solution is
accepted, ``0`` otherwise: smooth, exponentially convergent (rate ``kappa``)
followers of the least-squares solutions. With informative noise-free data
from ``t_i`` on, ``|Theta_hat(t) - Theta| <= (1 + kappa (t - t_i))
e^{-kappa (t - t_i)} |Theta_hat(t_i) - Theta|`` (two first-order stages in
series).

*The rig's torques* (``torques=True``). On a rig the arm also feels
gravity on a centre of mass off the pivot, viscous and Coulomb friction and
slowly varying disturbance torques. They move with the pitch and the rates,
so with the response to the excitation: left out of the regression they bias
``Theta``. With ``torques`` each row carries them as regressors of known
structure and unknown size, per unit of the row's inertia::

    pitch:  alpha sin(phi_v) + beta cos(phi_v) - b_v dphi_v
    yaw:    d_h - b_h dphi_h

(``alpha sin + beta cos`` is a gravity torque towards any rest pitch, and a
constant torque about the pitch axis to first order in the pitch; the
viscous column also takes the first harmonic of Coulomb friction under a
periodic excitation.) Filtered by ``R(s)`` like the others and normalized
like their row, they are partialled out (Frisch-Waugh-Lovell): the row's
data become the Schur complements

    Phibar - P_n^T P_nn^-1 P_n,   xibar - P_n^T P_nn^-1 x_n,   E - x_n^T P_nn^-1 x_n

of the information ``P_nn`` of the torque regressors and their cross terms
``P_n``, ``x_n`` with the row's regressors and output, each with the row's
forgetting. This is exactly the least-squares solution of the augmented
regression for ``Theta`` (the torque coefficients are not needed by the
law: the disturbance observer of the rig law rejects the torques
themselves), so the anchor, the ridge, the projection and the tests on the
data above hold unchanged on the torque-free part of the information. A
sampled loop on a noisy rig turns it on
(:meth:`drrs.control.robust.RobustController.for_sampled_loop`).

References
----------
V. Adetola and M. Guay, "Finite-time parameter estimation in adaptive control
of nonlinear systems", IEEE Trans. Autom. Control 53(3), 2008, 807-811.
P. A. Ioannou and J. Sun, *Robust Adaptive Control*, Prentice Hall, 1996
(least squares with forgetting, ch. 4; projection, sec. 4.4, 8.5).
R. Kulhavy and M. B. Zarrop, "On a general concept of forgetting", Int. J.
Control 58(4), 1993, 905-924.
L. Ljung, *System Identification: Theory for the User*, 2nd ed., Prentice
Hall, 1999.
L. Ljung and T. Soderstrom, *Theory and Practice of Recursive
Identification*, MIT Press, 1983.

"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from drrs.errors import ConfigError
from drrs.layout import LEAST_SQUARES, LEAST_SQUARES_GAINS, TORQUE_REGRESSION

FloatArray = NDArray[np.float64]

# Layout of the estimator state vector (drrs.layout.LEAST_SQUARES): the
# filter helpers s/(s+gamma) xi2 and 1/(s+gamma) F1 (the paper's structure;
# 0 for the gimbal); filtered regressors, row v (3) then row h (3), see
# derivative; xibar and Phibar (3x3) per row; the rows' energies E;
# Theta_hat in the paper's order; the last estimate from well-conditioned data.
_Z1 = LEAST_SQUARES.slice("z1")
_Z2 = LEAST_SQUARES.slice("z2")
_PHIF = LEAST_SQUARES.slice("phif")
_XIBAR = LEAST_SQUARES.slice("xibar")
_PHIBAR = LEAST_SQUARES.slice("phibar")
_ENERGY = LEAST_SQUARES.slice("energy")
_THETA = LEAST_SQUARES.slice("theta")
_ANCHOR = LEAST_SQUARES.slice("anchor")
N_STATES = LEAST_SQUARES.size
# the torque regression's state follows (drrs.layout.TORQUE_REGRESSION), offset by N_STATES
_T = {name: N_STATES + TORQUE_REGRESSION.start(name) for name in TORQUE_REGRESSION.names()}
#: Number of torque regressors per row (pitch, yaw), see *The rig's torques*.
TORQUE_REGRESSORS = (3, 2)
#: Relative ridge on the torque regressors' information (numerical safety only).
TORQUE_RIDGE = 1e-9

#: Plant structures the estimator's yaw row can assume (see the module notes).
STRUCTURES = ("gimbal", "paper")
#: Relative weight of the ridge on the gimbal's ``rho`` (see *The ridge on the gimbal's rho*).
RHO_RIDGE = 1e-4


def reciprocal_condition_2x2(m: FloatArray) -> float:
    """``sigma_min / sigma_max`` of a 2x2 matrix (0 for the zero matrix).

    Uses ``sigma_max^2 + sigma_min^2 = |M|_F^2`` and ``sigma_max sigma_min = |det M|``.
    """
    f = float(m[0, 0] ** 2 + m[0, 1] ** 2 + m[1, 0] ** 2 + m[1, 1] ** 2)
    d = abs(float(m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]))
    if f == 0.0:
        return 0.0
    smax2 = 0.5 * (f + math.sqrt(max(f * f - 4.0 * d * d, 0.0)))
    return d / smax2


def _solve3(m: list[list[float]], b: list[float]) -> list[float] | None:
    """Solve a 3x3 system by Cramer's rule (``None`` if singular)."""
    c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1]
    c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2]
    c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0]
    det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02
    if det == 0.0 or not math.isfinite(det):
        return None
    c10 = m[0][2] * m[2][1] - m[0][1] * m[2][2]
    c11 = m[0][0] * m[2][2] - m[0][2] * m[2][0]
    c12 = m[0][1] * m[2][0] - m[0][0] * m[2][1]
    c20 = m[0][1] * m[1][2] - m[0][2] * m[1][1]
    c21 = m[0][2] * m[1][0] - m[0][0] * m[1][2]
    c22 = m[0][0] * m[1][1] - m[0][1] * m[1][0]
    inv = 1.0 / det
    return [
        (c00 * b[0] + c10 * b[1] + c20 * b[2]) * inv,
        (c01 * b[0] + c11 * b[1] + c21 * b[2]) * inv,
        (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv,
    ]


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

    def bounds(self, row: int) -> tuple[float, float]:
        """Admissible interval of the first parameter of ``row`` (see *Projection*)."""
        return (0.0, math.inf) if (row == 1 and self.gimbal) else (-1.0, 1.0)

    def ridge_weight(self, row: int) -> float:
        """Relative weight ``eps1`` of the ridge on the first parameter of ``row``."""
        return self.eps1 * RHO_RIDGE if (row == 1 and self.gimbal) else self.eps1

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
    def hold(dz: FloatArray, rows: tuple[int, ...] = (0, 1)) -> FloatArray:
        """``dz`` with the rates of the estimates of ``rows`` set to 0 (0: pitch, 1: yaw).

        The data keep being filtered; the rows' estimates (and anchors) stay
        where they are. Row ``k`` holds ``Theta[k]`` and ``Theta2[k, :]``
        (``Theta[2 + 2k : 4 + 2k]``).
        """
        dz = dz.copy()
        for k in rows:
            for i in (k, 2 + 2 * k, 3 + 2 * k):
                dz[_THETA.start + i] = 0.0
                dz[_ANCHOR.start + i] = 0.0
        return dz

    @staticmethod
    def energy(z: FloatArray) -> tuple[float, float]:
        """Energies ``E`` of the two rows' filtered outputs (pitch, yaw)."""
        return float(z[_ENERGY][0]), float(z[_ENERGY][1])

    @staticmethod
    def theta(z: FloatArray) -> FloatArray:
        """``Theta_hat`` (6,) held in ``z``: the paper's or the gimbal's parameters."""
        return z[_THETA]

    def data(self, z: FloatArray, row: int) -> tuple[FloatArray, FloatArray, float]:
        """``(Phibar (3, 3), xibar (3,), E)`` of row ``row`` (0: pitch, 1: yaw).

        With ``torques``, the data with the torque regressors partialled out
        (see *The rig's torques*).
        """
        pb = z[_PHIBAR].reshape(2, 3, 3)[row]
        xb = z[_XIBAR].reshape(2, 3)[row]
        e = float(z[_ENERGY][row])
        if not self.torques:
            return pb, xb, e
        m = TORQUE_REGRESSORS[row]
        suffix = "_v" if row == 0 else "_h"
        pnn = z[_T["pnn" + suffix] : _T["pnn" + suffix] + m * m].reshape(m, m)
        pn = z[_T["pn" + suffix] : _T["pn" + suffix] + 3 * m].reshape(m, 3)
        xn = z[_T["xn" + suffix] : _T["xn" + suffix] + m]
        return partial_out(pnn, pn, xn, pb, xb, e)

    def informative(self, z: FloatArray) -> bool:
        """True when both rows have informative input data (see ``info_min``)."""
        for row in (0, 1):
            pb, _, _ = self.data(z, row)
            p11, p22, p12 = pb[1, 1], pb[2, 2], pb[1, 2]
            if not (p11 > 0.0 and p22 > 0.0):
                return False
            if (p11 * p22 - p12 * p12) < self.info_min * p11 * p22:
                return False
        return True

    def solve_row(self, z: FloatArray, row: int, anchor: FloatArray | None) -> FloatArray | None:
        """Regularized, projected least-squares ``[Theta1_k, Theta2_k1, Theta2_k2]``.

        Without ``anchor`` the ridge pulls ``Theta1_k`` to 0 (weight
        ``eps1 E_k``) and the input columns by the relative ``mu``; with it,
        every column is pulled towards ``anchor`` (3,) with weight ``delta``
        relative to its own excitation (plus ``eps1 E_k`` on ``Theta1_k``).
        Returns ``None`` if the normal equations are singular.
        """
        pb, xb, e = self.data(z, row)
        h = pb.tolist()
        rhs = xb.tolist()
        eps1 = self.ridge_weight(row)
        if anchor is None:
            ridge = [eps1 * e, self.mu * h[1][1], self.mu * h[2][2]]
        else:
            ridge = [
                self.delta * h[0][0] + eps1 * e,
                self.delta * h[1][1],
                self.delta * h[2][2],
            ]
            rhs = [rhs[i] + ridge[i] * float(anchor[i]) for i in range(3)]
        for i in range(3):
            h[i][i] += ridge[i]
        # Jacobi scaling: the columns differ by many decades (rate products
        # against rotor inputs), which an unscaled elimination would not survive.
        if not (h[0][0] > 0.0 and h[1][1] > 0.0 and h[2][2] > 0.0):
            return None
        # The scaling is by the reciprocals k_i = 1 / sqrt(h_ii), so that it
        # takes multiplications only (the compiled kernel does the same).
        k = [1.0 / math.sqrt(h[i][i]) for i in range(3)]
        m = [[h[i][j] * k[i] * k[j] for j in range(3)] for i in range(3)]
        bb = [rhs[i] * k[i] for i in range(3)]
        y = _solve3(m, bb)
        if y is None:
            return None
        sol = [y[i] * k[i] for i in range(3)]
        lo, hi = self.bounds(row)
        if sol[0] < lo or sol[0] > hi:
            t1 = min(max(sol[0], lo), hi)
            d0 = math.sqrt(h[0][0])
            b1 = bb[1] - m[1][0] * t1 * d0
            b2 = bb[2] - m[2][0] * t1 * d0
            det = m[1][1] * m[2][2] - m[1][2] * m[2][1]
            if det == 0.0:
                return None
            inv = 1.0 / det
            sol = [
                t1,
                (m[2][2] * b1 - m[1][2] * b2) * inv * k[1],
                (m[1][1] * b2 - m[2][1] * b1) * inv * k[2],
            ]
        out = np.array(sol)
        if not np.all(np.isfinite(out)):
            return None
        return out

    def _solve(self, z: FloatArray, anchor: FloatArray | None) -> FloatArray | None:
        rv = self.solve_row(z, 0, None if anchor is None else anchor[[0, 2, 3]])
        rh = self.solve_row(z, 1, None if anchor is None else anchor[[1, 4, 5]])
        if rv is None or rh is None:
            return None
        th2 = np.array([[rv[1], rv[2]], [rh[1], rh[2]]])
        if reciprocal_condition_2x2(th2) < self.rcond_min:
            return None
        return np.array([rv[0], rh[0], rv[1], rv[2], rh[1], rh[2]])

    def anchor_target(self, z: FloatArray) -> FloatArray | None:
        """Least squares from well-conditioned data only, or ``None`` (see ``info_min``)."""
        if not self.informative(z):
            return None
        return self._solve(z, None)

    def target(self, z: FloatArray) -> FloatArray | None:
        """The accepted ``Theta`` (6,) that ``Theta_hat`` follows, or ``None`` while unusable."""
        anchor = z[_ANCHOR]
        if reciprocal_condition_2x2(anchor[2:].reshape(2, 2)) < self.rcond_min:
            return None
        return self._solve(z, anchor)

    def derivative(
        self, z: FloatArray, x: FloatArray, omega_in: FloatArray
    ) -> tuple[FloatArray, FloatArray | None]:
        """``dz/dt`` and the accepted target, given the plant state ``x`` and input ``Omega``."""
        g = self.gamma
        s, c = math.sin(x[0]), math.cos(x[0])
        z1, z2 = z[_Z1], z[_Z2]
        phif = z[_PHIF]
        dz = np.empty(self.n_states)
        dz[_Z2] = -g * z2
        if self.gimbal:
            s2dh = s * s * x[3]
            phi = np.array(
                [
                    s * c * x[3] * x[3],
                    omega_in[0],
                    omega_in[1],
                    s2dh,
                    c * omega_in[0],
                    c * omega_in[1],
                ]
            )
            yaw_out = c * c * x[3]
            xi_f = np.array([x[2] - g * z1[0] - z2[0], yaw_out - g * z1[1] - z2[1]])
            # regressor of rho: -s/(s+gamma)[s^2 dphi_h] = -(s^2 dphi_h - gamma w)
            freg = phif.copy()
            freg[3] = -(s2dh - g * phif[3])
        else:
            tvh = s / c * x[2] * x[3]
            sec = 1.0 / c
            phi = np.array(
                [
                    s * c * x[3] * x[3],
                    omega_in[0],
                    omega_in[1],
                    tvh,
                    omega_in[0] * sec,
                    omega_in[1] * sec,
                ]
            )
            yaw_out = x[3]
            xi_f = x[2:4] - g * z1 - z2
            dz[3] += tvh
            freg = phif
        dz[_Z1.start] = -g * z1[0] + x[2]
        dz[_Z1.start + 1] = -g * z1[1] + yaw_out
        dz[_PHIF] = -g * phif + phi
        pbs = z[_PHIBAR].reshape(2, 3, 3)
        xbs = z[_XIBAR].reshape(2, 3)
        dpb = np.empty((2, 3, 3))
        dxb = np.empty((2, 3))
        # normalization of the gimbal's yaw row by its inertia factor (see *Normalization*)
        norm = 1.0
        if self.gimbal:
            norm = 1.0 / (c * c + max(float(z[_THETA.start + 1]), 0.0) * s * s)
        if self.torques:
            nf = z[_T["nf"] : _T["nf"] + 5]
            dz[_T["nf"] : _T["nf"] + 5] = -g * nf + np.array([s, c, x[2], 1.0, x[3]])
        for k in (0, 1):
            nk = norm if k == 1 else 1.0
            f = freg[3 * k : 3 * k + 3] * nk
            xik = xi_f[k] * nk
            q = float(f @ f)
            tr = float(pbs[k, 0, 0] + pbs[k, 1, 1] + pbs[k, 2, 2])
            lam = self.lam if self.renew_min * self.lam * tr <= q else q / (self.renew_min * tr)
            dpb[k] = -lam * pbs[k] + np.outer(f, f)
            dxb[k] = -lam * xbs[k] + f * xik
            dz[_ENERGY.start + k] = -lam * z[_ENERGY.start + k] + xik * xik
            if self.torques:
                self._torque_data(dz, z, nf[0:3] if k == 0 else nf[3:5] * nk, f, xik, lam, k)
        dz[_PHIBAR] = dpb.ravel()
        dz[_XIBAR] = dxb.ravel()
        anchor = self.anchor_target(z)
        if anchor is None:
            dz[_ANCHOR] = 0.0
        else:
            dz[_ANCHOR] = self.kappa * (anchor - z[_ANCHOR])
        target = self.target(z)
        if target is None:
            dz[_THETA] = 0.0
        else:
            dz[_THETA] = self.kappa * (target - z[_THETA])
        return dz, target

    @staticmethod
    def _torque_data(
        dz: FloatArray,
        z: FloatArray,
        fn: FloatArray,
        f: FloatArray,
        xi: float,
        lam: float,
        row: int,
    ) -> None:
        """Write the rates of row ``row``'s torque data into ``dz`` (same forgetting ``lam``)."""
        suffix = "_v" if row == 0 else "_h"
        for name, value in (
            ("pnn", np.outer(fn, fn)),
            ("pn", np.outer(fn, f)),
            ("xn", fn * xi),
        ):
            sl = slice(_T[name + suffix], _T[name + suffix] + value.size)
            dz[sl] = -lam * z[sl] + value.ravel()


def partial_out(
    pnn: FloatArray, pn: FloatArray, xn: FloatArray, pb: FloatArray, xb: FloatArray, e: float
) -> tuple[FloatArray, FloatArray, float]:
    """A row's data with the torque regressors partialled out (Schur complements).

    ``pnn`` (m, m), m <= 3, is the information of the torque regressors,
    ``pn`` (m, 3) and ``xn`` (m,) their products with the row's regressors
    and output; ``pb`` (3, 3), ``xb`` (3,), ``e`` the row's own data. Returns
    ``(pb - pn^T S^-1 pn, xb - pn^T S^-1 xn, e - xn^T S^-1 xn)`` with ``S =
    pnn`` after Jacobi scaling and a relative ridge :data:`TORQUE_RIDGE`; a
    regressor with no information yet is left out (its row and column of
    ``S`` those of the identity, its products zero). ``S`` is solved by its
    Cholesky factor, in the operations of the compiled
    :func:`drrs.fast.robust_kernels.row_data`; the data are returned unchanged
    where the factor fails.
    """
    m = pnn.shape[0]
    keep = [i < m and float(pnn[i, i]) > 0.0 for i in range(3)]
    if not any(keep):
        return pb, xb, e
    # the scaling and the factor's diagonal as reciprocals (multiplications only)
    r = [1.0 / math.sqrt(float(pnn[i, i])) if keep[i] else 1.0 for i in range(3)]

    def scaled(i: int, j: int) -> float:
        if keep[i] and keep[j]:
            v = float(pnn[i, j]) * r[i] * r[j]
            return v + TORQUE_RIDGE if i == j else v
        return 1.0 if i == j else 0.0

    a = [[scaled(i, j) for j in range(3)] for i in range(3)]
    if not a[0][0] > 0.0:
        return pb, xb, e
    i00 = 1.0 / math.sqrt(a[0][0])
    l10 = a[1][0] * i00
    l20 = a[2][0] * i00
    q11 = a[1][1] - l10 * l10
    if not q11 > 0.0:
        return pb, xb, e
    i11 = 1.0 / math.sqrt(q11)
    l21 = (a[2][1] - l20 * l10) * i11
    q22 = a[2][2] - l20 * l20 - l21 * l21
    if not q22 > 0.0:
        return pb, xb, e
    i22 = 1.0 / math.sqrt(q22)

    def solve(b0: float, b1: float, b2: float) -> list[float]:
        u0 = b0 * i00
        u1 = (b1 - l10 * u0) * i11
        u2 = (b2 - l20 * u0 - l21 * u1) * i22
        v2 = u2 * i22
        v1 = (u1 - l21 * v2) * i11
        v0 = (u0 - l10 * v1 - l20 * v2) * i00
        return [v0, v1, v2]

    b = [[float(pn[i, j]) * r[i] if keep[i] else 0.0 for j in range(3)] for i in range(3)]
    c = [float(xn[i]) * r[i] if keep[i] else 0.0 for i in range(3)]
    cols = [solve(b[0][j], b[1][j], b[2][j]) for j in range(3)]  # X = S^-1 B, by column
    xc = solve(c[0], c[1], c[2])
    if not math.isfinite(sum(sum(col) for col in cols) + sum(xc)):
        return pb, xb, e

    def bt(i: int, col: list[float]) -> float:  # (B^T X)_i of one column X
        return b[0][i] * col[0] + b[1][i] * col[1] + b[2][i] * col[2]

    q = [[float(pb[i, j]) - bt(i, cols[j]) for j in range(3)] for i in range(3)]
    pb_out = np.array(
        [[q[i][j] if i == j else 0.5 * (q[i][j] + q[j][i]) for j in range(3)] for i in range(3)]
    )
    xb_out = np.array([float(xb[i]) - bt(i, xc) for i in range(3)])
    e_out = max(e - (c[0] * xc[0] + c[1] * xc[1] + c[2] * xc[2]), 0.0)
    return pb_out, xb_out, e_out
