"""Reference commands ``r(t)`` for the two angles, with their derivatives.

Each command gives ``r(t)``, ``dr(t)`` and ``ddr(t)`` as (2,) arrays [rad,
rad/s, rad/s^2]. A command with ``constant = True`` is followed by the integral
LQR servo; any other by the tracking law (paper sec. 3.1).
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drrs.errors import CommandError, ConfigError
from drrs.parsing import parse_number

FloatArray = NDArray[np.float64]


class Command:
    """Base class of reference commands."""

    #: True when ``r`` never changes; selects the integral servo.
    constant: bool = False

    def r(self, t: float) -> FloatArray:
        """Commanded angles ``[phi_v, phi_h]`` at time ``t`` [rad]."""
        raise NotImplementedError

    def dr(self, t: float) -> FloatArray:
        """First time derivative of :meth:`r` [rad/s]."""
        raise NotImplementedError

    def ddr(self, t: float) -> FloatArray:
        """Second time derivative of :meth:`r` [rad/s^2]."""
        raise NotImplementedError

    def describe(self) -> str:
        """A short human-readable label."""
        return type(self).__name__

    def r_many(self, t: FloatArray | Sequence[float]) -> FloatArray:
        """:meth:`r` at each time of ``t``, as an array (n, 2) [rad]."""
        return np.array([self.r(float(ti)) for ti in np.asarray(t, dtype=float)]).reshape(-1, 2)

    def dr_many(self, t: FloatArray | Sequence[float]) -> FloatArray:
        """:meth:`dr` at each time of ``t``, as an array (n, 2) [rad/s]."""
        return np.array([self.dr(float(ti)) for ti in np.asarray(t, dtype=float)]).reshape(-1, 2)

    def ddr_many(self, t: FloatArray | Sequence[float]) -> FloatArray:
        """:meth:`ddr` at each time of ``t``, as an array (n, 2) [rad/s^2]."""
        return np.array([self.ddr(float(ti)) for ti in np.asarray(t, dtype=float)]).reshape(-1, 2)

    def pitch_peak(self, duration: float) -> tuple[float, float] | None:
        """``(t, r_v(t))`` where ``|r_v|`` is largest on ``[0, duration]``, if known exactly.

        ``None`` (the default) means unknown: callers then sample ``r``.
        """
        return None


def _vec2(value: Sequence[float] | FloatArray, what: str) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise CommandError(f"{what} must be two numbers [phi_v, phi_h], got {value!r}") from None
    if arr.shape != (2,):
        raise CommandError(f"{what} must be two numbers [phi_v, phi_h], got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise CommandError(f"{what} must be finite, got {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class Step(Command):
    """A constant command ``r(t) = value`` for ``t >= 0`` [rad]."""

    value: Sequence[float] = (math.pi / 4, -math.pi / 3)
    constant: bool = field(default=True, init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", tuple(_vec2(self.value, "step value").tolist()))

    def r(self, t: float) -> FloatArray:  # noqa: D102
        return np.array(self.value, dtype=float)

    def r_many(self, t: FloatArray | Sequence[float]) -> FloatArray:  # noqa: D102
        return np.tile(np.array(self.value, dtype=float), (np.asarray(t).size, 1))

    def pitch_peak(self, duration: float) -> tuple[float, float] | None:  # noqa: D102
        return 0.0, float(self.value[0])

    def dr(self, t: float) -> FloatArray:  # noqa: D102
        return np.zeros(2)

    def ddr(self, t: float) -> FloatArray:  # noqa: D102
        return np.zeros(2)

    def describe(self) -> str:  # noqa: D102
        return f"step [{self.value[0]:.4g}, {self.value[1]:.4g}] rad"


@dataclass(frozen=True)
class Harmonic(Command):
    """``r_i(t) = amplitude_i sin(frequency t + phase_i)``.

    The defaults give the paper's ``r(t) = pi/4 [sin(t/2), cos(t/2)]``.

    Parameters
    ----------
    amplitude : (2,) [rad]
    frequency : float [rad/s]
    phase : (2,) [rad]

    """

    amplitude: Sequence[float] = (math.pi / 4, math.pi / 4)
    frequency: float = 0.5
    phase: Sequence[float] = (0.0, math.pi / 2)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", tuple(_vec2(self.amplitude, "amplitude").tolist()))
        object.__setattr__(self, "phase", tuple(_vec2(self.phase, "phase").tolist()))
        if not (math.isfinite(self.frequency) and self.frequency > 0):
            raise CommandError(f"frequency must be positive and finite, got {self.frequency}")

    def _arg(self, t: float) -> FloatArray:
        return self.frequency * t + np.asarray(self.phase)

    def r(self, t: float) -> FloatArray:  # noqa: D102
        return np.asarray(self.amplitude) * np.sin(self._arg(t))

    def r_many(self, t: FloatArray | Sequence[float]) -> FloatArray:  # noqa: D102
        tt = np.asarray(t, dtype=float).reshape(-1, 1)
        return np.asarray(self.amplitude) * np.sin(self.frequency * tt + np.asarray(self.phase))

    def pitch_peak(self, duration: float) -> tuple[float, float] | None:
        """Exact: ``|A sin(w t + p)|`` peaks at ``t_k = (pi/2 - p + k pi) / w``.

        The first ``t_k >= 0`` is taken; if it lies past ``duration`` the
        largest value is at an end of the interval.
        """
        a, w, ph = float(self.amplitude[0]), float(self.frequency), float(self.phase[0])
        k0 = math.ceil((ph - math.pi / 2) / math.pi)
        t_k = (math.pi / 2 - ph + k0 * math.pi) / w
        if t_k <= duration:
            return t_k, a * math.sin(w * t_k + ph)
        ends = [(0.0, a * math.sin(ph)), (duration, a * math.sin(w * duration + ph))]
        return max(ends, key=lambda e: abs(e[1]))

    def dr(self, t: float) -> FloatArray:  # noqa: D102
        return np.asarray(self.amplitude) * self.frequency * np.cos(self._arg(t))

    def ddr(self, t: float) -> FloatArray:  # noqa: D102
        return -np.asarray(self.amplitude) * self.frequency**2 * np.sin(self._arg(t))

    def describe(self) -> str:  # noqa: D102
        return f"harmonic, amplitude {list(self.amplitude)} rad, {self.frequency:g} rad/s"


@dataclass(frozen=True)
class Steps(Command):
    """A piecewise-constant command: ``values[i]`` from ``times[i]`` until ``times[i + 1]``.

    ``times[0]`` must be 0, so the command is defined from the start of a run,
    and the times strictly increasing; the last value holds to the end (and
    the first before 0). Switch times past a run's end are never reached.
    Between switches ``dr = ddr = 0``. Like a :class:`Step`, it is followed by
    the integral servo (``constant`` is True: ``r`` is constant between
    switches, and the servo integrates ``r(t) - y``).

    Parameters
    ----------
    times : (m,) switch times [s]
    values : (m, 2) commanded angles ``[phi_v, phi_h]`` from each switch [rad]
    """

    times: Sequence[float]
    values: Sequence[Sequence[float]]
    constant: bool = field(default=True, init=False)

    def __post_init__(self) -> None:
        try:
            tt = [float(v) for v in self.times]
        except (TypeError, ValueError):
            raise CommandError(f"steps: times must be numbers, got {self.times!r}") from None
        try:
            vals = [tuple(_vec2(v, "steps value").tolist()) for v in self.values]
        except TypeError:
            raise CommandError(f"steps: values must be pairs, got {self.values!r}") from None
        if not tt or len(tt) != len(vals):
            raise CommandError(
                f"steps: need as many values as switch times, got {len(tt)} and {len(vals)}"
            )
        if not all(math.isfinite(v) for v in tt):
            raise CommandError(f"steps: switch times must be finite, got {tt}")
        if any(b <= a for a, b in itertools.pairwise(tt)):
            shown = ", ".join(f"{v:g}" for v in tt)
            raise CommandError(
                f"steps: switch times must be strictly increasing, got [{shown}] s; "
                "list the switches in time order, each time once"
            )
        if tt[0] != 0.0:
            raise CommandError(
                f"steps: the first switch time must be 0 (got {tt[0]:g} s); start with "
                "0:RV,RH, the reference from t = 0"
            )
        object.__setattr__(self, "times", tuple(tt))
        object.__setattr__(self, "values", tuple(vals))

    @classmethod
    def from_rows(cls, rows: Sequence[Sequence[float]]) -> Steps:
        """The command of rows ``[t, rv, rh]``: each value from its time to the next row's.

        The first row's value also holds before its time (its time is taken
        as 0), so the rows may start after the run does.

        Raises
        ------
        CommandError
            If there is no row, a row is not three finite numbers, or the
            times are negative or do not increase.

        """
        try:
            arr = np.asarray(rows, dtype=float)
        except (TypeError, ValueError):
            raise CommandError("steps must be rows [t, rv, rh] of numbers") from None
        if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
            raise CommandError("steps must be a non-empty list of rows [t, rv, rh]")
        if not np.all(np.isfinite(arr)):
            raise CommandError("steps must be finite numbers")
        if arr[0, 0] < 0 or np.any(np.diff(arr[:, 0]) <= 0):
            shown = ", ".join(f"{v:g}" for v in arr[:, 0])
            raise CommandError(
                f"step times must be non-negative and increasing, got [{shown}] s; "
                "list the rows in time order, each time once"
            )
        times = [0.0, *arr[1:, 0].tolist()]
        return cls(times, arr[:, 1:].tolist())

    def _index(self, t: float) -> int:
        return max(0, int(np.searchsorted(self.times, t, side="right")) - 1)

    def r(self, t: float) -> FloatArray:  # noqa: D102
        return np.array(self.values[self._index(t)], dtype=float)

    def r_many(self, t: FloatArray | Sequence[float]) -> FloatArray:  # noqa: D102
        tt = np.asarray(t, dtype=float).reshape(-1)
        j = np.clip(np.searchsorted(self.times, tt, side="right") - 1, 0, len(self.times) - 1)
        return np.asarray(self.values, dtype=float)[j].reshape(-1, 2)

    def dr(self, t: float) -> FloatArray:  # noqa: D102
        return np.zeros(2)

    def ddr(self, t: float) -> FloatArray:  # noqa: D102
        return np.zeros(2)

    def pitch_peak(self, duration: float) -> tuple[float, float] | None:
        """Exact: the largest ``|r_v|`` of the values switched to by ``duration``."""
        live = [i for i, ti in enumerate(self.times) if ti <= duration] or [0]
        i = max(live, key=lambda k: abs(self.values[k][0]))
        return float(self.times[i]), float(self.values[i][0])

    def describe(self) -> str:  # noqa: D102
        parts = [
            f"{t:g} s: [{v[0]:.4g}, {v[1]:.4g}]"
            for t, v in zip(self.times, self.values, strict=True)
        ]
        return "steps " + "; ".join(parts) + " rad"


class FunctionCommand(Command):
    """A command from a user function ``r(t) -> (2,)``.

    Derivatives come from ``dr`` and ``ddr`` when given, otherwise from central
    differences with step ``h`` (error ``O(h^2)``).
    """

    def __init__(
        self,
        fun: Callable[[float], Sequence[float]],
        *,
        dr: Callable[[float], Sequence[float]] | None = None,
        ddr: Callable[[float], Sequence[float]] | None = None,
        h: float = 1e-4,
    ) -> None:
        if not callable(fun):
            raise CommandError("FunctionCommand needs a callable r(t) -> [phi_v, phi_h]")
        self._fun = fun
        self._dfun = dr
        self._ddfun = ddr
        self._h = h
        _vec2(fun(0.0), "r(0)")

    def r(self, t: float) -> FloatArray:  # noqa: D102
        return _vec2(self._fun(t), f"r({t:g})")

    def dr(self, t: float) -> FloatArray:  # noqa: D102
        if self._dfun is not None:
            return _vec2(self._dfun(t), f"dr({t:g})")
        h = self._h
        return (self.r(t + h) - self.r(t - h)) / (2 * h)

    def ddr(self, t: float) -> FloatArray:  # noqa: D102
        if self._ddfun is not None:
            return _vec2(self._ddfun(t), f"ddr({t:g})")
        h = self._h
        return (self.r(t + h) - 2 * self.r(t) + self.r(t - h)) / (h * h)

    def describe(self) -> str:  # noqa: D102
        return "user function"


#: Interpolations of :class:`SampledCommand`.
INTERPOLATIONS = ("previous", "linear", "cubic")
#: Most samples a :class:`SampledCommand` (and a ``csv:`` command file) may
#: have: a million rows, 1000 s at 1 kHz. A longer file is refused, before it
#: is parsed, with its number of rows; resample it.
MAX_COMMAND_ROWS = 1_000_000
#: Most bytes a command file may have (a hundred per row): a larger file is
#: refused before its rows are counted.
MAX_COMMAND_BYTES = 100 * MAX_COMMAND_ROWS


def _too_many_rows(where: str, rows: int) -> CommandError:
    return CommandError(
        f"{where} has {rows} rows, more than the {MAX_COMMAND_ROWS} a sampled command may "
        "have; resample it to fewer rows"
    )


def _count_rows(path: Path) -> int:
    """The lines of ``path`` (a last line without a newline counted), read in binary chunks."""
    lines, last = 0, b"\n"
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            lines += chunk.count(b"\n")
            last = chunk[-1:]
    return lines + (last != b"\n")


class SampledCommand(Command):
    """A command interpolated from samples.

    Before the first sample the first value holds, after the last the last.

    Parameters
    ----------
    t : (n,) strictly increasing times [s], ``n >= 2``
    r : (n, 2) angles [rad]
    interp : {"previous", "linear", "cubic"}
        ``"previous"``: each sample holds until the next (piecewise constant;
        ``dr = ddr = 0``; followed by the integral servo, like a step);
        ``"linear"``: straight lines between samples (``dr`` the segment's
        slope, ``ddr = 0``: the tracking law's feedforward sees no
        acceleration at the kinks; ``r`` never leaves the range of the two
        samples around ``t``); ``"cubic"`` (default of the constructor): a
        natural C2 cubic spline, which overshoots between plateaus of a
        stepped signal. :meth:`from_csv` defaults to ``"linear"``.
    label : str
        What :meth:`describe` returns.
    """

    def __init__(
        self, t: ArrayLike, r: ArrayLike, *, interp: str = "cubic", label: str = "samples"
    ) -> None:
        from scipy.interpolate import CubicSpline

        if interp not in INTERPOLATIONS:
            raise CommandError(f"interp={interp!r}: choose one of {', '.join(INTERPOLATIONS)}")
        tt = np.asarray(t, dtype=float)
        rr = np.asarray(r, dtype=float)
        if tt.ndim != 1 or rr.shape != (tt.size, 2):
            raise CommandError(
                f"sampled command needs times (n,) and angles (n, 2), got {tt.shape} and {rr.shape}"
            )
        if tt.size < 2:
            raise CommandError("sampled command needs at least two samples")
        if tt.size > MAX_COMMAND_ROWS:
            raise _too_many_rows("sampled command", tt.size)
        if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(rr))):
            raise CommandError("sampled command has a non-finite time or angle")
        if np.any(np.diff(tt) <= 0):
            raise CommandError("sampled command times must be strictly increasing")
        self._t0, self._t1 = float(tt[0]), float(tt[-1])
        self._tt, self._rr = tt.copy(), rr.copy()
        self.interp = interp
        self.constant = interp == "previous"
        self._spline = CubicSpline(tt, rr, bc_type="natural") if interp == "cubic" else None
        self._label = label

    def _eval(self, t: float, nu: int) -> FloatArray:
        if t < self._t0 or t > self._t1:
            if nu:
                return np.zeros(2)
            t = min(max(t, self._t0), self._t1)
        if self._spline is not None:
            return np.asarray(self._spline(t, nu), dtype=float)
        i = int(np.searchsorted(self._tt, t, side="right")) - 1
        i = min(max(i, 0), self._tt.size - 2)
        if self.interp == "previous":
            if nu:
                return np.zeros(2)
            j = int(np.searchsorted(self._tt, t, side="right")) - 1
            return self._rr[max(j, 0)].copy()
        slope = (self._rr[i + 1] - self._rr[i]) / (self._tt[i + 1] - self._tt[i])
        if nu == 1:
            return slope
        if nu == 2:
            return np.zeros(2)
        return self._rr[i] + slope * (t - self._tt[i])

    def r(self, t: float) -> FloatArray:  # noqa: D102
        return self._eval(t, 0)

    def dr(self, t: float) -> FloatArray:  # noqa: D102
        return self._eval(t, 1)

    def ddr(self, t: float) -> FloatArray:  # noqa: D102
        return self._eval(t, 2)

    def r_many(self, t: FloatArray | Sequence[float]) -> FloatArray:  # noqa: D102
        tt = np.clip(np.asarray(t, dtype=float).reshape(-1), self._t0, self._t1)
        if self.interp == "linear":
            return np.column_stack([np.interp(tt, self._tt, self._rr[:, k]) for k in range(2)])
        if self.interp == "previous":
            j = np.clip(np.searchsorted(self._tt, tt, side="right") - 1, 0, self._tt.size - 1)
            return self._rr[j]
        return super().r_many(tt)

    def _derivative_many(self, t: FloatArray | Sequence[float], nu: int) -> FloatArray:
        tt = np.asarray(t, dtype=float).reshape(-1)
        out = np.zeros((tt.size, 2))
        inside = (tt >= self._t0) & (tt <= self._t1)
        if self.interp == "previous" or not np.any(inside):
            return out
        ti = tt[inside]
        if self._spline is not None:
            out[inside] = np.asarray(self._spline(ti, nu), dtype=float).reshape(-1, 2)
            return out
        if nu == 1:
            i = np.clip(np.searchsorted(self._tt, ti, side="right") - 1, 0, self._tt.size - 2)
            slope = (self._rr[i + 1] - self._rr[i]) / (self._tt[i + 1] - self._tt[i])[:, None]
            out[inside] = slope
        return out

    def dr_many(self, t: FloatArray | Sequence[float]) -> FloatArray:  # noqa: D102
        return self._derivative_many(t, 1)

    def ddr_many(self, t: FloatArray | Sequence[float]) -> FloatArray:  # noqa: D102
        return self._derivative_many(t, 2)

    def pitch_peak(self, duration: float) -> tuple[float, float] | None:
        """Exact for ``"previous"`` and ``"linear"`` (the peak is at a sample or an end).

        ``None`` for ``"cubic"``: the callers sample it.
        """
        if self.interp == "cubic":
            return None
        knots = self._tt[(self._tt > 0.0) & (self._tt < duration)]
        cand = np.concatenate([[0.0], knots, [max(duration, 0.0)]])
        rv = self.r_many(cand)[:, 0]
        i = int(np.argmax(np.abs(rv)))
        return float(cand[i]), float(rv[i])

    def describe(self) -> str:  # noqa: D102
        return self._label

    @classmethod
    def from_csv(cls, path: str | Path, *, interp: str = "linear") -> SampledCommand:
        """Read a CSV with columns ``t, r_v, r_h`` (a header line is optional).

        ``interp`` as for the constructor; default ``"linear"``. A file of more
        than :data:`MAX_COMMAND_ROWS` rows (besides a header) or
        :data:`MAX_COMMAND_BYTES` bytes is refused with a
        :class:`~drrs.errors.CommandError` before it is parsed.
        """
        path = Path(path)
        if not path.is_file():
            raise CommandError(f"command file {str(path)!r} does not exist")
        size = path.stat().st_size
        if size > MAX_COMMAND_BYTES:
            raise CommandError(
                f"command file {str(path)!r} has {size} bytes, more than the "
                f"{MAX_COMMAND_BYTES} of {MAX_COMMAND_ROWS} rows a sampled command may have; "
                "resample it to fewer rows"
            )
        try:
            lines = _count_rows(path)
        except OSError as exc:
            raise CommandError(f"cannot read command file {str(path)!r} ({exc})") from None
        if lines > MAX_COMMAND_ROWS + 1:  # a header line allowed
            raise _too_many_rows(f"command file {str(path)!r}", lines)
        rows: list[list[float]] = []
        try:
            with path.open(newline="") as fh:
                for lineno, row in enumerate(csv.reader(fh), start=1):
                    if not row or all(not c.strip() for c in row):
                        continue
                    try:
                        vals = [float(c) for c in row]
                    except ValueError:
                        if lineno == 1:
                            continue  # header
                        raise CommandError(
                            f"{path}:{lineno}: expected three numbers t,r_v,r_h, got {row}"
                        ) from None
                    if len(vals) != 3:
                        raise CommandError(
                            f"{path}:{lineno}: expected three numbers t,r_v,r_h, got {len(vals)}"
                        )
                    if not all(math.isfinite(v) for v in vals):
                        raise CommandError(
                            f"{path}:{lineno}: t,r_v,r_h must be finite numbers, got {row}"
                        )
                    if rows and vals[0] <= rows[-1][0]:
                        raise CommandError(
                            f"{path}:{lineno}: time {vals[0]:g} s does not come after the "
                            f"previous row's {rows[-1][0]:g} s; sort the rows by time, each "
                            "time once"
                        )
                    rows.append(vals)
        except (csv.Error, UnicodeDecodeError) as exc:
            raise CommandError(f"{path}: not a CSV of numbers t,r_v,r_h ({exc})") from None
        if len(rows) < 2:
            raise CommandError(f"{path}: needs at least two rows t,r_v,r_h")
        arr = np.array(rows)
        return cls(
            arr[:, 0], arr[:, 1:], interp=interp, label=f"samples from {path.name} ({interp})"
        )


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
