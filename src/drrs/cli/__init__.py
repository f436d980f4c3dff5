"""The ``drrs`` command line.

Every input error is reported as one line on standard error with exit code 2,
before any work starts, and no output file is left behind. A run's summary
line gives its final error and its RMS error against the command; its exit
code says how it ended (:mod:`drrs.verdict`): 0 completed (and met its
``--require-rms`` / ``--require-final`` criterion), 3 pitch limit, 4 not
finite, 5 supervisor trip, 6 criterion missed, 130 interrupted (Ctrl-C),
143 terminated (SIGTERM).
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager, contextmanager, suppress
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any, NoReturn

from drrs.batch import Terminated
from drrs.commands import INTERPOLATIONS, Command, parse_command
from drrs.control.designs import controller_names
from drrs.effects import EFFECT_NAMES, RigEffects, effects_with_overrides, preset_effects
from drrs.errors import ConfigError, DrrsError
from drrs.params import PARAMETER_NAMES, PlantParams, preset, preset_names, with_overrides
from drrs.validate import (
    PLANTS,
    PROGRESS_AFTER,
    SECONDS_PER_STEP_FAST,
    Estimate,
    check_budget,
    check_output_path,
    check_scheduler,
    estimate_run,
    human_seconds,
    parse_vector,
)
from drrs.validate import parse_number as _parse_number
from drrs.verdict import (
    EXIT_INTERRUPTED,
    EXIT_LIMIT,
    EXIT_NONFINITE,
    EXIT_OK,
    EXIT_TERMINATED,
    EXIT_USAGE,
    Verdict,
    errors,
    exit_codes_text,
    judge,
    verdict,
)

if TYPE_CHECKING:
    from numpy.typing import NDArray

    FloatArray = NDArray[Any]

#: Defaults shared by ``simulate``, ``run`` and ``replay``: the paper's plant,
#: controller and step command (section 4.1).
DEFAULT_PRESET = "paper"
DEFAULT_CONTROLLER = "paper"
DEFAULT_COMMAND = "step:pi/4,-pi/3"
DEFAULT_PLANT = "gimbal"

EPILOG = "exit codes:\n" + exit_codes_text()
#: Memory a Monte-Carlo run's record and its draw hold until the report [bytes].
MONTECARLO_BYTES_PER_RUN = 4000.0


def _version() -> str:
    from drrs import __version__

    return __version__


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's layout and shows each option's default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "%(default)" not in text
            and "default" not in text
            and action.option_strings
            and default is not None
            and default is not False
            and default != []
            and default is not argparse.SUPPRESS
        ):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit code 2."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        kwargs.setdefault("epilog", EPILOG)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message.splitlines()[0][:300]}\n")


def parse_number(text: str, what: str) -> float:
    """A number, or an expression in ``pi`` such as ``-pi/4`` or ``3*pi/4``.

    See :func:`drrs.validate.parse_number` (no ``eval``; bounded magnitude).
    """
    return _parse_number(text, what)


def parse_sets(items: Sequence[str]) -> dict[str, float]:
    """Parse ``NAME=VALUE`` items of ``--set`` (values may use ``pi``, e.g. ``pi/4``)."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(f"--set {item[:60]!r}: expected NAME=VALUE, e.g. --set kf=4e-3")
        if name not in PARAMETER_NAMES:
            raise ConfigError(
                f"--set {item[:60]!r}: unknown parameter {name[:30]!r}; "
                f"settable names are {' '.join(PARAMETER_NAMES)}"
            )
        out[name] = parse_number(text, f"--set {name}")
    return out


# --- signals ------------------------------------------------------------------------

#: How long a second interrupt waits for the cleanup of the first before the
#: process exits at once [s].
FORCE_EXIT_AFTER = 5.0


def _inside_compiled_call(frame: FrameType | None) -> bool:
    """True if Python code runs here on behalf of a compiled (numba) kernel.

    Such a kernel calls back into Python as it returns; an exception raised
    there is not expected by the kernel and crashes the interpreter.
    """
    depth = 0
    while frame is not None and depth < 4:
        if f"{os.sep}numba{os.sep}" in frame.f_code.co_filename:
            return True
        frame, depth = frame.f_back, depth + 1
    return False


