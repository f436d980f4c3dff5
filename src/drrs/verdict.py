"""The verdict on a run: did it complete, did it track its command, and its exit code.

A run that completed is not necessarily a run that did its job: the arm may
end far from the command, or swing about it. :func:`verdict` tells the two
apart. A run that completed *tracked* its command when it meets the default
criterion: the RMS of ``r - y`` over the last :data:`TRACK_WINDOW` seconds of
the run (at most its second half) is below :data:`TRACK_TOL` on both axes,
the criterion the Monte-Carlo study applies to a rig's sampled runs
(:mod:`drrs.montecarlo.report`). A run of a single step also reports its 2 %
settling time and its overshoot. Explicit criteria (``--require-rms``,
``--require-final``) replace the default one. The verdict becomes the exit
code of the command line:

====  ===================================================================
code  meaning
====  ===================================================================
0     the run completed and tracked its command (or met the criterion given)
2     bad input: nothing was computed, no file written
3     the run stopped at the pitch limit (``status = "phi_v_limit"``)
4     the run stopped being finite (``status = "nonfinite"``)
5     the safety supervisor stopped a rig run (``drrs run``)
6     the run completed but missed its criterion
      (``--require-rms``, ``--require-final``)
7     the run completed but did not track its command (the default
      criterion; ``--explore`` makes it 0, the summary still says so)
130   interrupted (Ctrl-C, SIGINT)
143   terminated (SIGTERM)
====  ===================================================================

An unexpected internal error (a bug) exits with 1 and a traceback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drrs.errors import ConfigError
from drrs.metrics import overshoot, settling_time

if TYPE_CHECKING:
    from drrs.simulation import Result

FloatArray = NDArray[np.float64]

EXIT_OK = 0
EXIT_BUG = 1
EXIT_USAGE = 2
EXIT_LIMIT = 3
EXIT_NONFINITE = 4
EXIT_TRIPPED = 5
EXIT_CRITERION = 6
EXIT_UNTRACKED = 7
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143

#: Every exit code the command line documents, with its meaning.
EXIT_CODES: dict[int, str] = {
    EXIT_OK: "the run completed and tracked its command (or met the --require-* criterion)",
    EXIT_USAGE: "bad input: one line on standard error, nothing computed, no file written",
    EXIT_LIMIT: "the run stopped at the pitch limit (phi_v_limit)",
    EXIT_NONFINITE: "the run stopped being finite (nonfinite)",
    EXIT_TRIPPED: "the safety supervisor stopped the rig run (tripped)",
    EXIT_CRITERION: "the run completed but missed its --require-rms / --require-final criterion",
    EXIT_UNTRACKED: "the run completed but did not track its command (--explore: exit 0)",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C); no partial output file, recordings kept",
    EXIT_TERMINATED: "terminated (SIGTERM); no partial output file, recordings kept",
}

#: The default criterion: a completed run tracked its command when the RMS of
#: ``r - y`` over its last ``TRACK_WINDOW`` seconds (at most its second half)
#: is below ``TRACK_TOL`` on both axes [rad, s].
TRACK_TOL = 0.02
TRACK_WINDOW = 5.0


def tracking_window(t_end: float) -> tuple[float, float]:
    """The window ``(t_from, t_end)`` the default criterion judges [s]."""
    return max(t_end - TRACK_WINDOW, 0.5 * t_end), t_end


#: Exit code of each run status.
STATUS_EXIT: dict[str, int] = {
    "ok": EXIT_OK,
    "completed": EXIT_OK,
    "phi_v_limit": EXIT_LIMIT,
    "nonfinite": EXIT_NONFINITE,
    "tripped": EXIT_TRIPPED,
    "interrupted": EXIT_INTERRUPTED,
}


def exit_codes_text() -> str:
    """The exit codes as lines ``code  meaning`` (for ``--help`` and the docs)."""
    return "\n".join(f"  {code:>3}  {meaning}" for code, meaning in EXIT_CODES.items())


@dataclass(frozen=True)
class Verdict:
    """How a run ended and how close it came to its command.

    Attributes
    ----------
    status : the run's status (``"ok"``, ``"phi_v_limit"``, ...)
    final_error : (2,) ``|r - y|`` at the last sample [rad]
    rms_error : (2,) RMS of ``r - y`` over the run from ``rms_from`` [rad]
    rms_from : start of that window [s]
    require_rms, require_final : the explicit criterion [rad], if any (largest axis)
    exit_code : the command line's exit code (see the module's table)
    reason : one phrase: why the code is what it is
    tracked : the run completed and met the default criterion (``None``: not judged)
    window_rms : (2,) RMS of ``r - y`` over ``window`` [rad] (``nan``: not judged)
    window : ``(t_from, t_to)`` judged by the default criterion [s]
    settling_time, overshoot : (2,) of a single step (2 % settling [s], overshoot
        as a fraction of the step), else ``None``
    """

    status: str
    final_error: FloatArray
    rms_error: FloatArray
    rms_from: float
    require_rms: float | None
    require_final: float | None
    exit_code: int
    reason: str
    tracked: bool | None = None
    window_rms: FloatArray = field(default_factory=lambda: np.full(2, np.nan))
    window: tuple[float, float] = (math.nan, math.nan)
    settling_time: FloatArray | None = None
    overshoot: FloatArray | None = None

    @property
    def passed(self) -> bool:
        """True when the exit code is 0."""
        return self.exit_code == EXIT_OK

    def summary(self) -> str:
        """One line: tracked or not (and by how much), step metrics, final and RMS error."""
        fe, rms = self.final_error, self.rms_error
        parts = []
        if self.tracked is not None:
            w, (a, b) = self.window_rms, self.window
            span = f"RMS error over t in [{a:.3g}, {b:.3g}] s [{w[0]:.3g}, {w[1]:.3g}] rad"
            if self.tracked:
                parts.append(f"tracked its command: {span}, below {TRACK_TOL:g} rad")
            else:
                parts.append(f"did NOT track its command: {span}, above {TRACK_TOL:g} rad")
        if self.settling_time is not None and self.overshoot is not None:
            st = ", ".join("never" if math.isnan(v) else f"{v:.3g}" for v in self.settling_time)
            ov = 100.0 * self.overshoot
            parts.append(f"2 % settling [{st}] s, overshoot [{ov[0]:.3g}, {ov[1]:.3g}] %")
        window = "" if self.rms_from <= 0 else f" from t={self.rms_from:g} s"
        parts.append(
            f"final error [{fe[0]:.3g}, {fe[1]:.3g}] rad, "
            f"RMS error{window} [{rms[0]:.3g}, {rms[1]:.3g}] rad"
        )
        if self.reason:
            parts.append(self.reason)
        return "; ".join(parts)


def errors(
    t: ArrayLike, y: ArrayLike, r: ArrayLike, *, rms_from: float = 0.0
) -> tuple[FloatArray, FloatArray]:
    """Final ``|r - y|`` and RMS of ``r - y`` on ``t >= rms_from``, per axis [rad].

    ``nan`` where there is no sample (or the samples are not finite).
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    e = np.asarray(r, dtype=float).reshape(-1, 2) - np.asarray(y, dtype=float).reshape(-1, 2)
    if tt.size == 0 or e.shape[0] != tt.size:
        return np.full(2, np.nan), np.full(2, np.nan)
    final = np.abs(e[-1])
    sel = tt >= rms_from - 1e-12
    if not np.any(sel):
        sel = np.zeros(tt.size, dtype=bool)
        sel[-1] = True
    rms = np.sqrt(np.mean(e[sel] ** 2, axis=0))
    return final, rms


