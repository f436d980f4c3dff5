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

Execution
---------
The runs go through :func:`drrs.batch.run_batch`: in this process, over a
pool of local processes, or on a Dask cluster. Plant ``i`` gives tasks
``2 i`` (step) and ``2 i + 1`` (harmonic); consecutive plants are bundled
into payloads of :func:`plants_per_chunk` plants, which depends on ``n``
only, so that cheap runs do not pay a process round trip (and a store commit)
each. With a :class:`~drrs.store.ResultStore` every payload is committed as it
finishes, keyed by its chunk index; the store's configuration
(:func:`study_config`) holds everything the records depend on, chunk size
included, so a resumed study neither loses nor repeats a run.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.atomic import write_json
from drrs.batch import run_batch
from drrs.commands import Command, Harmonic, Step
from drrs.control.designs import controller_names
from drrs.errors import ConfigError
from drrs.metrics import (
    final_error,
    max_abs_rotor_speed,
    rms_error,
    settling_time,
)
from drrs.model import DEFAULT_PLANT, check_plant, theta_true
from drrs.params import PlantParams
from drrs.simulation import simulate
from drrs.store import ResultStore, canonical
from drrs.validate import check_arguments

FloatArray = NDArray[np.float64]

#: Success thresholds [rad].
STEP_TOL = 0.01
HARMONIC_TOL = 0.01
DURATION = 20.0
RMS_FROM = 10.0
MIN_GEOMETRY_SINE = 0.25
#: Base integration step [s] and step-halving tolerances on the plant state of
#: the study's runs (:class:`drrs.integrators.DyadicETDRK4`: a step is halved
#: until its error estimate is below ``STEP_ATOL + STEP_RTOL |x|``). The step
#: control watches the plant state only; on the gimbal the robust estimate
#: needs its filters integrated about as accurately, which a 5 ms base step
#: gives (500/500 plants of seed 0, against 180/200 at 20 ms). Checked against
#: ``dt = 1 ms`` on seed 1: the same verdicts on 400 robust runs of 200 plants
#: (judged errors within 1.9e-4 rad) and 200 paper runs of 100 plants.
DEFAULT_DT = 5e-3
STEP_ATOL = 1e-6
STEP_RTOL = 1e-4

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

#: Version of the run records; bump it when :func:`run_one` changes what it records.
RECORD_SCHEMA = 2

#: Most plants bundled into one payload (see :func:`plants_per_chunk`).
MAX_PLANTS_PER_CHUNK = 8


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


def _finite(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _finite_list(a: FloatArray | Sequence[float]) -> list[float | None]:
    return [_finite(v) for v in np.asarray(a, dtype=float)]


def criteria(duration: float = DURATION) -> dict[str, str]:
    """The success criteria of a study of runs ``duration`` seconds long, as in the report."""
    return {
        "step": f"status ok and |r - y| < {STEP_TOL} rad on both axes at t = {duration} s",
        "harmonic": (
            f"status ok and RMS(r - y) < {HARMONIC_TOL} rad on both axes over "
            f"t in [{RMS_FROM}, {duration}] s"
        ),
        "plant": "both runs succeed",
    }


def run_one(
    draw: Draw,
    controller: str,
    kind: str,
    dt: float,
    duration: float = DURATION,
    plant: str = DEFAULT_PLANT,
) -> dict[str, Any]:
    """Run one plant (on the plant model ``plant``) under one command and judge it.

    Returns a JSON-ready record: plain ``bool``, ``int``, ``str``, lists, and
    floats that are finite or ``None`` (so it can be stored with
    ``allow_nan=False``).
    """
    command: Command = Step(draw.step) if kind == "step" else Harmonic()
    res = simulate(
        draw.params,
        controller=controller,
        command=command,
        duration=duration,
        dt=dt,
        output_dt=max(1, round(0.05 / dt)) * dt,
        atol=STEP_ATOL,
        rtol=STEP_RTOL,
        plant=plant,
    )
    th = theta_true(draw.params, plant)
    finite = bool(np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.omega)))
    ran = bool(res.ok and finite and res.t[-1] >= duration - 1e-9)
    fe = final_error(res)
    rms = rms_error(res, t_from=RMS_FROM, t_to=duration)
    if kind == "step":
        success = ran and bool(np.all(np.abs(fe) < STEP_TOL))
        err = np.abs(fe)
    else:
        success = ran and bool(np.all(rms < HARMONIC_TOL))
        err = rms
    th_hat = res.theta_hat[-1]
    th2_err = float(np.linalg.norm(th_hat[2:] - th[2:]) / np.linalg.norm(th[2:]))
    return {
        "index": int(draw.index),
        "controller": str(controller),
        "command": str(kind),
        "plant_model": str(plant),
        "step": [float(v) for v in draw.step] if kind == "step" else None,
        "plant": {k: float(v) for k, v in asdict(draw.params).items()},
        "status": str(res.status),
        "message": str(res.message),
        "success": bool(success),
        "settling_time_2pct": _finite_list(settling_time(res)) if kind == "step" else None,
        "tracking_error": _finite_list(err),
        "tracking_error_kind": (
            "abs_final" if kind == "step" else f"rms_{RMS_FROM:g}_{duration:g}s"
        ),
        "theta2_relative_error": _finite(th2_err),
        "max_abs_rotor_speed": _finite_list(max_abs_rotor_speed(res)),
        "t_end": _finite(res.t[-1]),
    }