class _Signals:
    """SIGINT and SIGTERM for the command line.

    The first raises :class:`KeyboardInterrupt` (:class:`~drrs.batch.Terminated`
    for SIGTERM), so that pools, clusters, files and motors are cleaned up on
    the way out; if it arrives while Python code runs inside a compiled
    kernel's call, it is raised 50 ms later, outside it. Later signals are
    ignored while the cleanup runs, unless it has taken more than
    :data:`FORCE_EXIT_AFTER` seconds: then the process exits at once (its
    workers die with it).
    """

    def __init__(self) -> None:
        self.reset()
        self.cmd = ""

    def reset(self) -> None:
        self.first: int | None = None
        self.raised = False
        self.when = 0.0

    def code(self) -> int:
        return EXIT_TERMINATED if self.first == signal.SIGTERM else EXIT_INTERRUPTED

    def handler(self, signum: int, frame: FrameType | None) -> None:
        if self.raised:
            if time.monotonic() - self.when > FORCE_EXIT_AFTER:
                with _quiet():
                    os.write(2, f"drrs {self.cmd}: interrupted again; exiting now\n".encode())
                os._exit(self.code())
            return
        if self.first is None:
            self.first = signum
        if _inside_compiled_call(frame):
            retry = threading.Timer(0.05, os.kill, (os.getpid(), self.first))
            retry.daemon = True
            retry.start()
            return
        self.raised = True
        self.when = time.monotonic()
        raise Terminated if self.first == signal.SIGTERM else KeyboardInterrupt

    @contextmanager
    def installed(self) -> Iterator[None]:
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        old_int = signal.signal(signal.SIGINT, self.handler)
        old_term = signal.signal(signal.SIGTERM, self.handler)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)


def _quiet() -> AbstractContextManager[None]:
    """A message that cannot be written (a closed stream) is not an error."""
    return suppress(Exception)


_SIGNALS = _Signals()


# --- shared option handling ----------------------------------------------------------


def _accepts(func: Callable[..., Any], name: str) -> bool:
    try:
        return name in inspect.signature(func).parameters
    except (TypeError, ValueError):
        return False


def _plant_kw(func: Callable[..., Any], plant: str) -> dict[str, Any]:
    """``{"plant": plant}`` if ``func`` takes it; ``--plant paper`` needs that."""
    if _accepts(func, "plant"):
        return {"plant": plant}
    if plant != DEFAULT_PLANT:
        raise ConfigError(
            f"--plant {plant}: this version of drrs simulates only the {DEFAULT_PLANT}"
        )
    return {}


def _params(args: argparse.Namespace) -> PlantParams:
    return with_overrides(preset(args.preset), parse_sets(args.set))


def _command(args: argparse.Namespace) -> Command:
    return parse_command(args.command, interp=args.interp)


def _x0(args: argparse.Namespace) -> FloatArray | None:
    import numpy as np

    if args.x0 is None:
        return None
    return np.array(parse_vector(args.x0, "--x0 PHI_V,PHI_H,DPHI_V,DPHI_H", 4))


