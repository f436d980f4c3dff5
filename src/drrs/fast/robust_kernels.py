"""numba kernels of the ``robust`` controller: excitation, identification logic, estimator.

Each function mirrors a reference function (named in its docstring) of
:mod:`drrs.control.robust` and :mod:`drrs.estimation.least_squares`, branch
for branch and operation for operation. The closed loop around them (plant,
IOL law, outer loop, ETDRK4 with step halving) is the one of
:mod:`drrs.fast.kernels`, whose ``control`` and ``nonlinear`` call these for
the ``ROBUST`` controller kind.

Joint state ``y`` of the closed loop: plant ``x`` (4), then the controller's
``z`` (:data:`drrs.layout.ROBUST_Y`): servo ``q`` (2), closed-loop clock,
measured clock, log amplitude, the state at the start (4), then the estimator.

The gains travel as one float64 array, laid out by
:data:`drrs.layout.ROBUST_GAINS` (packed by
:meth:`drrs.control.robust.RobustController.kernel`); the offsets below are
derived from :mod:`drrs.layout`.

"""

from __future__ import annotations

import math

from drrs.control.robust import WARM_TRACKING
from drrs.estimation.least_squares import TORQUE_RIDGE
from drrs.fast.jit import inline_kernel, scalar_kernel
from drrs.layout import ROBUST_GAINS, ROBUST_Y, STRUCTURE_CODES, TORQUE_REGRESSION

# layout of y (plant x first), drrs.layout.ROBUST_Y
Q = ROBUST_Y.start("q")
RUN = ROBUST_Y.start("run")
MEAS = ROBUST_Y.start("meas")
LOGA = ROBUST_Y.start("loga")
POSE = ROBUST_Y.start("pose")  # the state at the start (4)
AGE = ROBUST_Y.start("age")  # the identification's clock
BASE = ROBUST_Y.start("base")  # the baseline of a moving start (4)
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
# the torque regression (LeastSquaresEstimator(torques=True)) follows the
# estimator, drrs.layout.TORQUE_REGRESSION; a rig law's observer follows it
N_TORQUE = TORQUE_REGRESSION.size
NF = N_ROBUST + TORQUE_REGRESSION.start("nf")
PNN_V = N_ROBUST + TORQUE_REGRESSION.start("pnn_v")
PNN_H = N_ROBUST + TORQUE_REGRESSION.start("pnn_h")
PN_V = N_ROBUST + TORQUE_REGRESSION.start("pn_v")
PN_H = N_ROBUST + TORQUE_REGRESSION.start("pn_h")
XN_V = N_ROBUST + TORQUE_REGRESSION.start("xn_v")
XN_H = N_ROBUST + TORQUE_REGRESSION.start("xn_h")

# layout of the gains array, drrs.layout.ROBUST_GAINS
G_GAMMA = ROBUST_GAINS.start("gamma")
G_LAM = ROBUST_GAINS.start("lam")
G_KAPPA = ROBUST_GAINS.start("kappa")
G_EPS1 = ROBUST_GAINS.start("eps1")
G_MU = ROBUST_GAINS.start("mu")
G_INFO_MIN = ROBUST_GAINS.start("info_min")
G_DELTA = ROBUST_GAINS.start("delta")
G_RCOND_MIN = ROBUST_GAINS.start("rcond_min")
G_RENEW_MIN = ROBUST_GAINS.start("renew_min")
G_LOG_A_MAX = ROBUST_GAINS.start("log_a_max")
G_RHO = ROBUST_GAINS.start("rho")
G_FREQUENCY = ROBUST_GAINS.start("frequency")
G_RATE_MEASURABLE = ROBUST_GAINS.start("rate_measurable")
G_ANGLE_SAFE = ROBUST_GAINS.start("angle_safe")
G_YAW_SAFE = ROBUST_GAINS.start("yaw_safe")
G_YAW_RATE_SAFE = ROBUST_GAINS.start("yaw_rate_safe")
G_MEASURE_PITCH = ROBUST_GAINS.start("measure_pitch")
G_T_HOLD = ROBUST_GAINS.start("t_hold")
G_SETTLE_TOL = ROBUST_GAINS.start("settle_tol")
G_NOISE_ENERGY = ROBUST_GAINS.start("noise_energy")
G_STRUCTURE = ROBUST_GAINS.start("structure")
G_RHO_RIDGE = ROBUST_GAINS.start("rho_ridge")
G_TORQUES = ROBUST_GAINS.start("torques")
G_PULSE_RATIO = ROBUST_GAINS.start("pulse_ratio")
G_PULSE_GAIN = ROBUST_GAINS.start("pulse_gain")
G_PULSE_HOLD = ROBUST_GAINS.start("pulse_hold")
G_T_WARM = ROBUST_GAINS.start("t_warm")
G_MOVING_RATE = ROBUST_GAINS.start("moving_rate")
G_MOVING_BANDWIDTH = ROBUST_GAINS.start("moving_bandwidth")
G_PULSE_QUIET = ROBUST_GAINS.start("pulse_quiet")
N_GAINS = ROBUST_GAINS.size
GIMBAL = STRUCTURE_CODES["gimbal"]


