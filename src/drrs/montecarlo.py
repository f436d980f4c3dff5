"""Monte-Carlo study of a controller over random plants of unknown geometry and scale.

Each draw is a plant and a step command; every plant is run under the step
and under the paper's harmonic command. A run succeeds when the simulation
neither diverges nor reaches the pitch singularity and

* step: ``|r - y| < 0.01 rad`` on both axes at ``t = 20 s``;
* harmonic: the RMS of ``r - y`` over ``t in [10, 20] s`` is below 0.01 rad on
  both axes.

A plant succeeds when both its runs do; the success rate is over plants, with a
Wilson 95 % interval (Wilson, 1927, "Probable inference, the law of succession,
and statistical inference", JASA 22(158), 209-212; computed by
:func:`scipy.stats.binomtest`).

The distribution (:func:`sample_plant`)
---------------------------------------
* ``beta_a, beta_b`` uniform on the circle, kept when ``|sin(beta_a - beta_b)| >= 0.25``;
* ``J2, J3`` log-uniform on ``[1e-3, 1] kg m^2`` (three decades each),
  ``J1`` log-uniform on ``[max(|J2 - J3|, 1e-3 (J2 + J3)), J2 + J3]``, so the
  rigid-body triangle inequalities hold and ``J1`` spans three decades;
* ``kf`` log-uniform on ``[4e-6, 4e-3] N s^2/rad^2`` (Quanser Aero 2 to the
  paper's Table 1), ``ktau`` log-uniform on ``[4e-7, 4e-4] N m s^2/rad^2``,
  ``ell`` log-uniform on ``[0.1, 1] m``;
* step command ``r_v`` uniform on ``[-pi/4, pi/4]``, ``r_h`` uniform on
  ``[-pi/2, pi/2]`` rad (safe angles: the pitch limit is 80 deg).

Same seed, same draws, same result: the draws come from one
:class:`numpy.random.Generator` in the parent process, and results are
collected in draw order whatever the number of workers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.atomic import write_json
from drrs.commands import Command, Harmonic, Step
from drrs.errors import ConfigError
from drrs.metrics import (
    final_error,
    max_abs_rotor_speed,
    rms_error,
    settling_time,
)
from drrs.model import theta_true
from drrs.params import PlantParams
from drrs.simulation import simulate

FloatArray = NDArray[np.float64]

#: Success thresholds [rad].
STEP_TOL = 0.01
HARMONIC_TOL = 0.01
DURATION = 20.0
RMS_FROM = 10.0
MIN_GEOMETRY_SINE = 0.25

#: The sampling distribution, as written into the report.
DISTRIBUTION = {
    "beta_a, beta_b": "uniform on [-pi, pi) each, kept when |sin(beta_a - beta_b)| >= 0.25",
    "J2, J3": "log-uniform on [1e-3, 1] kg m^2 each",
    "J1": "log-uniform on [max(|J2 - J3|, 1e-3 (J2 + J3)), J2 + J3] kg m^2",
    "kf": "log-uniform on [4e-6, 4e-3] N s^2/rad^2",
    "ktau": "log-uniform on [4e-7, 4e-4] N m s^2/rad^2",
    "ell": "log-uniform on [0.1, 1] m",
    "step": "r_v uniform on [-pi/4, pi/4], r_h uniform on [-pi/2, pi/2] rad",
    "harmonic": "the paper's r(t) = pi/4 [sin(t/2), cos(t/2)]",
}


@dataclass(frozen=True)
class Draw:
    """One sampled plant and step command."""

    index: int
    params: PlantParams
    step: tuple[float, float]


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def sample_plant(rng: np.random.Generator) -> PlantParams:
    """Draw one plant from the documented distribution (see the module docstring)."""
    while True:
        ba = float(rng.uniform(-math.pi, math.pi))
        bb = float(rng.uniform(-math.pi, math.pi))
        if abs(math.sin(ba - bb)) >= MIN_GEOMETRY_SINE:
            break
    j2 = _log_uniform(rng, 1e-3, 1.0)
    j3 = _log_uniform(rng, 1e-3, 1.0)
    lo = max(abs(j2 - j3), 1e-3 * (j2 + j3))
    j1 = _log_uniform(rng, lo, j2 + j3)
    # Guard the triangle inequality against rounding at the interval ends.
    j1 = min(max(j1, abs(j2 - j3) * (1 + 1e-9)), (j2 + j3) * (1 - 1e-9))
    return PlantParams(
        J1=j1,
        J2=j2,
        J3=j3,
        kf=_log_uniform(rng, 4e-6, 4e-3),
        ktau=_log_uniform(rng, 4e-7, 4e-4),
        ell=_log_uniform(rng, 0.1, 1.0),
        beta_a=ba,
        beta_b=bb,
    )


def sample_draws(n: int, seed: int) -> list[Draw]:
    """``n`` plants with their step commands, from ``numpy.random.default_rng(seed)``."""
    if n < 1:
        raise ConfigError(f"n={n} must be a positive number of plants")
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        p = sample_plant(rng)
        step = (
            float(rng.uniform(-math.pi / 4, math.pi / 4)),
            float(rng.uniform(-math.pi / 2, math.pi / 2)),
        )
        out.append(Draw(index=i, params=p, step=step))
    return out


def _finite_list(a: FloatArray | Sequence[float]) -> list[float | None]:
    return [float(v) if math.isfinite(float(v)) else None for v in np.asarray(a, dtype=float)]


def run_one(draw: Draw, controller: str, kind: str, dt: float) -> dict[str, Any]:
    """Run one plant under one command and judge it; returns a JSON-ready record."""
    command: Command = Step(draw.step) if kind == "step" else Harmonic()
    res = simulate(
        draw.params,
        controller=controller,
        command=command,
        duration=DURATION,
        dt=dt,
        output_dt=0.05 if dt <= 0.05 else dt,
    )
    th = theta_true(draw.params)
    finite = bool(np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.omega)))
    ran = res.ok and finite and res.t[-1] >= DURATION - 1e-9
    fe = final_error(res)
    rms = rms_error(res, t_from=RMS_FROM, t_to=DURATION)
    if kind == "step":
        success = ran and bool(np.all(np.abs(fe) < STEP_TOL))
        err = np.abs(fe)
    else:
        success = ran and bool(np.all(rms < HARMONIC_TOL))
        err = rms
    th_hat = res.theta_hat[-1]
    th2_err = float(np.linalg.norm(th_hat[2:] - th[2:]) / np.linalg.norm(th[2:]))
    return {
        "index": draw.index,
        "controller": controller,
        "command": kind,
        "step": list(draw.step) if kind == "step" else None,
        "plant": asdict(draw.params),
        "status": res.status,
        "message": res.message,
        "success": success,
        "settling_time_2pct": _finite_list(settling_time(res)) if kind == "step" else None,
        "tracking_error": _finite_list(err),
        "tracking_error_kind": "abs_final" if kind == "step" else "rms_10_20s",
        "theta2_relative_error": th2_err if math.isfinite(th2_err) else None,
        "max_abs_rotor_speed": _finite_list(max_abs_rotor_speed(res)),
        "t_end": float(res.t[-1]),
    }


def _task(args: tuple[Draw, str, str, float]) -> dict[str, Any]:
    return run_one(*args)


def wilson_interval(k: int, n: int) -> tuple[float, float]:
    """Wilson 95 % interval of a binomial proportion ``k / n``."""
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def run_study(
    *,
    controller: str,
    n: int,
    seed: int,
    dt: float = 5e-3,
    jobs: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run the study and return the JSON-ready report.

    Parameters
    ----------
    controller : str
        A registered controller name.
    n : int
        Number of plants (each run under a step and the harmonic command).
    seed : int
        Seed of the draws.
    dt : float
        Integration step [s].
    jobs : int
        Worker processes (1: run in this process).
    progress : callable, optional
        Called as ``progress(done, total)``.

    """
    if jobs < 1:
        raise ConfigError(f"jobs={jobs} must be at least 1")
    draws = sample_draws(n, seed)
    tasks = [(d, controller, kind, dt) for d in draws for kind in ("step", "harmonic")]
    records: list[dict[str, Any]] = []
    if jobs == 1:
        for i, t in enumerate(tasks):
            records.append(_task(t))
            if progress:
                progress(i + 1, len(tasks))
    else:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            for i, rec in enumerate(ex.map(_task, tasks, chunksize=4)):
                records.append(rec)
                if progress:
                    progress(i + 1, len(tasks))
    by_plant = [records[2 * i]["success"] and records[2 * i + 1]["success"] for i in range(n)]
    k = int(sum(by_plant))
    per_command = {}
    for kind in ("step", "harmonic"):
        kk = sum(1 for r in records if r["command"] == kind and r["success"])
        per_command[kind] = {
            "successes": kk,
            "success_rate": kk / n,
            "ci95": wilson_interval(kk, n),
        }
    return {
        "controller": controller,
        "n": n,
        "seed": seed,
        "dt": dt,
        "successes": k,
        "success_rate": k / n,
        "ci95": list(wilson_interval(k, n)),
        "per_command": per_command,
        "criteria": {
            "step": f"status ok and |r - y| < {STEP_TOL} rad on both axes at t = {DURATION} s",
            "harmonic": (
                f"status ok and RMS(r - y) < {HARMONIC_TOL} rad on both axes over "
                f"t in [{RMS_FROM}, {DURATION}] s"
            ),
            "plant": "both runs succeed",
        },
        "distribution": DISTRIBUTION,
        "plant_success": by_plant,
        "runs": records,
    }


