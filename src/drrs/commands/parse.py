"""Commands as the command line writes them (``step:RV,RH``, ``steps:...``, ``csv:FILE``)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from drrs.commands.sampled import SampledCommand
from drrs.commands.shapes import Command, Harmonic, Step, Steps
from drrs.errors import CommandError, ConfigError
from drrs.parsing import parse_number

FloatArray = NDArray[np.float64]


def parse_command(text: str, *, interp: str = "linear") -> Command:
    """Parse a command-line command spec.

    Accepted forms (angles in rad; numbers may be written ``pi/4``, ``-pi/3``):

    * ``step:RV,RH``;
    * ``steps:T1:RV,RH;T2:RV,RH;...``: piecewise constant, ``[RV, RH]`` from
      time ``Ti`` [s] on (``T1 = 0``, times increasing), see :class:`Steps`;
    * ``harmonic`` (the paper's) or ``harmonic:A,W`` (amplitude [rad] and
      frequency [rad/s], the paper's phases);
    * ``csv:PATH`` (columns ``t,r_v,r_h``), interpolated by ``interp``
      (``previous``, ``linear`` (default) or ``cubic``; see :class:`SampledCommand`).

    Raises
    ------
    CommandError
        If the text matches none of these forms.

    """
    kind, _, arg = text.strip().partition(":")
    kind = kind.lower()
    usage = "use step:RV,RH, steps:T1:RV,RH;T2:RV,RH;..., harmonic, harmonic:A,W or csv:PATH"

    def numbers(part: str, count: int) -> list[float]:
        items = part.split(",")
        if len(items) != count or any(not p.strip() for p in items):
            raise CommandError(f"malformed command {text[:80]!r}: {usage}")
        try:
            return [parse_number(p, "command") for p in items]
        except ConfigError as exc:
            raise CommandError(f"malformed command {text[:80]!r}: {exc}") from None

    try:
        if kind == "step":
            return Step(numbers(arg, 2))
        if kind == "steps":
            return _parse_steps(text, arg)
        if kind == "harmonic":
            if not arg:
                return Harmonic()
            a, w = numbers(arg, 2)
            return Harmonic(amplitude=(a, a), frequency=w)
        if kind == "csv" and arg:
            return SampledCommand.from_csv(arg, interp=interp)
    except CommandError as exc:
        if "command" in str(exc):
            raise
        # a refusal of the command's own checks (a frequency, the order of switches)
        raise CommandError(f"malformed command {text[:80]!r}: {exc}") from None
    raise CommandError(f"malformed command {text[:80]!r}: {usage}")


#: An example of the ``steps:`` syntax, for error messages.
STEPS_EXAMPLE = "steps:0:0.3,1.0;5:0,0"


def _parse_steps(text: str, arg: str) -> Steps:
    """The :class:`Steps` of ``steps:T1:RV,RH;T2:RV,RH;...`` (``arg``: after ``steps:``).

    Empty items (a trailing ``;``) are skipped. Each error names the switch
    (counted from 1), what is wrong and how to write it.
    """
    shown = f"malformed command {text[:80]!r}"
    fix = f"write each switch as T:RV,RH, separated by ';' (e.g. {STEPS_EXAMPLE})"
    segs = [seg for seg in arg.split(";") if seg.strip()]
    if not segs:
        raise CommandError(f"{shown}: no switches; {fix}")
    times: list[float] = []
    values: list[list[float]] = []
    for k, seg in enumerate(segs, start=1):
        where = f"switch {k} {seg.strip()[:40]!r}"
        when, sep, pair = seg.partition(":")
        if not sep:
            raise CommandError(f"{shown}: {where} has no ':' after its time; {fix}")
        if not when.strip():
            raise CommandError(f"{shown}: {where} has no time before ':'; {fix}")
        items = pair.split(",")
        if len(items) != 2 or any(not p.strip() for p in items):
            n = len([p for p in items if p.strip()])
            raise CommandError(
                f"{shown}: {where} needs two angles RV,RH separated by a comma, got {n} "
                f"value{'' if n == 1 else 's'}; {fix}"
            )
        try:
            times.append(parse_number(when, f"steps {where}: time"))
            values.append([parse_number(p, f"steps {where}: angle") for p in items])
        except ConfigError as exc:
            raise CommandError(f"{shown}: {exc}") from None
    return Steps(times, values)
