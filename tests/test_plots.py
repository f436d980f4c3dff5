"""Figures: panels, scales, titles and notes; drrs plot on run files and its errors."""

import dataclasses
import math

import numpy as np
import pytest
from PIL import Image

from drrs import plots
from drrs.cli import main
from drrs.commands import Harmonic, Step
from drrs.params import preset
from drrs.plots.style import _plt
from drrs.rig.recorder import RECORD_COLUMNS, Recorder
from drrs.runio import read_run
from drrs.simulation import simulate


@pytest.fixture(scope="module")
def step_run():
    return simulate(preset("paper"), controller="paper", command=Step(), duration=2.0)


@pytest.fixture(scope="module")
def harmonic_run():
    return simulate(preset("paper"), controller="paper", command=Harmonic(), duration=2.0)


def _names(folder):
    """Files in ``folder``, without the run descriptions ``*.csv.json`` beside CSVs."""
    return sorted(p.name for p in folder.iterdir() if not p.name.endswith(".csv.json"))


def _size(path):
    with Image.open(path) as im:
        return im.size


def _scaled(res, factor):
    return dataclasses.replace(res, omega=res.omega * factor)


def _texts(fig):
    out = [fig._suptitle.get_text() if fig._suptitle else ""]
    out += [t.get_text() for t in fig.texts]
    for ax in fig.axes:
        out += [ax.get_title(loc="left"), ax.get_ylabel()]
        leg = ax.get_legend()
        if leg:
            out += [t.get_text() for t in leg.get_texts()]
        out += [t.get_text() for t in ax.texts]
    return out


def test_response_has_error_panels_on_a_symlog_axis(harmonic_run):
    fig = plots.plot_response([("Table 1", harmonic_run)], title="Harmonic", plant="gimbal")
    assert len(fig.axes) == 6
    errs = [ax for ax in fig.axes if "error" in ax.get_title(loc="left")]
    assert len(errs) == 2
    assert all(ax.get_yscale() == "symlog" for ax in errs)
    title = fig._suptitle.get_text()
    assert "controller paper" in title
    assert "plant gimbal" in title
    _plt().close(fig)


def test_response_without_errors_keeps_the_four_panels(step_run):
    fig = plots.plot_response([("a", step_run)], errors=False)
    assert len(fig.axes) == 4
    _plt().close(fig)


def test_rotor_axis_is_symlog_when_traces_span_decades(step_run):
    runs = [(f"x{a}", _scaled(step_run, a)) for a in (1.0, 1 / 30)]
    fig = plots.plot_response(runs)
    rot = [ax for ax in fig.axes if "rotor" in ax.get_title(loc="left")]
    assert [ax.get_yscale() for ax in rot] == ["symlog", "symlog"]
    assert "symlog axis" in rot[0].get_title(loc="left")
    _plt().close(fig)
    assert plots.rotor_scale_for([np.array([1.0, -2.0, 1.5])]) == "linear"
    fig = plots.plot_response([("one", step_run)], rotor_scale="linear")
    rot = [ax for ax in fig.axes if "rotor" in ax.get_title(loc="left")]
    assert rot[0].get_yscale() == "linear"
    _plt().close(fig)


def test_estimates_use_one_notation(step_run):
    fig = plots.plot_estimates(step_run, title="Step", plant="paper")
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert [lab.split(" ")[0] for lab in labels] == list(plots.THETA_LABELS)
    assert all(r"\hat\Theta_" in lab and "(1," not in lab for lab in labels)
    assert "plant paper" in fig._suptitle.get_text()
    _plt().close(fig)


def test_sweep_figures_carry_the_scaling_note(step_run):
    note = plots.figure_note("sweep_inertia")
    assert note == plots.figure_note("sweep_motor")
    assert "x0.5" in note
    assert plots.figure_note("step_response") == ""
    fig = plots.plot_response([("a", step_run)], note=note)
    assert note in _texts(fig)
    _plt().close(fig)


def test_comparison_names_every_controller():
    p = preset("paper")
    results = {
        c: simulate(p, controller=c, command=Step([0.3, 0.2]), duration=1.0)
        for c in ("paper", "oracle", "robust")
    }
    fig = plots.plot_comparison(results, title="Step 0.3, 0.2", plant="gimbal")
    assert len(fig.axes) == 8
    title = fig._suptitle.get_text()
    assert "paper, oracle, robust" in title
    assert any("exact" in t and "oracle" in t for t in _texts(fig))
    _plt().close(fig)


def _report():
    statuses = [
        ("ok", True), ("ok", True),  # success
        ("nonfinite", False), ("ok", True),
        ("ok", True), ("phi_v_limit", False),
        ("ok", False), ("ok", True),  # error too large
    ]  # fmt: skip
    betas = [(0.5, -0.5), (1.0, -1.5), (2.0, 0.3), (-1.0, 1.0)]
    runs = []
    for i, (ba, bb) in enumerate(betas):
        for j, kind in enumerate(("step", "harmonic")):
            st, ok = statuses[2 * i + j]
            runs.append(
                {
                    "index": i,
                    "command": kind,
                    "plant": {"beta_a": ba, "beta_b": bb},
                    "status": st,
                    "success": ok,
                }
            )
    plant_ok = [runs[2 * i]["success"] and runs[2 * i + 1]["success"] for i in range(4)]
    return {
        "controller": "robust",
        "n": 4,
        "runs": runs,
        "plant_success": plant_ok,
        "success_rate": sum(plant_ok) / 4,
        "ci95": [0.05, 0.7],
    }


