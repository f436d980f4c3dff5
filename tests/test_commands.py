import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import drrs
from drrs.commands import FunctionCommand, Harmonic, SampledCommand, Step, Steps, parse_command
from drrs.errors import CommandError
from drrs.simulation import check_command


def test_paper_harmonic():
    h = drrs.Harmonic()
    for t in (0.0, 1.3, 7.0):
        np.testing.assert_allclose(
            h.r(t), math.pi / 4 * np.array([math.sin(t / 2), math.cos(t / 2)])
        )
        np.testing.assert_allclose(
            h.dr(t), math.pi / 8 * np.array([math.cos(t / 2), -math.sin(t / 2)]), atol=1e-15
        )
        np.testing.assert_allclose(h.ddr(t), -h.r(t) / 4, atol=1e-15)


def test_function_command_differences_match_derivatives():
    f = drrs.FunctionCommand(lambda t: [0.3 * math.sin(2 * t), 0.1 * t * t])
    for t in (0.5, 2.0):
        np.testing.assert_allclose(f.dr(t), [0.6 * math.cos(2 * t), 0.2 * t], atol=1e-7)
        np.testing.assert_allclose(f.ddr(t), [-1.2 * math.sin(2 * t), 0.2], atol=1e-4)


def test_sampled_command_reproduces_a_line(tmp_path):
    path = tmp_path / "cmd.csv"
    t = np.linspace(0, 10, 11)
    path.write_text("t,r_v,r_h\n" + "\n".join(f"{a},{0.02 * a},{-0.05 * a + 0.1}" for a in t))
    c = parse_command(f"csv:{path}")
    np.testing.assert_allclose(c.r(3.3), [0.066, -0.065], atol=1e-12)
    np.testing.assert_allclose(c.dr(3.3), [0.02, -0.05], atol=1e-12)
    np.testing.assert_allclose(c.ddr(3.3), [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(c.r(20.0), [0.2, -0.4], atol=1e-12)  # holds the last value


@pytest.mark.parametrize(
    "text", ["step:1", "step:a,b", "stp:1,2", "harmonic:x", "csv:", "", "step:1,2,3"]
)
def test_malformed_commands(text):
    with pytest.raises(CommandError, match=r"malformed command|does not exist"):
        parse_command(text)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("harmonic:0.1,-1", "frequency must be positive and finite, got -1.0"),
        ("harmonic:0,0", "frequency must be positive"),
        ("steps:0:0,0;0:1,1", "switch times must be strictly increasing"),
    ],
)
def test_a_command_its_own_checks_refuse_is_named_in_the_message(text, needle):
    with pytest.raises(CommandError, match=rf"^malformed command '{re.escape(text)}': .*{needle}"):
        parse_command(text)


