"""The filtered regression of ``robust``'s estimator and its data matrices.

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

Each row keeps its own data matrices, the paper's ``Phibar``, ``xibar``, and
in addition the energy ``E`` of its filtered output::

    dPhibar_k = -lam_k Phibar_k + phi_k phi_k^T
    dxibar_k  = -lam_k xibar_k  + phi_k xi_f,k
    dE_k      = -lam_k E_k      + xi_f,k^2

The estimator (:mod:`drrs.estimation.least_squares`) solves these data;
:func:`data_derivative` is the compiled law of the data's rates and
:func:`row_data` gives a row's data as the estimator solves them.

Notes
-----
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


*Forgetting.* ``lam_k = lam min(1, q_k / (renew_min lam tr Phibar_k))`` with
``q_k = |phi_k|^2``: old data are forgotten at rate ``lam`` while new
information keeps arriving at a rate of at least ``renew_min`` of what is
stored, and more slowly when it does not (the stored information then never
falls below ``q_k / (renew_min lam)``). Without excitation (a step at rest
needs no rotor input, so ``Phi -> 0``) the data are kept, not forgotten to
nothing, while a plant change under excitation is forgotten at rate ``lam``
(forgetting only the part of the information that is renewed: Kulhavy and
Zarrop, 1993; Ljung and Soderstrom, 1983, ch. 5).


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
sampled loop on a rig turns it on
(:meth:`drrs.control.robust.RobustController.for_sampled_loop`).


The kernels work on the joint state ``y`` of the closed loop,
:data:`drrs.layout.ROBUST_Y` (plant ``x`` first, then ``robust``'s state,
whose estimator's state is :data:`drrs.layout.LEAST_SQUARES`, followed by
:data:`drrs.layout.TORQUE_REGRESSION` with ``torques``), and on the gains of
:data:`drrs.layout.ROBUST_GAINS`; the offsets below are derived from
:mod:`drrs.layout`.

References
----------
P. A. Ioannou and J. Sun, *Robust Adaptive Control*, Prentice Hall, 1996
(least squares with forgetting, ch. 4; normalization, sec. 4.3.2).
R. Kulhavy and M. B. Zarrop, "On a general concept of forgetting", Int. J.
Control 58(4), 1993, 905-924.
L. Ljung and T. Soderstrom, *Theory and Practice of Recursive
Identification*, MIT Press, 1983.

"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from drrs.fast.jit import inline_kernel
from drrs.layout import LEAST_SQUARES, ROBUST_GAINS, ROBUST_Y, STRUCTURE_CODES, TORQUE_REGRESSION

FloatArray = NDArray[np.float64]

#: Number of torque regressors per row (pitch, yaw), see *The rig's torques*.
TORQUE_REGRESSORS = (3, 2)
#: Relative ridge on the torque regressors' information (numerical safety only).
TORQUE_RIDGE = 1e-9

# the estimator's fields in the joint state y (plant x first), drrs.layout.ROBUST_Y
EST = ROBUST_Y.start("est")
Z1 = ROBUST_Y.start("est.z1")
Z2 = ROBUST_Y.start("est.z2")
PHIF = ROBUST_Y.start("est.phif")
XIBAR = ROBUST_Y.start("est.xibar")
PHIBAR = ROBUST_Y.start("est.phibar")
ENERGY = ROBUST_Y.start("est.energy")
THETA = ROBUST_Y.start("est.theta")
ANCHOR = ROBUST_Y.start("est.anchor")
N_ROBUST = ROBUST_Y.size
assert EST + LEAST_SQUARES.size == N_ROBUST
# the torque regression (torques) follows the estimator, drrs.layout.TORQUE_REGRESSION
N_TORQUE = TORQUE_REGRESSION.size
NF = N_ROBUST + TORQUE_REGRESSION.start("nf")
PNN_V = N_ROBUST + TORQUE_REGRESSION.start("pnn_v")
PNN_H = N_ROBUST + TORQUE_REGRESSION.start("pnn_h")
PN_V = N_ROBUST + TORQUE_REGRESSION.start("pn_v")
PN_H = N_ROBUST + TORQUE_REGRESSION.start("pn_h")
XN_V = N_ROBUST + TORQUE_REGRESSION.start("xn_v")
XN_H = N_ROBUST + TORQUE_REGRESSION.start("xn_h")

# the regression's gains, drrs.layout.ROBUST_GAINS
G_GAMMA = ROBUST_GAINS.start("gamma")
G_LAM = ROBUST_GAINS.start("lam")
G_RENEW_MIN = ROBUST_GAINS.start("renew_min")
G_STRUCTURE = ROBUST_GAINS.start("structure")
G_TORQUES = ROBUST_GAINS.start("torques")
GIMBAL = STRUCTURE_CODES["gimbal"]


@inline_kernel
def data_derivative(
    y: FloatArray, om: FloatArray, g: FloatArray, out: FloatArray, s: float, c: float
) -> None:  # pragma: no cover - compiled
    """The rates of the filters and of the rows' data into ``out`` (the estimator's fields).

    ``y`` is the joint state (:data:`drrs.layout.ROBUST_Y`, plant ``x`` in
    ``y[0:4]``), ``om`` the rotor input ``Omega`` acting on the plant, ``g``
    the gains (:data:`drrs.layout.ROBUST_GAINS`), ``s, c = sin, cos`` of the
    pitch ``y[0]``. The filters ``R(s) = 1/(s + gamma)`` of the regressors::

        row v:  phi_v = [s c dphi_h^2, Omega_1, Omega_2],   xi_f,v = s/(s + gamma) dphi_v
        gimbal: phi_h = [s^2 dphi_h, c Omega_1, c Omega_2],  xi_f,h = s/(s + gamma) [c^2 dphi_h]
                (regressor of rho: -s/(s + gamma) [s^2 dphi_h])
        paper:  phi_h = [tan(phi_v) dphi_v dphi_h, Omega_1 sec, Omega_2 sec],
                xi_f,h = s/(s + gamma) dphi_h - R(s) F1

    with ``s/(s + gamma) u = u - gamma z1`` (``dz1 = -gamma z1 + u``), and
    the data of each row ``k`` (the gimbal's yaw row divided by ``norm = 1 /
    (c^2 + rho_hat s^2)``), forgotten at ``lam_k`` (see *Forgetting*)::

        dPhibar_k = -lam_k Phibar_k + f_k f_k^T,  dxibar_k = -lam_k xibar_k + f_k xi_k,
        dE_k = -lam_k E_k + xi_k^2

    and with ``torques`` the torque regressors' data (:func:`_torque_data`).
    """
    gam = g[G_GAMMA]
    gimbal = g[G_STRUCTURE] == GIMBAL
    phi0 = s * c * y[3] * y[3]
    phi1 = om[0]
    phi2 = om[1]
    out[Z2] = -gam * y[Z2]
    out[Z2 + 1] = -gam * y[Z2 + 1]
    xi0 = y[2] - gam * y[Z1] - y[Z2]
    if gimbal:
        s2dh = s * s * y[3]
        phi3 = s2dh
        phi4 = c * om[0]
        phi5 = c * om[1]
        yaw_out = c * c * y[3]
        xi1 = yaw_out - gam * y[Z1 + 1] - y[Z2 + 1]
        # regressor of rho: -s/(s+gamma)[s^2 dphi_h]
        f3 = -(s2dh - gam * y[PHIF + 3])
    else:
        yaw_out = y[3]
        xi1 = y[3] - gam * y[Z1 + 1] - y[Z2 + 1]
        tvh = s / c * y[2] * y[3]
        sec = 1.0 / c
        phi3 = tvh
        phi4 = om[0] * sec
        phi5 = om[1] * sec
        out[Z2 + 1] += tvh
        f3 = y[PHIF + 3]
    out[Z1] = -gam * y[Z1] + y[2]
    out[Z1 + 1] = -gam * y[Z1 + 1] + yaw_out
    out[PHIF + 0] = -gam * y[PHIF + 0] + phi0
    out[PHIF + 1] = -gam * y[PHIF + 1] + phi1
    out[PHIF + 2] = -gam * y[PHIF + 2] + phi2
    out[PHIF + 3] = -gam * y[PHIF + 3] + phi3
    out[PHIF + 4] = -gam * y[PHIF + 4] + phi4
    out[PHIF + 5] = -gam * y[PHIF + 5] + phi5
    lam0 = g[G_LAM]
    rn = g[G_RENEW_MIN]
    norm = 1.0
    if gimbal:  # the yaw row's inertia factor (see *Normalization*)
        norm = 1.0 / (c * c + max(y[THETA + 1], 0.0) * s * s)
    torques = g[G_TORQUES] != 0.0
    if torques:  # the torque regressors [sin, cos, dphi_v | 1, dphi_h], filtered
        out[NF] = -gam * y[NF] + s
        out[NF + 1] = -gam * y[NF + 1] + c
        out[NF + 2] = -gam * y[NF + 2] + y[2]
        out[NF + 3] = -gam * y[NF + 3] + 1.0
        out[NF + 4] = -gam * y[NF + 4] + y[3]
    for k in range(2):
        o = PHIF + 3 * k
        fa = y[o]
        fb = y[o + 1]
        fc = y[o + 2]
        xik = xi0
        if k == 1:
            fa = f3 * norm
            fb = fb * norm
            fc = fc * norm
            xik = xi1 * norm
        q = fa * fa + fb * fb + fc * fc
        pb = PHIBAR + 9 * k
        tr = y[pb] + y[pb + 4] + y[pb + 8]
        # forgetting: lam_k = lam min(1, q_k / (renew_min lam tr Phibar_k))
        lam = lam0 if rn * lam0 * tr <= q else q / (rn * tr)
        for i in range(3):
            fi = fa if i == 0 else (fb if i == 1 else fc)
            for j in range(3):
                fj = fa if j == 0 else (fb if j == 1 else fc)
                out[pb + 3 * i + j] = -lam * y[pb + 3 * i + j] + fi * fj
            xb = XIBAR + 3 * k + i
            out[xb] = -lam * y[xb] + fi * xik
        out[ENERGY + k] = -lam * y[ENERGY + k] + xik * xik
        if torques:
            _torque_data(y, k, fa, fb, fc, xik, norm, lam, out)


@inline_kernel
def _torque_data(
    y: FloatArray,
    k: int,
    fa: float,
    fb: float,
    fc: float,
    xik: float,
    norm: float,
    lam: float,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Rates of row ``k``'s torque data, with the row's forgetting ``lam``.

    ::


        dP_nn = -lam P_nn + n n^T,   dP_n = -lam P_n + n f^T,   dx_n = -lam x_n + n xi

    ``n`` the row's filtered torque regressors (the yaw's normalized by
    ``norm``, as its own), ``fa, fb, fc`` and ``xik`` the row's regressors
    ``f`` and output ``xi`` as the row uses them.
    """
    if k == 0:
        m = 3
        onn = PNN_V
        on = PN_V
        ox = XN_V
        n0 = y[NF]
        n1 = y[NF + 1]
        n2 = y[NF + 2]
    else:
        m = 2
        onn = PNN_H
        on = PN_H
        ox = XN_H
        n0 = y[NF + 3] * norm
        n1 = y[NF + 4] * norm
        n2 = 0.0
    for i in range(m):
        ni = n0 if i == 0 else (n1 if i == 1 else n2)
        for j in range(m):
            nj = n0 if j == 0 else (n1 if j == 1 else n2)
            o = onn + m * i + j
            out[o] = -lam * y[o] + ni * nj
        for j in range(3):
            fj = fa if j == 0 else (fb if j == 1 else fc)
            o = on + 3 * i + j
            out[o] = -lam * y[o] + ni * fj
        out[ox + i] = -lam * y[ox + i] + ni * xik


