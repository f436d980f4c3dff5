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
from pathlib import Path
from typing import Any

from drrs.batch import check_local_jobs, run_batch
from drrs.commands import Harmonic, Step
from drrs.control.registry import controller_names, make_controller, worker_reference
from drrs.errors import ConfigError
from drrs.model import DEFAULT_PLANT, check_plant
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
    ORACLE,
    RECORD_SCHEMA,
    RMS_FROM,
    STEP_ATOL,
    STEP_RTOL,
    STOP_UNRESOLVED,
    build_report,
    criteria,
    has_rig_effects,
)
from drrs.montecarlo.rig import (
    SAMPLED_MAX_SUBSTEP,
    STREAM_NOISE,
    RunSetup,
    StudyEffects,
    check_initial,
    effects_config,
    initial_config,
    initial_state,
    noise_entropy,
    plant_effects,
    plant_substep,
    sampled_settings,
)
from drrs.montecarlo.runs import Task, _run_chunk, chunk_check
from drrs.sampled import simulate_sampled
from drrs.sampled.controller import COMMAND_RATES
from drrs.simulation import simulate
from drrs.store import ResultStore, canonical
from drrs.validate import check_arguments

#: Most plants bundled into one payload (see :func:`plants_per_chunk`).
MAX_PLANTS_PER_CHUNK = 8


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
    effects: StudyEffects | None = None,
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
    effects: StudyEffects | None,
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
    effects: StudyEffects | None,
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
    effects: StudyEffects | None = None,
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
    effects : str, RigEffects or ScaledEffects, optional
        Rig effects of the sampled loop: a preset name (``"quanser_aero2"``),
        scaled to each plant by :func:`drrs.effects.scaled_to`, a
        :class:`~drrs.montecarlo.rig.ScaledEffects` (effects with their own
        plant, e.g. a preset file's, scaled alike), or a ``RigEffects`` used as
        given on every plant; default none (exact angles).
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
    check_local_jobs(jobs, scheduler)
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
    # one design, whose assumption each true plant must meet (built once: a
    # controller's assumption does not depend on the plant it was built for)
    design = make_controller(controller, draws[0].params, plant=plant)
    for d in draws:
        design.check_assumption(d.params)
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