@scalar_kernel
def excitation(t, y, g, om):  # pragma: no cover - compiled
    """Rotor input of the identification phase (robust.py ``excitation``)."""
    a = math.exp(min(y[LOGA], g[G_LOG_A_MAX]))
    if y[MEAS] >= g[G_T_HOLD]:
        on, n0, n1, ratio = pulse(y, g)
        if on:
            ap = min(a * ratio * g[G_PULSE_GAIN], math.exp(g[G_LOG_A_MAX]))
            tau = y[MEAS] - g[G_T_HOLD] - g[G_PULSE_QUIET]
            sn = math.sin(g[G_FREQUENCY] * tau) if tau > 0.0 else 0.0
            om[0] = n0 * ap * sn
            om[1] = n1 * ap * sn
            wc = g[G_PULSE_HOLD]
            if wc > 0.0:  # the pitch held along its estimated row
                vp = -wc * wc * (y[0] - y[POSE]) - 2.0 * wc * y[2]
                q0 = y[THETA + 2]
                q1 = y[THETA + 3]
                nq = q0 * q0 + q1 * q1
                om[0] += q0 * vp / nq
                om[1] += q1 * vp / nq
            return
    wt = g[G_FREQUENCY] * t
    om[0] = a * math.cos(wt)
    om[1] = a * math.sin(wt)


@inline_kernel
def pulse(y, g):  # pragma: no cover - compiled
    """``(on, n0, n1, ratio)``: the pulse across the pitch's row (robust.py ``pulse``)."""
    p0 = y[THETA + 2]
    p1 = y[THETA + 3]
    npn = math.hypot(p0, p1)
    nh = math.hypot(y[THETA + 4], y[THETA + 5])
    if not (nh > 0.0 and npn >= g[G_PULSE_RATIO] * nh):
        return False, 0.0, 0.0, 0.0
    return True, -p1 / npn, p0 / npn, npn / nh


@inline_kernel
def rcond2(m00, m01, m10, m11):  # pragma: no cover - compiled
    """``sigma_min / sigma_max`` of a 2x2 matrix (least_squares.py ``reciprocal_condition_2x2``)."""
    f = m00 * m00 + m01 * m01 + m10 * m10 + m11 * m11
    d = abs(m00 * m11 - m01 * m10)
    if f == 0.0:
        return 0.0
    smax2 = 0.5 * (f + math.sqrt(max(f * f - 4.0 * d * d, 0.0)))
    return d / smax2


