"""Messages on standard error: progress of a long computation and a run's summary line."""

from __future__ import annotations

import sys
import threading
import time
from contextlib import AbstractContextManager, suppress

from drrs.validate import PROGRESS_AFTER, Estimate, human_seconds
from drrs.verdict import Verdict


def _quiet() -> AbstractContextManager[None]:
    """A message that cannot be written (a closed stream) is not an error."""
    return suppress(Exception)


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
