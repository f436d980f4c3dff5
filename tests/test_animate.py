"""Animation: arm geometry, frame times, GIF frames and size, MP4, one-line errors."""

import math
import sys

import numpy as np
import pytest
from PIL import Image

from drrs import animate
from drrs.cli import main
from drrs.commands import Step
from drrs.errors import ConfigError
from drrs.params import preset
from drrs.simulation import simulate


@pytest.fixture(scope="module")
def run_csv(tmp_path_factory):
    res = simulate(preset("paper"), controller="oracle", command=Step([0.5, -0.5]), duration=2.0)
    path = tmp_path_factory.mktemp("anim") / "run.csv"
    res.to_csv(path)
    return path


def test_arm_frame_matches_the_model():
    for pv, ph in [(0.0, 0.0), (0.4, -1.2), (-0.9, 2.5)]:
        f = animate.arm_frame(pv, ph)
        np.testing.assert_allclose(f.T @ f, np.eye(3), atol=1e-12)
        assert np.linalg.det(f) == pytest.approx(1.0)
        # i_B = cos(phi_v) i_C + sin(phi_v) k_C is horizontal, along the yaw heading
        i_b = math.cos(pv) * f[:, 0] + math.sin(pv) * f[:, 2]
        np.testing.assert_allclose(i_b, [math.cos(ph), math.sin(ph), 0.0], atol=1e-12)
        # the pitch axis j_C stays horizontal
        assert abs(f[2, 1]) < 1e-12


def test_rotors_and_thrusts():
    p = preset("paper")
    pose = animate.arm_pose(0.0, 0.0, [2.0, -1.0], p, omega_scale=2.0)
    np.testing.assert_allclose(pose.rotor, [[-p.ell, 0, 0], [p.ell, 0, 0]], atol=1e-12)
    b = p.beta_a
    np.testing.assert_allclose(pose.axis[0], [0, -math.sin(b), math.cos(b)], atol=1e-12)
    # thrust ~ w|w|: the fastest rotor draws 0.8 ell, a negative speed points backwards
    assert np.linalg.norm(pose.thrust[0]) == pytest.approx(0.8 * p.ell)
    assert np.linalg.norm(pose.thrust[1]) == pytest.approx(0.2 * p.ell)
    assert pose.thrust[1] @ pose.axis[1] < 0


def test_frame_times():
    t = np.linspace(0.0, 2.0, 201)
    assert animate.frame_times(t, fps=10, duration=None, stride=None).size == 21
    assert animate.frame_times(t, fps=10, duration=0.5, stride=None).size == 6
    st = animate.frame_times(t, fps=10, duration=None, stride=50)
    np.testing.assert_allclose(st, [0.0, 0.5, 1.0, 1.5, 2.0])
    with pytest.raises(ConfigError, match="not both"):
        animate.frame_times(t, fps=10, duration=1.0, stride=2)
    with pytest.raises(ConfigError, match="exceed"):
        animate.frame_times(t, fps=10, duration=1e4, stride=None)
    with pytest.raises(ConfigError, match="fps"):
        animate.frame_times(t, fps=0, duration=None, stride=None)


def test_gif_frames_and_size(tmp_path, run_csv, capsys):
    out = tmp_path / "arm.gif"
    code = main(
        ["animate", str(run_csv), "--out", str(out), "--fps", "4", "--duration", "1", "--dpi", "40"]
    )
    assert code == 0
    with Image.open(out) as im:
        assert im.size == (360, 180)
        assert im.n_frames == 5
        im.seek(2)
        frame = np.asarray(im.convert("RGB"))
    assert frame.std() > 5  # something is drawn
    assert "5 frames" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["arm.gif"]


def test_gif_by_stride_with_geometry_override(tmp_path, run_csv):
    out = tmp_path / "arm.gif"
    args = ["animate", str(run_csv), "--out", str(out), "--stride", "100", "--dpi", "30"]
    assert main([*args, "--set", "beta_a=pi/3", "--set", "ell=0.5"]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 3
        assert im.size == (270, 135)


def test_mp4(tmp_path, run_csv):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "arm.mp4"
    args = ["animate", str(run_csv), "--out", str(out), "--fps", "5", "--duration", "0.6"]
    assert main(args) == 0
    assert out.read_bytes()[4:8] == b"ftyp"


def test_mp4_without_ffmpeg_is_one_line(tmp_path, run_csv, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    out = tmp_path / "arm.mp4"
    assert main(["animate", str(run_csv), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "imageio-ffmpeg" in err
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--out", "x.avi"], "give a file ending in .gif or .mp4"),
        (["--out", "x.gif", "--fps", "0"], "--fps 0"),
        (["--out", "x.gif", "--set", "mass=1"], "unknown parameter"),
        (["--out", "x.gif", "--set", "beta_b=pi/4"], "singular rotor geometry"),
    ],
)
def test_bad_options_are_one_line(tmp_path, run_csv, capsys, monkeypatch, extra, needle):
    monkeypatch.chdir(tmp_path)
    assert main(["animate", str(run_csv), *extra]) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_missing_or_wrong_input(tmp_path, capsys):
    assert main(["animate", str(tmp_path / "none.csv"), "--out", str(tmp_path / "a.gif")]) == 2
    assert "does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n")
    assert main(["animate", str(bad), "--out", str(tmp_path / "a.gif")]) == 2
    assert "missing column" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_recording_metadata_gives_the_geometry(tmp_path):
    from drrs.runio import Run

    run = Run(t=np.array([0.0, 1.0]), phi=np.zeros((2, 2)), meta={"preset": "quanser_aero2",
              "sets": {"ell": 0.2}})  # fmt: skip
    p = animate.geometry_for(run, None, {})
    assert p.ell == 0.2
    assert p.beta_b == pytest.approx(math.pi / 2)
    assert animate.geometry_for(run, "paper", {}).ell == preset("paper").ell
