"""The ``drrs`` console script: signals answered from its first instruction.

Loading the command line (numpy, SciPy, numba, the kernels' cache) takes a
second or more. A SIGTERM or a Ctrl-C in that time would otherwise end the
process by the signal (exit -15) or with a traceback; here they exit with the
command line's codes, 143 and 130, after one line, until the command line
installs its own handlers (:mod:`drrs.cli.interrupts`).
"""

from __future__ import annotations

import os
import signal
import sys

EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


def _while_starting(signum: int, frame: object) -> None:
    code = EXIT_TERMINATED if signum == signal.SIGTERM else EXIT_INTERRUPTED
    what = "terminated" if signum == signal.SIGTERM else "interrupted"
    try:
        sys.stderr.write(f"drrs: {what} while starting; nothing was run\n")
        sys.stderr.flush()
    finally:
        os._exit(code)


def main() -> int:
    """Install the start-up handlers, then run the command line."""
    for sig in (signal.SIGTERM, signal.SIGINT):
        try:
            if signal.getsignal(sig) is signal.SIG_IGN:
                continue  # a signal the parent ignores (a background job) stays ignored
            signal.signal(sig, _while_starting)
        except (ValueError, OSError):  # not the main thread, or a platform without it
            pass
    from drrs.cli import main as cli_main

    return cli_main()


if __name__ == "__main__":
    raise SystemExit(main())