def test_montecarlo_map_shades_the_band_and_marks_reasons(tmp_path):
    rep = _report()
    assert [plots.plant_failure_reason(rep["runs"][2 * i : 2 * i + 2]) for i in range(4)] == [
        None, "nonfinite", "phi_v_limit", "error",
    ]  # fmt: skip
    fig = plots.plot_montecarlo(rep, plant="gimbal")
    texts = " | ".join(_texts(fig))
    assert "excluded: |sin(beta_a - beta_b)| < 0.25" in texts
    for needle in ("nonfinite", "phi_v_limit", "error too large", "success (1)"):
        assert needle in texts
    assert "controller robust" in texts
    assert "plant gimbal" in texts
    out = tmp_path / "mc.png"
    plots.save(fig, out)
    assert _size(out) == (round(7.8 * 110), round(5.6 * 110))


def test_save_writes_svg_by_suffix(tmp_path, step_run):
    out = tmp_path / "f.svg"
    plots.save(plots.plot_estimates(step_run), out)
    assert out.read_text()[:200].lstrip().startswith("<?xml")


def test_drrs_plot_of_a_simulate_csv(tmp_path, capsys, harmonic_run):
    csv = tmp_path / "run.csv"
    harmonic_run.to_csv(csv)
    out = tmp_path / "fig" / "run.png"
    assert main(["plot", str(csv), "--command", "harmonic", "--out", str(out)]) == 0
    run = read_run(csv)  # the description beside the CSV names plant and controller
    assert (run.controller, run.plant) == ("paper", harmonic_run.plant)
    assert run.theta_true is not None
    # five rows of panels: angles, errors, rates, rotors, estimates
    assert _size(out) == (11 * 110, round((2.6 * 5 + 0.6) * 110))
    out2 = tmp_path / "noref.png"
    assert main(["plot", str(csv), "--out", str(out2), "--dpi", "50"]) == 0
    assert _size(out2) == (11 * 50, round((2.6 * 4 + 0.6) * 50))
    assert _names(tmp_path) == ["fig", "noref.png", "run.csv"]


@pytest.mark.parametrize(
    ("title", "drawn"),
    [("$x^$", r"\$x^\$"), ("$$", r"\$\$"), ("a $x^2$ b", "a $x^2$ b"), ("5$", "5$")],
)
def test_a_title_with_malformed_mathtext_is_drawn_as_written(tmp_path, step_run, title, drawn):
    # Matplotlib fails to draw a line with a malformed $...$; valid mathtext stays math
    assert plots.describe_title(title) == drawn
    assert plots.describe_title("run", plant=title) == f"run\nplant {drawn}"
    csv, out = tmp_path / "run.csv", tmp_path / "f.png"
    step_run.to_csv(csv)
    assert main(["plot", str(csv), "--title", title, "--plant", title, "--out", str(out)]) == 0
    assert _size(out)[0] > 0


def _recording(path, n=50):
    meta = {"preset": "quanser_aero2", "sets": {}, "command_spec": "step:0.3,1.0", "rate": 500.0}
    with Recorder(path, meta) as rec:
        for k in range(n):
            t = k / 500
            rec.append([k, t, t, 0.3 * t, t, 0.0, 0.0, 10.0 * math.sin(t), 5.0, 0.0, 0.0])
        rec.close("completed")


def test_drrs_plot_of_a_recording(tmp_path):
    rec = tmp_path / "rec.csv"
    _recording(rec)
    run = read_run(rec)
    assert run.kind == "recording"
    assert run.r is not None
    np.testing.assert_allclose(run.r[-1], [0.3, 1.0])
    assert run.theta_hat is None
    out = tmp_path / "rec.png"
    assert main(["plot", str(rec), "--out", str(out)]) == 0
    # four rows: angles, errors, rates, rotor commands (a recording has no estimates)
    assert _size(out) == (11 * 110, round((2.6 * 4 + 0.6) * 110))
    assert len(RECORD_COLUMNS) == 11


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (None, "does not exist"),
        ("a,b,c\n1,2,3\n", "missing column(s) t, phi_v, phi_h"),
        ("t,phi_v,phi_h\n0,0,0\n0.1,x,0\n", ":3: malformed number"),
        ("t,phi_v,phi_h\n0,0,0\n0.1,0\n", ":3: 2 values for 3 columns"),
        ("t,phi_v,phi_h\n0,0,0\n0,0,0\n", "times must increase"),
        ("t,phi_v,phi_h\n", "no rows"),
        ("t,phi_v,phi_h\n0,nan,0\n", "not finite"),
        ("# drrs-recording {}\nk,t\n", "column line"),
    ],
)
def test_drrs_plot_refuses_bad_input_in_one_line(tmp_path, capsys, content, needle):
    src = tmp_path / "in.csv"
    if content is not None:
        src.write_text(content)
    out = tmp_path / "out.png"
    assert main(["plot", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert err.count("\n") == 1
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == (["in.csv"] if content is not None else [])


@pytest.mark.parametrize(("out", "needle"), [("dir", "is a folder"), ("f.jpg", ".png, .svg, .pdf")])
def test_drrs_plot_refuses_bad_outputs(tmp_path, capsys, step_run, out, needle):
    csv = tmp_path / "run.csv"
    step_run.to_csv(csv)
    (tmp_path / "dir").mkdir()
    assert main(["plot", str(csv), "--out", str(tmp_path / out)]) == 2
    assert needle in capsys.readouterr().err
    assert _names(tmp_path) == ["dir", "run.csv"]


def test_bad_command_is_one_line(tmp_path, capsys, step_run):
    csv = tmp_path / "run.csv"
    step_run.to_csv(csv)
    assert main(["plot", str(csv), "--command", "sine", "--out", str(tmp_path / "x.png")]) == 2
    assert "malformed command" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