@inline_kernel
def informative(dv, dh, g):  # pragma: no cover - compiled
    """Both rows' input data informative (least_squares.py ``informative``).

    ``dv``, ``dh``: the rows' data as :func:`row_data` returns them.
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
def _scaled(y, o, m, i, j, ri, rj, ki, kj):  # pragma: no cover - compiled
    """Entry ``(i, j)`` of a row's scaled torque information ``S`` (identity where left out).

    ``ri``, ``rj``: the reciprocals ``1 / sqrt(P_nn,ii)`` of the scaling.
    """
    if ki and kj:
        v = y[o + m * i + j] * ri * rj
        return v + TORQUE_RIDGE if i == j else v
    return 1.0 if i == j else 0.0


@inline_kernel
def _solve_chol3(i00, l10, i11, l20, l21, i22, b0, b1, b2):  # pragma: no cover - compiled
    """``S^-1 b`` from the Cholesky factor ``L`` of ``S`` (3x3), its diagonal as reciprocals."""
    u0 = b0 * i00
    u1 = (b1 - l10 * u0) * i11
    u2 = (b2 - l20 * u0 - l21 * u1) * i22
    v2 = u2 * i22
    v1 = (u1 - l21 * v2) * i11
    v0 = (u0 - l10 * v1 - l20 * v2) * i00
    return v0, v1, v2


@inline_kernel
def row_data(y, row, g):  # pragma: no cover - compiled
    """A row's data ``(Phibar (9, row-major), xibar (3), E)`` as one tuple of 13.

    least_squares.py ``data``: the state's own, or with the torque regressors
    partialled out (``partial_out``: Schur complements of the Jacobi-scaled
    information with its relative ridge; a regressor with no information yet
    is left out). The solve is by Cholesky factors where the reference uses
    LU; both data are returned unchanged where the factor fails.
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


