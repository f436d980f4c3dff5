"""The sampled law given the command's rate through the rate filter (command_rate)."""

from __future__ import annotations

import numpy as np
import pytest

import drrs
from drrs.commands import FunctionCommand, Steps
from drrs.control.registry import make_controller
from drrs.effects import preset_effects
from drrs.errors import ConfigError
from drrs.metrics import rms_error
from drrs.sampled import MeasuredRates, SampledController, simulate_sampled

AERO = drrs.preset("quanser_aero2")
SLOPE = (0.1, -0.2)
RAMP = FunctionCommand(
    lambda t: [SLOPE[0] * t, SLOPE[1] * t], dr=lambda t: list(SLOPE), ddr=lambda t: [0.0, 0.0]
)


def _commands_on_the_ramp(command_rate: str, n: int, rate: float = 500.0) -> np.ndarray:
    """Rotor commands when the measured angles are the ramp itself, sample by sample."""
    sc = SampledController(
        make_controller("oracle", AERO), RAMP, rate=rate, command_rate=command_rate
    )
    h = 1.0 / rate
    state = sc.init(RAMP.r(0.0))
    out = []
    for k in range(n):
        w, state = sc.step(k * h, RAMP.r(k * h), state)
        out.append(w)
    return np.array(out)


def test_a_ramps_filtered_rate_is_its_slope_once_the_filter_has_settled():
    # The differentiator s wf^2 / (s^2 + 2 zeta wf s + wf^2) has unit DC gain on the
    # rate, and its first-order hold is exact for a ramp: after the transient
    # (exp(-zeta wf t), below 1e-20 at 1 s) the filtered command rate is the slope
    # itself, and the law's command that of the exact rate. At the start the filter
    # is at rest, so the first commands differ.
    exact = _commands_on_the_ramp("exact", 600)
    filtered = _commands_on_the_ramp("filtered", 600)
    np.testing.assert_allclose(filtered[500:], exact[500:], rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(filtered[1] - exact[1])) > 1e-3 * np.max(np.abs(exact[1]))


def test_filtered_rate_removes_the_filters_forcing_of_the_harmonic():
    # e'' + K_d e'(t - tau) + K_p e = K_d (dr(t) - dr(t - tau)) with the exact rate;
    # the right-hand side is 0 with the filtered one: the errors drop from the
    # forcing's 5 mrad to what sampling leaves (the pitch's below a tenth of it,
    # the yaw's below a fifth).
    runs = {
        cr: simulate_sampled(
            AERO, controller="oracle", command=drrs.Harmonic(), rate=500.0, command_rate=cr
        )
        for cr in ("exact", "filtered")
    }
    assert all(r.ok for r in runs.values())
    e_exact = rms_error(runs["exact"], t_from=10.0)
    e_filtered = rms_error(runs["filtered"], t_from=10.0)
    assert e_exact[0] > 3e-3
    assert e_filtered[0] < 0.1 * e_exact[0]
    assert e_filtered[1] < 0.2 * e_exact[1]


def test_constant_commands_and_measured_rates_are_left_as_they_are():
    steps = Steps([0.0, 5.0], [[0.2, 0.5], [-0.1, 0.3]])
    for cmd, est in (
        (steps, None),
        (drrs.Step([0.3, 1.0]), None),
        (drrs.Harmonic(), MeasuredRates()),
    ):
        sc = SampledController(
            make_controller("oracle", AERO), cmd, estimator=est, command_rate="filtered"
        )
        assert not sc.filters_command
    a = simulate_sampled(AERO, controller="oracle", command=steps, duration=8.0)
    b = simulate_sampled(
        AERO, controller="oracle", command=steps, duration=8.0, command_rate="filtered"
    )
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.omega, b.omega)


