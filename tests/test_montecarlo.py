"""The Monte-Carlo study: distribution, interval, determinism, command line."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import drrs.montecarlo
import drrs.montecarlo.runs
import drrs.montecarlo.study
from drrs.cli import main
from drrs.errors import ConfigError
from drrs.montecarlo import (
    MIN_GEOMETRY_SINE,
    plants_per_chunk,
    run_study,
    sample_draws,
    sample_plant,
    study_config,
    wilson_interval,
)
from drrs.store import ResultStore


def test_distribution_is_valid_and_spans_three_decades():
    rng = np.random.default_rng(123)
    plants = [sample_plant(rng) for _ in range(3000)]
    for p in plants:
        assert abs(math.sin(p.beta_a - p.beta_b)) >= MIN_GEOMETRY_SINE
        assert -math.pi <= p.beta_a < math.pi
        assert -math.pi <= p.beta_b < math.pi
    for name, lo, hi in (
        ("J1", 2e-6, 2.0),
        ("J2", 1e-3, 1.0),
        ("J3", 1e-3, 1.0),
        ("kf", 4e-6, 4e-3),
        ("ktau", 4e-7, 4e-4),
    ):
        v = np.array([getattr(p, name) for p in plants])
        assert np.all((v >= lo) & (v <= hi)), name
        assert math.log10(v.max() / v.min()) > 2.8, name  # three decades, up to sampling
    # log-uniform: the median of log10 kf sits at the middle of the range
    lk = np.log10([p.kf for p in plants])
    assert np.median(lk) == pytest.approx(math.log10(4e-6 * 4e-3) / 2, abs=0.1)


def test_draws_are_deterministic_and_prefix_stable():
    a = sample_draws(5, seed=3)
    b = sample_draws(8, seed=3)
    assert a == b[:5]
    assert sample_draws(5, seed=4) != a
    for d in a:
        assert abs(d.step[0]) <= math.pi / 4
        assert abs(d.step[1]) <= math.pi / 2
    with pytest.raises(ConfigError):
        sample_draws(0, seed=1)


def test_wilson_interval_closed_form():
    """Wilson bounds at k = 0 and k = n are 0, z^2/(n+z^2) and n/(n+z^2), 1."""
    z2 = 1.959963984540054**2
    lo, hi = wilson_interval(0, 10)
    assert lo == pytest.approx(0.0, abs=1e-12)
    assert hi == pytest.approx(z2 / (10 + z2), rel=1e-9)
    lo, hi = wilson_interval(10, 10)
    assert lo == pytest.approx(10 / (10 + z2), rel=1e-9)
    assert hi == pytest.approx(1.0)


def test_study_is_deterministic_and_worker_independent():
    r1 = run_study(controller="oracle", n=2, seed=11, jobs=1)
    r2 = run_study(controller="oracle", n=2, seed=11, jobs=2)
    assert json.dumps(r1, sort_keys=True) == json.dumps(r2, sort_keys=True)
    # the oracle is the exact IOL: it succeeds on every plant
    assert r1["success_rate"] == 1.0
    assert len(r1["runs"]) == 4
    assert [r["command"] for r in r1["runs"]] == ["step", "harmonic", "step", "harmonic"]
    for rec in r1["runs"]:
        assert rec["status"] == "ok"
        assert rec["theta2_relative_error"] == pytest.approx(0.0, abs=1e-12)


def test_cli_writes_json_and_png(tmp_path, capsys):
    out = tmp_path / "mc.json"
    argv = ["montecarlo", "--controller", "oracle", "--n", "1", "--seed", "2"]
    code = main([*argv, "--jobs", "1", "--quiet", "--out", str(out)])
    assert code == 0
    data = json.loads(out.read_text())
    assert data["n"] == 1
    assert data["success_rate"] == 1.0
    assert data["ci95"][0] <= 1.0 <= data["ci95"][1] + 1e-12
    png = out.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "success 1/1" in capsys.readouterr().err


def test_cli_refuses_bad_input(tmp_path):
    assert main(["montecarlo", "--controller", "nope", "--out", str(tmp_path / "a.json")]) == 2
    assert main(["montecarlo", "--controller", "oracle", "--out", str(tmp_path / "a.txt")]) == 2
    assert not list(tmp_path.iterdir())


def test_records_are_strict_json_with_none_for_undefined_values():
    """Failed runs (no settling time, stopped at the pitch limit) still store as JSON."""
    report = run_study(controller="paper", n=3, seed=0, jobs=1)
    text = json.dumps(report, allow_nan=False)
    assert "NaN" not in text
    assert "Infinity" not in text
    assert any(r["status"] == "phi_v_limit" for r in report["runs"])
    assert any(r["settling_time_2pct"] == [None, None] for r in report["runs"])
    for rec in report["runs"]:
        assert type(rec["success"]) is bool
        assert rec["t_end"] is None or math.isfinite(rec["t_end"])


def test_chunks_depend_on_n_only():
    assert plants_per_chunk(1) == 1
    assert plants_per_chunk(199) == 1
    assert plants_per_chunk(500) == 5
    assert plants_per_chunk(10_000) == drrs.montecarlo.MAX_PLANTS_PER_CHUNK
    a = study_config(controller="oracle", n=4, seed=1, dt=5e-3)
    assert set(a) >= {"controller", "n", "seed", "dt", "duration", "distribution"}
    assert a == study_config(controller="oracle", n=4, seed=1, dt=5e-3)
    assert a != study_config(controller="oracle", n=4, seed=2, dt=5e-3)


def test_interrupted_study_resumes_to_the_uninterrupted_report(tmp_path, monkeypatch, capsys):
    # Two plants per payload, so the store holds chunks, not single runs.
    monkeypatch.setattr(drrs.montecarlo.study, "plants_per_chunk", lambda n: 2)
    kwargs = {"controller": "oracle", "n": 6, "seed": 21, "dt": 5e-3}
    full = run_study(**kwargs, jobs=1)
    store = tmp_path / "mc.sqlite"
    # a process that dies (os._exit: no clean-up) while running plant 4 (the third chunk)
    script = textwrap.dedent(f"""
        import os
        import drrs.montecarlo.runs as runs
        import drrs.montecarlo.study as mc

        run_one = runs.run_one

        def dying(draw, *args):
            if draw.index == 4:
                os._exit(3)
            return run_one(draw, *args)

        runs.run_one = dying
        mc.plants_per_chunk = lambda n: 2
        mc.run_study(**{kwargs!r}, jobs=1, store={str(store)!r})
    """)
    proc = subprocess.run([sys.executable, "-c", script], check=False, capture_output=True)
    assert proc.returncode == 3, proc.stderr.decode()
    config = study_config(**kwargs)
    assert config["plants_per_chunk"] == 2
    with ResultStore(store, config) as st:
        assert st.done() == {0, 1}
    capsys.readouterr()
    resumed = run_study(**kwargs, jobs=2, store=store, progress=True)
    assert resumed == full
    assert resumed["runs"] == full["runs"]
    bar = capsys.readouterr().err.strip().splitlines()[-1]
    assert "12/12 runs" in bar
    assert "ETA" in bar
    with ResultStore(store, config) as st:
        assert len(st) == 3
    # resuming again runs nothing and gives the same report
    monkeypatch.setattr(drrs.montecarlo.runs, "run_one", None)
    assert run_study(**kwargs, jobs=1, store=store) == full
    # the chunking is part of the configuration
    monkeypatch.undo()
    with pytest.raises(ConfigError, match="differs in: plants_per_chunk"):
        run_study(**kwargs, jobs=1, store=store)


def test_local_dask_study_equals_in_process():
    pytest.importorskip("dask.distributed")
    kwargs = {"controller": "oracle", "n": 3, "seed": 5, "dt": 5e-3}
    local = run_study(**kwargs, jobs=1)
    dask = run_study(**kwargs, jobs=1, scheduler="local")
    assert dask == local


def test_cli_store_resumes_and_refuses_another_seed(tmp_path, capsys):
    store = tmp_path / "mc.sqlite"
    argv = ["montecarlo", "--controller", "oracle", "--n", "2", "--jobs", "1", "--quiet"]
    argv += ["--store", str(store)]
    a, b, c = (tmp_path / f"{k}.json" for k in "abc")
    assert main([*argv, "--seed", "2", "--out", str(a)]) == 0
    assert main([*argv, "--seed", "2", "--out", str(b)]) == 0
    assert json.loads(a.read_text()) == json.loads(b.read_text())
    capsys.readouterr()
    assert main([*argv, "--seed", "3", "--out", str(c)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "differs in: seed" in err
    assert not c.exists()
    assert not c.with_suffix(".png").exists()


def test_cli_replaces_a_report_only_with_overwrite_and_resumes_its_store(tmp_path, capsys):
    store = tmp_path / "mc.sqlite"
    argv = ["montecarlo", "--controller", "oracle", "--n", "1", "--jobs", "1", "--quiet"]
    argv += ["--store", str(store)]
    a, b, c = (tmp_path / f"{k}.json" for k in "abc")
    assert main([*argv, "--out", str(a)]) == 0
    report, figure = a.read_bytes(), a.with_suffix(".png").read_bytes()
    b.write_text("{}")  # an existing report
    c.with_suffix(".png").write_text("x")  # an existing figure, without its report
    for out, existing in ((a, a), (b, b), (c, c.with_suffix(".png"))):
        capsys.readouterr()
        assert main([*argv, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1
        assert f"{str(existing)!r} exists; give --overwrite to replace it" in err
    # refused: nothing written over, nothing new
    assert a.read_bytes() == report
    assert a.with_suffix(".png").read_bytes() == figure
    assert b.read_text() == "{}"
    assert c.with_suffix(".png").read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "a.json", "a.png", "b.json", "c.png", "mc.sqlite"
    ]  # fmt: skip
    # the same study into its own store, with --overwrite: resumed, the report replaced
    assert main([*argv, "--out", str(b), "--overwrite"]) == 0
    assert json.loads(b.read_text()) == json.loads(report)
    assert b.with_suffix(".png").is_file()


def test_study_runs_with_a_step_coarser_than_the_default_output_spacing():
    # dt = 20 ms is coarser than the 10 ms default output spacing of simulate;
    # the kernel warm-up must not trip over it
    r = run_study(controller="robust", n=1, seed=3, dt=2e-2, jobs=1)
    assert r["dt"] == 2e-2
    assert [rec["status"] for rec in r["runs"]] == ["ok", "ok"]
    assert r["success_rate"] == 1.0


def test_the_study_checks_robust_assumption_on_its_true_plants():
    from drrs.montecarlo import check_assumption
    from drrs.params import PlantParams

    # rows 1000x apart and |sin| = 1.5e-3: sigma_min/sigma_max of Theta2 below 1e-6
    bad = PlantParams(
        J1=1.0, J2=1e-3, J3=1.0, kf=4e-3, ktau=7.5e-4, ell=1.0, beta_a=1.5e-3, beta_b=0.0
    )
    with pytest.raises(ConfigError, match="singular geometry for the robust controller"):
        check_assumption("robust", bad)
    check_assumption("oracle", bad)  # the oracle assumes nothing of the kind
    # the distribution keeps |sin(beta_a - beta_b)| >= 0.25: no draw is refused
    from drrs.control.registry import make_controller

    design = make_controller("robust", bad)
    for d in sample_draws(2000, seed=11):
        design.check_assumption(d.params)


def test_a_study_asks_the_design_for_its_assumption_not_its_name():
    import dataclasses as dc

    from drrs.control.designs import OracleController
    from drrs.control.registry import _REGISTERED, register_controller
    from drrs.errors import ParameterError

    @dc.dataclass(frozen=True, eq=False)
    class Picky(OracleController):
        def check_assumption(self, params):
            if params.J2 > 0.01:
                raise ParameterError(f"J2 = {params.J2:g} kg m^2 is above this design's 0.01")

    register_controller("picky", lambda params, plant="gimbal": Picky(params, plant=plant))
    try:
        # the study's draws span J2 in [1e-3, 1]: some plant is refused, before any run
        with pytest.raises(ParameterError, match=r"above this design's 0\.01"):
            run_study(controller="picky", n=20, seed=3, jobs=1)
    finally:
        _REGISTERED.pop("picky", None)