def test_bad_csv(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("t,r_v,r_h\n0,0,0\n1,zero,0\n")
    with pytest.raises(CommandError, match=r"bad\.csv:3"):
        parse_command(f"csv:{p}")
    p.write_text("0,0,0\n0,1,0\n")
    with pytest.raises(CommandError, match=r"bad\.csv:2: time 0 s does not come after"):
        parse_command(f"csv:{p}")
    p.write_text("0,0,0\n2,0,0\n1,0,0\n")
    with pytest.raises(CommandError, match=r"bad\.csv:3: .*sort the rows by time"):
        parse_command(f"csv:{p}")
    p.write_text("0,0,0\n1,nan,0\n")
    with pytest.raises(CommandError, match=r"bad\.csv:2: t,r_v,r_h must be finite"):
        parse_command(f"csv:{p}")
    p.write_text("t,r_v,r_h\n0,0,0\n")
    with pytest.raises(CommandError, match="needs at least two rows"):
        parse_command(f"csv:{p}")
    # each message says the file is the command's (a run's CSV given as csv:)
    for text in ("t,r_v,r_h\n0,0,0\n1,zero,0\n", "t,phi_v,phi_h,dphi_v\n0,0,0,0\n", "0,0,0\n"):
        p.write_text(text)
        with pytest.raises(CommandError, match=rf"^command file {re.escape(str(p))}[:]"):
            parse_command(f"csv:{p}")


def test_step_validation():
    with pytest.raises(CommandError, match="finite"):
        drrs.Step([float("nan"), 0.0])
    assert parse_command("step:0.5,-1").r(3.0).tolist() == [0.5, -1.0]


@pytest.mark.parametrize(
    ("phase", "duration", "t_peak", "r_peak"),
    [
        # first crest of sin(2 t + p) at t = (pi/2 - p + k pi) / 2 for the first k giving t >= 0
        (0.3, 10.0, (math.pi / 2 - 0.3) / 2, 1.0),
        (-2.0, 10.0, (math.pi / 2 + 2.0 - math.pi) / 2, -1.0),
        (4.0, 10.0, (math.pi / 2 - 4.0 + math.pi) / 2, -1.0),
        # no crest before the end: the larger end value
        (0.3, 0.5, 0.5, math.sin(1.3)),
        (1.8, 0.1, 0.0, math.sin(1.8)),
    ],
)
def test_harmonic_pitch_peak_closed_form(phase, duration, t_peak, r_peak):
    h = Harmonic(amplitude=(1.0, 0.5), frequency=2.0, phase=(phase, 0.0))
    t, r = h.pitch_peak(duration)
    assert t == pytest.approx(t_peak, abs=1e-12)
    assert r == pytest.approx(r_peak, abs=1e-12)
    # no sample of r_v on the interval exceeds it
    ts = np.linspace(0.0, duration, 100001)
    assert np.max(np.abs(h.r_many(ts)[:, 0])) <= abs(r) + 1e-12


def test_r_many_equals_r():
    ts = np.linspace(0.0, 7.0, 29)
    for cmd in (Step([0.2, -0.4]), Harmonic(), FunctionCommand(lambda t: [0.1 * t, math.cos(t)])):
        np.testing.assert_allclose(cmd.r_many(ts), np.array([cmd.r(t) for t in ts]), rtol=1e-15)


def test_exact_peak_refuses_a_harmonic_the_samples_would_miss():
    # amplitude just past the 80 deg limit, crest between the 2001 samples of [0, 20] s
    amp = math.radians(80.0) * (1 + 1e-7)
    h = Harmonic(amplitude=(amp, 0.0), frequency=0.5, phase=(0.001, 0.0))
    with pytest.raises(CommandError, match="phi_v limit"):
        drrs.simulate(drrs.preset("paper"), controller="oracle", command=h, duration=20.0)


# --- piecewise-constant commands and interpolated samples ------------------------------


def test_steps_closed_form():
    c = parse_command("steps:0:0.3,1.0;5:-pi/8,0.5;12.5:0,0")
    assert isinstance(c, Steps)
    assert c.times == (0.0, 5.0, 12.5)
    a, b, z = (0.3, 1.0), (-math.pi / 8, 0.5), (0, 0)
    cases = [(0.0, a), (4.999, a), (5.0, b), (12.4, b), (12.5, z), (1e6, z), (-1.0, a)]
    for t, want in cases:
        np.testing.assert_array_equal(c.r(t), want)
        np.testing.assert_array_equal(c.dr(t), [0, 0])
        np.testing.assert_array_equal(c.ddr(t), [0, 0])
    ts = np.array([t for t, _ in cases])
    np.testing.assert_array_equal(c.r_many(ts), [c.r(t) for t in ts])
    assert c.constant  # the integral servo follows it, plateau by plateau
    assert c.pitch_peak(4.0) == (0.0, 0.3)
    assert c.pitch_peak(20.0) == (5.0, -math.pi / 8)
    assert c.describe() == "steps 0 s: [0.3, 1]; 5 s: [-0.3927, 0.5]; 12.5 s: [0, 0] rad"


def test_steps_pitch_peak_is_exact_for_the_limit_check():
    c = Steps([0.0, 10.0], [[0.1, 0.0], [1.45, 0.0]])
    check_command(c, 9.99, math.radians(80))  # the big step comes after the run
    with pytest.raises(CommandError, match=r"command pitch 83.1 deg at t=10 s"):
        check_command(c, 10.0, math.radians(80))


@pytest.mark.parametrize(
    "text",
    ["steps:", "steps:1:0.3,0", "steps:0:0.3", "steps:0:0,0;0:1,1", "steps:0:0,0;3:1,1;2:0,0",
     "steps:0;1,1", "steps:0:a,b", "steps:x:0,0", "steps:0:0,0;inf:1,1"],
)  # fmt: skip
def test_malformed_steps(text):
    with pytest.raises(CommandError):
        parse_command(text)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("steps:", "no switches"),
        ("steps", "no switches"),
        (" steps: ; ", "no switches"),
        ("steps:0,0", "switch 1 '0,0' has no ':' after its time"),
        ("steps::0.3,1", "switch 1 ':0.3,1' has no time before ':'"),
        ("steps:0:0.3 1.0", "needs two angles RV,RH separated by a comma, got 1 value;"),
        ("steps:0:0.3", "needs two angles RV,RH separated by a comma, got 1 value;"),
        ("steps:0:0,0;2:1,1,1", "switch 2 '2:1,1,1' needs two angles"),
        ("steps:0:0,0;2:1,", "switch 2 '2:1,' needs two angles"),
        ("steps:0:nan,0", "switch 1 '0:nan,0': angle=nan is not finite"),
        ("steps:0:0,0;inf:1,1", "switch 2 'inf:1,1': time=inf is not finite"),
        ("steps:0:0,0;1e300:1,1", "time=1e300 is not finite or too large"),
        ("steps:0:0,0;x:1,1", "switch 2 'x:1,1': time: 'x' is not a number"),
        ("steps:0:0,0;3:1,1;2:0,0", "strictly increasing, got [0, 3, 2] s; list the switches"),
        ("steps:0:0,0;0:1,1", "strictly increasing, got [0, 0] s"),
        ("steps:5:0,0;0:1,1", "strictly increasing, got [5, 0] s"),
        ("steps:1:0.3,0", "first switch time must be 0 (got 1 s); start with 0:RV,RH"),
        ("steps:-1:0.3,0", "first switch time must be 0 (got -1 s)"),
    ],
)
def test_malformed_steps_say_what_is_wrong_and_how_to_write_it(text, needle):
    with pytest.raises(CommandError) as info:
        parse_command(text)
    msg = str(info.value)
    assert needle in msg
    assert "\n" not in msg
    if needle.startswith(("switch ", "no switches", "needs two")) and "not" not in needle:
        assert "e.g. steps:0:0.3,1.0;5:0,0" in msg  # a syntax error shows the syntax