def judge(
    status: str,
    final_error: FloatArray,
    rms_error: FloatArray,
    *,
    rms_from: float = 0.0,
    require_rms: float | None = None,
    require_final: float | None = None,
    window_rms: FloatArray | None = None,
    window: tuple[float, float] = (math.nan, math.nan),
    explore: bool = False,
    settling_time: FloatArray | None = None,
    overshoot: FloatArray | None = None,
) -> Verdict:
    """A :class:`Verdict` from a status and the errors (see :func:`verdict`).

    ``window_rms`` is the RMS error over ``window`` the default criterion
    judges (``None``: the run is not judged by it); ``explore`` keeps the exit
    code 0 for a completed run that did not track (the verdict still says so).
    """
    code = STATUS_EXIT.get(status, EXIT_NONFINITE)
    reason = "" if code == EXIT_OK else status
    tracked: bool | None = None
    explicit = require_rms is not None or require_final is not None
    if code == EXIT_OK and window_rms is not None:
        tracked = bool(np.all(np.asarray(window_rms) < TRACK_TOL))
    if code == EXIT_OK and explicit:
        missed = []
        worst_rms = float(np.max(rms_error))
        worst_final = float(np.max(final_error))
        if require_rms is not None and not (worst_rms <= require_rms):
            missed.append(f"RMS error {worst_rms:.3g} rad above --require-rms {require_rms:g}")
        if require_final is not None and not (worst_final <= require_final):
            missed.append(
                f"final error {worst_final:.3g} rad above --require-final {require_final:g}"
            )
        if missed:
            code = EXIT_CRITERION
            reason = "criterion missed: " + ", ".join(missed)
        else:
            reason = "criterion met"
    elif code == EXIT_OK and tracked is False and not explore:
        code = EXIT_UNTRACKED
    return Verdict(
        status=status,
        final_error=np.asarray(final_error, dtype=float),
        rms_error=np.asarray(rms_error, dtype=float),
        rms_from=float(rms_from),
        require_rms=require_rms,
        require_final=require_final,
        exit_code=code,
        reason=reason,
        tracked=tracked,
        window_rms=np.full(2, np.nan) if window_rms is None else np.asarray(window_rms, float),
        window=(float(window[0]), float(window[1])),
        settling_time=settling_time,
        overshoot=overshoot,
    )


