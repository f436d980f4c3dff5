"""The experiments of the paper's section 4, as data, and the ``drrs paper`` job.

* ``step``: ``r = [pi/4, -pi/3]`` (sec. 4.1), Table 1 plant, ``paper`` controller;
* ``harmonic``: ``r = pi/4 [sin(t/2), cos(t/2)]`` (sec. 4.2);
* ``inertia_x*``: ``J1, J2, J3`` scaled by 0.1, 0.5, 1.5, 2 (sec. 4.3);
* ``motor_x*``: ``kf, ktau`` scaled by 0.5, 10, 100, 1000;
* ``beta_a_*``: ``beta_a`` in pi/8, pi/6, pi/4, pi/3 with ``beta_b = -beta_a``.

The experiments themselves, as data, are :mod:`drrs.paper`'s (re-exported
here). The paper does not say which command its sweeps use; they use the step of
sec. 4.1 here, the experiment whose figures they mirror. Gains and
``Theta_hat(0)`` stay at the paper's values throughout, as in the paper.

The runs are made on the paper's printed model, as the paper made them
(``metrics.json`` key ``runs``), and again on the physical gimbal plant
(key ``runs_gimbal``, same names), with the same controller; the figure
``plant_comparison.png`` overlays the two for the step and the harmonic.
``compare_step.png`` and ``compare_harmonic.png`` set the paper's design
beside ``robust`` and the ``oracle`` on the physical plant (key
``comparison_gimbal``, runs named ``step:paper``, ...).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from drrs import metrics, plots
from drrs.atomic import write_json
from drrs.batch import run_batch
from drrs.commands import parse_command
from drrs.errors import ConfigError
from drrs.paper import COMPARED, PAPER_STEP, Experiment, comparison_experiments, paper_experiments
from drrs.params import PlantParams, preset
from drrs.simulation import Result, simulate
from drrs.validate import check_arguments
from drrs.verdict import verdict

#: Figures of the paper: file stem, title, and the runs each draws.
FIGURES: tuple[tuple[str, str, str], ...] = (
    ("step_response", "Step command: adaptive IOL (paper)", "step"),
    ("step_estimates", "Step command: parameter estimates", "step"),
    ("harmonic_response", "Harmonic command: adaptive IOL (paper)", "harmonic"),
    ("harmonic_estimates", "Harmonic command: parameter estimates", "harmonic"),
    ("sweep_inertia", "Inertia J1, J2, J3 scaled by alpha", "inertia_x"),
    ("sweep_motor", "Rotor coefficients kf, ktau scaled by alpha", "motor_x"),
    ("sweep_beta", "Rotor tilt beta_a, beta_b = -beta_a", "beta_a_"),
)


def _run(job: tuple[Experiment, float]) -> Result:
    exp, duration = job
    return simulate(
        exp.params,
        controller=exp.controller,
        command=exp.command,
        duration=duration,
        plant=exp.plant,
    )


def run_all(
    experiments: Iterable[Experiment], *, duration: float, jobs: int = 0, progress: bool = True
) -> list[Result]:
    """Run experiments through :func:`drrs.batch.run_batch`; results in their order."""
    exps = list(experiments)
    # Compile (or load from the on-disk cache) the fast kernels once here, so
    # that worker processes only load them.
    simulate(preset("paper"), controller="paper", command=PAPER_STEP, duration=0.01)
    return run_batch(
        _run,
        [(e, duration) for e in exps],
        jobs=min(jobs, len(exps)) if jobs > 0 else jobs,
        progress=progress,
        label="experiments",
    )


def _clean(a: np.ndarray | float) -> Any:
    """JSON-safe: arrays to lists, nan to None."""
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 0:
        v = float(arr)
        return v if math.isfinite(v) else None
    return [_clean(v) for v in arr]


def run_metrics(exp: Experiment, res: Result) -> dict[str, Any]:
    """The metrics.json entry of one run (the schema of the README's metrics.json, plus context).

    ``tracked`` is the verdict of :func:`drrs.verdict.verdict` (the RMS error
    over the run's last 5 s below 0.02 rad), ``tracking_rms`` that RMS error
    and ``tracking_window`` its window [s].
    """
    entry: dict[str, Any] = {
        "controller": exp.controller,
        "plant_model": exp.plant,
        "command": exp.command.describe(),
        "plant": dataclasses.asdict(exp.params),
        "status": res.status,
        "message": res.message,
        "duration": float(res.t[-1]),
        "final_error": _clean(metrics.final_error(res)),
        "max_abs_rotor_speed": _clean(metrics.max_abs_rotor_speed(res)),
        "theta_hat_final": _clean(res.theta_hat[-1]),
        "theta_hat_initial": _clean(res.theta_hat[0]),
        "theta_true": _clean(res.theta_true),
        "theta_hat_moved": float(np.linalg.norm(res.theta_hat[-1] - res.theta_hat[0])),
        "parameter_error": metrics.parameter_error(res),
    }
    v = verdict(res)
    entry["tracked"] = v.tracked
    entry["tracking_rms"] = _clean(v.window_rms)
    entry["tracking_window"] = _clean(np.asarray(v.window))
    if exp.command.constant:
        entry["settling_time_2pct"] = _clean(metrics.settling_time(res))
        entry["overshoot"] = _clean(metrics.overshoot(res))
    else:
        entry["rms_error_after_10s"] = _clean(metrics.rms_error(res, t_from=10.0))
    return entry


def write_figures(out: Path, exps: list[Experiment], results: dict[str, Result]) -> list[Path]:
    """Draw the seven figures of :data:`FIGURES` into ``out``."""
    by_name = {e.name: e for e in exps}
    written = []
    for stem, title, key in FIGURES:
        if stem.endswith("_estimates"):
            fig = plots.plot_estimates(results[key], title=title, plant=results[key].plant)
        else:
            names = [
                n for n in results if n == key or (key.endswith(("_x", "_")) and n.startswith(key))
            ]
            fig = plots.plot_response(
                [(by_name[n].label or n, results[n]) for n in names],
                title=title,
                plant=results[names[0]].plant,
                note=plots.figure_note(stem),
            )
        path = out / f"{stem}.png"
        plots.save(fig, str(path))
        written.append(path)
    return written


def write_plant_comparison(out: Path, paper: dict[str, Result], gimbal: dict[str, Result]) -> Path:
    """Draw ``plant_comparison.png``: the step and the harmonic on both plant models."""
    fig = plots.plot_plant_overlay(
        [
            ("step", paper["step"], gimbal["step"]),
            ("harmonic", paper["harmonic"], gimbal["harmonic"]),
        ],
        title="The paper's controller on the paper's model and on the physical gimbal (Table 1)",
    )
    path = out / "plant_comparison.png"
    plots.save(fig, str(path))
    return path


def write_controller_comparison(out: Path, results: dict[str, Result]) -> list[Path]:
    """Draw ``compare_step.png`` and ``compare_harmonic.png`` from the comparison runs."""
    written = []
    for kind in ("step", "harmonic"):
        runs = {c: results[f"{kind}:{c}"] for c in COMPARED}
        fig = plots.plot_comparison(
            runs,
            title=f"Table 1, {kind}: the paper's design, robust and the oracle",
            plant=runs["paper"].plant,
        )
        path = out / f"compare_{kind}.png"
        plots.save(fig, str(path))
        written.append(path)
    return written


def run_paper(
    out: Path, *, duration: float = 20.0, jobs: int = 0, progress: bool = True
) -> dict[str, Any]:
    """Run every experiment of section 4 and write the figures and ``metrics.json``.

    Raises
    ------
    ConfigError
        If ``out`` exists and is not a folder, or the duration is not positive.

    """
    check_arguments(duration=duration, jobs=jobs, progress=progress)
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"--duration {duration} must be a positive number of seconds")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} exists and is not a folder; choose a folder path")
    exps = paper_experiments()
    exps_g = paper_experiments(plant="gimbal")
    exps_c = comparison_experiments("gimbal")
    t0 = time.monotonic()
    every = run_all([*exps, *exps_g, *exps_c], duration=duration, jobs=jobs, progress=progress)
    n, ng = len(exps), len(exps_g)
    results = {e.name: r for e, r in zip(exps, every[:n], strict=True)}
    results_g = {e.name: r for e, r in zip(exps_g, every[n : n + ng], strict=True)}
    results_c = {e.name: r for e, r in zip(exps_c, every[n + ng :], strict=True)}
    out.mkdir(parents=True, exist_ok=True)
    if progress:  # drawing takes seconds: say so, after the runs' progress bar
        print(f"drawing {len(FIGURES) + 3} figures into {out} ...", file=sys.stderr, flush=True)
    write_figures(out, exps, results)
    write_plant_comparison(out, results, results_g)
    write_controller_comparison(out, results_c)
    data = {
        "runs": {e.name: run_metrics(e, results[e.name]) for e in exps},
        "runs_gimbal": {e.name: run_metrics(e, results_g[e.name]) for e in exps_g},
        "comparison_gimbal": {e.name: run_metrics(e, results_c[e.name]) for e in exps_c},
        "duration": duration,
        "wall_time_s": round(time.monotonic() - t0, 2),
    }
    write_json(out / "metrics.json", data)
    if progress:
        print(f"wrote {len(FIGURES) + 3} figures and metrics.json to {out}", file=sys.stderr)
    return data


def record_run(payload: dict[str, Any]) -> dict[str, Any]:
    """Run one closed loop described by plain data and return its metrics.

    ``payload``: ``{"params": {J1..beta_b}, "controller": name,
    "command": "step:RV,RH" | "harmonic" | ..., "duration": seconds,
    "plant": "paper" | "gimbal"}`` (``plant`` default ``"paper"``); other
    keys are ignored. The record is JSON-serializable, for
    :class:`drrs.store.ResultStore` and :func:`drrs.batch.run_batch` sweeps.
    """
    exp = Experiment(
        name=str(payload.get("name", "")),
        params=PlantParams(**payload["params"]),
        command=parse_command(payload["command"]),
        controller=payload["controller"],
        plant=str(payload.get("plant", "paper")),
    )
    res = _run((exp, float(payload["duration"])))
    return run_metrics(exp, res)