def test_steps_constructor_checks_like_the_parser():
    with pytest.raises(CommandError, match="as many values as switch times, got 2 and 1"):
        Steps([0.0, 1.0], [[0.1, 0.2]])
    with pytest.raises(CommandError, match="steps value must be finite"):
        Steps([0.0], [[math.inf, 0.0]])
    with pytest.raises(CommandError, match="steps value must be two numbers"):
        Steps([0.0], [[0.1, 0.2, 0.3]])
    with pytest.raises(CommandError, match="first switch time must be 0"):
        Steps([0.5], [[0.1, 0.2]])
    # a trailing ';' is allowed; spaces around the numbers too
    assert parse_command("steps: 0 : 0.1 , pi/8 ; 2 : 0,0 ;") == Steps(
        [0.0, 2.0], [[0.1, math.pi / 8], [0.0, 0.0]]
    )


def test_steps_past_the_pitch_limit_are_refused_only_if_reached():
    c = parse_command("steps:0:0,0;3:1.5,0")  # 1.5 rad = 85.9 deg from t = 3 s
    check_command(c, 2.9, math.radians(80))
    with pytest.raises(CommandError, match=r"command pitch 85.9 deg at t=3 s reaches the phi_v"):
        check_command(c, 3.0, math.radians(80))
    with pytest.raises(CommandError, match=r"command pitch -85.9 deg at t=0 s"):
        check_command(parse_command("steps:0:-1.5,0;1:0,0"), 0.5, math.radians(80))


