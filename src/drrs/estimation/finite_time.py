"""Filtered-regressor finite-time parameter estimator (paper sec. 3.2).

The regression ``dxi2 - F1 = Phi Theta`` is filtered by ``R(s) = 1/(s + gamma)``::

    xi_f  = s/(s+gamma) xi2 - 1/(s+gamma) F1        Phi_f = 1/(s+gamma) Phi

so that ``xi_f = Phi_f Theta`` needs no measured acceleration. Data matrices
with exponential forgetting ``lambda``::

    dxibar  = -lambda xibar  + Phi_f^T xi_f
    dPhibar = -lambda Phibar + Phi_f^T Phi_f

and the finite-time update (eq. FT_estimator)::

    dTheta_hat = -c1 Xi / |Xi|^(1-a1) - c2 Xi / |Xi|^(1-a2),   Xi = Phibar Theta_hat - xibar

``Xi |Xi|^(a-1)`` is extended by 0 at ``Xi = 0`` (its limit for ``a > 0``).

``Xi |Xi|^(a-1)`` takes one power where ``a1 = a2`` (the paper's gains).

Implementation: ``s/(s+gamma) xi2 = xi2 - gamma z1`` with ``dz1 = -gamma z1 + xi2``
and ``z1(0) = xi2(0)/gamma`` (so ``xi_f(0) = 0``, consistent with the zero initial
state of ``Phi_f``: the filtered regression then holds exactly for all ``t``).

The law is the compiled kernel :func:`paper_derivative_sc` on the joint state
of the closed loop (:data:`drrs.layout.PAPER_Y`);
:meth:`FiniteTimeEstimator.derivative` packs an estimator's state and calls it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from drrs.errors import ConfigError
from drrs.fast.jit import scalar_kernel
from drrs.layout import FINITE_TIME, PAPER_GAINS, PAPER_Y

FloatArray = NDArray[np.float64]

# Layout of the estimator state vector (drrs.layout.FINITE_TIME).
_Z1 = FINITE_TIME.slice("z1")
_Z2 = FINITE_TIME.slice("z2")
_PHIF = FINITE_TIME.slice("phif")
_XIBAR = FINITE_TIME.slice("xibar")
_PHIBAR = FINITE_TIME.slice("phibar")
_THETA = FINITE_TIME.slice("theta")
N_STATES = FINITE_TIME.size


# the joint state of the compiled closed loop (drrs.layout.PAPER_Y): plant x,
# servo q, then the estimator's fields
P_Z1 = PAPER_Y.start("est.z1")
P_Z2 = PAPER_Y.start("est.z2")
P_PHIF = PAPER_Y.start("est.phif")
P_XIBAR = PAPER_Y.start("est.xibar")
P_PHIBAR = PAPER_Y.start("est.phibar")
P_THETA = PAPER_Y.start("est.theta")
# the estimator's gains (drrs.layout.PAPER_GAINS)
PG_GAMMA = PAPER_GAINS.start("gamma")
PG_LAM = PAPER_GAINS.start("lam")
PG_C1 = PAPER_GAINS.start("c1")
PG_C2 = PAPER_GAINS.start("c2")
PG_A1 = PAPER_GAINS.start("a1")
PG_A2 = PAPER_GAINS.start("a2")


@scalar_kernel
def paper_derivative_sc(
    y: FloatArray, om: FloatArray, est: FloatArray, out: FloatArray, s: float, c: float
) -> None:  # pragma: no cover - compiled
    """``dz/dt`` of the estimator into ``out[P_Z1:]`` (see the module's equations).

    ``y`` is the joint state ``[x (4), q (2), estimator (64)]`` of ``paper``
    (:data:`drrs.layout.PAPER_Y`) and ``om`` the ``Omega`` acting on the
    plant; ``est`` holds the gains (:data:`drrs.layout.PAPER_GAINS`).
    ``out[:P_Z1]`` is not touched. ``s, c`` are ``sin, cos(phi_v)`` (the
    caller has them: computed once per stage). The regressor is the paper
    model's (:func:`drrs.model.regressor`)::

        Phi = [[s c dphi_h^2, 0, Omega_1, Omega_2, 0, 0],
               [0, tan(phi_v) dphi_v dphi_h, 0, 0, Omega_1 sec, Omega_2 sec]]

    with ``F1 = [0, tan(phi_v) dphi_v dphi_h]``.
    """
    tn = s / c
    dv = y[2]
    dh = y[3]
    g = est[PG_GAMMA]
    lam = est[PG_LAM]
    # regressor Phi (2, 6), model.regressor, and F1
    sec = 1.0 / c
    p00 = s * c * dh * dh
    p11 = s * sec * dv * dh
    f1 = tn * dv * dh
    # filters
    xif0 = dv - g * y[P_Z1] - y[P_Z2]
    xif1 = dh - g * y[P_Z1 + 1] - y[P_Z2 + 1]
    out[P_Z1] = -g * y[P_Z1] + dv
    out[P_Z1 + 1] = -g * y[P_Z1 + 1] + dh
    out[P_Z2] = -g * y[P_Z2]
    out[P_Z2 + 1] = -g * y[P_Z2 + 1] + f1
    for j in range(P_XIBAR - P_PHIF):
        out[P_PHIF + j] = -g * y[P_PHIF + j]
    out[P_PHIF] += p00
    out[P_PHIF + 2] += om[0]
    out[P_PHIF + 3] += om[1]
    out[P_PHIF + 7] += p11
    out[P_PHIF + 10] += om[0] * sec
    out[P_PHIF + 11] += om[1] * sec
    # data matrices: Phi_f (2, 6) at y[P_PHIF:P_XIBAR], row-major
    for i in range(6):
        a0 = y[P_PHIF + i]
        a1 = y[P_PHIF + 6 + i]
        out[P_XIBAR + i] = -lam * y[P_XIBAR + i] + a0 * xif0 + a1 * xif1
        for j in range(6):
            o = P_PHIBAR + 6 * i + j
            out[o] = -lam * y[o] + a0 * y[P_PHIF + j] + a1 * y[P_PHIF + 6 + j]
    # finite-time update
    nrm2 = 0.0
    for i in range(6):
        acc = -y[P_XIBAR + i]
        for j in range(6):
            acc += y[P_PHIBAR + 6 * i + j] * y[P_THETA + j]
        out[P_THETA + i] = acc  # Xi, scaled below
        nrm2 += acc * acc
    n = math.sqrt(nrm2)
    if n == 0.0:
        f = 0.0
    else:
        p1 = n ** (est[PG_A1] - 1.0)
        # the paper's gains have a1 = a2: one power serves both terms, bit for bit
        p2 = p1 if est[PG_A2] == est[PG_A1] else n ** (est[PG_A2] - 1.0)
        f = -est[PG_C1] * p1 - est[PG_C2] * p2
    for i in range(6):
        out[P_THETA + i] *= f


@dataclass(frozen=True)
class FiniteTimeEstimator:
    """Gains of the finite-time estimator; the state is an explicit vector.

    Parameters
    ----------
    gamma : float
        Filter pole of ``R(s) = 1/(s + gamma)`` [1/s].
    lam : float
        Forgetting rate of the data matrices [1/s].
    c1, c2 : float
        Update gains.
    a1, a2 : float
        Update exponents (the paper's text asks ``0 < a1 < 1 < a2``; its
        simulations use ``a1 = a2 = 0.5``).

    """

    gamma: float = 1e3
    lam: float = 0.8
    c1: float = 0.1
    c2: float = 0.1
    a1: float = 0.5
    a2: float = 0.5

    def __post_init__(self) -> None:
        for name in ("gamma", "lam", "c1", "c2", "a1", "a2"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"estimator gain {name}={v} must be positive and finite")

    n_states = N_STATES

    def init(self, theta0: FloatArray, xi2_0: FloatArray) -> FloatArray:
        """Initial state: filters at rest, empty data matrices, ``Theta_hat(0) = theta0``."""
        z = np.zeros(N_STATES)
        z[_Z1] = np.asarray(xi2_0, dtype=float) / self.gamma
        z[_THETA] = theta0
        return z

    def linear_rates(self) -> FloatArray:
        """Diagonal of the stiff linear part of :meth:`derivative` (for exponential integrators)."""
        rates = np.zeros(N_STATES)
        rates[_Z1] = rates[_Z2] = rates[_PHIF] = -self.gamma
        rates[_XIBAR] = rates[_PHIBAR] = -self.lam
        return rates

    @staticmethod
    def theta(z: FloatArray) -> FloatArray:
        """``Theta_hat`` held in the state ``z``."""
        return z[_THETA]

    @staticmethod
    def data(z: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The data matrices ``(xibar (6,), Phibar (6, 6))`` held in ``z``."""
        return z[_XIBAR], z[_PHIBAR].reshape(6, 6)

    @cached_property
    def gains(self) -> FloatArray:
        """The gains in the kernel's layout :data:`~drrs.layout.PAPER_GAINS`."""
        names = ("gamma", "lam", "c1", "c2", "a1", "a2")
        return PAPER_GAINS.pack({name: float(getattr(self, name)) for name in names})

    def derivative(self, z: FloatArray, x: FloatArray, omega_in: FloatArray) -> FloatArray:
        """``dz/dt`` given the plant state ``x`` and the applied input ``Omega``.

        The kernel :func:`paper_derivative_sc` on the joint state ``[x, q = 0, z]``.
        """
        y = np.zeros(P_Z1 + N_STATES)
        y[:4] = x[:4]
        y[P_Z1:] = z
        out = np.zeros(y.size)
        om = np.array([float(omega_in[0]), float(omega_in[1])])
        paper_derivative_sc(y, om, self.gains, out, math.sin(y[0]), math.cos(y[0]))
        return out[P_Z1:]
