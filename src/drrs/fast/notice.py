"""A line when a kernel is being compiled, so that the first run after an install is not silent.

numba compiles a kernel the first time it is called in a process, unless its
machine code is in the on-disk cache (:mod:`drrs.fast.cache`); compiling takes
from a few seconds to a minute on a loaded machine, loading from the cache a
fraction of a second. :func:`compile_notice` wraps a kernel's first call: if
that call has not returned after :data:`NOTICE_AFTER` seconds it is compiling,
and one line says so on the ``drrs`` logger (the command line prints it on
standard error unless ``--quiet``), followed by one when it is done.

The notice is timed, not guessed from numba's cache files: a timer thread
wakes while the compiler runs (LLVM releases the interpreter's lock), so the
notice needs no knowledge of numba's internals.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: Seconds a first call may take before it is announced as compiling.
NOTICE_AFTER = 1.5

#: What the line promises: the time a compilation takes on two cores.
EXPECTED = "about 20 s on two quiet cores, more on a loaded machine; once per installation"

LOGGER = logging.getLogger("drrs")


def _first_call(kernel: Any) -> bool:
    """True while ``kernel`` (a numba dispatcher) has no machine code in this process."""
    return not getattr(kernel, "signatures", ())


@contextmanager
def compile_notice(kernel: Any, what: str) -> Iterator[None]:
    """Announce the call inside the block as compiling ``what`` if it takes long.

    Does nothing once ``kernel`` has machine code in this process (every call
    after the first).
    """
    if not _first_call(kernel):
        yield
        return
    start = time.monotonic()
    shown = threading.Event()

    def announce() -> None:
        shown.set()
        LOGGER.info("drrs: compiling %s (%s)...", what, EXPECTED)

    timer = threading.Timer(NOTICE_AFTER, announce)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
        if shown.is_set():
            LOGGER.info(
                "drrs: compiled %s in %.0f s (cached for later runs)",
                what,
                time.monotonic() - start,
            )