@inline_kernel
def solve_row(d, row, g, use_anchor, a0, a1, a2):  # pragma: no cover - compiled
    """Regularized, projected least squares ``(ok, theta1, theta2_1, theta2_2)`` of a row.

    least_squares.py ``solve_row`` with ``_solve3`` on the row's data ``d``
    (:func:`row_data`); the anchor values are ``a0, a1, a2`` if
    ``use_anchor``. ``ok`` is False where the reference returns ``None``.
    """
    e = d[12]
    # interval and ridge weight of the first parameter (least_squares.py bounds, ridge_weight)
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
    # _solve3: Cramer's rule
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
def solve(dv, dh, y, g, use_anchor):  # pragma: no cover - compiled
    """Both rows, gated on ``Theta2``'s conditioning (least_squares.py ``_solve``).

    ``dv``, ``dh``: the rows' data (:func:`row_data`); the anchor is
    ``y[ANCHOR:]`` if ``use_anchor``. Returns ``(ok, Theta (6, as a tuple))``;
    ``ok`` is False where the reference returns ``None``.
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
def _follow(out, y, at, ok, sol, kappa):  # pragma: no cover - compiled
    """``d/dt y[at:at+6] = kappa (sol - y)`` where ``ok`` (a follower), else at rest."""
    for i in range(6):
        out[at + i] = kappa * (sol[i] - y[at + i]) if ok else 0.0


@inline_kernel
def _torque_data(y, k, fa, fb, fc, xik, norm, lam, out):  # pragma: no cover - compiled
    """Rates of row ``k``'s torque data (least_squares.py ``_torque_data``), same ``lam``.

    ``fa, fb, fc`` and ``xik`` are the row's regressors and output as the row
    uses them (the yaw's normalized by ``norm``, as are its torque regressors).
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


@scalar_kernel
def derivative(y, om, g, out):  # pragma: no cover - compiled
    """``dz/dt`` of the controller into ``out[4:]`` (robust.py ``derivative``).

    ``out[4:6]`` must already hold the servo's ``dq`` of the closed loop
    (``r - y`` for a step, 0 otherwise), as :func:`drrs.fast.kernels.nonlinear`
    computes it; it is zeroed here while the loop is open.
    """
    derivative_sc(y, om, g, out, math.sin(y[0]), math.cos(y[0]))


@scalar_kernel
def derivative_sc(y, om, g, out, s, c):  # pragma: no cover - compiled
    """:func:`derivative` given ``s, c = sin, cos`` of the pitch ``y[0]`` (the caller has them)."""
    # --- estimator (least_squares.py derivative) ---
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
    if gimbal:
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
    kappa = g[G_KAPPA]
    ne = g[G_NOISE_ENERGY]
    has_target = False
    sol = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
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
    # --- head (robust.py derivative) ---
    out[MEAS] = 0.0
    out[LOGA] = 0.0
    out[AGE] = 0.0
    for i in range(4):
        out[POSE + i] = 0.0
        out[BASE + i] = 0.0
    if y[RUN] > 0.0:
        out[RUN] = 1.0
        if ne > 0.0:
            for k in range(2):  # a quiet row holds its Theta_hat and anchor entries
                if y[ENERGY + k] < ne:
                    for i in (k, 2 + 2 * k, 3 + 2 * k):
                        out[THETA + i] = 0.0
                        out[ANCHOR + i] = 0.0
        return
    out[Q] = 0.0
    out[Q + 1] = 0.0
    out[RUN] = 0.0
    p0 = POSE
    out[AGE] = 1.0
    warm = y[AGE] < g[G_T_WARM]
    moving = False
    if warm:  # the starting state follows the settling rate estimates
        k = WARM_TRACKING / g[G_T_WARM]
        for i in range(4):
            out[POSE + i] = k * (y[i] - y[POSE + i])
            out[BASE + i] = k * (y[i] - y[BASE + i])
    else:
        # a moving start is measured from the baseline of the arm's own motion;
        # with the pitch's test it follows the arm from rest too (robust.py)
        moving = max(abs(y[POSE + 2]), abs(y[POSE + 3])) >= g[G_MOVING_RATE]
        if moving or g[G_MEASURE_PITCH] > 0.0:
            wb = g[G_MOVING_BANDWIDTH]
            for i in range(4):
                out[BASE + i] = wb * (y[i] - y[BASE + i])
        if moving:
            p0 = BASE
    dv = abs(y[2] - y[p0 + 2])
    dh = abs(y[3] - y[p0 + 3])
    unsafe = abs(y[0] - y[p0]) > g[G_ANGLE_SAFE] or abs(y[1] - y[p0 + 1]) > g[G_YAW_SAFE]
    if warm:
        dv = 0.0
        dh = 0.0
        unsafe = False
    if g[G_MEASURE_PITCH] > 0.0:
        answered = dv >= g[G_RATE_MEASURABLE] or unsafe or y[LOGA] >= g[G_LOG_A_MAX]
        answered = answered or dh >= g[G_YAW_RATE_SAFE]
        if not (warm or moving):
            # the swings' amplitudes at the excitation's frequency (robust.py)
            w = g[G_FREQUENCY]
            sv = math.hypot(y[2] - y[BASE + 2], w * (y[0] - y[BASE]))
            sh = math.hypot(y[3] - y[BASE + 3], w * (y[1] - y[BASE + 1]))
            answered = answered or sv >= g[G_RATE_MEASURABLE] or sh >= g[G_YAW_RATE_SAFE]
    else:
        answered = math.hypot(dv, dh) >= g[G_RATE_MEASURABLE]
    measured = y[MEAS] > 0.0 or answered
    if unsafe:
        out[LOGA] = -g[G_RHO]
    elif not measured and y[LOGA] < g[G_LOG_A_MAX]:
        out[LOGA] = g[G_RHO]
    if measured:
        out[MEAS] = 1.0
    ready = y[MEAS] >= g[G_T_HOLD] and has_target
    if ready and y[MEAS] < g[G_T_HOLD] + g[G_PULSE_QUIET] + math.pi / g[G_FREQUENCY]:
        ready = not pulse(y, g)[0]  # a pulse's half turn is not over yet
    if ready:
        err2 = 0.0
        nrm2 = 0.0
        for i in range(2, 6):
            dv = y[THETA + i] - sol[i]
            err2 += dv * dv
            nrm2 += sol[i] * sol[i]
        if math.sqrt(err2) <= g[G_SETTLE_TOL] * math.sqrt(nrm2):
            out[RUN] = 1.0
