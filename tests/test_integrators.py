import dataclasses
import math

import numpy as np
import pytest

from drrs.integrators import (
    HO_FIELDS,
    DyadicETDRK4,
    ETDRK4Coefficients,
    HochbruckOstermannCoefficients,
    etdrk4_step,
    hochbruck_ostermann_step,
)


@pytest.mark.parametrize("z", [-1.0, -3.0, -0.5, 0.7])
def test_coefficients_match_closed_forms(z):
    h = 1.0
    co = ETDRK4Coefficients.build(np.array([z]), h)
    e = math.exp(z)
    assert co.f1[0] == pytest.approx((-4 - z + e * (4 - 3 * z + z * z)) / z**3, rel=1e-10)
    assert co.f2[0] == pytest.approx((2 + z + e * (z - 2)) / z**3, rel=1e-10)
    assert co.f3[0] == pytest.approx((-4 - 3 * z - z * z + e * (4 - z)) / z**3, rel=1e-10)
    assert co.q[0] == pytest.approx((math.exp(z / 2) - 1) / z, rel=1e-10)


def test_coefficients_at_zero_are_rk4():
    co = ETDRK4Coefficients.build(np.array([0.0, -1e-9]), 0.1)
    np.testing.assert_allclose(co.f1, 0.1 / 6, rtol=1e-8)
    np.testing.assert_allclose(co.f2, 0.1 / 6, rtol=1e-8)
    np.testing.assert_allclose(co.f3, 0.1 / 6, rtol=1e-8)
    np.testing.assert_allclose(co.q, 0.05, rtol=1e-8)


def _forced_filter_error(h: float, gamma: float = 1e3, scheme: str = "etdrk4") -> float:
    # y' = -gamma y + sin(t) + y_slow,  y_slow' = cos(t): y_slow = sin(t); y has a
    # closed form: y = (2 sin t * gamma - 2 cos t) / (gamma^2 + 1) + C e^{-gamma t}.
    # scheme: Cox-Matthews ETDRK4 ("etdrk4") or Hochbruck and Ostermann's ("ho").
    rates = np.array([-gamma, 0.0])

    def n(t, y):
        return np.array([math.sin(t) + y[1], math.cos(t)])

    if scheme == "etdrk4":
        co = ETDRK4Coefficients.build(rates, h)
        step = etdrk4_step
    else:
        co = HochbruckOstermannCoefficients.build(rates, h)
        step = hochbruck_ostermann_step
    y = np.zeros(2)
    t = 0.0
    for _ in range(round(2.0 / h)):
        y, _err = step(n, t, y, h, co)
        t += h
    c0 = 2.0 / (gamma**2 + 1)
    exact = (2 * math.sin(t) * gamma - 2 * math.cos(t)) / (gamma**2 + 1) + c0 * math.exp(-gamma * t)
    return abs(y[0] - exact) + abs(y[1] - math.sin(t))


def test_etdrk4_accurate_and_convergent_on_stiff_forced_filter():
    errs = [_forced_filter_error(h) for h in (0.2, 0.1, 0.05, 0.025)]
    # stable and accurate although gamma*h = 200
    assert errs[0] < 1e-5
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
    assert min(orders) > 2.5, (errs, orders)


def test_dyadic_stepper_halves_on_stiff_closed_loop():
    # x' = -k x with k = 2e4: explicit RK4 at h = 1e-3 is unstable (|k h| > 2.79);
    # the stepper must refine and match exp(-k t).
    k = 2e4

    def n(t, y):
        return np.array([-k * y[0]])

    st = DyadicETDRK4(n, np.zeros(1), 1e-3, atol=1e-12, rtol=1e-6)
    y = np.array([1.0])
    for i in range(3):
        y = st.advance(i * 1e-3, y)
    assert st.finest_level >= 4
    assert abs(y[0] - math.exp(-k * 3e-3)) < 1e-10


# --- Hochbruck-Ostermann's scheme and its error estimate ------------------------


def test_hochbruck_ostermann_coefficients_at_zero_are_runge_kutta():
    h = 0.1
    co = HochbruckOstermannCoefficients.build(np.array([0.0, -1e-9]), h)
    want = {
        "e": 1.0,
        "e2": 1.0,
        "a1": h / 2,
        "b2": h / 2,
        "c1": h,
        "c2": h / 2,
        "d2": h / 8,
        "w4": h / 6,
        "w5": 2 * h / 3,
    }
    for name, value in want.items():
        np.testing.assert_allclose(getattr(co, name), value, rtol=1e-8, err_msg=name)
    np.testing.assert_allclose(co.d4, 0.0, atol=1e-10)
    assert tuple(f.name for f in dataclasses.fields(co)) == HO_FIELDS


