"""Fixed-step exponential time differencing (ETDRK4) for ``dy = L y + N(t, y)``.

The closed loop has a stiff *linear* part, the regressor filters
(``-gamma = -1e3``) and the forgetting integrals (``-lambda``); the rest
(plant, servo, estimate) is non-stiff. With ``L`` diagonal, ETDRK4 treats the
stiff part exactly, so a step of 1 ms stays accurate and stable although
``gamma h = 1`` (an explicit RK4 step would have to stay under about 2.7 ms to be
stable, and well under 1 ms to be accurate). Where ``L = 0`` the scheme is the
classical RK4.

References
----------
S. M. Cox and P. C. Matthews, "Exponential time differencing for stiff
systems", J. Comput. Phys. 176 (2002) 430-455 (the scheme).
A.-K. Kassam and L. N. Trefethen, "Fourth-order time-stepping for stiff PDEs",
SIAM J. Sci. Comput. 26 (2005) 1214-1233 (the contour-integral evaluation of
the coefficients, which avoids the cancellation of the closed forms near 0).

"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_CONTOUR_POINTS = 64


def _contour_mean(
    z: FloatArray, fun: Callable[[NDArray[np.complex128]], NDArray[np.complex128]]
) -> FloatArray:
    """Mean of ``fun`` on a unit circle around each ``z`` (Kassam-Trefethen)."""
    roots = np.exp(1j * np.pi * (np.arange(1, _CONTOUR_POINTS + 1) - 0.5) / _CONTOUR_POINTS)
    w = z[:, None] + roots[None, :]
    return np.asarray(np.real(np.mean(fun(w), axis=1)), dtype=float)


@dataclass(frozen=True)
class ETDRK4Coefficients:
    """ETDRK4 coefficients for a diagonal ``L`` and a step ``h`` (Cox-Matthews)."""

    e: FloatArray
    e2: FloatArray
    q: FloatArray
    f1: FloatArray
    f2: FloatArray
    f3: FloatArray

    @classmethod
    def build(cls, rates: FloatArray, h: float) -> ETDRK4Coefficients:
        """Coefficients for ``L = diag(rates)`` and step ``h``."""
        z = np.asarray(rates, dtype=float) * h
        uniq, inv = np.unique(z, return_inverse=True)
        q = 0.5 * h * _contour_mean(uniq / 2, lambda w: (np.exp(w) - 1) / w)
        f1 = h * _contour_mean(uniq, lambda w: (-4 - w + np.exp(w) * (4 - 3 * w + w**2)) / w**3)
        f2 = h * _contour_mean(uniq, lambda w: (2 + w + np.exp(w) * (w - 2)) / w**3)
        f3 = h * _contour_mean(uniq, lambda w: (-4 - 3 * w - w**2 + np.exp(w) * (4 - w)) / w**3)
        return cls(
            e=np.exp(z),
            e2=np.exp(z / 2),
            q=q[inv],
            f1=f1[inv],
            f2=f2[inv],
            f3=f3[inv],
        )


def etdrk4_step(
    nonlinear: Callable[[float, FloatArray], FloatArray],
    t: float,
    y: FloatArray,
    h: float,
    co: ETDRK4Coefficients,
) -> FloatArray:
    """One ETDRK4 step of ``dy = L y + N(t, y)`` (``N`` = ``nonlinear``)."""
    nu = nonlinear(t, y)
    a = co.e2 * y + co.q * nu
    na = nonlinear(t + h / 2, a)
    b = co.e2 * y + co.q * na
    nb = nonlinear(t + h / 2, b)
    c = co.e2 * a + co.q * (2 * nb - nu)
    nc = nonlinear(t + h, c)
    return co.e * y + co.f1 * nu + 2 * co.f2 * (na + nb) + co.f3 * nc
