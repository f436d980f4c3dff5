"""Python side of the compiled fast path: packing inputs, building the Result."""

from __future__ import annotations

import contextlib
import functools
import math
import signal
import threading
from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command, Harmonic, Step
from drrs.control.base import Controller, OuterLoop
from drrs.control.designs import OracleController, PaperController
from drrs.control.robust import RobustController
from drrs.errors import ConfigError
from drrs.estimation.least_squares import RHO_RIDGE
from drrs.integrators import ETDRK4Coefficients
from drrs.model import rotor_speed, theta_true
from drrs.params import PlantParams

FloatArray = NDArray[np.float64]

#: Deepest step halving, the same as :class:`drrs.integrators.DyadicETDRK4`'s default.
MAX_DEPTH = 14
#: Base steps per call of the compiled loop (control returns to Python between calls).
CHUNK_STEPS = 2000


#: Most samples of a tabulated command (six float64 columns: about 240 MB).
MAX_TABLE = 5_000_000


def fast_supported(controller: Controller, command: Command) -> bool:
    """True if the compiled path covers this controller and command.

    Covered: :class:`OracleController`, :class:`PaperController` and
    :class:`RobustController` (any settings, the ``noise_energy`` dead zone
    included; subclasses are not) under any command: :class:`Step` and
    :class:`Harmonic` exactly, every other command through a table
    (:func:`encode_table`).
    """
    return type(controller) in (OracleController, PaperController, RobustController) and (
        isinstance(command, Command)
    )


def encode_table(command: Command, duration: float, h: float) -> FloatArray:
    """A command other than a step or harmonic as the kernels' ``TABLE`` array.

    ``r, dr, ddr`` are sampled at ``t = 0, h, 2h, ...`` past ``duration``. A
    ``constant`` command (followed by the servo: :class:`~drrs.commands.Steps`,
    a ``previous``-interpolated :class:`~drrs.commands.SampledCommand`) holds
    each sample, so its switches are kept exactly when they fall on the grid
    and moved to the next grid point otherwise; any other command is
    interpolated linearly, whose error is at most ``h^2/8`` times the largest
    second derivative of ``r`` (and of ``dr``, ``ddr``) [rad, rad/s, rad/s^2].
    :func:`simulate_fast` uses the base step, ``h = dt``.
    """
    from drrs.fast import kernels

    n = math.ceil(duration / h) + 2
    ts: FloatArray = np.arange(n, dtype=np.float64) * float(h)
    r = np.asarray(command.r_many(ts), dtype=np.float64).reshape(n, 2)
    if command.constant:
        dr = np.zeros((n, 2))
        ddr = np.zeros((n, 2))
    else:
        dr = np.asarray(command.dr_many(ts), dtype=np.float64).reshape(n, 2)
        ddr = np.asarray(command.ddr_many(ts), dtype=np.float64).reshape(n, 2)
    head = [float(kernels.TABLE), 1.0 if command.constant else 0.0, h, float(n)]
    cols = [r[:, 0], r[:, 1], dr[:, 0], dr[:, 1], ddr[:, 0], ddr[:, 1]]
    return np.concatenate([np.array(head), *cols])


def robust_gains(ctrl: RobustController) -> FloatArray:
    """The settings of ``ctrl`` as the gains array of :mod:`drrs.fast.robust_kernels`."""
    from drrs.fast import robust_kernels as rk

    e = ctrl.estimator
    g = np.empty(rk.N_GAINS)
    g[rk.G_GAMMA] = e.gamma
    g[rk.G_LAM] = e.lam
    g[rk.G_KAPPA] = e.kappa
    g[rk.G_EPS1] = e.eps1
    g[rk.G_MU] = e.mu
    g[rk.G_INFO_MIN] = e.info_min
    g[rk.G_DELTA] = e.delta
    g[rk.G_RCOND_MIN] = e.rcond_min
    g[rk.G_RENEW_MIN] = e.renew_min
    g[rk.G_LOG_A_MAX] = math.log(ctrl.a_max)
    g[rk.G_RHO] = ctrl.rho
    g[rk.G_FREQUENCY] = ctrl.frequency
    g[rk.G_RATE_MEASURABLE] = ctrl.rate_measurable
    g[rk.G_ANGLE_SAFE] = ctrl.angle_safe
    g[rk.G_T_HOLD] = ctrl.t_hold
    g[rk.G_SETTLE_TOL] = ctrl.settle_tol
    g[rk.G_NOISE_ENERGY] = ctrl.noise_energy
    g[rk.G_STRUCTURE] = plant_code(ctrl.structure)
    g[rk.G_RHO_RIDGE] = RHO_RIDGE
    return g


