"""The verdict: completed and tracked are told apart, on hand-built errors."""

import math

import numpy as np
import pytest

from drrs.verdict import (
    EXIT_CRITERION,
    EXIT_LIMIT,
    EXIT_OK,
    EXIT_UNTRACKED,
    TRACK_TOL,
    judge,
    tracking_window,
    window_rms,
)


def test_the_window_is_the_last_five_seconds_at_most_the_second_half():
    assert tracking_window(20.0) == (15.0, 20.0)
    assert tracking_window(8.0) == (4.0, 8.0)  # half of 8 s is less than 5 s
    assert tracking_window(10.0) == (5.0, 10.0)


def test_window_rms_of_a_hand_built_error():
    # y = 0 until 15 s, then 0.03 rad on the pitch and 0.04 cos(...) on the yaw
    # (mean square 0.04^2 / 2 over whole periods); r = 0: the window [15, 20] s
    t = np.linspace(0.0, 20.0, 20001)
    y = np.zeros((t.size, 2))
    late = t >= 15.0
    y[late, 0] = 0.03
    y[late, 1] = 0.04 * np.cos(2 * math.pi * t[late])  # five whole periods
    rms, window = window_rms(t, y, np.zeros_like(y))
    assert window == (15.0, 20.0)
    assert rms[0] == pytest.approx(0.03, rel=1e-12)
    assert rms[1] == pytest.approx(0.04 / math.sqrt(2), rel=1e-3)


def test_tracked_is_below_the_tolerance_on_both_axes():
    z = np.zeros(2)
    below = judge("ok", z, z, window_rms=np.array([0.999 * TRACK_TOL, 0.0]), window=(15, 20))
    assert below.tracked is True
    assert below.exit_code == EXIT_OK
    assert "tracked its command: RMS error over t in [15, 20] s" in below.summary()
    above = judge("ok", z, z, window_rms=np.array([0.0, 1.001 * TRACK_TOL]), window=(15, 20))
    assert above.tracked is False
    assert above.exit_code == EXIT_UNTRACKED
    assert "did NOT track its command" in above.summary()
    explored = judge("ok", z, z, window_rms=np.array([0.0, 1.0]), explore=True)
    assert (explored.tracked, explored.exit_code) == (False, EXIT_OK)
    assert "did NOT track" in explored.summary()


def test_a_stopped_run_is_not_judged_on_tracking():
    z = np.zeros(2)
    v = judge("phi_v_limit", z, z, window_rms=np.array([1.0, 1.0]))
    assert v.tracked is None
    assert v.exit_code == EXIT_LIMIT
    assert "track" not in v.summary()


def test_an_explicit_criterion_replaces_the_default_one():
    fe = np.array([0.001, 0.002])
    rms = np.array([0.5, 0.5])
    untracked = np.array([0.5, 0.5])
    # met: exit 0 although the default criterion is not
    v = judge("ok", fe, rms, require_final=0.005, window_rms=untracked)
    assert v.exit_code == EXIT_OK
    assert v.reason == "criterion met"
    # missed: exit 6, not 7
    v = judge("ok", fe, rms, require_rms=0.1, window_rms=np.zeros(2))
    assert v.exit_code == EXIT_CRITERION


def test_a_better_tracking_never_gives_a_worse_code():
    # the exit code is monotone in the error: lowering the window's RMS error
    # never turns a pass into a failure
    z = np.zeros(2)
    levels = np.geomspace(1e-6, 1.0, 60)
    codes = [judge("ok", z, z, window_rms=np.array([e, e / 2])).exit_code for e in levels]
    passed = [c == EXIT_OK for c in codes]
    assert passed == sorted(passed, reverse=True)
    assert passed[0]
    assert not passed[-1]
