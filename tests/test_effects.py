"""Each rig effect against a known answer from mathematics."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import drrs
from drrs.effects import (
    EFFECT_NAMES,
    RigEffects,
    dynamics_with_effects,
    effects_with_overrides,
    measure,
    preset_effects,
    quantize,
)
from drrs.effects.plant import advance_plant
from drrs.errors import ParameterError
from drrs.model import dynamics, p

PAPER = drrs.preset("paper")
AERO = drrs.preset("quanser_aero2")


def _run(s0, w_cmd, t, effects, params=AERO, max_step=1e-3):
    return advance_plant(
        np.asarray(s0, float), np.asarray(w_cmd, float), t, params, effects, max_step=max_step
    )


def test_ideal_effects_are_the_ideal_model():
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = rng.uniform(-1, 1, 4)
        w = rng.uniform(-300, 300, 2)
        s = np.concatenate([x, [0.0, 0.0]])
        got = dynamics_with_effects(s, w, AERO, RigEffects())
        np.testing.assert_allclose(got[:4], dynamics(x, p(w), AERO), rtol=1e-14, atol=1e-14)
        np.testing.assert_array_equal(got[4:], 0.0)


@pytest.mark.parametrize("b", [0.002, 0.008])
def test_pitch_free_decay_under_viscous_damping(b):
    # J2 ddphi = -b dphi  =>  dphi = v0 exp(-b t / J2), phi = v0 J2 / b (1 - exp(-b t / J2))
    eff = RigEffects(viscous_v=b)
    v0, j = 0.7, AERO.J2
    for t in (0.5, 2.0, 5.0):
        s = _run([0, 0, v0, 0, 0, 0], [0, 0], t, eff)
        assert s[2] == pytest.approx(v0 * math.exp(-b * t / j), rel=1e-10)
        assert s[0] == pytest.approx(v0 * j / b * (1 - math.exp(-b * t / j)), rel=1e-10)


def test_yaw_free_decay_under_viscous_damping():
    eff = RigEffects(viscous_h=0.0055)
    v0, j = -1.2, AERO.J3
    for t in (1.0, 4.0):
        s = _run([0, 0, 0, v0, 0, 0], [0, 0], t, eff)
        assert s[3] == pytest.approx(v0 * math.exp(-0.0055 * t / j), rel=1e-10)
        assert s[0] == 0.0


def test_small_angle_gravity_pendulum_period():
    # J2 ddphi = -m g d sin(phi)  =>  T = 2 pi sqrt(J2 / (m g d)) for small phi
    eff = preset_effects("quanser_aero2")
    eff = RigEffects(gravity_torque=eff.gravity_torque)
    mgd = eff.gravity_torque
    period = 2 * math.pi * math.sqrt(AERO.J2 / mgd)
    h, n = 0.01, int(2.2 * period / 0.01)
    s = np.array([1e-3, 0, 0, 0, 0, 0])
    ts, phis = [0.0], [s[0]]
    for k in range(n):
        s = _run(s, [0, 0], h, eff, max_step=h)
        ts.append((k + 1) * h)
        phis.append(s[0])
    ph = np.array(phis)
    idx = np.nonzero((ph[:-1] > 0) & (ph[1:] <= 0))[0]  # downward zero crossings
    assert len(idx) >= 2
    tc = [ts[i] + h * ph[i] / (ph[i] - ph[i + 1]) for i in idx]
    assert tc[1] - tc[0] == pytest.approx(period, rel=1e-4)
    # and the torque restores: pushes back towards 0 from either side
    for phi in (0.2, -0.2):
        d = dynamics_with_effects(np.array([phi, 0, 0, 0, 0, 0]), [0, 0], AERO, eff)
        assert d[2] * phi < 0


def test_coulomb_friction_decelerates_at_a_constant_rate():
    # J3 ddphi_h = -c sgn(dphi_h): dphi_h = v0 - c t / J3 until it stops at t* = J3 v0 / c
    c, v0, j = 0.003, 0.5, AERO.J3
    eff = RigEffects(coulomb_h=c, coulomb_velocity=1e-3)
    t_stop = j * v0 / c
    for t in (0.5, 0.5 * t_stop, 0.9 * t_stop):
        s = _run([0, 0, 0, v0, 0, 0], [0, 0], t, eff)
        assert s[3] == pytest.approx(v0 - c * t / j, abs=1e-6)
    s = _run([0, 0, 0, v0, 0, 0], [0, 0], t_stop + 0.5, eff)
    assert abs(s[3]) < 1e-3
    assert s[1] == pytest.approx(0.5 * v0 * t_stop, rel=1e-3)


def test_constant_disturbance_accelerates_uniformly():
    # one axis at a time (the axes couple through the gyroscopic terms)
    t = 1.5
    s = _run([0, 0, 0, 0, 0, 0], [0, 0], t, RigEffects(disturbance_v=0.002))
    assert s[0] == pytest.approx(0.002 * t**2 / (2 * AERO.J2), rel=1e-10)
    s = _run([0, 0, 0, 0, 0, 0], [0, 0], t, RigEffects(disturbance_h=-0.001))
    assert s[1] == pytest.approx(-0.001 * t**2 / (2 * AERO.J3), rel=1e-10)
    assert s[0] == 0.0


@pytest.mark.parametrize(
    ("w_cmd", "limit", "expected"),
    [(150.0, math.inf, 150.0), (900.0, 270.0, 270.0), (-900.0, 270.0, -270.0)],
)
def test_rotor_lag_step_response(w_cmd, limit, expected):
    # tau dw = sat(w_cmd) - w  =>  w = sat(w_cmd) (1 - exp(-t / tau))
    tau = 0.16
    eff = RigEffects(rotor_lag=tau, rotor_limit=limit)
    for t in (0.05, 0.16, 0.5):
        s = _run([0, 0, 0, 0, 0, 0], [w_cmd, w_cmd], t, eff)
        np.testing.assert_allclose(s[4:], expected * (1 - math.exp(-t / tau)), rtol=1e-9)


def test_saturation_without_lag_clips_the_applied_speed():
    eff = RigEffects(rotor_limit=100.0)
    s = np.zeros(6)
    d_sat = dynamics_with_effects(s, [500.0, -20.0], PAPER, eff)
    d_ref = dynamics(s[:4], p(np.array([100.0, -20.0])), PAPER)
    np.testing.assert_allclose(d_sat[:4], d_ref, rtol=1e-14)


def test_thrust_scale_scales_the_pitch_force_by_exactly_that_factor():
    # Level arm (phi_v = 0) in helicopter mode (beta_a = 0), pitching at dv, rotor a
    # commanded past its limit L, rotor b at rest. By hand, with C's column a
    # [kf ell cos(beta_a) - ktau sin(beta_a), kf ell sin(beta_a) + ktau cos(beta_a)]
    # = [kf ell, ktau] and s = 0, c = 1 (so the yaw inertia is J3):
    #   ddphi_v = (kf ell L^2 - b_v dv + d_v) / J2
    #   ddphi_h = (ktau L^2 + d_h) / J3
    # Scaling the thrust kf by 1.3 scales the thrust term of ddphi_v by exactly
    # 1.3 and leaves ddphi_h unchanged (rotor a's thrust has no yaw part here).
    import dataclasses

    par = dataclasses.replace(AERO, beta_a=0.0)
    lim, dv, b_v, d_v, d_h = 150.0, 0.4, 2e-3, 1e-3, -5e-4
    eff = RigEffects(rotor_limit=lim, viscous_v=b_v, disturbance_v=d_v, disturbance_h=d_h)
    s = np.array([0.0, 0.3, dv, 0.0, 0.0, 0.0])
    w_cmd = [400.0, 0.0]
    rest = (-b_v * dv + d_v) / par.J2
    for scale in (1.0, 1.3):
        q = dataclasses.replace(par, kf=scale * par.kf)
        ds = dynamics_with_effects(s, w_cmd, q, eff)
        thrust = scale * par.kf * par.ell * lim**2 / par.J2
        assert ds[:2] == pytest.approx([dv, 0.0], abs=1e-15)
        assert ds[2] == pytest.approx(thrust + rest, rel=1e-12)
        assert ds[3] == pytest.approx((par.ktau * lim**2 + d_h) / par.J3, rel=1e-12)
        np.testing.assert_array_equal(ds[4:], 0.0)
    base = dynamics_with_effects(s, w_cmd, par, eff)[2] - rest
    scaled = dynamics_with_effects(s, w_cmd, dataclasses.replace(par, kf=1.3 * par.kf), eff)[2]
    assert scaled - rest == pytest.approx(1.3 * base, rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(-20.0, 20.0, allow_nan=False), st.sampled_from([256, 1024, 2048, 4096]))
def test_quantization_error_is_at_most_half_a_count(angle, counts):
    eff = RigEffects(encoder_counts=counts)
    res = 2 * math.pi / counts
    q = quantize(np.array([angle, -angle]), eff)
    assert np.all(np.abs(q - [angle, -angle]) <= res / 2 * (1 + 1e-9))
    np.testing.assert_allclose(q / res, np.round(q / res), atol=1e-6)


def test_measurement_noise_is_seeded_with_the_given_std():
    eff = RigEffects(noise_std=1e-3)
    x = np.array([0.3, -0.2, 0, 0])
    a = np.array([measure(x, eff, np.random.default_rng(5)) for _ in range(3)])
    np.testing.assert_array_equal(a[0], a[1])
    rng = np.random.default_rng(7)
    ys = np.array([measure(x, eff, rng) for _ in range(20000)]) - x[:2]
    assert np.mean(ys, axis=0) == pytest.approx([0, 0], abs=5 * 1e-3 / math.sqrt(20000))
    assert np.std(ys, axis=0) == pytest.approx([1e-3, 1e-3], rel=0.03)
    with pytest.raises(ParameterError, match="Generator"):
        measure(x, eff)


def test_encoders_by_hand():
    # 4 counts per revolution: res = pi/2. Noise is added before the rounding:
    # 0.3 + 0.5 * 1.0 = 0.8 rad = 0.509 counts -> 1 count = pi/2;
    # -2.0 + 0.5 * (-0.4) = -2.2 rad = -1.401 counts -> -1 count = -pi/2.
    # Half a count rounds to even: 3 pi/4 = 1.5 counts -> 2 counts = pi.
    from drrs.effects.sensor import encoder_angles

    out = np.empty(2)
    encoder_angles(np.array([0.3, -2.0]), 0.5, math.pi / 2, np.array([1.0, -0.4]), out)
    np.testing.assert_array_equal(out, [math.pi / 2, -math.pi / 2])
    encoder_angles(np.array([0.75 * math.pi, 0.25 * math.pi]), 0.0, math.pi / 2, out, out)
    np.testing.assert_array_equal(out, [math.pi, 0.0])
    # no grid, no noise: the angles as they are; measure reads the first two of x
    encoder_angles(np.array([0.123, -4.5]), 0.0, 0.0, np.full(2, np.nan), out)
    np.testing.assert_array_equal(out, [0.123, -4.5])
    y = measure(np.array([0.3, -2.0, 9.0, 9.0]), RigEffects(encoder_counts=4))
    np.testing.assert_array_equal(y, [0.0, -math.pi / 2])  # 0.19 and -1.27 counts


@pytest.mark.parametrize(
    ("name", "value", "match"),
    [
        ("viscous_v", -1.0, "negative"),
        ("rotor_lag", math.nan, "finite"),
        ("encoder_counts", 10.5, "whole"),
        ("input_delay", 1.5, "whole"),
        ("rotor_limit", 0.0, "positive"),
        ("coulomb_velocity", 0.0, "positive"),
        ("noise_std", "x", "not a number"),
    ],
)
def test_bad_effects_are_refused(name, value, match):
    with pytest.raises(ParameterError, match=match):
        RigEffects(**{name: value})


def test_unknown_effect_override_is_refused():
    with pytest.raises(ParameterError, match="unknown effect"):
        effects_with_overrides(RigEffects(), {"friction": 1.0})
    assert effects_with_overrides(RigEffects(), {"input_delay": 2}).input_delay == 2


def test_aero2_preset_has_every_effect_on():
    eff = preset_effects("quanser_aero2")
    default = RigEffects()
    for name in EFFECT_NAMES:
        if name in ("coulomb_velocity", "rest_pitch"):
            continue  # a smoothing scale; the Aero 2's CM is below the pivot when level
        assert getattr(eff, name) != getattr(default, name), name
    assert eff.rest_pitch == 0.0
    # M_b g D_m from the manual's M_b = 1.07 kg, D_m = 2.4 mm
    assert eff.gravity_torque == pytest.approx(1.07 * 9.81 * 0.0024, rel=1e-3)
    assert AERO.J1 + AERO.J2 >= AERO.J3
    assert (AERO.beta_a, AERO.beta_b) == (0.0, math.pi / 2)
    assert preset_effects("paper").ideal
    with pytest.raises(ParameterError, match="unknown effects preset"):
        preset_effects("nope")
    # the published figures the preset stands on (user manual, identification reports)
    assert (AERO.J2, AERO.J3, AERO.ell) == (0.0232, 0.0238, 0.168)
    assert 3.73e-6 <= AERO.kf <= 4.03e-6
    assert eff.rotor_lag == 0.16
    assert eff.encoder_counts == 2048


@pytest.mark.parametrize(
    "effects",
    [
        RigEffects(),
        preset_effects("quanser_aero2"),
        RigEffects(rotor_limit=100.0, coulomb_h=0.003, coulomb_v=0.001, rotor_lag=0.05),
        RigEffects(gravity_torque=0.025, rest_pitch=-0.3),
    ],
)
@pytest.mark.parametrize("plant", ["gimbal", "paper"])
def test_plant_step_is_rk4_of_the_extended_plant(effects, plant):
    """The compiled RK4 step against scipy's DOP853 on the equations written out here.

    The extended plant of drrs.effects' notes, from the inertias and the
    allocation matrix (no Theta): J2 ddv = (J1 - J3) s c dh^2 + M_v + tau_v;
    gimbal: (J1 s^2 + J3 c^2) ddh = -2 (J1 - J3) s c dv dh + c M_h + tau_h;
    paper: J3 c ddh = (J3 - J1 + J2) s dv dh + M_h, plus tau_h / J3;
    dw = (sat(w_cmd) - w) / lag (w = sat(w_cmd) without a lag).
    """
    from scipy.integrate import solve_ivp

    prm = AERO
    cmat = drrs.allocation_matrix(prm)
    j1, j2, j3 = prm.J1, prm.J2, prm.J3
    e = effects

    def rhs(_t, y, w_cmd):
        pv, _, dv, dh, wa, wb = y
        w_sat = np.clip(w_cmd, -e.rotor_limit, e.rotor_limit)
        w = np.array([wa, wb]) if e.rotor_lag > 0 else w_sat
        mv, mh = cmat @ (w * np.abs(w))
        sgn = np.tanh(np.array([dv, dh]) / e.coulomb_velocity)
        tau_v = (
            -e.gravity_torque * math.sin(pv - e.rest_pitch)
            - e.viscous_v * dv
            - e.coulomb_v * sgn[0]
            + e.disturbance_v
        )
        tau_h = -e.viscous_h * dh - e.coulomb_h * sgn[1] + e.disturbance_h
        s, c = math.sin(pv), math.cos(pv)
        ddv = ((j1 - j3) * s * c * dh**2 + mv + tau_v) / j2
        if plant == "gimbal":
            ddh = (-2 * (j1 - j3) * s * c * dv * dh + c * mh + tau_h) / (j1 * s * s + j3 * c * c)
        else:
            ddh = ((j3 - j1 + j2) * s * dv * dh + mh) / (j3 * c) + tau_h / j3
        dw = (w_sat - np.array([wa, wb])) / e.rotor_lag if e.rotor_lag > 0 else np.zeros(2)
        return [dv, dh, ddv, ddh, dw[0], dw[1]]

    rng = np.random.default_rng(11)
    for _ in range(10):
        s0 = np.concatenate([rng.uniform(-1, 1, 4), rng.uniform(-200, 200, 2)])
        w = rng.uniform(-400, 400, 2)
        h = float(rng.uniform(1e-4, 0.02))
        ref = solve_ivp(rhs, (0.0, h), s0, args=(w,), method="DOP853", rtol=1e-13, atol=1e-13)
        assert ref.success
        got = advance_plant(s0, w, h, AERO, effects, plant=plant)
        # classical RK4 with substeps dt <= 1 ms: on the rotors' lag, e^(-dt/lag) is
        # matched to its 4th power, an error (h/lag) (dt/lag)^4 / 120 |w_cmd - w|,
        # at most 0.4 * 0.02^4 / 120 * 600 = 3.2e-7 rad/s (lag 0.05 s, h 0.02 s)
        np.testing.assert_allclose(got[:4], ref.y[:4, -1], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(got[4:], ref.y[4:, -1], rtol=0, atol=4e-7)


def test_plant_step_converges_at_fourth_order():
    # halving the substep divides the error of classical RK4 by about 2^4 = 16
    eff = RigEffects(rotor_limit=100.0, coulomb_h=0.003, viscous_v=0.005, rotor_lag=0.05)
    s0 = np.array([0.4, 0.1, 0.8, -1.5, 50.0, -80.0])
    w = np.array([300.0, -250.0])
    fine = advance_plant(s0, w, 0.4, AERO, eff, max_step=1e-4)
    errs = [
        np.max(np.abs(advance_plant(s0, w, 0.4, AERO, eff, max_step=m) - fine))
        for m in (0.02, 0.01, 0.005)
    ]
    for coarse, finer in itertools.pairwise(errs):
        assert 12.0 < coarse / finer < 20.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_step": 0.0}, "max_step"),
        ({"max_step": float("nan")}, "max_step"),
        ({"theta": np.array([0.1, 0.2, float("nan"), 0.0, 0.0, 1.0])}, "theta"),
        ({"theta": np.zeros(4)}, "theta"),
    ],
)
def test_plant_integrator_refuses_bad_settings(kwargs, match):
    from drrs.effects.plant import PlantIntegrator
    from drrs.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        PlantIntegrator(AERO, preset_effects("quanser_aero2"), **kwargs)


@pytest.mark.parametrize("plant", ["gimbal", "paper"])
def test_gravity_balances_at_the_rest_pitch(plant):
    """tau_v = -G sin(phi_v - phi_r): zero at the rest pitch, -G sin(pi/4) a quarter
    turn/2 above it, and the same law in the compiled plant step."""
    from drrs.effects.plant import advance_plant

    g, rest = 0.025, 0.2
    eff = RigEffects(gravity_torque=g, rest_pitch=rest)
    at_rest = np.array([rest, 0.4, 0.0, 0.0, 0.0, 0.0])  # at rest, rotors stopped
    d = dynamics_with_effects(at_rest, [0.0, 0.0], AERO, eff, plant=plant)
    assert d[2] == 0.0
    above = np.array([rest + math.pi / 4, 0.4, 0.0, 0.0, 0.0, 0.0])
    d = dynamics_with_effects(above, [0.0, 0.0], AERO, eff, plant=plant)
    assert d[2] == pytest.approx(-g * math.sin(math.pi / 4) / AERO.J2, rel=1e-14)
    # the compiled step holds the arm at its rest pitch (no input, no motion)
    s = advance_plant(at_rest, np.zeros(2), 0.5, AERO, eff, plant=plant)
    np.testing.assert_allclose(s[:4], at_rest[:4], atol=1e-15)


@pytest.mark.parametrize("rest", [math.pi / 2, -2.0, math.nan])
def test_rest_pitch_past_a_quarter_turn_is_refused(rest):
    with pytest.raises(ParameterError, match="rest_pitch"):
        RigEffects(rest_pitch=rest)
