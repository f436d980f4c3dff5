"""A command interpolated from samples, or read from a CSV file of them."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drrs.commands.shapes import Command
from drrs.errors import CommandError

FloatArray = NDArray[np.float64]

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
                            f"command file {path}:{lineno}: expected three numbers t,r_v,r_h, "
                            f"got {row}"
                        ) from None
                    if len(vals) != 3:
                        raise CommandError(
                            f"command file {path}:{lineno}: expected three numbers t,r_v,r_h, "
                            f"got {len(vals)}"
                        )
                    if not all(math.isfinite(v) for v in vals):
                        raise CommandError(
                            f"command file {path}:{lineno}: t,r_v,r_h must be finite numbers, "
                            f"got {row}"
                        )
                    if rows and vals[0] <= rows[-1][0]:
                        raise CommandError(
                            f"command file {path}:{lineno}: time {vals[0]:g} s does not come "
                            f"after the previous row's {rows[-1][0]:g} s; sort the rows by "
                            "time, each time once"
                        )
                    rows.append(vals)
        except (csv.Error, UnicodeDecodeError) as exc:
            raise CommandError(
                f"command file {path}: not a CSV of numbers t,r_v,r_h ({exc})"
            ) from None
        if len(rows) < 2:
            raise CommandError(f"command file {path}: needs at least two rows t,r_v,r_h")
        arr = np.array(rows)
        return cls(
            arr[:, 0], arr[:, 1:], interp=interp, label=f"samples from {path.name} ({interp})"
        )
