"""The sampled law given the command's rate through the rate filter (command_rate)."""

from __future__ import annotations

import numpy as np
import pytest

import drrs
from drrs.commands import FunctionCommand, Steps
from drrs.control.registry import make_controller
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
    with pytest.raises(ConfigError, match="does not run command_rate='filtered'"):
        SampledController(oracle, drrs.Harmonic(), command_rate="filtered", engine="compiled")
    sc = SampledController(oracle, drrs.Harmonic(), command_rate="filtered")
    assert (sc.filters_command, sc.engine) == (True, "reference")
