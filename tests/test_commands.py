import math

import numpy as np
import pytest

import drrs
from drrs.commands import parse_command
from drrs.errors import CommandError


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


def test_bad_csv(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("t,r_v,r_h\n0,0,0\n1,zero,0\n")
    with pytest.raises(CommandError, match=r"bad\.csv:3"):
        parse_command(f"csv:{p}")
    p.write_text("0,0,0\n0,1,0\n")
    with pytest.raises(CommandError, match="strictly increasing"):
        parse_command(f"csv:{p}")


def test_step_validation():
    with pytest.raises(CommandError, match="finite"):
        drrs.Step([float("nan"), 0.0])
    assert parse_command("step:0.5,-1").r(3.0).tolist() == [0.5, -1.0]