def test_a_single_plateau_is_a_step():
    p = drrs.preset("paper")
    kw = {"controller": "oracle", "duration": 3.0, "dt": 2e-3, "output_dt": 0.1,
          "engine": "reference"}  # fmt: skip
    a = drrs.simulate(p, command=Steps([0.0], [[0.3, -0.2]]), **kw)
    b = drrs.simulate(p, command=Step([0.3, -0.2]), **kw)
    np.testing.assert_array_equal(a.x, b.x)


def test_the_servo_follows_each_plateau():
    p = drrs.preset("paper")
    c = Steps([0.0, 6.0], [[0.3, 0.5], [-0.2, -0.4]])
    res = drrs.simulate(p, controller="oracle", command=c, duration=12.0, dt=5e-3,
                        output_dt=0.05)  # fmt: skip
    at = {round(t, 2): i for i, t in enumerate(res.t)}
    np.testing.assert_allclose(res.x[at[5.95], :2], [0.3, 0.5], atol=5e-3)
    np.testing.assert_allclose(res.x[-1, :2], [-0.2, -0.4], atol=5e-3)


def test_sampled_command_interpolations_closed_form():
    t = [0.0, 1.0, 3.0]
    r = [[0.0, 1.0], [0.5, 1.0], [0.5, -1.0]]
    lin = SampledCommand(t, r, interp="linear")
    np.testing.assert_allclose(lin.r(0.5), [0.25, 1.0])
    np.testing.assert_allclose(lin.r(2.0), [0.5, 0.0])
    np.testing.assert_allclose(lin.dr(0.5), [0.5, 0.0])
    np.testing.assert_allclose(lin.dr(2.0), [0.0, -1.0])
    np.testing.assert_allclose(lin.ddr(2.0), [0.0, 0.0])
    np.testing.assert_allclose(lin.r(9.0), [0.5, -1.0])
    np.testing.assert_allclose(lin.dr(9.0), [0.0, 0.0])
    np.testing.assert_allclose(lin.r_many([0.5, 2.0, 9.0]), [lin.r(0.5), lin.r(2.0), lin.r(9.0)])
    assert not lin.constant
    prev = SampledCommand(t, r, interp="previous")
    np.testing.assert_allclose(prev.r(0.999), [0.0, 1.0])
    np.testing.assert_allclose(prev.r(1.0), [0.5, 1.0])
    np.testing.assert_allclose(prev.r(2.9), [0.5, 1.0])
    np.testing.assert_allclose(prev.r(3.5), [0.5, -1.0])
    np.testing.assert_allclose(prev.dr(2.0), [0.0, 0.0])
    assert prev.constant
    np.testing.assert_allclose(prev.r_many([0.999, 1.0, 3.5]), [[0, 1], [0.5, 1], [0.5, -1]])
    assert lin.pitch_peak(0.5) == (0.5, 0.25)
    assert lin.pitch_peak(10.0) == (1.0, 0.5)
    assert prev.pitch_peak(0.5) == (0.0, 0.0)
    with pytest.raises(CommandError, match="interp='spline'"):
        SampledCommand(t, r, interp="spline")


