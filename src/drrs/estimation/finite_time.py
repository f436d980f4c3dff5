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

Implementation: ``s/(s+gamma) xi2 = xi2 - gamma z1`` with ``dz1 = -gamma z1 + xi2``
and ``z1(0) = xi2(0)/gamma`` (so ``xi_f(0) = 0``, consistent with the zero initial
state of ``Phi_f``: the filtered regression then holds exactly for all ``t``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from drrs.errors import ConfigError
from drrs.layout import FINITE_TIME
from drrs.model import F1, regressor

FloatArray = NDArray[np.float64]

# Layout of the estimator state vector (drrs.layout.FINITE_TIME).
_Z1 = FINITE_TIME.slice("z1")
_Z2 = FINITE_TIME.slice("z2")
_PHIF = FINITE_TIME.slice("phif")
_XIBAR = FINITE_TIME.slice("xibar")
_PHIBAR = FINITE_TIME.slice("phibar")
_THETA = FINITE_TIME.slice("theta")
N_STATES = FINITE_TIME.size


def power_term(xi: FloatArray, a: float) -> FloatArray:
    """``Xi |Xi|^(a-1)``, extended continuously by 0 at ``Xi = 0``."""
    n = float(np.sqrt(xi @ xi))
    if n == 0.0:
        return np.zeros_like(xi)
    return xi * n ** (a - 1.0)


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

    def update(self, xi: FloatArray) -> FloatArray:
        """``dTheta_hat`` for the residual ``Xi`` (eq. FT_estimator)."""
        return -self.c1 * power_term(xi, self.a1) - self.c2 * power_term(xi, self.a2)

    def derivative(self, z: FloatArray, x: FloatArray, omega_in: FloatArray) -> FloatArray:
        """``dz/dt`` given the plant state ``x`` and the applied input ``Omega``."""
        g = self.gamma
        xi2 = x[2:4]
        phi = regressor(x, omega_in)
        z1 = z[_Z1]
        phi_f = z[_PHIF].reshape(2, 6)
        xi_f = xi2 - g * z1 - z[_Z2]
        xibar, phibar = self.data(z)
        theta = z[_THETA]
        dz = np.empty(N_STATES)
        dz[_Z1] = -g * z1 + xi2
        dz[_Z2] = -g * z[_Z2] + F1(x)
        dz[_PHIF] = (-g * phi_f + phi).ravel()
        dz[_XIBAR] = -self.lam * xibar + phi_f.T @ xi_f
        dz[_PHIBAR] = (-self.lam * phibar + phi_f.T @ phi_f).ravel()
        dz[_THETA] = self.update(phibar @ theta - xibar)
        return dz
