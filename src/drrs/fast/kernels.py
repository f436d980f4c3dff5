"""numba kernels of the continuous closed loop: plant, law, exponential RK4 with step halving.

The loop is written once for every compiled controller: it asks the
controller, through the operations of :mod:`drrs.fast.kinds`, for its
identification phase, its law and its state's derivative, and numba compiles
it once per controller kind with that kind's implementations inlined (they
live with the controllers: :mod:`drrs.control.designs`,
:mod:`drrs.control.robust_kind`, :mod:`drrs.control.baselines`). The plant's
accelerations are :func:`drrs.model.plant_accelerations`; the integrator is
that of :mod:`drrs.integrators`. Compiled functions are cached on disk
(``cache=True``), so the compilation cost is paid once per installation.
"""

from __future__ import annotations

import math

import numpy as np

from drrs.fast.jit import allocating_kernel, inline_kernel, scalar_kernel
from drrs.fast.kinds import identifying, law_input, servo_always, state_derivative
from drrs.layout import ORACLE_Y
from drrs.model import plant_accelerations

# command kinds
STEP = 0
HARMONIC = 1
TABLE = 2  # any other command, sampled on a uniform grid (engine.encode_table)
# status codes
OK = 0
LIMIT = 1
NONFINITE = 2
NONFINITE_AT_START = 3
UNRESOLVED = 4

N_ORACLE = ORACLE_Y.size
# the servo's offset in every joint state (drrs.layout)
Q = ORACLE_Y.start("q")


@scalar_kernel
def servo(cmd):  # pragma: no cover - compiled
    """True for a command followed by the integral servo (``Command.constant``)."""
    return cmd[0] == STEP or (cmd[0] == TABLE and cmd[1] == 1.0)


@scalar_kernel
def reference(t, cmd, out):  # pragma: no cover - compiled
    """``r, dr, ddr`` of a command into ``out`` (3, 2) (commands.py).

    A ``TABLE`` command ``[TABLE, hold, h, n, r_v (n), r_h, dr_v, dr_h, ddr_v,
    ddr_h]`` holds the sample at or before ``t`` (``hold = 1``: piecewise
    constant, ``dr = ddr = 0``) or interpolates ``r, dr, ddr`` linearly.
    """
    if cmd[0] == STEP:
        for k in range(2):
            out[0, k] = cmd[1 + k]
            out[1, k] = 0.0
            out[2, k] = 0.0
    elif cmd[0] == TABLE:
        h = cmd[2]
        n = int(cmd[3])
        x = t / h
        if cmd[1] == 1.0:
            i = min(max(math.floor(x + 1e-9), 0), n - 1)
            for k in range(2):
                out[0, k] = cmd[4 + k * n + i]
                out[1, k] = 0.0
                out[2, k] = 0.0
        else:
            i = min(max(math.floor(x), 0), n - 2)
            f = min(max(x - i, 0.0), 1.0)
            for row in range(3):
                for k in range(2):
                    o = 4 + (2 * row + k) * n + i
                    out[row, k] = cmd[o] + f * (cmd[o + 1] - cmd[o])
    else:
        w = cmd[3]
        for k in range(2):
            a = cmd[1 + k]
            arg = w * t + cmd[4 + k]
            out[0, k] = a * math.sin(arg)
            out[1, k] = a * w * math.cos(arg)
            out[2, k] = -a * w * w * math.sin(arg)


@inline_kernel
def control(t, y, lp, ref, om):  # pragma: no cover - compiled
    """Rotor input of the closed loop ``lp`` (designs.py, robust.py ``control``)."""
    control_sc(t, y, lp, ref, om, math.sin(y[0]), math.cos(y[0]), False, ref[1])


@inline_kernel
def control_sc(t, y, lp, ref, om, s, c, dr_given, dr):  # pragma: no cover - compiled
    """:func:`control` given ``s, c = sin, cos`` of the pitch ``y[0]``.

    The controller's identification phase, if it has one, else its law
    (:mod:`drrs.fast.kinds`). With ``dr_given`` the law takes the command's
    rate from ``dr`` (2) instead of the command (the sampled loop's filtered
    command rate).
    """
    if identifying(t, y, lp, om):
        return
    reference(t, lp.cmd, ref)
    if dr_given:
        ref[1, 0] = dr[0]
        ref[1, 1] = dr[1]
    law_input(t, y, lp, ref, om, s, c, servo(lp.cmd))


@inline_kernel
def nonlinear(t, y, lp, out, ref, om):  # pragma: no cover - compiled
    """``N(t, y) = f(t, y) - L y`` of the closed loop ``lp`` (simulation.py ``nonlinear``)."""
    # sp, cp (not s, c): inlined into hochbruck_ostermann, where c is a stage
    sp = math.sin(y[0])
    cp = math.cos(y[0])
    control_sc(t, y, lp, ref, om, sp, cp, False, ref[1])  # the law and the plant share sin, cos
    dv = y[2]
    dh = y[3]
    out[0] = dv
    out[1] = dh
    # the plant's accelerations (drrs.model.plant_accelerations)
    out[2], out[3] = plant_accelerations(lp.plant, lp.theta_p, om[0], om[1], sp, cp, dv, dh)
    if servo(lp.cmd) or servo_always(lp):
        out[Q] = ref[0, 0] - y[0]
        out[Q + 1] = ref[0, 1] - y[1]
    else:
        out[Q] = 0.0
        out[Q + 1] = 0.0
    state_derivative(y, om, lp, out, sp, cp)
    rates = lp.rates
    for i in range(y.size):
        out[i] -= rates[i] * y[i]