def test_csv_command_defaults_to_linear_which_does_not_overshoot(tmp_path):
    path = tmp_path / "plateaus.csv"
    rows = [(0, 0, 0), (1, 0, 0), (1.01, 0.5, 0), (3, 0.5, 0), (3.01, 0, 0), (5, 0, 0)]
    path.write_text("t,r_v,r_h\n" + "".join(f"{a},{b},{c}\n" for a, b, c in rows))
    ts = np.linspace(0, 5, 2001)
    lin = parse_command(f"csv:{path}")
    assert lin.describe().endswith("(linear)")
    assert np.max(lin.r_many(ts)[:, 0]) == pytest.approx(0.5)
    assert np.min(lin.r_many(ts)[:, 0]) == pytest.approx(0.0)
    cubic = parse_command(f"csv:{path}", interp="cubic")
    assert np.max(cubic.r_many(ts)[:, 0]) > 0.52  # the natural spline overshoots a plateau
    prev = parse_command(f"csv:{path}", interp="previous")
    assert set(np.round(prev.r_many(ts)[:, 0], 12)) == {0.0, 0.5}


def test_linear_and_previous_at_hand_chosen_points():
    # r_v through (0, 1), (2, 3), (5, -3): slopes 1 and -2; r_h constant 0.5
    c = SampledCommand([0.0, 2.0, 5.0], [[1.0, 0.5], [3.0, 0.5], [-3.0, 0.5]], interp="linear")
    ts = [0.0, 1.0, 2.0, 3.5, 4.5, 5.0, 6.0, -1.0]
    want_r = [1.0, 2.0, 3.0, 0.0, -2.0, -3.0, -3.0, 1.0]
    want_dr = [1.0, 1.0, -2.0, -2.0, -2.0, -2.0, 0.0, 0.0]  # at a sample: the next segment's
    for t, r, dr in zip(ts, want_r, want_dr, strict=True):
        np.testing.assert_allclose(c.r(t), [r, 0.5], atol=1e-15)
        np.testing.assert_allclose(c.dr(t), [dr, 0.0], atol=1e-15)
        np.testing.assert_array_equal(c.ddr(t), [0.0, 0.0])  # no acceleration, kinks included
    np.testing.assert_allclose(c.r_many(ts)[:, 0], want_r, atol=1e-15)
    np.testing.assert_allclose(c.dr_many(ts)[:, 0], want_dr, atol=1e-15)
    np.testing.assert_array_equal(c.ddr_many(ts), np.zeros((len(ts), 2)))
    z = SampledCommand([0.0, 2.0, 5.0], [[1.0, 0.5], [3.0, 0.5], [-3.0, 0.5]], interp="previous")
    for t, r in [(0.0, 1.0), (1.999, 1.0), (2.0, 3.0), (4.999, 3.0), (5.0, -3.0), (9.0, -3.0)]:
        np.testing.assert_array_equal(z.r(t), [r, 0.5])
        np.testing.assert_array_equal(z.dr(t), [0.0, 0.0])
        np.testing.assert_array_equal(z.ddr(t), [0.0, 0.0])


def _samples(draw):
    n = draw(st.integers(2, 8))
    gaps = draw(st.lists(st.floats(0.01, 5.0), min_size=n - 1, max_size=n - 1))
    t = np.concatenate([[draw(st.floats(0.0, 3.0))], np.cumsum(gaps)])
    t[1:] += t[0]
    r = np.array(draw(st.lists(st.tuples(st.floats(-1.3, 1.3), st.floats(-10, 10)),
                               min_size=n, max_size=n)))  # fmt: skip
    return t, r


@given(st.data())
def test_linear_never_leaves_its_neighbours_interval(data):
    t, r = _samples(data.draw)
    c = SampledCommand(t, r, interp="linear")
    q = np.array(data.draw(st.lists(st.floats(-1.0, float(t[-1]) + 1.0), min_size=1)))
    got = c.r_many(q)
    lo, hi = r.min(axis=0), r.max(axis=0)  # the hull of all the data
    assert np.all(got >= lo - 1e-12)
    assert np.all(got <= hi + 1e-12)
    # and, inside, between the two samples around each query
    j = np.clip(np.searchsorted(t, q, side="right") - 1, 0, t.size - 2)
    inside = (q >= t[0]) & (q <= t[-1])
    a, b = r[j], r[j + 1]
    assert np.all(got[inside] >= np.minimum(a, b)[inside] - 1e-12)
    assert np.all(got[inside] <= np.maximum(a, b)[inside] + 1e-12)
    np.testing.assert_allclose(got, [c.r(float(x)) for x in q], atol=1e-12)