def test_command_rate_is_checked():
    oracle = make_controller("oracle", AERO)
    with pytest.raises(ConfigError, match="command_rate='bogus' must be one of exact, filtered"):
        SampledController(oracle, drrs.Harmonic(), command_rate="bogus")
    sc = SampledController(oracle, drrs.Harmonic(), command_rate="filtered")
    assert (sc.filters_command, sc.engine) == (True, "compiled")
    sc = SampledController(oracle, RAMP, command_rate="filtered")  # a user function
    assert (sc.filters_command, sc.engine) == (True, "reference")


def _both_engines(**kw):
    """The harmonic with the filtered command rate, compiled then reference."""
    runs = [
        simulate_sampled(
            AERO, command=drrs.Harmonic(), command_rate="filtered", engine=engine, **kw
        )
        for engine in ("compiled", "reference")
    ]
    assert runs[0].ok
    assert runs[1].ok
    return runs


@pytest.mark.parametrize(
    ("controller", "effects"),
    [
        ("oracle", preset_effects("quanser_aero2")),
        pytest.param("robust", None, marks=pytest.mark.slow),
    ],
)
def test_compiled_filtered_command_rate_equals_the_reference(controller, effects):
    runs = _both_engines(controller=controller, effects=effects)
    # the engines' rate-filter coefficients agree to ~1e-11 (closed form against
    # SciPy); the rig law's gains take that to ~1e-8 of the rotors' speeds
    np.testing.assert_allclose(runs[0].x, runs[1].x, rtol=0, atol=1e-7)
    scale = float(np.max(np.abs(runs[1].omega)))
    np.testing.assert_allclose(runs[0].omega, runs[1].omega, rtol=0, atol=1e-7 * scale)
    # and the compiled filtered run is not the exact one
    exact = simulate_sampled(AERO, controller=controller, command=drrs.Harmonic(), effects=effects)
    assert np.max(np.abs(exact.x - runs[0].x)) > 1e-3


def test_compiled_filtered_command_rate_equals_the_reference_at_irregular_samples():
    # late (up to 14 periods), early and on-time samples: the command's filter is
    # updated over the measured interval, in both engines alike
    rng = np.random.default_rng(3)
    dts = 2e-3 * rng.choice([1.0, 0.4, 1.7, 6.3, 14.0, 0.07], size=1499)
    times = np.concatenate([[0.0], np.cumsum(dts)])
    runs = _both_engines(controller="oracle", duration=(len(times) - 1) * 2e-3, sample_times=times)
    np.testing.assert_allclose(runs[0].x, runs[1].x, rtol=0, atol=1e-7)


def test_the_study_runs_with_the_filtered_command_rate_and_keys_its_store_on_it():
    from drrs.montecarlo import run_study, study_config

    kw = {"controller": "oracle", "n": 2, "seed": 0, "jobs": 1, "rate": 500.0}
    exact = run_study(**kw)
    filtered = run_study(**kw, command_rate="filtered")
    for a, b in zip(exact["runs"], filtered["runs"], strict=True):
        if a["command"] == "step":  # a constant command is not filtered
            assert a["tracking_error"] == b["tracking_error"]
        else:  # the harmonic's error falls (by 20 times in the median over 500 plants)
            assert max(b["tracking_error"]) < 0.5 * max(a["tracking_error"])
    assert filtered["command_rate"] == "filtered"
    assert "command_rate" not in exact  # the exact rate's key is as before
    cfg = {k: v for k, v in kw.items() if k != "jobs"}
    keyed = study_config(**cfg, dt=1e-3, command_rate="filtered")
    assert keyed != study_config(**cfg, dt=1e-3)


def test_the_study_refuses_a_filtered_rate_without_the_sampled_loop():
    from drrs.montecarlo import run_study

    with pytest.raises(ConfigError, match="applies to the sampled loop"):
        run_study(controller="oracle", n=1, seed=0, jobs=1, command_rate="filtered")
    with pytest.raises(ConfigError, match="command_rate='bogus'"):
        run_study(controller="oracle", n=1, seed=0, jobs=1, rate=500.0, command_rate="bogus")