@scalar_kernel
def etd_stage(e2, q, y, n, out):  # pragma: no cover - compiled
    """``out = e2 y + q n``: the stages ``a`` and ``b`` of ETDRK4 (integrators.py)."""
    for i in range(out.size):
        out[i] = e2[i] * y[i] + q[i] * n[i]


@scalar_kernel
def etd_stage_c(e2, q, a, nu, nb, out):  # pragma: no cover - compiled
    """``out = e2 a + q (2 nb - nu)``: the stage ``c`` of ETDRK4."""
    for i in range(out.size):
        out[i] = e2[i] * a[i] + q[i] * (2 * nb[i] - nu[i])


@scalar_kernel
def etd_combine(e, f1, f2, f3, y, nu, na, nb, nc, out):  # pragma: no cover - compiled
    """``out = e y + f1 nu + 2 f2 (na + nb) + f3 nc``: the new state (``out`` may be ``y``)."""
    for i in range(out.size):
        out[i] = e[i] * y[i] + f1[i] * nu[i] + 2 * f2[i] * (na[i] + nb[i]) + f3[i] * nc[i]


@inline_kernel
def hochbruck_ostermann(t, y, h, d, co, lp, ynew, work, ref, om, have_nu):  # pragma: no cover
    """One step at depth ``d`` (integrators.py :func:`hochbruck_ostermann_step`).

    ``co`` holds the coefficients of every depth (``HO_FIELDS`` order); the
    stages' ``N`` are left in ``work[0:5]`` (``N(y), N(a), N(b), N(c), N(d)``)
    for the error estimate ``w5 (N(d) - (N(a) + N(b)) / 2)``. With
    ``have_nu``, ``work[0]`` already holds ``N(t, y)`` (a step redone from the
    same point, or a point whose row was just recorded) and is not recomputed.
    Returns True if ``ynew`` is finite.
    """
    e = co[0, d]
    e2 = co[1, d]
    a1 = co[2, d]
    b2 = co[3, d]
    c1 = co[4, d]
    c2 = co[5, d]
    d2 = co[6, d]
    d4 = co[7, d]
    w4 = co[8, d]
    w5 = co[9, d]
    nu = work[0]
    na = work[1]
    nb = work[2]
    nc = work[3]
    nd = work[4]
    a = work[5]
    b = work[6]
    c = work[7]
    dd = work[8]
    s = work[9]
    n = y.size
    if not have_nu:
        nonlinear(t, y, lp, nu, ref, om)
    for i in range(n):
        a[i] = e2[i] * y[i] + a1[i] * nu[i]
    nonlinear(t + h / 2, a, lp, na, ref, om)
    for i in range(n):
        b[i] = a[i] + b2[i] * (na[i] - nu[i])
    nonlinear(t + h / 2, b, lp, nb, ref, om)
    for i in range(n):
        s[i] = na[i] + nb[i] - 2 * nu[i]
        c[i] = e[i] * y[i] + c1[i] * nu[i] + c2[i] * s[i]
    nonlinear(t + h, c, lp, nc, ref, om)
    for i in range(n):
        dd[i] = a[i] + d2[i] * s[i] + d4[i] * (nc[i] - nu[i])
    nonlinear(t + h / 2, dd, lp, nd, ref, om)
    chk = 0.0  # stays 0 while every ynew[i] is finite (inf - inf and NaN - NaN are NaN)
    for i in range(n):
        v = e[i] * y[i] + c1[i] * nu[i] + w4[i] * (nc[i] - nu[i]) + w5[i] * (nd[i] - nu[i])
        ynew[i] = v
        chk += v - v
    return chk == 0.0


@scalar_kernel
def _last_row(t, y, lp, ref, om, t_out, y_out, om_out, rows):  # pragma: no cover - compiled
    """Record the row of a run's end at ``t`` if its rotor input is finite; the new count."""
    control(t, y, lp, ref, om)
    if math.isfinite(om[0]) and math.isfinite(om[1]):
        t_out[rows] = t
        for i in range(y.size):
            y_out[rows, i] = y[i]
        om_out[rows, 0] = om[0]
        om_out[rows, 1] = om[1]
        rows += 1
    return rows


