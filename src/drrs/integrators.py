"""Exponential Runge-Kutta integrators for ``dy = L y + N(t, y)``, ``L`` diagonal.

The closed loop has a stiff *linear* part, the regressor filters
(``-gamma = -1e3``) and the forgetting integrals (``-lambda``); the rest
(plant, servo, estimate) is non-stiff. An exponential integrator treats the
stiff part exactly, so a step of 10 ms stays stable although ``gamma h = 10``
(an explicit RK4 step would have to stay under about 2.7 ms to be stable).
Where ``L = 0`` the schemes are explicit Runge-Kutta methods.

Two fourth-order schemes are here:

* :func:`hochbruck_ostermann_step`, the five-stage scheme of Hochbruck and
  Ostermann, which keeps its fourth order on stiff problems and carries an
  embedded third-order solution for the step control;
  :class:`DyadicETDRK4`, and so :func:`drrs.simulate`, uses it.
* :func:`etdrk4_step`, the four-stage scheme of Cox and Matthews (ETDRK4),
  for the single controller step of a sampled loop. Its stages are accurate
  to low order only on the stiff components, and a state they force through a
  product loses accuracy: the estimator's ``xibar``, forced by
  ``Phi_f^T xi_f`` with ``xi_f = xi2 - gamma z1 - z2``. On the paper's step
  at a fixed 10 ms step, ``xibar``'s local errors are about 600 times those of
  Hochbruck and Ostermann's scheme and, amplified by the estimate, put the
  angles 1.9e-5 rad off (2e-8 rad with that scheme).

References
----------
M. Hochbruck and A. Ostermann, "Explicit exponential Runge-Kutta methods for
semilinear parabolic problems", SIAM J. Numer. Anal. 43 (2005) 1069-1090
(the five-stage scheme, eq. (5.19), of stiff order 4).
S. M. Cox and P. C. Matthews, "Exponential time differencing for stiff
systems", J. Comput. Phys. 176 (2002) 430-455 (ETDRK4).
A.-K. Kassam and L. N. Trefethen, "Fourth-order time-stepping for stiff PDEs",
SIAM J. Sci. Comput. 26 (2005) 1214-1233 (the contour-integral evaluation of
the coefficients, which avoids the cancellation of the closed forms near 0).

"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from drrs.fast.jit import scalar_kernel

FloatArray = NDArray[np.float64]

_CONTOUR_POINTS = 64


def _contour_mean(
    z: FloatArray, fun: Callable[[NDArray[np.complex128]], NDArray[np.complex128]]
) -> FloatArray:
    """Mean of ``fun`` on a unit circle around each ``z`` (Kassam-Trefethen)."""
    roots = np.exp(1j * np.pi * (np.arange(1, _CONTOUR_POINTS + 1) - 0.5) / _CONTOUR_POINTS)
    w: NDArray[np.complex128] = (z[:, None] + roots[None, :]).astype(np.complex128)
    return np.asarray(np.real(np.mean(fun(w), axis=1)), dtype=np.float64)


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
        """Coefficients for ``L = diag(rates)`` and step ``h``.

        The last few are kept (a study builds the same ones for every run);
        their arrays are read-only.
        """
        r = np.ascontiguousarray(rates, dtype=float)
        return _built(r.tobytes(), float(h))

    @classmethod
    def _compute(cls, rates: FloatArray, h: float) -> ETDRK4Coefficients:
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


@functools.lru_cache(maxsize=16)
def _built(rates: bytes, h: float) -> ETDRK4Coefficients:
    co = ETDRK4Coefficients._compute(np.frombuffer(rates, dtype=float), h)
    for a in (co.e, co.e2, co.q, co.f1, co.f2, co.f3):
        a.setflags(write=False)
    return co


@scalar_kernel
def phi123(x: float) -> tuple[float, float, float]:
    """``phi_1, phi_2, phi_3`` of a real ``x``: ``phi_k(x) = sum_j x^j / (j + k)!``.

    Their series below ``|x| = 1`` (the closed forms cancel near 0), the closed
    forms ``(e^x - 1)/x``, ``(e^x - 1 - x)/x^2``, ``(e^x - 1 - x - x^2/2)/x^3`` above.
    """
    if abs(x) < 1.0:
        p1 = 0.0
        p2 = 0.0
        p3 = 0.0
        term = 1.0  # x^j / j!
        for j in range(24):
            # x^j / (j + k)! = term * j! / (j + k)!
            p1 += term / (j + 1)
            p2 += term / ((j + 1) * (j + 2))
            p3 += term / ((j + 1) * (j + 2) * (j + 3))
            term *= x / (j + 1)
        return p1, p2, p3
    e = math.exp(x)
    return (e - 1.0) / x, (e - 1.0 - x) / (x * x), (e - 1.0 - x - 0.5 * x * x) / (x * x * x)


@scalar_kernel
def etd_coefficients(
    values: FloatArray, index: NDArray[np.int64], h: float, co: FloatArray, tab: FloatArray
) -> None:
    """ETDRK4 coefficients ``e, e2, q, f1, f2, f3`` (rows of ``co``) for a step ``h``.

    ``values`` are the distinct rates, ``index`` gives each component's
    (``rates = values[index]``); ``tab`` is scratch of shape ``(6,
    values.size)``. With ``z = rate h`` and ``phi_k = phi_k(z)``::

        e = e^z, e2 = e^(z/2), q = h/2 phi_1(z/2),
        f1 = h (phi_1 - 3 phi_2 + 4 phi_3), f2 = h (phi_2 - 2 phi_3), f3 = h (4 phi_3 - phi_2)
    """
    nv = values.size
    for v in range(nv):
        z = values[v] * h
        p1, p2, p3 = phi123(z)
        q1, _, _ = phi123(0.5 * z)
        tab[0, v] = math.exp(z)
        tab[1, v] = math.exp(0.5 * z)
        tab[2, v] = 0.5 * h * q1
        tab[3, v] = h * (p1 - 3.0 * p2 + 4.0 * p3)
        tab[4, v] = h * (p2 - 2.0 * p3)
        tab[5, v] = h * (4.0 * p3 - p2)
    for i in range(index.size):
        for r in range(6):
            co[r, i] = tab[r, index[i]]


def direct_coefficients(rates: FloatArray, h: float) -> ETDRK4Coefficients:
    """:class:`ETDRK4Coefficients` of real ``rates`` by the ``phi_k`` formulas, for any ``h``.

    ``q = h/2 phi_1(z/2)``, ``f1 = h (phi_1 - 3 phi_2 + 4 phi_3)``,
    ``f2 = h (phi_2 - 2 phi_3)``, ``f3 = h (4 phi_3 - phi_2)``, ``z = rate h``:
    a few operations per distinct rate instead of the contour means of
    :meth:`ETDRK4Coefficients.build` (which they match to about 1e-14,
    relative), for steps whose length changes from one to the next (a sampled
    loop's measured intervals). The kernel :func:`etd_coefficients` computes
    them (the compiled sampled loop calls it too).
    """
    uniq, inv = np.unique(np.asarray(rates, dtype=float), return_inverse=True)
    index = np.ascontiguousarray(inv.ravel(), dtype=np.int64)
    co = np.empty((6, index.size))
    etd_coefficients(np.ascontiguousarray(uniq), index, float(h), co, np.empty((6, uniq.size)))
    return ETDRK4Coefficients(e=co[0], e2=co[1], q=co[2], f1=co[3], f2=co[4], f3=co[5])


def etdrk4_step(
    nonlinear: Callable[[float, FloatArray], FloatArray],
    t: float,
    y: FloatArray,
    h: float,
    co: ETDRK4Coefficients,
) -> tuple[FloatArray, FloatArray]:
    """One Cox-Matthews ETDRK4 step of ``dy = L y + N(t, y)`` (``N`` = ``nonlinear``).

    Returns
    -------
    y_new : array
        The fourth-order solution at ``t + h``.
    err : array
        ``y_new - y_low`` with ``y_low = y + h (N_1 + N_4)/2``, a second-order
        (trapezoidal) solution from the same stages. It estimates the local
        error where ``L = 0`` and is meaningful only there.

    """
    nu = nonlinear(t, y)
    a = co.e2 * y + co.q * nu
    na = nonlinear(t + h / 2, a)
    b = co.e2 * y + co.q * na
    nb = nonlinear(t + h / 2, b)
    c = co.e2 * a + co.q * (2 * nb - nu)
    nc = nonlinear(t + h, c)
    y_new = co.e * y + co.f1 * nu + 2 * co.f2 * (na + nb) + co.f3 * nc
    return y_new, y_new - (y + 0.5 * h * (nu + nc))


def _phi123_contour(z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``phi_1, phi_2, phi_3`` at ``z``, ``phi_k(w) = (e^w - sum_{j<k} w^j / j!) / w^k``."""
    return (
        _contour_mean(z, lambda w: (np.exp(w) - 1) / w),
        _contour_mean(z, lambda w: (np.exp(w) - 1 - w) / w**2),
        _contour_mean(z, lambda w: (np.exp(w) - 1 - w - w**2 / 2) / w**3),
    )


#: The fields of :class:`HochbruckOstermannCoefficients`, in the order of the
#: compiled kernels' coefficient array (:func:`drrs.fast.kernels.hochbruck_ostermann`).
HO_FIELDS = ("e", "e2", "a1", "b2", "c1", "c2", "d2", "d4", "w4", "w5")


@dataclass(frozen=True)
class HochbruckOstermannCoefficients:
    """Coefficients of :func:`hochbruck_ostermann_step` for a diagonal ``L`` and a step ``h``.

    With ``phi_k = phi_k(h L)`` and ``psi_k = phi_k(h L / 2)``: ``e = e^{hL}``,
    ``e2 = e^{hL/2}``, ``a1 = h psi_1 / 2``, ``b2 = h psi_2``, ``c1 = h phi_1``,
    ``c2 = h phi_2``, ``d2 = h a52`` with ``a52 = psi_2 / 2 - phi_3 + phi_2 / 4
    - psi_3 / 2``, ``d4 = h (psi_2 / 4 - a52)``, ``w4 = h (4 phi_3 - phi_2)``
    and ``w5 = h (4 phi_2 - 8 phi_3)``.
    """

    e: FloatArray
    e2: FloatArray
    a1: FloatArray
    b2: FloatArray
    c1: FloatArray
    c2: FloatArray
    d2: FloatArray
    d4: FloatArray
    w4: FloatArray
    w5: FloatArray

    @classmethod
    def build(cls, rates: FloatArray, h: float) -> HochbruckOstermannCoefficients:
        """Coefficients for ``L = diag(rates)`` and step ``h``."""
        z = np.asarray(rates, dtype=float) * h
        uniq, inv = np.unique(z, return_inverse=True)
        p1, p2, p3 = _phi123_contour(uniq)
        s1, s2, s3 = _phi123_contour(uniq / 2)
        a52 = s2 / 2 - p3 + p2 / 4 - s3 / 2
        return cls(
            e=np.exp(z),
            e2=np.exp(z / 2),
            a1=(h / 2 * s1)[inv],
            b2=(h * s2)[inv],
            c1=(h * p1)[inv],
            c2=(h * p2)[inv],
            d2=(h * a52)[inv],
            d4=(h * (s2 / 4 - a52))[inv],
            w4=(h * (4 * p3 - p2))[inv],
            w5=(h * (4 * p2 - 8 * p3))[inv],
        )


def hochbruck_ostermann_step(
    nonlinear: Callable[[float, FloatArray], FloatArray],
    t: float,
    y: FloatArray,
    h: float,
    co: HochbruckOstermannCoefficients,
) -> tuple[FloatArray, FloatArray]:
    """One step of Hochbruck and Ostermann's fourth-order scheme for ``dy = L y + N(t, y)``.

    Five stages, at ``t, t + h/2, t + h/2, t + h, t + h/2`` (``N(y)`` short
    for ``N(t, y)`` at the stage's time)::

        a = e2 y + a1 N(y)                   b = a + b2 (N(a) - N(y))
        c = e y + c1 N(y) + c2 (N(a) + N(b) - 2 N(y))
        d = a + d2 (N(a) + N(b) - 2 N(y)) + d4 (N(c) - N(y))
        y_new = e y + c1 N(y) + w4 (N(c) - N(y)) + w5 (N(d) - N(y))

    Where ``L = 0`` this is the Runge-Kutta method of order 4
    ``y_new = y + h (N(y) + 4 N(d) + N(c)) / 6`` with ``a = y + h N(y) / 2``,
    ``b = y + h N(a) / 2``, ``c = y + h (N(a) + N(b)) / 2`` and
    ``d = y + h (2 N(y) + N(a) + N(b)) / 8``.

    Returns
    -------
    y_new : array
        The fourth-order solution at ``t + h``.
    err : array
        ``y_new - y_low = w5 (N(d) - (N(a) + N(b)) / 2)``, where ``y_low`` is
        ``y_new`` with ``N(d)`` replaced by the mean of the other two stages at
        ``t + h/2``: a third-order solution from the same stages (the classical
        Runge-Kutta weights ``y + h (N(y) + 2 N(a) + 2 N(b) + N(c)) / 6`` where
        ``L = 0``). It estimates the local error of ``y_low``, ``O(h^4)``, so it
        bounds that of ``y_new``, ``O(h^5)``, by a margin that grows as the step
        shrinks: for ``dy/dt = k y`` with ``L = 0`` it is ``(k h)^4 y / 48``,
        against the local error ``(k h)^5 y / 120``.

    """
    nu = nonlinear(t, y)
    a = co.e2 * y + co.a1 * nu
    na = nonlinear(t + h / 2, a)
    b = a + co.b2 * (na - nu)
    nb = nonlinear(t + h / 2, b)
    s = na + nb - 2 * nu
    c = co.e * y + co.c1 * nu + co.c2 * s
    nc = nonlinear(t + h, c)
    d = a + co.d2 * s + co.d4 * (nc - nu)
    nd = nonlinear(t + h / 2, d)
    y_new = co.e * y + co.c1 * nu + co.w4 * (nc - nu) + co.w5 * (nd - nu)
    return y_new, co.w5 * (nd - 0.5 * (na + nb))


class DyadicETDRK4:
    """Hochbruck-Ostermann steps over base intervals of length ``dt``, halved where needed.

    Each interval is covered by steps ``dt / 2^k``. A step
    (:func:`hochbruck_ostermann_step`) is accepted when its embedded error
    estimate on the components ``check`` (default: those with ``L = 0``)
    satisfies ``|err| <= atol + rtol |y_new|`` and the result is finite;
    otherwise it is redone as two half steps, down to ``dt / 2^max_depth``.
    After two accepted halves the step grows back to their parent's size, and
    the next interval starts one level coarser than the finest level the last
    one needed, so the step grows back after a stiff transient. Where nothing
    needs it this is the fixed step ``dt``.

    The estimate is of order ``h^4``, one order below the scheme's local
    error, so a step that meets it is accurate to better than the tolerance;
    the accumulated (global) error is then of the order of the tolerance times
    the length of the run in units of ``dt``, less where the loop is stable
    and forgets its errors.
    """

    def __init__(
        self,
        nonlinear: Callable[[float, FloatArray], FloatArray],
        rates: FloatArray,
        dt: float,
        *,
        check: NDArray[np.intp] | None = None,
        atol: float = 1e-7,
        rtol: float = 1e-5,
        max_depth: int = 14,
    ) -> None:
        self.nonlinear = nonlinear
        self.rates = np.asarray(rates, dtype=float)
        self.dt = dt
        self.check = np.flatnonzero(self.rates == 0.0) if check is None else np.asarray(check)
        self.atol = atol
        self.rtol = rtol
        self.max_depth = max_depth
        self._coeffs: dict[int, HochbruckOstermannCoefficients] = {}
        self.level = 0
        self.finest_level = 0
        #: True if the last :meth:`advance` accepted a step at ``max_depth`` that
        #: missed the tolerance (the interval is not resolved to it).
        self.unresolved = False

    def _co(self, depth: int) -> HochbruckOstermannCoefficients:
        co = self._coeffs.get(depth)
        if co is None:
            co = HochbruckOstermannCoefficients.build(self.rates, self.dt / 2**depth)
            self._coeffs[depth] = co
        return co

    def _advance(self, t: float, y: FloatArray, depth: int) -> tuple[FloatArray, int]:
        h = self.dt / 2**depth
        try:
            y_new, err = hochbruck_ostermann_step(self.nonlinear, t, y, h, self._co(depth))
        except (ValueError, OverflowError):
            # math.sin(inf) and the like in a diverging run: a non-finite step,
            # as the compiled kernels (which return NaN) see it
            y_new = err = np.full_like(y, math.nan)
        yc = y_new[self.check]
        ok = bool(np.all(np.isfinite(y_new))) and bool(
            np.all(np.abs(err[self.check]) <= self.atol + self.rtol * np.abs(yc))
        )
        if ok or depth >= self.max_depth:
            if not ok and np.all(np.isfinite(y_new)):
                self.unresolved = True
            return y_new, depth
        y_mid, d1 = self._advance(t, y, depth + 1)
        if not np.all(np.isfinite(y_mid)):
            return y_mid, d1
        y_end, d2 = self._advance(t + h / 2, y_mid, depth + 1)
        return y_end, max(d1, d2)

    def advance(self, t: float, y: FloatArray) -> FloatArray:
        """Advance ``y`` from ``t`` to ``t + dt``; may return non-finite values."""
        self.unresolved = False
        level = max(0, self.level - 1)
        n = 2**level
        h = self.dt / n
        deepest = level
        for j in range(n):
            y, d = self._advance(t + j * h, y, level)
            deepest = max(deepest, d)
            if not np.all(np.isfinite(y)):
                break
        self.level = deepest
        self.finest_level = max(self.finest_level, deepest)
        return y
