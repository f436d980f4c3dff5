"""The commands of closed form: a step, a harmonic, steps, a user function."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from drrs.errors import CommandError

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
        a = self.amplitude
        return f"harmonic, amplitude [{a[0]:.4g}, {a[1]:.4g}] rad, {self.frequency:g} rad/s"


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