@given(st.data())
def test_previous_is_the_last_sample_at_or_before_t(data):
    t, r = _samples(data.draw)
    c = SampledCommand(t, r, interp="previous")
    assert c.constant  # followed by the integral servo
    for x in data.draw(st.lists(st.floats(-1.0, float(t[-1]) + 1.0), min_size=1, max_size=5)):
        before = np.nonzero(t <= x)[0]
        want = r[before[-1]] if before.size else r[0]
        np.testing.assert_array_equal(c.r(x), want)
        np.testing.assert_array_equal(c.r_many([x])[0], want)
        np.testing.assert_array_equal(c.dr(x), [0.0, 0.0])


def test_cubic_is_the_natural_spline():
    # Through (0, 0), (1, 1), (2, 0) the natural spline has S''(0) = S''(2) = 0 and
    # 4 S''(1) = 6 ((0 - 1) - (1 - 0)), so S''(1) = -3 and S(t) = -t^3/2 + 3t/2 on [0, 1].
    c = SampledCommand([0.0, 1.0, 2.0], [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]], interp="cubic")
    assert c.r(0.5)[0] == pytest.approx(-(0.5**3) / 2 + 1.5 * 0.5, abs=1e-14)
    assert c.r(1.5)[0] == pytest.approx(0.6875, abs=1e-14)  # symmetric
    assert c.dr(0.0)[0] == pytest.approx(1.5, abs=1e-14)
    assert c.ddr(1.0)[0] == pytest.approx(-3.0, abs=1e-13)
    assert c.ddr(0.0)[0] == pytest.approx(0.0, abs=1e-14)
    assert c.ddr(2.0)[0] == pytest.approx(0.0, abs=1e-14)
    # The natural spline reproduces exactly the data of a cubic whose second derivative
    # vanishes at both ends; p'' being linear, that cubic is a straight line.
    t = np.linspace(-1.0, 4.0, 7)
    line = SampledCommand(t, np.column_stack([0.3 * t - 0.1, -2.0 * t]), interp="cubic")
    q = np.linspace(-1.0, 4.0, 41)
    np.testing.assert_allclose(line.r_many(q), np.column_stack([0.3 * q - 0.1, -2.0 * q]),
                               atol=1e-13)  # fmt: skip
    np.testing.assert_allclose(line.dr_many(q), np.tile([0.3, -2.0], (q.size, 1)), atol=1e-12)


def test_the_python_constructor_and_from_csv_take_interp(tmp_path):
    path = tmp_path / "c.csv"
    path.write_text("0,0,0\n1,1,2\n")
    for interp in ("previous", "linear", "cubic"):
        c = SampledCommand.from_csv(path, interp=interp)
        assert c.interp == interp
        assert c.describe() == f"samples from c.csv ({interp})"
        assert c.constant == (interp == "previous")
    assert SampledCommand.from_csv(path).interp == "linear"
    assert SampledCommand([0, 1], [[0, 0], [1, 1]]).interp == "cubic"  # the constructor's
    with pytest.raises(CommandError, match="choose one of previous, linear, cubic"):
        parse_command(f"csv:{path}", interp="nearest")


def test_step_accepts_pi_expressions():
    assert parse_command("step:pi/4,-pi/3") == Step([math.pi / 4, -math.pi / 3])
    with pytest.raises(CommandError, match="malformed command"):
        parse_command("step:9**9,0")
