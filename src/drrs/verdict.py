"""The verdict on a run: its final and RMS error against the command, and an exit code.

A run that completed is not necessarily a run that did its job: the arm may
end far from the command. :func:`verdict` measures that and turns it, with
the run's status and an optional criterion, into the exit code of the
command line:

====  ===================================================================
code  meaning
====  ===================================================================
0     the run completed (and met its criterion, if one was given)
2     bad input: nothing was computed, no file written
3     the run stopped at the pitch limit (``status = "phi_v_limit"``)
4     the run stopped being finite (``status = "nonfinite"``)
5     the safety supervisor stopped a rig run (``drrs run``)
6     the run completed but missed its criterion
      (``--require-rms``, ``--require-final``)
130   interrupted (Ctrl-C, SIGINT)
143   terminated (SIGTERM)
====  ===================================================================

An unexpected internal error (a bug) exits with 1 and a traceback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drrs.errors import ConfigError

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
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143

#: Every exit code the command line documents, with its meaning.
EXIT_CODES: dict[int, str] = {
    EXIT_OK: "the run completed (and met its --require-rms / --require-final criterion)",
    EXIT_USAGE: "bad input: one line on standard error, nothing computed, no file written",
    EXIT_LIMIT: "the run stopped at the pitch limit (phi_v_limit)",
    EXIT_NONFINITE: "the run stopped being finite (nonfinite)",
    EXIT_TRIPPED: "the safety supervisor stopped the rig run (tripped)",
    EXIT_CRITERION: "the run completed but missed its criterion",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C); no partial output file, recordings kept",
    EXIT_TERMINATED: "terminated (SIGTERM); no partial output file, recordings kept",
}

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
    rms_error : (2,) RMS of ``r - y`` over the judged window [rad]
    rms_from : start of that window [s]
    require_rms, require_final : the criterion [rad], if any (largest axis)
    exit_code : the command line's exit code (see the module's table)
    reason : one phrase: why the code is what it is
    """

    status: str
    final_error: FloatArray
    rms_error: FloatArray
    rms_from: float
    require_rms: float | None
    require_final: float | None
    exit_code: int
    reason: str

    @property
    def passed(self) -> bool:
        """True when the exit code is 0."""
        return self.exit_code == EXIT_OK

    def summary(self) -> str:
        """One line: final and RMS error per axis, and the criterion's outcome."""
        fe, rms = self.final_error, self.rms_error
        window = "" if self.rms_from <= 0 else f" from t={self.rms_from:g} s"
        text = (
            f"final error [{fe[0]:.3g}, {fe[1]:.3g}] rad, "
            f"RMS error{window} [{rms[0]:.3g}, {rms[1]:.3g}] rad"
        )
        return text + ("" if not self.reason else f"; {self.reason}")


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
) -> Verdict:
    """A :class:`Verdict` from a status and the errors (see :func:`verdict`)."""
    code = STATUS_EXIT.get(status, EXIT_NONFINITE)
    reason = "" if code == EXIT_OK else status
    if code == EXIT_OK:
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
        elif require_rms is not None or require_final is not None:
            reason = "criterion met"
    return Verdict(
        status=status,
        final_error=np.asarray(final_error, dtype=float),
        rms_error=np.asarray(rms_error, dtype=float),
        rms_from=float(rms_from),
        require_rms=require_rms,
        require_final=require_final,
        exit_code=code,
        reason=reason,
    )


def verdict(
    res: Result,
    *,
    rms_from: float = 0.0,
    require_rms: float | None = None,
    require_final: float | None = None,
) -> Verdict:
    """Judge a :class:`drrs.Result`: final error, RMS error and exit code.

    Parameters
    ----------
    res : Result
        A run of :func:`drrs.simulate` or :func:`drrs.sampled.simulate_sampled`.
    rms_from : float
        Start of the RMS window [s] (default the whole run).
    require_rms, require_final : float, optional
        Criterion [rad] on the largest axis: the run passes (exit code 0) only
        when it completed and its RMS (final) error is at most this.

    Returns
    -------
    Verdict
        Exit code 0 (completed, criterion met), 3 (``phi_v_limit``), 4
        (``nonfinite``) or 6 (criterion missed).
    """
    for name, value in (("require_rms", require_rms), ("require_final", require_final)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{name}={value!r} must be a non-negative number of radians")
    t = np.asarray(res.t, dtype=float)
    x = np.asarray(res.x, dtype=float)
    r = np.asarray(res.r, dtype=float)
    final, rms = errors(t, x[:, :2], r, rms_from=rms_from)
    return judge(
        str(res.status),
        final,
        rms,
        rms_from=rms_from,
        require_rms=require_rms,
        require_final=require_final,
    )
