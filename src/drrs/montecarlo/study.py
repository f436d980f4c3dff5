"""Running the Monte-Carlo study: runs, payloads, the store configuration (:mod:`drrs.montecarlo`).

The runs go through :func:`drrs.batch.run_batch`: in this process, over a
pool of local processes, or on a Dask cluster. Plant ``i`` gives tasks
``2 i`` (step) and ``2 i + 1`` (harmonic); consecutive plants are bundled
into payloads of :func:`plants_per_chunk` plants, which depends on ``n``
only, so that cheap runs do not pay a process round trip (and a store commit)
each. With a :class:`~drrs.store.ResultStore` every payload is committed as it
finishes, keyed by its chunk index; the store's configuration
(:func:`study_config`) holds everything the records depend on, chunk size
included, so a resumed study neither loses nor repeats a run.

Worker processes find the controller by name: a built-in or an entry point of
the group ``drrs.controllers`` directly, a controller registered at run time
through the module path of its factory, from which :func:`drrs.batch.run_batch`
registers it again in each worker. A study over several processes refuses up
front a run-time controller they cannot import
(:func:`drrs.control.registry.worker_reference`).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from drrs.batch import run_batch
from drrs.commands import Command, Harmonic, Step
from drrs.control.registry import controller_names, worker_reference
from drrs.control.robust import check_geometry
from drrs.effects import RigEffects
from drrs.errors import ConfigError
from drrs.estimation.least_squares import LeastSquaresEstimator
from drrs.metrics import (
    final_error,
    max_abs_rotor_speed,
    rms_error,
    settling_time,
)
from drrs.model import DEFAULT_PLANT, check_plant, theta_true
from drrs.montecarlo.budget import check_study_budget
from drrs.montecarlo.distribution import (
    DISTRIBUTION,
    MIN_GEOMETRY_SINE,
    Draw,
    sample_draws,
)
from drrs.montecarlo.report import (
    DEFAULT_DT,
    DURATION,
    FEASIBILITY_RULE,
    HARMONIC_TOL,
    ORACLE,
    RECORD_SCHEMA,
    RIG_TOL,
    RIG_WINDOW,
    RMS_FROM,
    STEP_ATOL,
    STEP_RTOL,
    STEP_TOL,
    STOP_UNRESOLVED,
    _finite,
    _finite_list,
    build_report,
    criteria,
    has_rig_effects,
)
from drrs.montecarlo.rig import (
    SAMPLED_MAX_SUBSTEP,
    STREAM_NOISE,
    RunSetup,
    check_initial,
    effects_config,
    finite_effects,
    initial_config,
    initial_state,
    noise_entropy,
    plant_effects,
    plant_substep,
    sampled_settings,
)
from drrs.paper import paper_experiments
from drrs.params import PlantParams
from drrs.sampled import simulate_sampled
from drrs.sampled.controller import COMMAND_RATES
from drrs.simulation import simulate
from drrs.store import ResultStore, canonical
from drrs.validate import check_arguments

#: Most plants bundled into one payload (see :func:`plants_per_chunk`).
MAX_PLANTS_PER_CHUNK = 8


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
            "feasibility": FEASIBILITY_RULE,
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
    rate: float | None = None,
    effects: str | RigEffects | None = None,
    initial: str = "rest",
    command_rate: str = "exact",
) -> dict[str, Any]:
    """The configuration a study's result store is keyed on.

    Everything the records depend on: controller, plant model, number of
    plants, seed, step and duration, the chunk size,
    :func:`distribution_version`, and the rig: the sample rate, the effects
    (a preset's name, values, scaling rule and reference plant, or an
    object's values; :func:`drrs.montecarlo.rig.effects_config`) and the
    initial-state option with its ranges, and a filtered command rate.
    """
    r, e = sampled_settings(rate, effects)
    rig = rig_config(r, e, initial, command_rate)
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
        "stop_unresolved": STOP_UNRESOLVED,
        "duration": float(duration),
        "plants_per_chunk": plants_per_chunk(n),
        "criteria": criteria(duration, rig=has_rig_effects(rig)),
        **rig,
    }


def rig_config(
    rate: float | None,
    effects: str | RigEffects | None,
    initial: str,
    command_rate: str = "exact",
) -> dict[str, Any]:
    """The study's ``rate``, ``effects`` and ``initial`` as in its store key and report.

    A ``command_rate`` other than the exact one is added as a key of its own
    (so the stores of studies with the exact rate keep their key).
    """
    out: dict[str, Any] = {
        "rate": rate,
        "effects": effects_config(effects),
        "max_substep": None if rate is None else SAMPLED_MAX_SUBSTEP,
        "initial": initial_config(initial),
    }
    if command_rate != "exact":
        out["command_rate"] = command_rate
    return out


def check_assumption(controller: str, params: PlantParams) -> None:
    """Refuse a true plant outside the documented assumption of ``controller``.

    The study knows the true plants, which a controller never reads: ``robust``
    assumes a non-degenerate geometry (:func:`drrs.control.robust.check_geometry`,
    with its estimator's ``rcond_min``). No draw of the study's distribution
    (``|sin(beta_a - beta_b)| >= 0.25``) is refused.

    Raises
    ------
    ConfigError
        If the plant is outside the assumption.

    """
    if controller == "robust":
        check_geometry(params, rcond_min=LeastSquaresEstimator().rcond_min)


def warm_up(
    controller: str,
    draw: Draw,
    dt: float,
    plant: str = DEFAULT_PLANT,
    setup: RunSetup | None = None,
) -> None:
    """Compile (or load from the on-disk cache) the kernels once, before workers start.

    With a sampled ``setup``, the sampled loop's kernels of ``controller`` and
    of the oracle (which checks the failed runs).
    """
    if setup is not None and setup.rate is not None:
        for ctrl in dict.fromkeys((controller, ORACLE)):
            simulate_sampled(
                draw.params,
                controller=ctrl,
                command=Step(draw.step),
                duration=2.0 / setup.rate,
                rate=setup.rate,
                effects=setup.effects,
                max_substep=setup.max_substep,
                plant=plant,
            )
        return
    for ctrl in dict.fromkeys((controller, ORACLE)):
        for command in (Step(draw.step), Harmonic()):
            simulate(
                draw.params,
                controller=ctrl,
                command=command,
                duration=2 * dt,
                dt=dt,
                output_dt=dt,
                plant=plant,
            )


def run_setups(
    draws: Sequence[Draw],
    *,
    seed: int,
    rate: float | None,
    effects: str | RigEffects | None,
    initial: str,
    plant: str = DEFAULT_PLANT,
    command_rate: str = "exact",
) -> list[RunSetup]:
    """The :class:`RunSetup` of every task (step, harmonic per plant), in task order."""
    out = []
    for d in draws:
        x0 = initial_state(seed, d.index, initial)
        if rate is None or effects is None:
            out += [RunSetup(x0=x0)] * 2
            continue
        e = plant_effects(effects, d.params)
        h = plant_substep(d.params, e, plant)
        out += [
            RunSetup(
                x0=x0,
                rate=rate,
                effects=e,
                max_substep=h,
                noise_entropy=noise_entropy(seed, d.index, kind),
                command_rate=command_rate,
            )
            for kind in STREAM_NOISE
        ]
    return out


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
    rate: float | None = None,
    effects: str | RigEffects | None = None,
    initial: str = "rest",
    command_rate: str = "exact",
) -> dict[str, Any]:
    """Run the study and return the JSON-ready report.

    Parameters
    ----------
    controller : str
        A registered controller name. Over several processes (``jobs > 1``
        or a ``scheduler``) one registered at run time must be a module-level
        function of an importable module (or be declared as an entry point of
        the group ``drrs.controllers``), which the workers import.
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
    rate : float, optional
        Run every plant in the sampled-data loop at this rate [Hz]
        (:func:`drrs.sampled.simulate_sampled`), from 1 Hz to 10 kHz; default
        the continuous loop (or 500 Hz when ``effects`` is given).
    effects : str or RigEffects, optional
        Rig effects of the sampled loop: a preset name (``"quanser_aero2"``),
        scaled to each plant by :func:`drrs.effects.scaled_to`, or an object
        used as given on every plant; default none (exact angles).
    initial : {"rest", "random"}
        Each plant starts at rest at zero, or at a state drawn per plant from
        :data:`drrs.montecarlo.rig.INITIAL_RANGES`.
    command_rate : {"exact", "filtered"}
        The command's rate the sampled law is given
        (:class:`drrs.sampled.SampledController`); ``"filtered"`` needs the
        sampled loop (``rate`` or ``effects``).

    Notes
    -----
    A failed run is run again with the oracle; if the oracle fails too, the
    run (and its plant) is infeasible (:data:`FEASIBILITY_RULE`), and the
    report gives the success rate over all plants and over feasible ones.
    The noise and initial-state seeds are in :mod:`drrs.montecarlo.rig`.
    A study too large for this machine's memory or a day's time is refused
    before any plant is drawn, by the rule the command line applies
    (:func:`drrs.montecarlo.budget.check_study_budget`).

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
        initial=initial,
    )
    check_plant(plant)
    check_initial(initial)
    rate, effects = sampled_settings(rate, effects)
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
    if command_rate not in COMMAND_RATES:
        raise ConfigError(
            f"command_rate={command_rate!r} must be one of {', '.join(COMMAND_RATES)}"
        )
    if command_rate != "exact" and rate is None:
        raise ConfigError(
            f"command_rate={command_rate!r} applies to the sampled loop: give a rate or effects"
        )
    check_study_budget(
        n=n,
        dt=dt,
        rate=rate,
        jobs=jobs,
        duration=duration,
        hints=("lower n, shorten duration or raise dt", "lower n, shorten duration or lower rate"),
    )
    draws = sample_draws(n, seed)
    for d in draws:
        check_assumption(controller, d.params)
    setups = run_setups(
        draws,
        seed=seed,
        rate=rate,
        effects=effects,
        initial=initial,
        plant=plant,
        command_rate=command_rate,
    )
    tasks: list[Task] = [
        (d, controller, kind, dt, duration, plant, setups[2 * d.index + j])
        for d in draws
        for j, kind in enumerate(("step", "harmonic"))
    ]
    per = 2 * plants_per_chunk(n)
    payloads = [tasks[i : i + per] for i in range(0, len(tasks), per)]
    if scheduler is not None or (jobs > 1 and len(payloads) > 1):
        # Workers register a run-time controller again from its module path
        # (drrs.batch); refuse now, in one line, one they cannot import.
        worker_reference(controller)
    config = study_config(
        controller=controller,
        n=n,
        seed=seed,
        dt=dt,
        duration=duration,
        plant=plant,
        rate=rate,
        effects=effects,
        initial=initial,
        command_rate=command_rate,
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
    check = None if st is None else st.validate
    if st is not None:
        st.validate = chunk_check(payloads)
    try:
        if jobs > 1 or scheduler is not None:
            warm_up(controller, draws[0], dt, plant, setups[0])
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
        if st is not None:
            st.validate = check
        if opened is not None:
            opened.close()
    records: list[dict[str, Any]] = [r for c in chunks for r in c["runs"]]
    if len(records) != len(tasks):
        raise ConfigError(f"the store holds {len(records)} runs for a study of {len(tasks)}")
    return build_report(
        records,
        controller=controller,
        n=n,
        seed=seed,
        dt=dt,
        duration=duration,
        plant=plant,
        rig=rig_config(rate, effects, initial, command_rate),
    )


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
            check_assumption(ctrl, params)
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
