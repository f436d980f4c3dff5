"""``drrs paper`` and ``drrs montecarlo``: many runs, in parallel, summarised."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from drrs import plots
from drrs.cli.options import DEFAULT_PLANT, _finite_option, _plant_kw, seed_option
from drrs.cli.usage import _Parser
from drrs.control.designs import controller_names
from drrs.effects import effects_preset_names
from drrs.errors import ConfigError
from drrs.experiments import run_paper
from drrs.montecarlo import DEFAULT_DT, run_study
from drrs.montecarlo.budget import check_study_budget
from drrs.montecarlo.report import RIG_WINDOW, has_rig_effects
from drrs.montecarlo.rig import MAX_RATE, MIN_RATE, ScaledEffects, sampled_settings
from drrs.presetfile import read_preset_file
from drrs.runio import write_json_atomic
from drrs.sampled.controller import COMMAND_RATES
from drrs.validate import (
    PLANTS,
    check_output_path,
    check_scheduler,
)
from drrs.verdict import EXIT_LIMIT, EXIT_NONFINITE, EXIT_OK, TRACK_TOL, TRACK_WINDOW


def _jobs(value: int) -> int:
    if value < 0:
        raise ConfigError(f"--jobs {value} must be 0 (one per core) or a number of processes")
    return (os.cpu_count() or 1) if value == 0 else value


def _cmd_paper(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ConfigError(f"--duration {args.duration:g} must be a positive number of seconds")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {args.out!r} exists and is not a folder; choose a folder path")
    check_output_path(out / "metrics.json", "--out")
    data = run_paper(out, duration=args.duration, jobs=_jobs(args.jobs), progress=not args.quiet)
    runs: dict[str, dict[str, Any]] = {}
    for key, suffix in (("runs", ""), ("runs_gimbal", " (gimbal)")):
        for name, entry in (data.get(key) or {}).items():
            runs[name + suffix] = entry

    def worst(field: str) -> tuple[str, float] | None:
        vals = [
            (n, max(abs(v) for v in e[field] if v is not None))
            for n, e in runs.items()
            if isinstance(e.get(field), list) and any(v is not None for v in e[field])
        ]
        return max(vals, key=lambda nv: nv[1]) if vals else None

    bad = {n: str(e.get("status")) for n, e in runs.items() if e.get("status") != "ok"}
    untracked = [
        n for n, e in runs.items() if e.get("status") == "ok" and e.get("tracked") is False
    ]
    fe, rms = worst("final_error"), worst("rms_error_after_10s")
    parts = [
        f"{len(runs)} runs completed"
        if not bad
        else f"{len(bad)} of {len(runs)} runs stopped early ("
        + ", ".join(f"{n}: {st}" for n, st in bad.items())
        + ")"
    ]
    done = len(runs) - len(bad)
    parts.append(
        f"{done - len(untracked)} of {done} completed runs tracked their command "
        f"(RMS error over the last {TRACK_WINDOW:g} s below {TRACK_TOL:g} rad)"
        + (f"; did NOT track: {', '.join(untracked)}" if untracked else "")
    )
    if fe is not None:
        parts.append(f"largest final error {fe[1]:.3g} rad ({fe[0]})")
    if rms is not None:
        parts.append(f"largest RMS error after 10 s {rms[1]:.3g} rad ({rms[0]})")
    print(f"drrs paper: {'; '.join(parts)}; results in {args.out}", file=sys.stderr)
    if "nonfinite" in bad.values():
        return EXIT_NONFINITE
    return EXIT_LIMIT if bad else EXIT_OK


# --- montecarlo ----------------------------------------------------------------------


def _rig_options(args: argparse.Namespace) -> tuple[float | None, str | None]:
    """``--rate`` and ``--effects`` as :func:`drrs.montecarlo.run_study` takes them, checked."""
    rate = args.rate
    if rate is not None and not (math.isfinite(rate) and MIN_RATE <= rate <= MAX_RATE):
        raise ConfigError(
            f"--rate {rate:g} must be a sample rate from {MIN_RATE:g} to {MAX_RATE:g} Hz, "
            "e.g. --rate 500 (or no --rate for the continuous study)"
        )
    effects: Any = args.effects
    if args.preset_file is not None:
        if args.effects is not None:
            raise ConfigError(
                f"--effects {args.effects} and --preset-file {args.preset_file} both give the "
                "rig effects; keep one"
            )
        pf = read_preset_file(args.preset_file)
        if pf.plant != args.plant:
            raise ConfigError(
                f"--preset-file {args.preset_file} holds for the {pf.plant} plant model, not the "
                f"{args.plant}; give --plant {pf.plant}"
            )
        # the file's effects belong to its plant: scaled to each plant, as a preset's
        effects = ScaledEffects(pf.effects, pf.params, f"file:{args.preset_file}")
    r, _ = sampled_settings(rate, effects)
    return r, effects


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    out = check_output_path(args.out, "--out", suffix=".json")
    png = check_output_path(out.with_suffix(".png"), "--out (its PNG)")
    for option, path in (("--out", out), ("--out (its PNG)", png)):
        if (path.exists() or path.is_symlink()) and not args.overwrite:
            raise ConfigError(
                f"{option} {str(path)!r} exists; give --overwrite to replace it, or another name"
            )
    if args.store is not None:
        # an existing store is resumed (ResultStore refuses a file that is not one)
        if Path(args.store).resolve() in (out.resolve(), png.resolve()):
            raise ConfigError(f"--store {args.store!r} is an --out file; give another path")
        if not Path(args.store).exists():
            check_output_path(args.store, "--store")
    if args.n < 1:
        raise ConfigError(f"--n {args.n} must be at least 1")
    if args.dt is not None:
        _finite_option("--dt", args.dt)
    rate, effects = _rig_options(args)
    if rate is not None and args.dt is not None:
        raise ConfigError(
            "--dt is the continuous loop's step; the sampled loop (--rate, --effects) "
            "integrates the plant in substeps of its own: drop --dt"
        )
    jobs = _jobs(args.jobs)
    dt = DEFAULT_DT if args.dt is None else args.dt
    check_study_budget(n=args.n, dt=dt, rate=rate, jobs=jobs)
    scheduler = check_scheduler(args.scheduler)
    if args.command_rate != "exact" and rate is None:
        raise ConfigError(
            "--command-rate filtered applies to the sampled loop: give --rate HZ too "
            "(e.g. --rate 500)"
        )
    rig_kw: dict[str, Any] = {}
    if rate is not None or args.initial != "rest":
        rig_kw = {"rate": rate, "effects": effects, "initial": args.initial}
    if args.command_rate != "exact":
        rig_kw["command_rate"] = args.command_rate
    report = run_study(
        controller=args.controller,
        n=args.n,
        seed=args.seed,
        dt=dt,
        jobs=jobs,
        scheduler=scheduler,
        store=args.store,
        progress=not args.quiet,
        **_plant_kw(run_study, args.plant),
        **rig_kw,
    )
    write_json_atomic(out, report)
    plots.save(plots.plot_montecarlo(report), str(out.with_suffix(".png")))
    lo, hi = report["ci95"]
    errs = [
        max(e for e in r["tracking_error"] if e is not None)
        for r in report.get("runs", [])
        if r.get("tracking_error") and any(e is not None for e in r["tracking_error"])
    ]
    judged = (
        f"RMS over the last {RIG_WINDOW:g} s"
        if has_rig_effects(report)
        else "step: final, harmonic: RMS from 10 s"
    )
    err_text = (
        f"; judged error ({judged}) median {np.median(errs):.3g} rad, worst {max(errs):.3g} rad"
        if errs
        else ""
    )
    n_inf = report.get("infeasible", 0)
    if report.get("ci95_feasible") is not None:
        flo, fhi = report["ci95_feasible"]
        feas_text = (
            f"; {n_inf} infeasible, success over the {report['feasible']} feasible "
            f"{100 * report['success_rate_feasible']:.2f} % "
            f"(95 % CI {100 * flo:.2f}-{100 * fhi:.2f} %)"
        )
    else:
        feas_text = f"; {n_inf} infeasible, none feasible"
    rig_text = ""
    if rate is not None:
        label = effects.name if isinstance(effects, ScaledEffects) else effects
        rig_text = f" sampled at {rate:g} Hz, effects {label or 'ideal'}"
        rig_text += ", scaled per plant," if effects and effects != "paper" else ","
    if args.initial != "rest":
        rig_text += f" initial state {args.initial},"
    if args.command_rate != "exact":
        rig_text += f" command rate {args.command_rate},"
    print(
        f"drrs montecarlo: {args.controller}:{rig_text} success "
        f"{report['successes']}/{report['n']} = "
        f"{100 * report['success_rate']:.2f} % (95 % CI {100 * lo:.2f}-{100 * hi:.2f} %)"
        f"{feas_text}{err_text}; wrote {args.out} and {out.with_suffix('.png')}",
        file=sys.stderr,
    )
    return EXIT_OK


def add_parsers(sub: argparse._SubParsersAction[_Parser]) -> None:
    """Add the ``drrs paper`` and ``drrs montecarlo`` subcommands to ``sub``."""
    p = sub.add_parser(
        "paper",
        help="reproduce every experiment of the paper's section 4",
        description="Run the 14 experiments of the paper's section 4 on both plant models, and "
        "the comparison of the paper's design with robust and the oracle, and write ten figures "
        "(the paper's seven, one overlaying the two plant models, two comparing the designs) "
        "and metrics.json.",
    )
    p.add_argument("--out", required=True, help="output folder for figures and metrics.json")
    p.add_argument("--duration", type=float, default=20.0, help="length of each run [s]")
    p.add_argument("--jobs", type=int, default=0, help="worker processes (0: one per core)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_paper)

    m = sub.add_parser(
        "montecarlo",
        help="success rate of a controller over random plants (JSON and PNG)",
        description="Run a controller on random plants of unknown geometry and scale; write "
        "the success rate (JSON) and a PNG over the geometry plane.",
    )
    m.add_argument(
        "--controller", default="robust", choices=controller_names(), help="controller studied"
    )
    m.add_argument(
        "--plant",
        default=DEFAULT_PLANT,
        choices=PLANTS,
        help="plant model: gimbal (physical) or paper (the paper's printed equations)",
    )
    m.add_argument("--n", type=int, default=500, help="number of random plants")
    m.add_argument("--seed", type=seed_option, default=0, help="seed of the draws")
    m.add_argument(
        "--dt",
        type=float,
        default=None,
        help="base integration step of the continuous loop [s] (default 0.02)",
    )
    m.add_argument(
        "--jobs",
        type=int,
        default=0,
        help="worker processes, or Dask workers with --scheduler local (0: one per core)",
    )
    m.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on Dask: 'local' starts a LocalCluster of --jobs workers, anything else is a "
        "scheduler address (tcp://host:8786); default: this machine's processes",
    )
    m.add_argument(
        "--store",
        default=None,
        metavar="FILE.sqlite",
        help="SQLite store the runs stream into; the same command with the same store resumes "
        "where it stopped",
    )
    m.add_argument(
        "--rate",
        type=float,
        default=None,
        metavar="HZ",
        help="run each plant in the sampled-data loop at this rate (1 to 10000 Hz), from "
        "encoder angles; alone: ideal effects (exact angles, no rotor limit); default: "
        "continuous (500 Hz with --effects)",
    )
    m.add_argument(
        "--effects",
        default=None,
        choices=effects_preset_names(),
        help="rig effects of the sampled loop: quanser_aero2 (the Aero 2's, scaled to each "
        "plant's size, docs/rig.md) or paper (none); without --rate the loop runs at 500 Hz",
    )
    m.add_argument(
        "--preset-file",
        default=None,
        metavar="FILE",
        help="rig effects from a preset file (e.g. written by drrs identify), scaled to each "
        "plant from the file's own plant as --effects scales a preset's; without --rate the "
        "loop runs at 500 Hz",
    )
    m.add_argument(
        "--initial",
        default="rest",
        choices=("rest", "random"),
        help="initial state: at rest at zero, or drawn per plant (pitch within 0.3 rad, any "
        "yaw, rates within 0.5 rad/s; docs/rig.md)",
    )
    m.add_argument(
        "--command-rate",
        default="exact",
        choices=COMMAND_RATES,
        help="the command's rate the sampled law is given: exact (default) or through the "
        "same rate filter as the measured rates (drrs simulate --help)",
    )
    m.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing report (--out and its PNG); without it they are refused "
        "(the --store of the same study is resumed, not replaced)",
    )
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.add_argument("--out", required=True, help="JSON file to write (the PNG goes next to it)")
    m.set_defaults(func=_cmd_montecarlo)