@allocating_kernel
def run(y, i_start, i_end, level, t_last, sc, lp):  # pragma: no cover - compiled
    """Base steps ``i_start`` to ``i_end`` of a run (simulation.py :func:`simulate`).

    The run is made of consecutive calls, so that the caller regains control
    (for an interrupt) between them. ``y`` is the state at ``t = i_start dt``,
    advanced in place; ``level`` the halving depth the previous call ended at
    (0 at the start); ``t_last`` the time of the last row already recorded
    (ignored for ``i_start = 0``, where the row at ``t = 0`` is recorded
    first). Returns ``(t_out, y_out, om_out, n_rows, status, stop_time,
    finest_level, level)``; ``stop_time`` is ``i_end dt`` while ``status`` is
    ``OK``. ``sc`` is the :class:`~drrs.fast.bundles.StepControl`, ``lp`` the
    :class:`~drrs.fast.bundles.ClosedLoop`. The step control is that of
    :class:`drrs.integrators.DyadicETDRK4`.

    This shell allocates the rows and the work arrays; the steps run in
    :func:`_steps`, compiled without reference counting (every view of the
    ETDRK4 stages would otherwise count a reference: measured, a step of
    ``robust``'s 61 states 2.2 us with it, 0.73 us without).
    """
    ny = y.size
    n_max = (i_end - i_start) // sc.every + 3
    t_out = np.empty(n_max)
    y_out = np.empty((n_max, ny))
    om_out = np.empty((n_max, 2))
    work = np.empty((10, ny))
    buf = np.empty((2, ny))
    ref = np.empty((3, 2))
    om = np.empty(2)
    rows, status, stop_time, finest, level = _steps(
        y, i_start, i_end, level, t_last, sc, lp, t_out, y_out, om_out, work, buf, ref, om
    )
    return t_out, y_out, om_out, rows, status, stop_time, finest, level


@scalar_kernel
def _steps(
    y, i_start, i_end, level, t_last, sc, lp, t_out, y_out, om_out, work, buf, ref, om
):  # pragma: no cover - compiled
    """The steps of :func:`run` into the caller's arrays.

    Returns ``(n_rows, status, stop_time, finest_level, level)``.
    """
    co = sc.co
    dt = sc.dt
    every = sc.every
    phi_lim = sc.phi_lim
    atol = sc.atol
    rtol = sc.rtol
    max_depth = sc.max_depth
    check = sc.check
    ynew = buf[0]
    ycur = buf[1]
    rows = 0
    finest = 0
    unit = 1 << max_depth

    if i_start == 0:
        control(0.0, y, lp, ref, om)
        if not (math.isfinite(om[0]) and math.isfinite(om[1])):
            return 0, NONFINITE_AT_START, 0.0, 0, level
        t_out[0] = 0.0
        for j in range(y.size):
            y_out[0, j] = y[j]
        om_out[0, 0] = om[0]
        om_out[0, 1] = om[1]
        rows = 1
        t_last = 0.0
    status = OK
    stop_time = i_end * dt
    have_nu = False  # work[0] holds N at the current point (hochbruck_ostermann)
    for i in range(i_start, i_end):
        t = i * dt
        # advance one base interval with step halving
        start = level - 1 if level > 0 else 0
        d = start
        pos = 0
        deepest = start
        for j in range(y.size):
            ycur[j] = y[j]
        finite = True
        unresolved = False
        while pos < unit:
            h = dt / (1 << d)
            fin = hochbruck_ostermann(
                t + pos * dt / unit, ycur, h, d, co, lp, ynew, work, ref, om, have_nu
            )
            ok = fin
            if ok:
                w5 = co[9, d]
                for j in check:
                    err = w5[j] * (work[4, j] - 0.5 * (work[1, j] + work[2, j]))
                    if abs(err) > atol + rtol * abs(ynew[j]):
                        ok = False
                        break
            if ok or d >= max_depth:
                have_nu = False
                ycur, ynew = ynew, ycur  # the accepted step becomes the current point
                pos += 1 << (max_depth - d)
                if d > deepest:
                    deepest = d
                if not fin:
                    finite = False
                    break
                if not ok:
                    unresolved = True  # accepted at max_depth, the tolerance missed
                while d > start and pos % (1 << (max_depth - d + 1)) == 0:
                    d -= 1
            else:
                have_nu = True  # redone in halves from the same point
                d += 1
        level = deepest
        if deepest > finest:
            finest = deepest
        t_new = (i + 1) * dt
        if not finite:
            status = NONFINITE
            stop_time = t
            if t_last != t:
                rows = _last_row(t, y, lp, ref, om, t_out, y_out, om_out, rows)
            break
        for j in range(y.size):
            y[j] = ycur[j]
        if abs(y[0]) >= phi_lim or (unresolved and sc.stop_unresolved):
            status = LIMIT if abs(y[0]) >= phi_lim else UNRESOLVED
            stop_time = t_new
            rows = _last_row(t_new, y, lp, ref, om, t_out, y_out, om_out, rows)
            break
        if (i + 1) % every == 0:
            # N at the row's point gives its Omega, and the next step's first stage
            nonlinear(t_new, y, lp, work[0], ref, om)
            have_nu = True
            if not (math.isfinite(om[0]) and math.isfinite(om[1])):
                status = NONFINITE
                stop_time = t_new
                break
            t_out[rows] = t_new
            for j in range(y.size):
                y_out[rows, j] = y[j]
            om_out[rows, 0] = om[0]
            om_out[rows, 1] = om[1]
            rows += 1
            t_last = t_new
    return rows, status, stop_time, finest, level
