"""Running a scenario: every output checked to lie inside ``--out`` before any work."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drrs import plots
from drrs.errors import ConfigError
from drrs.model import DEFAULT_PLANT
from drrs.montecarlo import run_study
from drrs.result import metadata_path
from drrs.runio import write_json_atomic
from drrs.sampled import simulate_sampled
from drrs.scenario.load import RUN_HINT, Scenario
from drrs.simulation import simulate
from drrs.store import is_store_file
from drrs.validate import check_budget, check_scheduler

# --- running ---------------------------------------------------------------------


def _targets(scenario: Scenario, out: Path) -> list[tuple[str, Path]]:
    """Every file the scenario writes: its key, and the path inside ``out``."""
    names = scenario.settings["output"]
    found = [(f"output.{k}", out / v) for k, v in names.items()]
    if scenario.kind == "run" and "csv" in names:
        found.append(("output.csv (its metadata)", metadata_path(out / names["csv"])))
    return found


def _check_inside(where: str, path: Path, inside: Path) -> Path:
    """``path`` resolved, if it lies inside the resolved folder ``inside``, else raise."""
    real = path.resolve()
    if real == inside or not real.is_relative_to(inside):
        raise ConfigError(
            f"{where} {str(path)!r} leads outside the --out folder {str(inside)!r} (through a "
            "symlink); give a name inside --out that no symlink leads out of"
        )
    probe = real.parent
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(f"{where} {str(path)!r}: {str(probe)!r} is not a folder")
    return real


def _preflight(
    scenario: Scenario, out: Path, *, scheduler: str | None, overwrite: bool
) -> str | None:
    """Check where the scenario writes and connects, before any work; the scheduler checked.

    Raises
    ------
    ConfigError
        For an output leading outside ``out`` or onto an existing file (without
        ``overwrite``), a store that is not one, a run's CSV the disk cannot
        hold, or a ``scheduler`` that cannot be used.
    """
    src = scenario.source
    s = scenario.settings
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} exists and is not a folder")
    inside = out.resolve()
    seen: dict[Path, str] = {}
    for key, path in _targets(scenario, out):
        where = f"{src}: {key}"
        real = _check_inside(where, path, inside)
        if real in seen:
            raise ConfigError(f"{where} {str(path)!r} is also {seen[real]}; give another name")
        seen[real] = key
        if path.is_dir():
            raise ConfigError(f"{where} {str(path)!r} is a folder; give a file name")
        if (path.exists() or path.is_symlink()) and not overwrite:
            raise ConfigError(
                f"{where} {str(path)!r} exists; give --overwrite to replace it, or another name"
            )
    if scenario.kind == "run":
        if scheduler is not None:
            raise ConfigError(
                f"--scheduler applies to a montecarlo scenario; {src} is a run: drop --scheduler"
            )
        if "csv" in s["output"]:
            check_budget(s["estimate"], out=out / s["output"]["csv"], hint=RUN_HINT)
        return None
    if s["store"] is not None:
        path = out / s["store"]
        where = f"{src}: store"
        real = _check_inside(where, path, inside)
        if real in seen:
            raise ConfigError(f"{where} {str(path)!r} is also {seen[real]}; give another name")
        if path.is_dir():
            raise ConfigError(f"{where} {str(path)!r} is a folder; give a file name")
        # An existing store is resumed; any other existing file is not written over.
        if path.exists() and not is_store_file(path) and not overwrite:
            raise ConfigError(
                f"{where} {str(path)!r} exists and is not a result store; give --overwrite to "
                "replace it, or another name"
            )
    return check_scheduler(scheduler)


def run_scenario(
    scenario: Scenario,
    out_dir: str | Path = ".",
    *,
    scheduler: str | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Run a scenario and write its outputs into ``out_dir``.

    Parameters
    ----------
    scenario : Scenario
        From :func:`load_scenario`.
    out_dir : path
        The folder every output goes to; a file named in the scenario that
        would lead outside it (through a symlink) is refused.
    scheduler : str, optional
        A Monte-Carlo scenario's Dask scheduler (``"local"`` or an address),
        as :func:`drrs.montecarlo.run_study` takes it; a file never names one.
    overwrite : bool
        Replace existing output files; without it an existing one is refused.

    Returns
    -------
    dict
        ``{"result": Result}`` (run) or ``{"report": dict}`` (montecarlo), and
        ``"written"``: the paths of the files written.

    Raises
    ------
    ConfigError
        Before any work: for an output leading outside ``out_dir``, an existing
        output without ``overwrite``, a ``store`` that is an existing file but
        no result store, a CSV the disk cannot hold, a ``scheduler`` that
        cannot be reached or is given to a run.

    """
    out = Path(out_dir)
    scheduler = _preflight(scenario, out, scheduler=scheduler, overwrite=overwrite)
    s = scenario.settings
    if scenario.kind == "montecarlo":
        return _run_montecarlo(scenario, out, scheduler)
    kwargs: dict[str, Any] = {}
    if s["model"] is not None:
        kwargs["plant"] = s["model"]
    if s["rate"] is None:
        res = simulate(
            s["params"],
            controller=s["controller"],
            command=s["command"],
            duration=s["duration"],
            dt=s["dt"],
            output_dt=0.01 if s["output_dt"] is None else s["output_dt"],
            phi_v_limit=s["phi_v_limit"],
            **kwargs,
        )
    else:
        res = simulate_sampled(
            s["params"],
            controller=s["controller"],
            command=s["command"],
            duration=s["duration"],
            rate=s["rate"],
            effects=s["effects"],
            seed=s["seed"],
            actuator_lag=s["actuator_lag"],
            output_dt=s["output_dt"],
            max_substep=s["dt"],
            phi_v_limit=s["phi_v_limit"],
            **kwargs,
        )
    written = []
    if "csv" in s["output"]:
        path = out / s["output"]["csv"]
        res.to_csv(path)
        written.append(path)
    if "figure" in s["output"]:
        path = out / s["output"]["figure"]
        sampled = f", sampled at {s['rate']:g} Hz" if s["rate"] else ""
        fig = plots.plot_response(
            [(s["controller_name"], res)],
            title=f"{scenario.name}: {res.command}{sampled}",
            plant=s["model"] or DEFAULT_PLANT,
        )
        plots.save(fig, path)
        written.append(path)
    return {"result": res, "written": written}


def _run_montecarlo(scenario: Scenario, out: Path, scheduler: str | None) -> dict[str, Any]:
    s = scenario.settings
    store = s["store"]
    if store is not None:
        path = out / store
        if path.exists() and not is_store_file(path):
            path.unlink()  # not a store: replaced, as --overwrite asked (_preflight)
        store = str(path)
        path.parent.mkdir(parents=True, exist_ok=True)
    report = run_study(
        controller=s["controller"],
        n=s["n"],
        seed=s["seed"],
        dt=s["dt"],
        jobs=s["jobs"],
        scheduler=scheduler,
        store=store,
        duration=s["duration"],
        **s["extra"],
    )
    written = []
    if "json" in s["output"]:
        path = out / s["output"]["json"]
        write_json_atomic(path, report)
        written.append(path)
    if "figure" in s["output"]:
        path = out / s["output"]["figure"]
        plots.save(plots.plot_montecarlo(report, title=""), path)
        written.append(path)
    return {"report": report, "written": written}