def write_json_atomic(path: str | Path, data: dict[str, Any]) -> None:
    """Write ``data`` as JSON via a temporary file and rename."""
    write_json(path, data, indent=1, allow_nan=True)


def plot_geometry(report: dict[str, Any], path: str | Path) -> None:
    """Draw plant success over the ``(beta_a, beta_b)`` plane to a PNG (matplotlib Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = report["runs"]
    n = report["n"]
    ba = np.array([runs[2 * i]["plant"]["beta_a"] for i in range(n)])
    bb = np.array([runs[2 * i]["plant"]["beta_b"] for i in range(n)])
    ok = np.array(report["plant_success"], dtype=bool)
    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    ax.scatter(ba[ok], bb[ok], s=10, c="tab:green", label=f"success ({int(ok.sum())})")
    ax.scatter(
        ba[~ok], bb[~ok], s=14, c="tab:red", marker="x", label=f"failure ({int((~ok).sum())})"
    )
    g = np.linspace(-math.pi, math.pi, 400)
    for off in (-2 * math.pi, -math.pi, 0.0, math.pi, 2 * math.pi):
        ax.plot(g, g + off, color="0.7", lw=0.8)
    ax.set_xlim(-math.pi, math.pi)
    ax.set_ylim(-math.pi, math.pi)
    ax.set_xlabel("beta_a [rad]")
    ax.set_ylabel("beta_b [rad]")
    lo, hi = report["ci95"]
    ax.set_title(
        f"{report['controller']}: success {100 * report['success_rate']:.1f} % "
        f"(95 % CI {100 * lo:.1f}-{100 * hi:.1f}), n = {n}",
        fontsize=9,
    )
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def table1_cases() -> dict[str, tuple[PlantParams, Command]]:
    """The paper's section-4 experiments as ``{name: (plant, command)}``.

    The step and harmonic runs on Table 1 and the three sweeps (inertia, rotor
    coefficients, rotor tilt), each under the paper's step: the runs of
    :func:`drrs.experiments.paper_experiments`.
    """
    from drrs.experiments import paper_experiments

    return {e.name: (e.params, e.command) for e in paper_experiments()}


def compare_table1(controllers: Sequence[str], *, dt: float = 1e-3) -> dict[str, Any]:
    """Metrics of each controller on each :func:`table1_cases` run (JSON-ready)."""
    out: dict[str, Any] = {}
    for name, (params, command) in table1_cases().items():
        row: dict[str, Any] = {}
        for ctrl in controllers:
            res = simulate(params, controller=ctrl, command=command, duration=DURATION, dt=dt)
            th = theta_true(params)
            row[ctrl] = {
                "status": res.status,
                "final_error": _finite_list(final_error(res)),
                "settling_time_2pct": _finite_list(settling_time(res)),
                "rms_error_after_10s": _finite_list(rms_error(res, t_from=RMS_FROM)),
                "theta2_relative_error": float(
                    np.linalg.norm(res.theta_hat[-1, 2:] - th[2:]) / np.linalg.norm(th[2:])
                ),
                "max_abs_rotor_speed": _finite_list(max_abs_rotor_speed(res)),
            }
        out[name] = row
    return out