def _criterion(args: argparse.Namespace) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in ("require_rms", "require_final"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise ConfigError(
                f"--{name.replace('_', '-')} {v:g} must be a non-negative angle [rad]"
            )
        out[name] = v
    if not (math.isfinite(args.rms_from) and args.rms_from >= 0):
        raise ConfigError(f"--rms-from {args.rms_from:g} must be a non-negative time [s]")
    return out


def _phi_v_limit(args: argparse.Namespace) -> float:
    v = args.phi_v_limit
    if not (math.isfinite(v) and 0 < v < 90):
        raise ConfigError(f"--phi-v-limit {v:g} must lie between 0 and 90 deg")
    return math.radians(v)


def _finite_option(name: str, value: float | None, *, positive: bool = True) -> None:
    if value is None:
        return
    if not math.isfinite(value) or (positive and value <= 0):
        raise ConfigError(f"{name} {value:g} must be a positive finite number")


class _Ticker:
    """Progress of a long computation: elapsed time against the estimate, on stderr.

    A background thread writes a line every few seconds (in place on a
    terminal). It can only write while the computation lets other threads
    run (the Python loops do; a compiled kernel runs to its end).
    """

    def __init__(self, cmd: str, est: Estimate, *, enabled: bool) -> None:
        self.cmd, self.est, self.enabled = cmd, est, enabled and est.seconds > PROGRESS_AFTER
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._tty = bool(getattr(sys.stderr, "isatty", lambda: False)())

    def __enter__(self) -> _Ticker:
        if self.enabled:
            print(f"drrs {self.cmd}: {self.est.describe()} (estimated)", file=sys.stderr)
            self.t0 = time.monotonic()
            self._thread = threading.Thread(target=self._run, daemon=True)
            self._thread.start()
        return self

    #: Seconds between progress lines (on a terminal, between redraws).
    period, tty_period = 5.0, 0.5

    def _run(self) -> None:
        period = self.tty_period if self._tty else self.period
        while not self._stop.wait(period):
            el = time.monotonic() - self.t0
            line = (
                f"drrs {self.cmd}: running, {human_seconds(el)} elapsed of about "
                f"{human_seconds(self.est.seconds)}"
            )
            with _quiet():
                sys.stderr.write(("\r" + line + "\x1b[K") if self._tty else line + "\n")
                sys.stderr.flush()

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)
            if self._tty:
                with _quiet():
                    sys.stderr.write("\n")


def _report(cmd: str, head: str, v: Verdict, tail: str) -> int:
    print(f"drrs {cmd}: {head}; {v.summary()}; {tail}", file=sys.stderr)
    return v.exit_code


# --- simulate ------------------------------------------------------------------------


def _cmd_simulate(args: argparse.Namespace) -> int:

    from drrs.simulation import check_start, simulate

    out = check_output_path(args.out, "--out")
    sampled = args.rate is not None or args.effects is not None or bool(args.effect)
    if sampled and args.rate is None:
        raise ConfigError(
            "--effects and --effect apply to the sampled loop: give --rate HZ too (e.g. --rate 500)"
        )
    for name in ("duration", "dt", "output_dt", "rate"):
        _finite_option(f"--{name.replace('_', '-')}", getattr(args, name))
    if args.output_dt < args.dt and not sampled:
        raise ConfigError(
            f"--output-dt {args.output_dt:g} must not be smaller than --dt {args.dt:g}"
        )
    crit = _criterion(args)
    limit = _phi_v_limit(args)
    params, command, x0 = _params(args), _command(args), _x0(args)
    check_start(x0, command, args.duration, limit)
    est = check_budget(
        estimate_run(duration=args.duration, dt=args.dt, output_dt=args.output_dt, rate=args.rate),
        out=out,
    )
    if sampled:
        from drrs.sampled import simulate_sampled

        if args.rate is not None and args.output_dt is not None:
            every = round(args.output_dt * args.rate)
            if every < 1 or abs(every / args.rate - args.output_dt) > 1e-9 * max(1, args.output_dt):
                raise ConfigError(
                    f"--output-dt {args.output_dt:g} s is not a multiple of the sample period "
                    f"{1 / args.rate:g} s of --rate {args.rate:g}; choose a multiple"
                )
        effects = _effects_from_args(args)
        call: Callable[[], Any] = lambda: simulate_sampled(  # noqa: E731
            params,
            controller=args.controller,
            command=command,
            duration=args.duration,
            rate=args.rate,
            effects=effects,
            seed=args.seed,
            actuator_lag=args.actuator_lag,
            output_dt=args.output_dt,
            max_substep=args.dt,
            phi_v_limit=limit,
            x0=x0,
            **_plant_kw(simulate_sampled, args.plant),
        )
        label = f", sampled at {args.rate:g} Hz"
    else:
        call = lambda: simulate(  # noqa: E731
            params,
            controller=args.controller,
            command=command,
            duration=args.duration,
            dt=args.dt,
            output_dt=args.output_dt,
            phi_v_limit=limit,
            x0=x0,
            **_plant_kw(simulate, args.plant),
        )
        label = ""
    with _Ticker("simulate", est, enabled=not args.quiet):
        res = call()
    v = verdict(res, rms_from=args.rms_from, **crit)
    try:
        res.to_csv(out)
    except OSError as exc:
        raise ConfigError(f"--out {args.out!r}: cannot write ({exc.strerror or exc})") from None
    return _report(
        "simulate",
        f"{res.controller}, {res.command}{label}: {res.status} ({res.message})",
        v,
        f"{len(res.t)} rows written to {args.out}",
    )


