"""SIGINT and SIGTERM: how the command line stops, and the exit codes it then returns.

The first signal unwinds the work (pools, clusters, files and motors are
cleaned up on the way out); the command then exits with 130 (Ctrl-C) or 143
(SIGTERM) and one line on standard error. A second signal is ignored while
the cleanup runs, unless the cleanup has taken more than
:data:`FORCE_EXIT_AFTER` seconds.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

from drrs.batch import Terminated
from drrs.cli.progress import _quiet
from drrs.verdict import EXIT_INTERRUPTED, EXIT_TERMINATED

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


_SIGNALS = _Signals()


def _interrupted() -> int:
    """Report an interrupted command on standard error; its exit code."""
    code = _SIGNALS.code() if _SIGNALS.first is not None else EXIT_INTERRUPTED
    word = "terminated" if code == EXIT_TERMINATED else "interrupted"
    with _quiet():
        print(
            f"drrs {_SIGNALS.cmd or ''}: {word}; no output file written".replace("drrs :", "drrs:"),
            file=sys.stderr,
        )
    return code


def _exit_after_signal(code: int) -> None:
    """After a signal, end the process even if a library thread never ends."""
    if _SIGNALS.first is None or not _in_main_thread():
        return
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


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()
