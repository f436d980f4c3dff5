"""The Monte-Carlo study: distribution, interval, determinism, command line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drrs.cli import main
from drrs.errors import ConfigError
from drrs.montecarlo import (
    MIN_GEOMETRY_SINE,
    run_study,
    sample_draws,
    sample_plant,
    wilson_interval,
)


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