#: One run: ``(draw, controller, kind, dt, duration, plant)``, the arguments of :func:`run_one`.
Task = tuple[Draw, str, str, float, float, str]


def _run_chunk(tasks: Sequence[Task]) -> dict[str, Any]:
    """Run a payload of tasks in order; ``{"runs": [record, ...]}`` (a store record)."""
    return {"runs": [run_one(*t) for t in tasks]}


def plants_per_chunk(n: int) -> int:
    """Plants bundled into one payload of a study of ``n`` plants.

    One plant per payload up to 199 plants (fine-grained progress and resume),
    then ``n // 100`` up to :data:`MAX_PLANTS_PER_CHUNK`: at least about 100
    payloads to balance over the workers, and at most 16 runs lost with a
    worker. A function of ``n`` only, so a resumed study chunks the same way
    whatever ``jobs`` or ``scheduler`` it is given.
    """
    return max(1, min(MAX_PLANTS_PER_CHUNK, n // 100))


def distribution_version() -> str:
    """Short hash of the distribution and success criteria, for the store configuration."""
    text = canonical(
        {
            "distribution": DISTRIBUTION,
            "criteria": criteria(DURATION),
            "min_geometry_sine": MIN_GEOMETRY_SINE,
            "record_schema": RECORD_SCHEMA,
        }
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def study_config(
    *,
    controller: str,
    n: int,
    seed: int,
    dt: float,
    duration: float = DURATION,
    plant: str = DEFAULT_PLANT,
) -> dict[str, Any]:
    """The configuration a study's result store is keyed on.

    Everything the records depend on: controller, plant model, number of
    plants, seed, step and duration, the chunk size, and
    :func:`distribution_version`.
    """
    return {
        "study": "drrs.montecarlo",
        "distribution": distribution_version(),
        "controller": controller,
        "plant": plant,
        "n": int(n),
        "seed": int(seed),
        "dt": float(dt),
        "atol": STEP_ATOL,
        "rtol": STEP_RTOL,
        "duration": float(duration),
        "plants_per_chunk": plants_per_chunk(n),
    }


def wilson_interval(k: int, n: int) -> tuple[float, float]:
    """Wilson 95 % interval of a binomial proportion ``k / n``."""
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def warm_up(controller: str, draw: Draw, dt: float, plant: str = DEFAULT_PLANT) -> None:
    """Compile (or load from the on-disk cache) the kernels once, before workers start."""
    for command in (Step(draw.step), Harmonic()):
        simulate(
            draw.params,
            controller=controller,
            command=command,
            duration=2 * dt,
            dt=dt,
            output_dt=dt,
            plant=plant,
        )


def run_study(
    *,
    controller: str,
    n: int,
    seed: int,
    dt: float = DEFAULT_DT,
    jobs: int = 2,
    scheduler: str | None = None,
    store: str | Path | ResultStore | None = None,
    progress: bool = False,
    duration: float = DURATION,
    plant: str = DEFAULT_PLANT,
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
        Worker processes, or Dask workers of ``scheduler="local"``
        (1: run in this process).
    scheduler : str, optional
        ``"local"`` for a Dask LocalCluster, or the address of a Dask
        scheduler; see :func:`drrs.batch.run_batch`.
    store : path or ResultStore, optional
        SQLite result store: each payload of runs is committed as it finishes,
        and payloads already in it are not run again. A path is opened (or
        created) with :func:`study_config` and closed on return; a store made
        for another configuration is refused with :class:`ConfigError`.
    progress : bool
        Progress bar of the runs (rate and ETA) on standard error.
    duration : float
        Length of each run [s], more than the start of the RMS window (10 s).
    plant : {"gimbal", "paper"}
        The plant model every run uses (:mod:`drrs.model`); default the
        physical gimbal.

    """
    check_arguments(
        controller=controller,
        n=n,
        seed=seed,
        dt=dt,
        jobs=jobs,
        scheduler=scheduler,
        progress=progress,
        duration=duration,
        plant=plant,
    )
    check_plant(plant)
    if controller not in controller_names():
        raise ConfigError(
            f"unknown controller {controller!r}; choose one of {', '.join(controller_names())}"
        )
    if jobs < 1:
        raise ConfigError(f"jobs={jobs} must be at least 1")
    if not (math.isfinite(duration) and duration > RMS_FROM):
        raise ConfigError(f"duration={duration} must exceed {RMS_FROM} s (the RMS window start)")
    if not (math.isfinite(dt) and 0 < dt < duration):
        raise ConfigError(f"dt={dt} must be positive and below the duration")
    draws = sample_draws(n, seed)
    tasks: list[Task] = [
        (d, controller, kind, dt, duration, plant) for d in draws for kind in ("step", "harmonic")
    ]
    per = 2 * plants_per_chunk(n)
    payloads = [tasks[i : i + per] for i in range(0, len(tasks), per)]
    config = study_config(
        controller=controller, n=n, seed=seed, dt=dt, duration=duration, plant=plant
    )
    if isinstance(store, ResultStore):
        differ = sorted(
            k for k in set(store.config) | set(config) if store.config.get(k) != config.get(k)
        )
        if differ:
            raise ConfigError(
                f"store {str(store.path)!r} was opened for another study "
                f"(differs in: {', '.join(differ)}); give it study_config(...) of this study"
            )
        st: ResultStore | None = store
        opened: ResultStore | None = None
    else:
        st = opened = None if store is None else ResultStore(store, config)
    try:
        if jobs > 1 or scheduler is not None:
            warm_up(controller, draws[0], dt, plant)
        chunks = run_batch(
            _run_chunk,
            payloads,
            jobs=jobs,
            scheduler=scheduler,
            store=st,
            progress=progress,
            label="runs",
            sizes=[len(p) for p in payloads],
        )
    finally:
        if opened is not None:
            opened.close()
    records: list[dict[str, Any]] = [r for c in chunks for r in c["runs"]]
    if len(records) != len(tasks):
        raise ConfigError(f"the store holds {len(records)} runs for a study of {len(tasks)}")
    return build_report(
        records, controller=controller, n=n, seed=seed, dt=dt, duration=duration, plant=plant
    )


def build_report(
    records: Sequence[dict[str, Any]],
    *,
    controller: str,
    n: int,
    seed: int,
    dt: float,
    duration: float = DURATION,
    plant: str = DEFAULT_PLANT,
) -> dict[str, Any]:
    """The study's report from its run records in task order (step, harmonic per plant)."""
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
        "plant": plant,
        "n": n,
        "seed": seed,
        "dt": dt,
        "step_tolerances": {"atol": STEP_ATOL, "rtol": STEP_RTOL},
        "successes": k,
        "success_rate": k / n,
        "ci95": list(wilson_interval(k, n)),
        "per_command": per_command,
        "criteria": criteria(duration),
        "distribution": DISTRIBUTION,
        "plant_success": by_plant,
        "runs": list(records),
    }


def write_json_atomic(path: str | Path, data: dict[str, Any]) -> None:
    """Write ``data`` as JSON via a temporary file and rename."""
    write_json(path, data, indent=1, allow_nan=True)


def table1_cases() -> dict[str, tuple[PlantParams, Command]]:
    """The paper's section-4 experiments as ``{name: (plant, command)}``.

    The step and harmonic runs on Table 1 and the three sweeps (inertia, rotor
    coefficients, rotor tilt), each under the paper's step: the runs of
    :func:`drrs.experiments.paper_experiments`.
    """
    from drrs.experiments import paper_experiments

    return {e.name: (e.params, e.command) for e in paper_experiments()}


def compare_table1(
    controllers: Sequence[str], *, dt: float = 1e-3, plant: str = DEFAULT_PLANT
) -> dict[str, Any]:
    """Metrics of each controller on each :func:`table1_cases` run on ``plant`` (JSON-ready)."""
    out: dict[str, Any] = {}
    for name, (params, command) in table1_cases().items():
        row: dict[str, Any] = {}
        for ctrl in controllers:
            res = simulate(
                params, controller=ctrl, command=command, duration=DURATION, dt=dt, plant=plant
            )
            th = theta_true(params, plant)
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