# --- paper ---------------------------------------------------------------------------


def _jobs(value: int) -> int:
    if value < 0:
        raise ConfigError(f"--jobs {value} must be 0 (one per core) or a number of processes")
    return (os.cpu_count() or 1) if value == 0 else value


def _cmd_paper(args: argparse.Namespace) -> int:
    from drrs.experiments import run_paper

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
    fe, rms = worst("final_error"), worst("rms_error_after_10s")
    parts = [
        f"{len(runs)} runs completed"
        if not bad
        else f"{len(bad)} of {len(runs)} runs stopped early ("
        + ", ".join(f"{n}: {st}" for n, st in bad.items())
        + ")"
    ]
    if fe is not None:
        parts.append(f"largest final error {fe[1]:.3g} rad ({fe[0]})")
    if rms is not None:
        parts.append(f"largest RMS error after 10 s {rms[1]:.3g} rad ({rms[0]})")
    print(f"drrs paper: {'; '.join(parts)}; results in {args.out}", file=sys.stderr)
    if "nonfinite" in bad.values():
        return EXIT_NONFINITE
    return EXIT_LIMIT if bad else EXIT_OK


# --- montecarlo ----------------------------------------------------------------------


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    import numpy as np

    from drrs.montecarlo import DEFAULT_DT, DURATION, run_study
    from drrs.runio import write_json_atomic

    out = check_output_path(args.out, "--out", suffix=".json")
    check_output_path(out.with_suffix(".png"), "--out (its PNG)")
    if args.store is not None:
        if Path(args.store).resolve() == out.resolve():
            raise ConfigError(f"--store {args.store!r} is the --out file; give another path")
        if not Path(args.store).exists():
            check_output_path(args.store, "--store")
    if args.n < 1:
        raise ConfigError(f"--n {args.n} must be at least 1")
    if args.dt is not None:
        _finite_option("--dt", args.dt)
    jobs = _jobs(args.jobs)
    dt = DEFAULT_DT if args.dt is None else args.dt
    runs = 2 * args.n
    steps = runs * (DURATION / dt)
    check_budget(
        Estimate(
            steps=steps,
            rows=runs,
            seconds=steps * SECONDS_PER_STEP_FAST / jobs,
            memory=runs * MONTECARLO_BYTES_PER_RUN,
            csv_bytes=0.0,
            unit="runs",
        ),
        hint="lower --n or raise --dt",
    )
    scheduler = check_scheduler(args.scheduler)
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
    )
    write_json_atomic(out, report)
    from drrs import plots

    plots.save(plots.plot_montecarlo(report), str(out.with_suffix(".png")))
    lo, hi = report["ci95"]
    errs = [
        max(e for e in r["tracking_error"] if e is not None)
        for r in report.get("runs", [])
        if r.get("tracking_error") and any(e is not None for e in r["tracking_error"])
    ]
    err_text = (
        f"; judged error (step: final, harmonic: RMS from 10 s) median {np.median(errs):.3g} rad, "
        f"worst {max(errs):.3g} rad"
        if errs
        else ""
    )
    print(
        f"drrs montecarlo: {args.controller}: success {report['successes']}/{report['n']} = "
        f"{100 * report['success_rate']:.2f} % (95 % CI {100 * lo:.2f}-{100 * hi:.2f} %)"
        f"{err_text}; wrote {args.out} and {out.with_suffix('.png')}",
        file=sys.stderr,
    )
    return EXIT_OK


# --- parsers -------------------------------------------------------------------------


def _add_plant_options(s: argparse.ArgumentParser, *, from_recording: bool = False) -> None:
    dflt = "the recording's" if from_recording else None
    s.add_argument(
        "--preset",
        default=None if from_recording else DEFAULT_PRESET,
        choices=preset_names(),
        help="base plant parameters" + (f" (default: {dflt})" if dflt else ""),
    )
    s.add_argument(
        "--plant",
        default=None if from_recording else DEFAULT_PLANT,
        choices=PLANTS,
        help="plant model: gimbal (the physical equations of motion) or paper (the paper's "
        "printed equations)" + (f" (default: {dflt})" if dflt else ""),
    )
    s.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"override a plant parameter ({' '.join(PARAMETER_NAMES)}; SI; values may be "
        "written pi/4); repeatable" + (f" (default: {dflt})" if dflt else ""),
    )