@pytest.mark.parametrize("z", [-1.0, -3.0, -0.5, 0.7, -40.0])
def test_hochbruck_ostermann_coefficients_match_closed_forms(z):
    def phis(x):
        e = math.exp(x)
        return (e - 1) / x, (e - 1 - x) / x**2, (e - 1 - x - x * x / 2) / x**3

    p1, p2, p3 = phis(z)
    s1, s2, s3 = phis(z / 2)
    a52 = s2 / 2 - p3 + p2 / 4 - s3 / 2
    co = HochbruckOstermannCoefficients.build(np.array([z]), 1.0)
    want = {
        "e": math.exp(z),
        "e2": math.exp(z / 2),
        "a1": s1 / 2,
        "b2": s2,
        "c1": p1,
        "c2": p2,
        "d2": a52,
        "d4": s2 / 4 - a52,
        "w4": 4 * p3 - p2,
        "w5": 4 * p2 - 8 * p3,
    }
    for name, value in want.items():
        assert getattr(co, name)[0] == pytest.approx(value, rel=1e-9, abs=1e-13), name


@pytest.mark.parametrize("kh", [0.03, 0.01, 0.003])
def test_error_estimate_on_exponential_decay_is_the_known_leading_term(kh):
    # dy/dt = -k y with L = 0: one step from y = 1 has the local error
    # (k h)^5 / 120 and the estimate (k h)^4 / 48 (both to leading order),
    # so the estimate bounds the error by 2.5 / (k h).
    k = 3.0
    h = kh / k
    co = HochbruckOstermannCoefficients.build(np.zeros(1), h)
    y, err = hochbruck_ostermann_step(lambda t, y: -k * y, 0.0, np.array([1.0]), h, co)
    true = y[0] - math.exp(-kh)
    assert true == pytest.approx(kh**5 / 120, rel=kh)
    assert err[0] == pytest.approx(kh**4 / 48, rel=kh)
    assert err[0] > true > 0


@pytest.mark.parametrize("phase", [0.3, 2.0])
def test_error_estimate_on_harmonic_oscillator_bounds_the_local_error(phase):
    # x'' = -w^2 x: in the energy norm |(w x, v)| the estimate is 2.5 / (w h)
    # times the true local error, for a step from any phase.
    w = 2 * math.pi

    def n(t, y):
        return np.array([y[1], -w * w * y[0]])

    norm = np.array([w, 1.0])
    for h in (0.04, 0.02, 0.01):
        co = HochbruckOstermannCoefficients.build(np.zeros(2), h)
        y0 = np.array([math.cos(phase), -w * math.sin(phase)])
        y, err = hochbruck_ostermann_step(n, 0.0, y0, h, co)
        exact = np.array([math.cos(phase + w * h), -w * math.sin(phase + w * h)])
        ratio = np.linalg.norm(err * norm) / np.linalg.norm((y - exact) * norm)
        assert ratio == pytest.approx(2.5 / (w * h), rel=0.01)


@pytest.mark.parametrize("tol", [1e-6, 1e-9])
def test_dyadic_stepper_meets_its_tolerance_on_harmonic_oscillator(tol):
    # Ten periods from a 0.25 s base step (far too coarse: the step control
    # must halve). Each accepted step's local error is below tol (the estimate
    # bounds it), so the final error is below tol times the number of steps.
    w = 2 * math.pi
    calls = [0]

    def n(t, y):
        calls[0] += 1
        return np.array([y[1], -w * w * y[0]])

    st = DyadicETDRK4(n, np.zeros(2), 0.25, atol=tol, rtol=tol)
    y = np.array([1.0, 0.0])
    for i in range(40):
        y = st.advance(i * 0.25, y)
    steps = calls[0] / 5  # five stages a step, rejected steps included
    assert st.finest_level >= 3
    assert not st.unresolved
    assert np.max(np.abs(y - [1.0, 0.0])) < tol * steps


def test_hochbruck_ostermann_keeps_fourth_order_on_stiff_forced_filter():
    errs = [_forced_filter_error(h, scheme="ho") for h in (0.2, 0.1, 0.05, 0.025)]
    assert errs[0] < 1e-6
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
    assert min(orders) > 3.5, (errs, orders)


# --- the phi functions and the direct coefficients (the kernels) ----------------------