def window_rms(t: ArrayLike, y: ArrayLike, r: ArrayLike) -> tuple[FloatArray, tuple[float, float]]:
    """RMS of ``r - y`` over :func:`tracking_window` of the run, and that window."""
    tt = np.asarray(t, dtype=float).reshape(-1)
    if tt.size == 0:
        return np.full(2, np.nan), (math.nan, math.nan)
    a, b = tracking_window(float(tt[-1]))
    _, rms = errors(tt, y, r, rms_from=a)
    return rms, (a, b)


def _single_step(res: Result) -> bool:
    """True for a run whose command is one constant value (a step from ``x0``)."""
    r = np.asarray(res.r, dtype=float)
    return r.shape[0] > 1 and bool(np.all(r == r[0]))


def verdict(
    res: Result,
    *,
    rms_from: float = 0.0,
    require_rms: float | None = None,
    require_final: float | None = None,
    explore: bool = False,
) -> Verdict:
    """Judge a :class:`drrs.Result`: completed, tracked, errors and exit code.

    Parameters
    ----------
    res : Result
        A run of :func:`drrs.simulate` or :func:`drrs.sampled.simulate_sampled`.
    rms_from : float
        Start of the reported RMS window [s] (default the whole run).
    require_rms, require_final : float, optional
        Explicit criterion [rad] on the largest axis, in place of the default
        one: the run passes (exit code 0) only when it completed and its RMS
        (final) error is at most this.
    explore : bool
        Exit code 0 for a run that completed without tracking its command
        (the verdict's ``tracked`` and summary still say so).

    Returns
    -------
    Verdict
        Exit code 0 (completed and tracked, or the criterion met), 3
        (``phi_v_limit``), 4 (``nonfinite``), 6 (criterion missed) or 7 (did
        not track its command).
    """
    for name, value in (("require_rms", require_rms), ("require_final", require_final)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{name}={value!r} must be a non-negative number of radians")
    t = np.asarray(res.t, dtype=float)
    x = np.asarray(res.x, dtype=float)
    r = np.asarray(res.r, dtype=float)
    final, rms = errors(t, x[:, :2], r, rms_from=rms_from)
    w, window = window_rms(t, x[:, :2], r)
    step = _single_step(res) and str(res.status) == "ok"
    return judge(
        str(res.status),
        final,
        rms,
        rms_from=rms_from,
        require_rms=require_rms,
        require_final=require_final,
        window_rms=w,
        window=window,
        explore=explore,
        settling_time=settling_time(res) if step else None,
        overshoot=overshoot(res) if step else None,
    )
