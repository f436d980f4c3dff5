"""The runs of a Monte-Carlo study: one plant under one command, judged, and payloads of them.

:func:`run_one` runs one task and records it; a failed run is run again with
the oracle to judge whether the plant is feasible (:data:`FEASIBILITY_RULE`).
:func:`check_assumption` refuses a plant outside a controller's documented
assumption.
:func:`compare_table1` runs the paper's cases with several controllers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

import numpy as np

from drrs.commands import Command, Harmonic, Step
from drrs.control.base import Controller
from drrs.control.registry import make_controller
from drrs.metrics import (
    final_error,
    max_abs_rotor_speed,
    rms_error,
    settling_time,
)
from drrs.model import DEFAULT_PLANT, theta_true
from drrs.montecarlo.distribution import (
    Draw,
)
from drrs.montecarlo.report import (
    DURATION,
    HARMONIC_TOL,
    ORACLE,
    RIG_TOL,
    RIG_WINDOW,
    RMS_FROM,
    STEP_ATOL,
    STEP_RTOL,
    STEP_TOL,
    STOP_UNRESOLVED,
    _finite,
    _finite_list,
)
from drrs.montecarlo.rig import (
    RunSetup,
    finite_effects,
)
from drrs.paper import paper_experiments
from drrs.params import PlantParams
from drrs.sampled import simulate_sampled
from drrs.simulation import simulate


def run_one(
    draw: Draw,
    controller: str,
    kind: str,
    dt: float,
    duration: float = DURATION,
    plant: str = DEFAULT_PLANT,
    setup: RunSetup | None = None,
) -> dict[str, Any]:
    """Run one plant (on the plant model ``plant``) under one command and judge it.

    ``setup`` gives the initial state and, for the sampled loop, the rate,
    the plant's effects, its substep and its noise (:class:`RunSetup`);
    default: at rest, continuous.

    Returns a JSON-ready record: plain ``bool``, ``int``, ``str``, lists, and
    floats that are finite or ``None`` (so it can be stored with
    ``allow_nan=False``).
    """
    setup = RunSetup() if setup is None else setup
    command: Command = Step(draw.step) if kind == "step" else Harmonic()
    x0 = np.array(setup.x0, dtype=float)
    if setup.rate is None:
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
            stop_unresolved=STOP_UNRESOLVED,
            x0=x0,
        )
        t_tol = 1e-9
    else:
        res = simulate_sampled(
            draw.params,
            controller=controller,
            command=command,
            duration=duration,
            rate=setup.rate,
            effects=setup.effects,
            x0=x0,
            seed=np.random.default_rng(list(setup.noise_entropy)),
            output_dt=max(1, round(0.05 * setup.rate)) / setup.rate,
            max_substep=setup.max_substep,
            plant=plant,
            command_rate=setup.command_rate,
        )
        t_tol = 0.5 / setup.rate
    th = theta_true(draw.params, plant)
    finite = bool(np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.omega)))
    ran = bool(res.ok and finite and res.t[-1] >= duration - t_tol)
    fe = final_error(res)
    rig = setup.effects is not None and not setup.effects.ideal
    if rig:
        # with rig effects both commands are judged on the RMS of the last seconds
        err = rms_error(res, t_from=duration - RIG_WINDOW, t_to=duration)
        tol = RIG_TOL
        err_kind = f"rms_{duration - RIG_WINDOW:g}_{duration:g}s"
    elif kind == "step":
        tol = STEP_TOL
        err = np.abs(fe)
        err_kind = "abs_final"
    else:
        err = rms_error(res, t_from=RMS_FROM, t_to=duration)
        tol = HARMONIC_TOL
        err_kind = f"rms_{RMS_FROM:g}_{duration:g}s"
    success = ran and bool(np.all(err < tol))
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
        "tracking_error_kind": err_kind,
        "tracking_tolerance": float(tol),
        "theta2_relative_error": _finite(th2_err),
        "max_abs_rotor_speed": _finite_list(max_abs_rotor_speed(res)),
        "t_end": _finite(res.t[-1]),
        "x0": [float(v) for v in setup.x0],
        "rate": setup.rate,
        "effects": None if setup.effects is None else finite_effects(setup.effects),
        "max_substep": None if setup.rate is None else float(setup.max_substep),
        "noise_entropy": list(setup.noise_entropy) if setup.rate is not None else None,
    }


def infeasibility_reason(oracle_record: dict[str, Any]) -> str:
    """Why the oracle failed a run, in one phrase (from its record)."""
    status = oracle_record["status"]
    if status != "ok":
        return f"oracle: {status} ({oracle_record['message']})"
    errs = [e for e in oracle_record["tracking_error"] if e is not None]
    if oracle_record["t_end"] is None or not errs:
        return f"oracle: the run did not finish ({oracle_record['message']})"
    tol = oracle_record["tracking_tolerance"]
    what = "final error" if oracle_record["tracking_error_kind"] == "abs_final" else "RMS error"
    return f"oracle: {what} {max(errs):.3g} rad, above {tol:g} rad"


def _judge_feasibility(record: dict[str, Any], task: Task) -> dict[str, Any]:
    """Add the feasibility of a run to its record (see :data:`FEASIBILITY_RULE`)."""
    record["oracle"] = None
    record["infeasible"] = False
    record["infeasible_reason"] = None
    if record["success"]:
        return record
    draw, controller, kind, dt, duration, plant, setup = task
    if controller == ORACLE:
        oracle = record
    else:
        oracle = run_one(draw, ORACLE, kind, dt, duration, plant, setup)
        record["oracle"] = {
            k: oracle[k] for k in ("status", "message", "success", "tracking_error", "t_end")
        }
    if not oracle["success"]:
        record["infeasible"] = True
        record["infeasible_reason"] = infeasibility_reason(oracle)
    return record


#: One run: ``(draw, controller, kind, dt, duration, plant, setup)``, the arguments of
#: :func:`run_one`.
Task = tuple[Draw, str, str, float, float, str, RunSetup]


def _run_chunk(tasks: Sequence[Task]) -> dict[str, Any]:
    """Run a payload of tasks in order; ``{"runs": [record, ...]}`` (a store record).

    A failed run is followed by the oracle's run of the same plant, command,
    setup and noise (:func:`_judge_feasibility`), in the same payload, so the
    store keeps it with the run.
    """
    return {"runs": [_judge_feasibility(run_one(*t), t) for t in tasks]}


def chunk_check(payloads: Sequence[Sequence[Task]]) -> Any:
    """The store's check of a stored payload (:attr:`drrs.store.ResultStore.validate`).

    A record of payload ``i`` must be ``{"runs": [...]}`` with one run per
    task, each of the task's plant and command with a boolean ``success``;
    anything else is damaged and run again.
    """

    def check(index: int, record: dict[str, Any]) -> str | None:
        if not 0 <= index < len(payloads):
            return f"no payload {index} in a study of {len(payloads)}"
        runs = record.get("runs")
        tasks = payloads[index]
        if not isinstance(runs, list) or len(runs) != len(tasks):
            return f"not the {len(tasks)} runs of payload {index}"
        for run, task in zip(runs, tasks, strict=True):
            if not (
                isinstance(run, dict)
                and run.get("index") == task[0].index
                and run.get("command") == task[2]
                and type(run.get("success")) is bool
                and isinstance(run.get("tracking_error"), list)
            ):
                return f"run of plant {task[0].index} ({task[2]}) is malformed"
        return None

    return check


def check_assumption(
    controller: str | Controller, params: PlantParams, *, plant: str = DEFAULT_PLANT
) -> None:
    """Refuse a true plant outside the documented assumption of ``controller``.

    The study knows the true plants, which a controller never reads; each
    design states its own assumption (:meth:`drrs.control.base.Controller.check_assumption`:
    ``robust`` assumes a non-degenerate geometry). No draw of the study's
    distribution (``|sin(beta_a - beta_b)| >= 0.25``) is refused.

    Raises
    ------
    ConfigError
        If the plant is outside the assumption.

    """
    make_controller(controller, params, plant=plant).check_assumption(params)


def table1_cases() -> dict[str, tuple[PlantParams, Command]]:
    """The paper's section-4 experiments as ``{name: (plant, command)}``.

    The step and harmonic runs on Table 1 and the three sweeps (inertia, rotor
    coefficients, rotor tilt), each under the paper's step: the runs of
    :func:`drrs.paper.paper_experiments`.
    """
    return {e.name: (e.params, e.command) for e in paper_experiments()}


def compare_table1(
    controllers: Sequence[str], *, dt: float = 1e-3, plant: str = DEFAULT_PLANT
) -> dict[str, Any]:
    """Metrics of each controller on each :func:`table1_cases` run on ``plant`` (JSON-ready)."""
    out: dict[str, Any] = {}
    for name, (params, command) in table1_cases().items():
        row: dict[str, Any] = {}
        for ctrl in controllers:
            check_assumption(ctrl, params, plant=plant)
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