def plant_code(plant: str) -> int:
    """The kernels' code of a plant model or law structure (``"gimbal"``, ``"paper"``)."""
    from drrs.fast import kernels

    return kernels.PLANT_PAPER if plant == "paper" else kernels.PLANT_GIMBAL


def pack_controller(ctrl: Controller) -> tuple[int, int, FloatArray, FloatArray, OuterLoop]:
    """``(kind, law, est, theta_c, outer)`` of a covered controller for the kernels.

    ``kind`` is the controller code of :mod:`drrs.fast.kernels`; ``law`` the
    code of the plant structure its IOL law inverts (:func:`plant_code`); ``est`` its
    gains (the paper estimator's ``[gamma, lambda, c1, c2, a1, a2]``, or
    :func:`robust_gains`); ``theta_c`` the fixed ``Theta`` of the law (the
    oracle's, the paper's ``Theta_hat(0)``; unused by ``robust``, whose law
    reads its estimate from the state); ``outer`` its LQR outer loop.
    """
    from drrs.fast import kernels

    if isinstance(ctrl, PaperController):
        e = ctrl.estimator
        est = np.array([e.gamma, e.lam, e.c1, e.c2, e.a1, e.a2], dtype=float)
        law = plant_code("paper")
        return kernels.PAPER, law, est, np.array(ctrl.theta0, dtype=float), ctrl.outer
    if isinstance(ctrl, RobustController):
        law = plant_code(ctrl.structure)
        return kernels.ROBUST, law, robust_gains(ctrl), np.zeros(6), ctrl.outer
    assert isinstance(ctrl, OracleController)
    law = plant_code(ctrl.structure)
    return kernels.ORACLE, law, np.zeros(6), np.array(ctrl.theta, dtype=float), ctrl.outer


def _encode_command(command: Command) -> FloatArray:
    if isinstance(command, Step):
        return np.array([0.0, *command.value, 0.0, 0.0, 0.0])
    assert isinstance(command, Harmonic)
    return np.array([1.0, *command.amplitude, command.frequency, *command.phase])


def _coefficients(rates: FloatArray, dt: float) -> FloatArray:
    """ETDRK4 coefficients of every halving level (6, MAX_DEPTH + 1, n), read-only.

    Cached on ``(rates, dt)``: a batch of runs of one controller shares them.
    """
    return _coefficients_cached(np.ascontiguousarray(rates, dtype=float).tobytes(), float(dt))


@functools.lru_cache(maxsize=16)
def _coefficients_cached(rates_bytes: bytes, dt: float) -> FloatArray:
    rates = np.frombuffer(rates_bytes, dtype=float)
    co = np.empty((6, MAX_DEPTH + 1, rates.size))
    for d in range(MAX_DEPTH + 1):
        c = ETDRK4Coefficients.build(rates, dt / 2**d)
        for k, arr in enumerate((c.e, c.e2, c.q, c.f1, c.f2, c.f3)):
            co[k, d] = arr
    co.flags.writeable = False
    return co