def _phi_exact(z: float) -> tuple[float, float, float]:
    """phi_1, phi_2, phi_3 by their closed forms in 60-digit arithmetic (no cancellation)."""
    import mpmath

    with mpmath.workdps(60):
        w = mpmath.mpf(z)
        if w == 0:
            return 1.0, 0.5, 1.0 / 6.0
        e = mpmath.exp(w)
        return (
            float((e - 1) / w),
            float((e - 1 - w) / w**2),
            float((e - 1 - w - w**2 / 2) / w**3),
        )


@pytest.mark.parametrize("z", [-40.0, -7.5, -1.0, -0.999, -0.3, 1e-7, 0.5, 0.9999, 1.0, 3.0])
def test_phi_functions_are_their_closed_forms(z):
    from drrs.integrators import phi123

    got = phi123(z)
    want = _phi_exact(z)
    # the series below |z| = 1, the closed forms in doubles above (relative error of
    # e^z - 1 - ... over z^k: a few ulps of e^z / phi_k, ~1e-14 at z = -40)
    np.testing.assert_allclose(got, want, rtol=2e-14, atol=0)


def test_phi_functions_near_zero_are_their_series():
    from drrs.integrators import phi123

    # phi_k(0) = 1/k!, and phi_k(z) = 1/k! + z/(k+1)! + z^2/(k+2)! + O(z^3)
    assert phi123(0.0) == (1.0, 0.5, 1.0 / 6.0)
    for z in (1e-12, -1e-9, 3e-6):
        p1, p2, p3 = phi123(z)
        assert p1 == pytest.approx(1 + z / 2 + z * z / 6, rel=1e-15)
        assert p2 == pytest.approx(1 / 2 + z / 6 + z * z / 24, rel=1e-15)
        assert p3 == pytest.approx(1 / 6 + z / 24 + z * z / 120, rel=1e-15)


def test_direct_coefficients_are_cox_matthews_closed_forms():
    from drrs.integrators import direct_coefficients, etd_coefficients

    rates = np.array([0.0, -1e-3, -0.5, -50.0, -400.0, -1e3, -1e5, 2.0, -50.0])
    for h in (1e-6, 1.5e-4, 2e-3, 2.9e-2, 0.1):
        d = direct_coefficients(rates, h)
        for i, r in enumerate(rates):
            z = r * h
            p1, p2, p3 = _phi_exact(z)
            q1, _, _ = _phi_exact(z / 2)
            # Cox & Matthews:
            # f1 = h (-4 - z + e^z (4 - 3z + z^2)) / z^3 = h (phi1 - 3 phi2 + 4 phi3),
            # f2 = h (2 + z + e^z (z - 2)) / z^3 = h (phi2 - 2 phi3),
            # f3 = h (-4 - 3z - z^2 + e^z (4 - z)) / z^3 = h (4 phi3 - phi2), q = h/2 phi1(z/2)
            want = [
                math.exp(z),
                math.exp(z / 2),
                h / 2 * q1,
                h * (p1 - 3 * p2 + 4 * p3),
                h * (p2 - 2 * p3),
                h * (4 * p3 - p2),
            ]
            got = [d.e[i], d.e2[i], d.q[i], d.f1[i], d.f2[i], d.f3[i]]
            # the combinations cancel (f2 ~ h/6 at z = 0 from phi2 - 2 phi3 = 1/2 - 1/3):
            # bounded by the size of their terms
            scale = h * (p1 + 3 * p2 + 4 * p3)
            np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14 * scale)
        # the contour means of build are another evaluation of the same functions
        b = ETDRK4Coefficients.build(rates, h)
        np.testing.assert_allclose(
            np.stack([d.e, d.e2, d.q, d.f1, d.f2, d.f3]),
            np.stack([b.e, b.e2, b.q, b.f1, b.f2, b.f3]),
            rtol=1e-11,
            atol=0,
        )
    # the kernel fills the rows of every component from its distinct rate
    values = np.array([-2.0, 0.0])
    index = np.array([1, 0, 0, 1], dtype=np.int64)
    co = np.full((6, 4), np.nan)
    etd_coefficients(values, index, 0.5, co, np.full((6, 2), np.nan))
    # z = 0: e = e2 = 1, q = h/2, f1 = f2 = f3 = h/6 (the RK4 weights); z = -1: e = 1/e
    np.testing.assert_array_equal(co[:, 0], co[:, 3])
    np.testing.assert_allclose(co[:, 0], [1.0, 1.0, 0.25, 0.5 / 6, 0.5 / 6, 0.5 / 6], rtol=1e-15)
    assert co[0, 1] == co[0, 2] == math.exp(-1.0)
