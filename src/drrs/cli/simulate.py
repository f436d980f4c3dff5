"""``drrs simulate``: one closed-loop run, continuous or sampled, written as CSV."""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable
from typing import Any

from drrs.cli.options import (
    _add_run_options,
    _add_sampled_options,
    _add_verdict_options,
    _command,
    _criterion,
    _effects_from_args,
    _finite_option,
    _params,
    _phi_v_limit,
    _plant_kw,
    _preset_label,
    _x0,
)
from drrs.cli.progress import _report, _Ticker
from drrs.cli.usage import _Parser
from drrs.errors import ConfigError
from drrs.montecarlo.rig import finite_effects
from drrs.parsing import parse_sets
from drrs.sampled import simulate_sampled
from drrs.sampled.controller import COMMAND_RATES
from drrs.simulation import DEFAULT_PHI_V_LIMIT, check_start, default_dt, simulate
from drrs.validate import check_budget, check_output_path, estimate_run
from drrs.verdict import verdict

#: The sampled loop's largest plant substep when ``--dt`` is not given [s].
SAMPLED_SUBSTEP = 1e-3


def _cmd_simulate(args: argparse.Namespace) -> int:

    out = check_output_path(args.out, "--out")
    sampled = (
        args.rate is not None
        or args.effects is not None
        or bool(args.effect)
        or args.command_rate is not None
    )
    if sampled and args.rate is None:
        raise ConfigError(
            "--effects, --effect and --command-rate apply to the sampled loop: "
            "give --rate HZ too (e.g. --rate 500)"
        )
    for name in ("duration", "dt", "output_dt", "rate"):
        _finite_option(f"--{name.replace('_', '-')}", getattr(args, name))
    if args.dt is not None and args.output_dt < args.dt and not sampled:
        raise ConfigError(
            f"--output-dt {args.output_dt:g} must not be smaller than --dt {args.dt:g}"
        )
    crit = _criterion(args)
    limit = _phi_v_limit(args)
    params, command, x0 = _params(args), _command(args), _x0(args)
    check_start(x0, command, args.duration, limit)
    est = check_budget(
        estimate_run(
            duration=args.duration,
            dt=(SAMPLED_SUBSTEP if sampled else default_dt(args.output_dt))
            if args.dt is None
            else args.dt,
            output_dt=args.output_dt,
            rate=args.rate,
        ),
        out=out,
    )
    if sampled:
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
            max_substep=SAMPLED_SUBSTEP if args.dt is None else args.dt,
            phi_v_limit=limit,
            x0=x0,
            command_rate=args.command_rate or "exact",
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
    # what made the run, so that plot, animate and replay redraw it as it was
    res.meta.update(
        {
            "preset": _preset_label(args),
            "sets": parse_sets(args.set),
            "params": dataclasses.asdict(params),
            "command_spec": args.command,
            "interp": args.interp,
            "x0": None if x0 is None else [float(v) for v in x0],
            "duration": float(args.duration),
            "tracked": v.tracked,
        }
    )
    if sampled:
        res.meta.update({"effects": finite_effects(effects), "seed": args.seed})
    try:
        res.to_csv(out)
    except OSError as exc:
        raise ConfigError(f"--out {args.out!r}: cannot write ({exc.strerror or exc})") from None
    return _report(
        "simulate",
        f"{res.controller}, {res.command}{label}: "
        + (str(res.message) if res.status == "ok" else f"{res.status} ({res.message})"),
        v,
        f"{len(res.t)} rows written to {args.out}",
    )


def add_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    """Add the ``drrs simulate`` subcommand to ``sub``."""
    s = sub.add_parser(
        "simulate",
        help="simulate one closed-loop run and write it as CSV",
        description="Simulate one closed-loop run (continuous, or sampled with --rate) and "
        "write it as CSV; the summary says whether it completed and tracked its command, "
        "with its final and RMS error.",
    )
    _add_run_options(s)
    s.add_argument("--duration", type=float, default=20.0, help="length of the run [s]")
    s.add_argument(
        "--dt",
        type=float,
        default=None,
        help="base integration step [s] (default: the largest of at most 10 ms dividing "
        f"--output-dt); sampled: largest plant substep (default {SAMPLED_SUBSTEP:g} s)",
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
    s.add_argument(
        "--command-rate",
        choices=COMMAND_RATES,
        default=None,
        help="the command's rate the law is given: exact (default) or filtered, through "
        "the same rate filter as the measured rates, which removes the filter's lag from "
        "the tracking of a moving command",
    )
    _add_verdict_options(s)
    s.add_argument("--quiet", action="store_true", help="no estimate or progress lines")
    s.set_defaults(func=_cmd_simulate)
