"""The compiled sampled loop (drrs.fast.sampled_loop) against the reference loop.

``simulate_sampled`` with the compiled engine runs the whole loop (encoders,
controller step, input delay, plant with its effects, rows) in compiled
calls; with ``engine="reference"`` it runs the readable Python loop of
``drrs.sampled.loop`` on the readable controller step. Both must give the
same run: the same measurements (the noise drawn in the same order), the
same commands and rows to rounding, the same end, and the generator left in
the same state.
"""

from __future__ import annotations

import dataclasses
import math
import signal

import numpy as np
import pytest

import drrs
from drrs.control.designs import OracleController
from drrs.effects import preset_effects
from drrs.sampled import simulate_sampled, stalled_sample_times

AERO = drrs.preset("quanser_aero2")
EFF = preset_effects("quanser_aero2")


def _both(params, **kw):
    """The run on both engines, each with its own generator of the same seed; and the generators."""
    out = {}
    for engine in ("reference", "compiled"):
        rng = np.random.default_rng(11)
        out[engine] = (simulate_sampled(params, engine=engine, seed=rng, **kw), rng)
    return out


def _assert_same_run(runs, tol=1e-8):
    (ref, rng_r), (fast, rng_f) = runs["reference"], runs["compiled"]
    assert (fast.status, fast.message) == (ref.status, ref.message)
    np.testing.assert_array_equal(fast.t, ref.t)
    # the same measurements, bit for bit: the same noise and encoder grid
    np.testing.assert_array_equal(fast.meta["y"], ref.meta["y"])
    for name in ("x", "omega", "theta_hat", "r"):
        a, b = getattr(fast, name), getattr(ref, name)
        scale = max(1.0, float(np.max(np.abs(b))))
        np.testing.assert_allclose(a, b, rtol=0, atol=tol * scale, err_msg=name)
    scale = max(1.0, float(np.max(np.abs(ref.meta["w_cmd"]))))
    np.testing.assert_allclose(fast.meta["w_cmd"], ref.meta["w_cmd"], rtol=0, atol=tol * scale)
    # the generator is left where the reference leaves it
    assert rng_f.bit_generator.state == rng_r.bit_generator.state