def simulate_fast(
    params: PlantParams,
    ctrl: Controller,
    command: Command,
    *,
    duration: float,
    x0: FloatArray,
    dt: float,
    output_dt: float,
    phi_v_limit: float,
    atol: float = 1e-7,
    rtol: float = 1e-5,
    plant: str = "gimbal",
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, str, float, int]:
    """Run the compiled closed loop; inputs already validated by :func:`drrs.simulate`.

    Returns
    -------
    t, x, omega, theta_hat, status (as :attr:`drrs.Result.status`), stop time [s],
    finest step level

    """
    from drrs.fast import kernels, robust_kernels

    theta_p = theta_true(params, plant)
    z0 = ctrl.init(x0, command)
    y0 = np.concatenate([x0, z0])
    rates = np.concatenate([np.zeros(4), ctrl.linear_rates()])
    kind, law, est, theta_c, outer = pack_controller(ctrl)
    assert kind != kernels.ROBUST or y0.size == robust_kernels.N_ROBUST
    n_steps = round(duration / dt)
    every = max(1, round(output_dt / dt))
    co = _coefficients(rates, dt)
    k6 = np.ascontiguousarray(outer.k6)
    k4 = np.ascontiguousarray(outer.k4)
    if isinstance(command, (Step, Harmonic)):
        cmd = _encode_command(command)
    else:
        if math.ceil(duration / dt) + 2 > MAX_TABLE:
            raise ConfigError(
                f"a tabulated command of {duration:g} s at dt={dt:g} s needs more than "
                f"{MAX_TABLE} samples; use engine='reference' or a larger dt"
            )
        cmd = encode_table(command, duration, dt)
    check = np.arange(4)  # the plant state, as in drrs.simulation
    y = y0.copy()
    parts: list[tuple[FloatArray, FloatArray, FloatArray]] = []
    level, finest, t_last, i = 0, 0, 0.0, 0
    status, stop = kernels.OK, n_steps * dt
    # The run goes in chunks of CHUNK_STEPS base steps, so that an interrupt
    # (Ctrl-C) is seen between two of them, within a fraction of a second.
    with _interrupts_between_chunks() as interrupted:
        while True:
            if interrupted:
                raise KeyboardInterrupt
            i_end = min(n_steps, i + CHUNK_STEPS)
            tc, yc, omc, rows_c, status, stop, fin, level = kernels.run(
                y,
                i,
                i_end,
                level,
                t_last,
                co,
                dt,
                every,
                phi_v_limit,
                atol,
                rtol,
                MAX_DEPTH,
                check,
                kind,
                law,
                plant_code(plant),
                theta_p,
                theta_c,
                k6,
                k4,
                cmd,
                est,
                rates,
            )
            finest = max(finest, int(fin))
            if rows_c:
                parts.append((tc[:rows_c], yc[:rows_c], omc[:rows_c]))
                t_last = float(tc[rows_c - 1])
            if status != kernels.OK or i_end >= n_steps:
                break
            i = i_end
        if interrupted:
            raise KeyboardInterrupt
    rows = sum(p[0].size for p in parts)
    if parts:
        t = np.concatenate([p[0] for p in parts])
        y = np.concatenate([p[1] for p in parts])
        om = np.concatenate([p[2] for p in parts])
    else:
        t, y, om = np.empty(0), np.empty((0, y0.size)), np.empty((0, 2))
    if kind == kernels.PAPER:
        theta_hat = y[:, 64:70].copy()
    elif kind == kernels.ROBUST:
        th = robust_kernels.THETA
        theta_hat = y[:, th : th + 6].copy()
    else:
        theta_hat = np.tile(theta_c, (rows, 1))
    names = {
        kernels.OK: "ok",
        kernels.LIMIT: "phi_v_limit",
        kernels.NONFINITE: "nonfinite",
        kernels.NONFINITE_AT_START: "nonfinite",
    }
    return (
        t,
        y[:, :4].copy(),
        rotor_speed(om),
        theta_hat,
        names[int(status)],
        float(stop),
        int(finest),
    )


@contextlib.contextmanager
def _interrupts_between_chunks() -> Iterator[list[int]]:
    """Hold SIGINT during the compiled calls; the caller raises it between two of them.

    A compiled kernel may call back into Python (numba does, to build some
    objects), and an interrupt raised there surfaces as a ``SystemError`` from
    deep inside the kernel. While this context is active (in the main thread
    only), SIGINT only records itself in the yielded list.
    """
    seen: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield seen
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is None or previous == signal.SIG_IGN:
        yield seen  # SIGINT ignored, or set outside Python: leave it so
        return

    def note(signum: int, frame: object) -> None:
        seen.append(signum)

    signal.signal(signal.SIGINT, note)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGINT, previous)
