"""Python side of the compiled fast path: packing inputs, building the Result."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command, Harmonic, Step
from drrs.control.base import Controller
from drrs.control.designs import OracleController, PaperController
from drrs.integrators import ETDRK4Coefficients
from drrs.model import rotor_speed, theta_true
from drrs.params import PlantParams

FloatArray = NDArray[np.float64]

#: Step-halving settings, the same as :class:`drrs.integrators.DyadicETDRK4`'s defaults.
ATOL, RTOL, MAX_DEPTH = 1e-7, 1e-5, 14


def fast_supported(controller: Controller, command: Command) -> bool:
    """True if the compiled path covers this controller and command."""
    return type(controller) in (OracleController, PaperController) and type(command) in (
        Step,
        Harmonic,
    )


def _encode_command(command: Command) -> FloatArray:
    if isinstance(command, Step):
        return np.array([0.0, *command.value, 0.0, 0.0, 0.0])
    assert isinstance(command, Harmonic)
    return np.array([1.0, *command.amplitude, command.frequency, *command.phase])


def _coefficients(rates: FloatArray, dt: float) -> FloatArray:
    co = np.empty((6, MAX_DEPTH + 1, rates.size))
    for d in range(MAX_DEPTH + 1):
        c = ETDRK4Coefficients.build(rates, dt / 2**d)
        for k, arr in enumerate((c.e, c.e2, c.q, c.f1, c.f2, c.f3)):
            co[k, d] = arr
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
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, str, float, int]:
    """Run the compiled closed loop; inputs already validated by :func:`drrs.simulate`.

    Returns
    -------
    t, x, omega, theta_hat, status (as :attr:`drrs.Result.status`), stop time [s],
    finest step level

    """
    from drrs.fast import kernels

    theta_p = theta_true(params)
    z0 = ctrl.init(x0, command)
    y0 = np.concatenate([x0, z0])
    rates = np.concatenate([np.zeros(4), ctrl.linear_rates()])
    if isinstance(ctrl, PaperController):
        kind = kernels.PAPER
        e = ctrl.estimator
        est = np.array([e.gamma, e.lam, e.c1, e.c2, e.a1, e.a2])
        theta_c = ctrl.theta0.copy()
        outer = ctrl.outer
    else:
        assert isinstance(ctrl, OracleController)
        kind = kernels.ORACLE
        est = np.zeros(6)
        theta_c = ctrl.theta.copy()
        outer = ctrl.outer
    n_steps = round(duration / dt)
    every = max(1, round(output_dt / dt))
    t, y, om, rows, status, stop, finest = kernels.run(
        y0,
        _coefficients(rates, dt),
        dt,
        n_steps,
        every,
        phi_v_limit,
        ATOL,
        RTOL,
        MAX_DEPTH,
        np.arange(4),  # the plant state, as in drrs.simulation
        kind,
        theta_p,
        theta_c,
        np.ascontiguousarray(outer.k6),
        np.ascontiguousarray(outer.k4),
        _encode_command(command),
        est,
        rates,
    )
    t, y, om = t[:rows], y[:rows], om[:rows]
    theta_hat = y[:, 64:70].copy() if kind == kernels.PAPER else np.tile(theta_c, (rows, 1))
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