CASES = {
    # every effect of the Aero 2, both rig laws, both commands
    "oracle-step": dict(controller="oracle", command=drrs.Step([0.3, 1.0]), rate=500.0),
    "robust-harmonic-100hz": dict(controller="robust", command=drrs.Harmonic(), rate=100.0),
    "paper-step": dict(controller="paper", command=drrs.Step([0.2, -0.4]), rate=250.0),
    # every 5th sample recorded
    "oracle-output-dt": dict(
        controller="oracle", command=drrs.Harmonic(), rate=500.0, output_dt=0.01
    ),
    # two samples of input delay on both sides of the loop
    "oracle-delay": dict(
        controller="oracle",
        command=drrs.Step([0.3, 1.0]),
        rate=200.0,
        effects=dataclasses.replace(EFF, input_delay=2),
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_loop_gives_the_reference_run(case):
    kw = {"effects": EFF, "duration": 4.0, **CASES[case]}
    runs = _both(AERO, **kw)
    assert runs["reference"][0].ok
    assert runs["compiled"][0].meta["y"].shape == runs["reference"][0].meta["y"].shape
    _assert_same_run(runs)


def test_compiled_loop_gives_the_reference_run_through_the_pulse(monkeypatch):
    """A Monte-Carlo plant whose yaw is about 100 times weaker than its pitch, with the
    Aero 2's effects scaled to it: the identification ends with the pulse across the
    pitch's row (from about 3.8 s), on both engines alike."""
    from drrs.effects import scaled_to
    from drrs.montecarlo import sample_draws

    params = sample_draws(21, 0)[20].params
    eff = scaled_to(EFF, params, reference=AERO)
    kw = dict(controller="robust", command=drrs.Step([0.3, 0.5]), rate=100.0, effects=eff)
    runs = _both(params, duration=5.0, **kw)
    _assert_same_run(runs)
    th = runs["compiled"][0].theta_hat[-1]
    assert math.hypot(th[2], th[3]) >= 7.0 * math.hypot(th[4], th[5])  # the pulse's case
    # without the pulse the commands part where it starts
    import drrs.control.robust_rig as robust_rig

    monkeypatch.setattr(robust_rig, "RIG_PULSE_RATIO", math.inf)
    plain = simulate_sampled(params, duration=5.0, seed=np.random.default_rng(11), **kw)
    w, w0 = runs["compiled"][0].meta["w_cmd"], plain.meta["w_cmd"]
    n = min(len(w), len(w0))  # without the pulse the run may end earlier, at the pitch limit
    parted = np.flatnonzero(np.any(w[:n] != w0[:n], axis=1))
    assert parted.size
    assert 3.0 < runs["compiled"][0].t[parted[0]] < 4.5


@pytest.mark.parametrize("clock", [pytest.param("measured", marks=pytest.mark.slow), "nominal"])
def test_compiled_loop_at_stalled_sample_times(clock):
    # late samples (2-28 ms stalls) taken at their times; the controller told the
    # measured time or k h
    times = stalled_sample_times(3.0, 500.0, seed=4)
    runs = _both(
        AERO,
        controller="robust",
        command=drrs.Step([0.3, 1.0]),
        rate=500.0,
        duration=3.0,
        effects=EFF,
        sample_times=times,
        controller_times=clock,
    )
    _assert_same_run(runs, tol=1e-6)


def test_compiled_loop_stops_at_the_pitch_limit_as_the_reference():
    # started pitching at 10 rad/s, the arm passes the pitch limit before the
    # rotors (at their limit) stop it: the run ends there, with the row at the
    # limit and its measurement
    runs = _both(
        AERO,
        controller="oracle",
        x0=np.array([0.5, 0.0, 10.0, 0.0]),
        command=drrs.Step([0.3, 0.0]),
        rate=500.0,
        duration=5.0,
        effects=EFF,
    )
    ref = runs["reference"][0]
    assert ref.status == "phi_v_limit"
    assert abs(ref.x[-1, 0]) >= np.deg2rad(80.0) - 1e-12
    _assert_same_run(runs)


def test_compiled_loop_stops_on_a_nonfinite_command_as_the_reference():
    # an oracle told a singular input matrix: its first command is not finite
    ctrl = OracleController(AERO)
    object.__setattr__(ctrl, "theta", np.zeros(6))
    runs = _both(AERO, controller=ctrl, rate=100.0, duration=0.5, effects=EFF)
    ref, fast = runs["reference"][0], runs["compiled"][0]
    assert ref.status == fast.status == "nonfinite"
    assert "command" in ref.message
    assert len(fast.t) == 1
    assert np.all(np.isfinite(fast.x))
    _assert_same_run(runs)


def test_compiled_loop_is_interrupted_between_chunks(monkeypatch, request):
    # Ctrl-C during a long run: seen between two compiled calls, raised as
    # KeyboardInterrupt (not lost, not a half-finished result)
    from drrs.fast import sampled_kernels as sk
    from drrs.fast import sampled_loop

    calls = []
    run = sk.sampled_run

    def interrupted_after_two(*args):
        calls.append(args[3])
        run(*args)
        if len(calls) == 2:
            # raise_signal runs the handler at once, in this thread: os.kill may
            # hand the signal to another thread, whose handler can run late
            signal.raise_signal(signal.SIGINT)

    # Python's own SIGINT handler, as in a process started from a terminal: a
    # process started in the background by a non-interactive shell inherits
    # SIGINT ignored, and the loop leaves an ignored signal ignored
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    request.addfinalizer(lambda: signal.signal(signal.SIGINT, previous))
    monkeypatch.setattr(sampled_loop, "CHUNK_SAMPLES", 100)
    monkeypatch.setattr(sk, "sampled_run", interrupted_after_two)
    with pytest.raises(KeyboardInterrupt):
        simulate_sampled(AERO, controller="oracle", rate=500.0, duration=20.0, effects=EFF)
    assert calls == [0, 100]  # chunks of 100 samples, none after the interrupt
    # the handler is restored: a run afterwards completes
    monkeypatch.setattr(sk, "sampled_run", run)
    assert simulate_sampled(AERO, controller="oracle", rate=500.0, duration=0.5).ok


def test_scalar_kernels_are_compiled_without_reference_counting():
    # the kernels that allocate nothing skip numba's reference counting (the
    # cost of a call is then the arithmetic); those that allocate keep it
    from drrs.control import baselines, iol
    from drrs.effects import dynamics
    from drrs.fast import jit, kernels, sampled_kernels

    if not jit.NRT_OFF:
        pytest.skip("this numba has no option to compile without reference counting")
    for fn in (
        iol.iol,
        baselines.linear_input,
        dynamics.advance,
        sampled_kernels.sampled_step,
    ):
        assert fn.targetoptions.get("_nrt") is False, fn
    for fn in (kernels.run, sampled_kernels.sampled_run):
        assert "_nrt" not in fn.targetoptions, fn