@inline_kernel
def _scaled(
    y: FloatArray, o: int, m: int, i: int, j: int, ri: float, rj: float, ki: bool, kj: bool
) -> float:  # pragma: no cover - compiled
    """Entry ``(i, j)`` of a row's scaled torque information ``S`` (identity where left out).

    ``S_ij = P_nn,ij r_i r_j`` (plus :data:`TORQUE_RIDGE` on the diagonal) of
    the ``m x m`` information at ``y[o:]``, row-major; ``ri``, ``rj``: the
    reciprocals ``1 / sqrt(P_nn,ii)`` of the Jacobi scaling.
    """
    if ki and kj:
        v = y[o + m * i + j] * ri * rj
        return v + TORQUE_RIDGE if i == j else v
    return 1.0 if i == j else 0.0


@inline_kernel
def _solve_chol3(
    i00: float,
    l10: float,
    i11: float,
    l20: float,
    l21: float,
    i22: float,
    b0: float,
    b1: float,
    b2: float,
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """``S^-1 b`` from the Cholesky factor ``L`` of ``S`` (3x3), its diagonal as reciprocals.

    Forward substitution ``L u = b``, then back substitution ``L^T v = u``.
    """
    u0 = b0 * i00
    u1 = (b1 - l10 * u0) * i11
    u2 = (b2 - l20 * u0 - l21 * u1) * i22
    v2 = u2 * i22
    v1 = (u1 - l21 * v2) * i11
    v0 = (u0 - l10 * v1 - l20 * v2) * i00
    return v0, v1, v2


@inline_kernel
def row_data(y: FloatArray, row: int, g: FloatArray) -> tuple[float, ...]:  # pragma: no cover
    """Row ``row``'s data ``(Phibar (9, row-major), xibar (3), E)`` as one tuple of 13.

    Without ``torques`` the data held in ``y``; with them, the data with the
    torque regressors partialled out (see *The rig's torques*), the Schur
    complements::

        Phibar - B^T S^-1 B (symmetrized),  xibar - B^T S^-1 c,  max(E - c^T S^-1 c, 0)

    of the Jacobi-scaled torque information ``S = D P_nn D + TORQUE_RIDGE I``
    (``D = diag(1 / sqrt(P_nn,ii))``), ``B = D P_n``, ``c = D x_n``. A
    regressor with no information yet (``P_nn,ii = 0``) is left out: its row
    and column of ``S`` are the identity's, its rows of ``B`` and ``c`` zero.
    ``S`` is solved by its Cholesky factor; the data are returned unchanged
    where the factor fails or the solution is not finite.
    """
    pb = PHIBAR + 9 * row
    xb = XIBAR + 3 * row
    e = y[ENERGY + row]
    raw = (
        y[pb],
        y[pb + 1],
        y[pb + 2],
        y[pb + 3],
        y[pb + 4],
        y[pb + 5],
        y[pb + 6],
        y[pb + 7],
        y[pb + 8],
        y[xb],
        y[xb + 1],
        y[xb + 2],
        e,
    )
    if g[G_TORQUES] == 0.0:
        return raw
    if row == 0:
        m = 3
        onn = PNN_V
        on = PN_V
        ox = XN_V
    else:
        m = 2
        onn = PNN_H
        on = PN_H
        ox = XN_H
    d0 = y[onn]
    d1 = y[onn + m + 1]
    d2 = y[onn + 2 * m + 2] if m == 3 else 0.0
    k0 = d0 > 0.0
    k1 = d1 > 0.0
    k2 = d2 > 0.0
    if not (k0 or k1 or k2):
        return raw
    # the scaling by reciprocals (multiplications only, as robust's own solve)
    r0 = 1.0 / math.sqrt(d0) if k0 else 1.0
    r1 = 1.0 / math.sqrt(d1) if k1 else 1.0
    r2 = 1.0 / math.sqrt(d2) if k2 else 1.0
    a00 = _scaled(y, onn, m, 0, 0, r0, r0, k0, k0)
    a10 = _scaled(y, onn, m, 1, 0, r1, r0, k1, k0)
    a11 = _scaled(y, onn, m, 1, 1, r1, r1, k1, k1)
    a20 = _scaled(y, onn, m, 2, 0, r2, r0, k2, k0)
    a21 = _scaled(y, onn, m, 2, 1, r2, r1, k2, k1)
    a22 = _scaled(y, onn, m, 2, 2, r2, r2, k2, k2)
    # Cholesky factor of S, its diagonal kept as reciprocals
    if not a00 > 0.0:
        return raw
    i00 = 1.0 / math.sqrt(a00)
    l10 = a10 * i00
    l20 = a20 * i00
    q11 = a11 - l10 * l10
    if not q11 > 0.0:
        return raw
    i11 = 1.0 / math.sqrt(q11)
    l21 = (a21 - l20 * l10) * i11
    q22 = a22 - l20 * l20 - l21 * l21
    if not q22 > 0.0:
        return raw
    i22 = 1.0 / math.sqrt(q22)
    # B = P_n scaled (m x 3), c = x_n scaled (m), zero where left out
    b00 = y[on] * r0 if k0 else 0.0
    b01 = y[on + 1] * r0 if k0 else 0.0
    b02 = y[on + 2] * r0 if k0 else 0.0
    b10 = y[on + 3] * r1 if k1 else 0.0
    b11 = y[on + 4] * r1 if k1 else 0.0
    b12 = y[on + 5] * r1 if k1 else 0.0
    b20 = y[on + 6] * r2 if k2 else 0.0
    b21 = y[on + 7] * r2 if k2 else 0.0
    b22 = y[on + 8] * r2 if k2 else 0.0
    c0 = y[ox] * r0 if k0 else 0.0
    c1 = y[ox + 1] * r1 if k1 else 0.0
    c2 = y[ox + 2] * r2 if k2 else 0.0
    # X = S^-1 [B | c], column by column
    x00, x10, x20 = _solve_chol3(i00, l10, i11, l20, l21, i22, b00, b10, b20)
    x01, x11, x21 = _solve_chol3(i00, l10, i11, l20, l21, i22, b01, b11, b21)
    x02, x12, x22 = _solve_chol3(i00, l10, i11, l20, l21, i22, b02, b12, b22)
    xc0, xc1, xc2 = _solve_chol3(i00, l10, i11, l20, l21, i22, c0, c1, c2)
    fin = x00 + x10 + x20 + x01 + x11 + x21 + x02 + x12 + x22 + xc0 + xc1 + xc2
    if not math.isfinite(fin):
        return raw
    # Phibar - B^T X (symmetrized), xibar - B^T X_c, E - c^T X_c
    q00 = raw[0] - (b00 * x00 + b10 * x10 + b20 * x20)
    q01 = raw[1] - (b00 * x01 + b10 * x11 + b20 * x21)
    q02 = raw[2] - (b00 * x02 + b10 * x12 + b20 * x22)
    q10 = raw[3] - (b01 * x00 + b11 * x10 + b21 * x20)
    q11 = raw[4] - (b01 * x01 + b11 * x11 + b21 * x21)
    q12 = raw[5] - (b01 * x02 + b11 * x12 + b21 * x22)
    q20 = raw[6] - (b02 * x00 + b12 * x10 + b22 * x20)
    q21 = raw[7] - (b02 * x01 + b12 * x11 + b22 * x21)
    q22 = raw[8] - (b02 * x02 + b12 * x12 + b22 * x22)
    r01 = 0.5 * (q01 + q10)
    r02 = 0.5 * (q02 + q20)
    r12 = 0.5 * (q12 + q21)
    return (
        q00,
        r01,
        r02,
        r01,
        q11,
        r12,
        r02,
        r12,
        q22,
        raw[9] - (b00 * xc0 + b10 * xc1 + b20 * xc2),
        raw[10] - (b01 * xc0 + b11 * xc1 + b21 * xc2),
        raw[11] - (b02 * xc0 + b12 * xc1 + b22 * xc2),
        max(e - (c0 * xc0 + c1 * xc1 + c2 * xc2), 0.0),
    )