def _add_run_options(s: argparse.ArgumentParser) -> None:
    _add_plant_options(s)
    s.add_argument(
        "--controller", default=DEFAULT_CONTROLLER, choices=controller_names(), help="controller"
    )
    s.add_argument(
        "--command",
        default=DEFAULT_COMMAND,
        metavar="SPEC",
        help="step:RV,RH | steps:T1:RV,RH;T2:RV,RH;... | harmonic | harmonic:A,W | csv:PATH "
        "(rad, rad/s, s; default: %(default)s, the paper's step)",
    )
    s.add_argument(
        "--interp",
        default="linear",
        choices=INTERPOLATIONS,
        help="interpolation of a csv:PATH command",
    )
    s.add_argument(
        "--x0",
        default=None,
        metavar="PHI_V,PHI_H,DPHI_V,DPHI_H",
        help="initial state [rad, rad/s] (default: at rest at zero)",
    )


def _add_verdict_options(s: argparse.ArgumentParser) -> None:
    s.add_argument(
        "--require-rms",
        type=float,
        default=None,
        metavar="RAD",
        help="exit 6 unless the RMS error (largest axis) is at most this",
    )
    s.add_argument(
        "--require-final",
        type=float,
        default=None,
        metavar="RAD",
        help="exit 6 unless the final error (largest axis) is at most this",
    )
    s.add_argument(
        "--rms-from",
        type=float,
        default=0.0,
        metavar="S",
        help="start of the RMS error window [s]",
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``drrs`` argument parser."""
    from drrs.simulation import DEFAULT_PHI_V_LIMIT

    parser = _Parser(prog="drrs", description="Adaptive control of dual-rotor rotational systems.")
    parser.add_argument("--version", action="version", version=f"drrs {_version()}")
    sub = parser.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    s = sub.add_parser(
        "simulate",
        help="simulate one closed-loop run and write it as CSV",
        description="Simulate one closed-loop run (continuous, or sampled with --rate) and "
        "write it as CSV; the summary gives the final and RMS error against the command.",
    )
    _add_run_options(s)
    s.add_argument("--duration", type=float, default=20.0, help="length of the run [s]")
    s.add_argument(
        "--dt", type=float, default=1e-3, help="integration step (sampled: largest substep) [s]"
    )
    s.add_argument("--output-dt", type=float, default=0.01, help="CSV row spacing [s]")
    s.add_argument(
        "--phi-v-limit",
        type=float,
        default=round(math.degrees(DEFAULT_PHI_V_LIMIT), 6),
        help="stop when |phi_v| reaches this [deg]",
    )
    s.add_argument("--out", required=True, help="CSV file to write")
    _add_sampled_options(s, rate_default=None)
    _add_verdict_options(s)
    s.add_argument("--quiet", action="store_true", help="no estimate or progress lines")
    s.set_defaults(func=_cmd_simulate)

    _add_rig_parsers(sub)
    # Figures, animations and scenario files: each module adds its subcommand,
    # whose handler is its main(args).
    from drrs import animate, plots, scenario

    for module in (plots, animate, scenario):
        module.add_parser(sub)

    p = sub.add_parser(
        "paper",
        help="reproduce every experiment of the paper's section 4",
        description="Run the 14 experiments of the paper's section 4 and write seven figures "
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
    m.add_argument("--seed", type=int, default=0, help="seed of the draws")
    m.add_argument(
        "--dt", type=float, default=None, help="base integration step [s] (default 0.02)"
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
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.add_argument("--out", required=True, help="JSON file to write (the PNG goes next to it)")
    m.set_defaults(func=_cmd_montecarlo)
    return parser


# --- Sampled-data loop and rigs -------------------------------------------------


def _add_sampled_options(s: argparse.ArgumentParser, *, rate_default: float | None) -> None:
    s.add_argument(
        "--rate",
        type=float,
        default=rate_default,
        metavar="HZ",
        help="run the controller sampled at this rate [Hz] from encoder angles, on the "
        "plant with rig effects" + (" (default: continuous)" if rate_default is None else ""),
    )
    s.add_argument(
        "--effects",
        choices=("preset", "none"),
        default=None,
        help="rig effects: the preset's (default with --rate) or none (the ideal plant)",
    )
    s.add_argument(
        "--effect",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"override a rig effect ({' '.join(EFFECT_NAMES)}); repeatable",
    )
    s.add_argument("--seed", type=int, default=0, help="seed of the measurement noise")
    s.add_argument(
        "--actuator-lag",
        type=float,
        default=None,
        metavar="S",
        help="rotor time constant the controller is told [s] (default: the rig's rotor_lag; "
        "0: none)",
    )


def _effects_from_args(args: argparse.Namespace, base: RigEffects | None = None) -> RigEffects:
    if base is None:
        base = RigEffects() if args.effects == "none" else preset_effects(args.preset)
    overrides: dict[str, float] = {}
    for item in args.effect:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(
                f"--effect {item[:60]!r}: expected NAME=VALUE, e.g. --effect rotor_lag=0.1"
            )
        overrides[name] = parse_number(text, f"--effect {name[:30]}")
    return effects_with_overrides(base, overrides)


def _cmd_run(args: argparse.Namespace) -> int:
    import numpy as np

    from drrs.control.designs import make_controller
    from drrs.rig import SafetyLimits, SimulatedRig, Supervisor, read_recording, run_realtime
    from drrs.rig.recorder import check_record_path
    from drrs.sampled import SampledController, angle_error_bound
    from drrs.simulation import DEFAULT_PHI_V_LIMIT, check_start

    if args.rig != "simulated":
        raise ConfigError(f"unknown rig {args.rig[:40]!r}; the command line knows 'simulated'")
    check_record_path(args.record, overwrite=args.overwrite)
    check_output_path(args.record, "--record")
    for name in ("duration", "rate", "max_lateness"):
        _finite_option(f"--{name.replace('_', '-')}", getattr(args, name))
    if not (math.isfinite(args.pitch_limit) and 0 < args.pitch_limit < 90):
        raise ConfigError(
            f"--pitch-limit {args.pitch_limit:g} must lie between 0 and 90 deg (safety pitch_limit)"
        )
    if not (math.isfinite(args.yaw_limit) and args.yaw_limit >= 0):
        raise ConfigError(f"--yaw-limit {args.yaw_limit:g} must be 0 (none) or positive [deg]")
    if args.rotor_limit is not None and not (args.rotor_limit > 0):
        raise ConfigError(f"--rotor-limit {args.rotor_limit:g} must be positive [rad/s]")
    if args.fsync_every < 0:
        raise ConfigError(f"--fsync-every {args.fsync_every} must be 0 (never) or positive")
    crit = _criterion(args)
    sets = parse_sets(args.set)
    params = with_overrides(preset(args.preset), sets)
    command = _command(args)
    x0 = _x0(args)
    effects = _effects_from_args(args)
    # The command's limits are simulate's, and the supervisor's pitch limit.
    limit = min(DEFAULT_PHI_V_LIMIT, math.radians(args.pitch_limit))
    check_start(x0, command, args.duration, limit)
    est = estimate_run(duration=args.duration, dt=1e-3, output_dt=None, rate=args.rate)
    check_budget(
        dataclasses.replace(est, seconds=args.duration, csv_bytes=est.rows * 220.0),
        out=args.record,
    )
    rotor_limit = effects.rotor_limit if args.rotor_limit is None else args.rotor_limit
    limits = SafetyLimits(
        pitch_limit=math.radians(args.pitch_limit),
        yaw_limit=math.radians(args.yaw_limit) if args.yaw_limit else math.inf,
        rotor_limit=rotor_limit,
    )
    actuator_lag = effects.rotor_lag if args.actuator_lag is None else args.actuator_lag
    ctrl = SampledController(
        make_controller(args.controller, params),
        command,
        rate=args.rate,
        rotor_limit=rotor_limit,
        actuator_lag=actuator_lag,
        input_delay=effects.input_delay,
        angle_error=angle_error_bound(effects),
    )
    meta: dict[str, object] = {
        "rig": args.rig,
        "preset": args.preset,
        "plant": args.plant,
        "sets": sets,
        "command_spec": args.command,
        "interp": args.interp,
        "x0": None if x0 is None else x0.tolist(),
        "effects": dataclasses.asdict(effects),
        "actuator_lag": actuator_lag,
        "seed": args.seed,
        "drrs_version": _version(),
    }
    rig = SimulatedRig(
        params,
        effects,
        seed=args.seed,
        x0=x0,
        **_plant_kw(SimulatedRig, args.plant),
    )
    report = run_realtime(
        rig,
        ctrl,
        duration=args.duration,
        record=args.record,
        meta=meta,
        supervisor=Supervisor(limits),
        priority=args.priority,
        fsync_every=args.fsync_every,
        max_lateness=args.max_lateness,
        overwrite=args.overwrite,
    )
    rec = read_recording(args.record)
    t = rec.column("k") / args.rate
    y = np.column_stack([rec.column("phi_v"), rec.column("phi_h")])
    final, rms = errors(t, y, command.r_many(t), rms_from=args.rms_from)
    v = judge(report.status, final, rms, rms_from=args.rms_from, **crit)
    code = v.exit_code
    if report.status == "interrupted":
        code = _SIGNALS.code() if _SIGNALS.first is not None else EXIT_INTERRUPTED
    print(
        f"drrs run: {report.status} ({report.reason}); {v.summary()}; "
        f"{report.summary().split('; ', 1)[1]}; recorded to {args.record}",
        file=sys.stderr,
    )
    return code


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-12)
    if isinstance(a, dict) and isinstance(b, dict):
        return set(a) == set(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return _same(float(a), float(b))
    return a == b


def _cmd_replay(args: argparse.Namespace) -> int:
    import numpy as np

    from drrs.rig import read_recording, replay_model

    rec = read_recording(args.record)
    meta = rec.meta

    def setting(option: str, given: object, key: str, fallback: object) -> Any:
        recorded = meta.get(key)
        if recorded is None:
            return fallback if given is None else given
        if given is not None and not _same(given, recorded):
            raise ConfigError(
                f"{option} {given} differs from the recording's {key} {recorded}; replay "
                "uses what the recording says: drop the option"
            )
        return recorded

    preset_name = setting("--preset", args.preset, "preset", DEFAULT_PRESET)
    if preset_name not in preset_names():
        raise ConfigError(f"the recording's preset {preset_name!r} is not one of {preset_names()}")
    plant = setting("--plant", args.plant, "plant", DEFAULT_PLANT)
    sets = setting("--set", parse_sets(args.set) if args.set else None, "sets", {})
    recorded_effects = meta.get("effects")
    base: RigEffects | None = None
    if args.effects == "none":
        base = RigEffects()
    elif args.effects == "preset":
        base = preset_effects(str(preset_name))
    elif isinstance(recorded_effects, dict):
        base = RigEffects(**recorded_effects)
    args.preset = preset_name
    effects = _effects_from_args(args, base)
    if isinstance(recorded_effects, dict):
        mine = dataclasses.asdict(effects)
        differ = [k for k in mine if not _same(mine[k], recorded_effects.get(k))]
        if differ:
            raise ConfigError(
                "rig effects differ from the recording's: "
                + ", ".join(f"{k} {mine[k]} (recorded {recorded_effects.get(k)})" for k in differ)
                + "; replay uses what the recording says: drop --effects/--effect"
            )
    params = with_overrides(preset(str(preset_name)), {k: float(v) for k, v in dict(sets).items()})
    fit = replay_model(rec, params, effects, plant=str(plant))
    state = "complete" if rec.complete else "cut short (no end mark)"
    tail = ""
    spec, rate = meta.get("command_spec"), meta.get("rate")
    if isinstance(spec, str) and isinstance(rate, (int, float)) and rate > 0:
        try:
            cmd = parse_command(spec, interp=str(meta.get("interp", "linear")))
            t = rec.column("k") / float(rate)
            y = np.column_stack([rec.column("phi_v"), rec.column("phi_h")])
            final, rms = errors(t, y, cmd.r_many(t))
            tail = (
                f"; recorded run against its command {spec}: final error "
                f"[{final[0]:.3g}, {final[1]:.3g}] rad, RMS error [{rms[0]:.3g}, {rms[1]:.3g}] rad"
            )
        except DrrsError:
            tail = f"; the recorded command {spec!r} cannot be rebuilt here"
    print(
        f"drrs replay: {len(fit.t)} samples, recording {state}; model ({preset_name}, "
        f"{plant}) minus record: RMS [{fit.residual_rms[0]:.3g}, {fit.residual_rms[1]:.3g}] rad, "
        f"max [{fit.residual_max[0]:.3g}, {fit.residual_max[1]:.3g}] rad{tail}"
    )
    return EXIT_OK


def _add_rig_parsers(sub: argparse._SubParsersAction[_Parser]) -> None:
    r = sub.add_parser(
        "run",
        help="run a controller in real time on a rig, recording each sample",
        description="Run a sampled controller in real time on a rig under a safety "
        "supervisor, recording every sample as it goes (readable after a kill).",
    )
    r.add_argument("--rig", default="simulated", help="the rig")
    _add_run_options(r)
    r.add_argument("--duration", type=float, default=5.0, help="length of the run [s]")
    r.add_argument("--record", required=True, help="recording file, appended sample by sample")
    r.add_argument("--pitch-limit", type=float, default=60.0, help="safety |phi_v| limit [deg]")
    r.add_argument(
        "--yaw-limit", type=float, default=0.0, help="safety |phi_h| limit [deg], 0: none"
    )
    r.add_argument(
        "--rotor-limit", type=float, default=None, help="rotor speed limit [rad/s] (default: rig's)"
    )
    r.add_argument(
        "--priority", type=int, default=None, help="SCHED_FIFO priority (Linux) (default: normal)"
    )
    r.add_argument("--fsync-every", type=int, default=0, help="force to disk every N samples")
    r.add_argument(
        "--max-lateness",
        type=float,
        default=0.1,
        help="stop when a sample starts this late [s] (a stalled loop is unsafe)",
    )
    r.add_argument("--overwrite", action="store_true", help="replace an existing recording")
    _add_sampled_options(r, rate_default=500.0)
    _add_verdict_options(r)
    r.set_defaults(func=_cmd_run)

    q = sub.add_parser(
        "replay",
        help="replay a recorded run through the model",
        description="Replay a recording through the model it was made with (preset, plant, "
        "parameters and effects from the recording's metadata; an option that contradicts "
        "them is an error).",
    )
    q.add_argument("--record", required=True, help="recording file")
    _add_plant_options(q, from_recording=True)
    q.add_argument(
        "--effects",
        choices=("preset", "none"),
        default=None,
        help="model effects (default: the recording's)",
    )
    q.add_argument(
        "--effect",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a model effect (default: the recording's)",
    )
    q.set_defaults(func=_cmd_replay)


# -------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``drrs`` console script; returns the exit code."""
    console = argv is None
    _SIGNALS.reset()
    with _SIGNALS.installed():
        try:
            code = _main(argv)
        except KeyboardInterrupt:
            code = _SIGNALS.code() if _SIGNALS.first is not None else EXIT_INTERRUPTED
            word = "terminated" if code == EXIT_TERMINATED else "interrupted"
            with _quiet():
                print(
                    f"drrs {_SIGNALS.cmd or ''}: {word}; no output file written".replace(
                        "drrs :", "drrs:"
                    ),
                    file=sys.stderr,
                )
    if console and _SIGNALS.first is not None and _in_main_thread():
        # The work is stopped and cleaned up; further signals must not turn
        # the rest of the exit into a traceback.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        stuck = [
            t for t in threading.enumerate() if t is not threading.current_thread() and not t.daemon
        ]
        for t in stuck:
            t.join(1.0)
        if any(t.is_alive() for t in stuck):
            # A library thread that never ends would hold the exit forever.
            with _quiet():
                sys.stdout.flush()
                sys.stderr.flush()
            os._exit(code)
    return code


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error (already printed)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    _SIGNALS.cmd = args.cmd
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except DrrsError as exc:
        msg = " ".join(str(exc).split())
        print(f"drrs {args.cmd}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print(
            f"drrs {args.cmd}: error: out of memory; shorten --duration or raise --output-dt",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        print(f"drrs {args.cmd}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_USAGE
