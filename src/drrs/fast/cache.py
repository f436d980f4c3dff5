"""Where numba caches the compiled kernels, chosen once, before any kernel is compiled.

In order: the folder the user named by ``NUMBA_CACHE_DIR`` (never
overridden), the package's ``__pycache__``, then the user's cache folder
(:func:`user_cache_dir`), set as ``numba.config.CACHE_DIR``: numba reads the
environment variable only when it is imported, which may be before drrs is,
while its cache locators read ``numba.config.CACHE_DIR`` when a kernel module
is imported. Where no folder can be written, the kernels are compiled
uncached (:data:`CACHE` False), after one line on standard error.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Any


def user_cache_dir() -> Path | None:
    """The user's kernel cache folder: ``$XDG_CACHE_HOME/drrs/numba`` or ``~/.cache/drrs/numba``."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    if base and os.path.isabs(base):
        return Path(base) / "drrs" / "numba"
    try:
        return Path.home() / ".cache" / "drrs" / "numba"
    except (RuntimeError, KeyError):  # no home folder
        return None


def _writable(folder: Path) -> bool:
    """Whether a file can be created in ``folder`` (made if missing), as numba checks it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def _choose_cache(here: Path | None = None) -> bool:
    """Choose where the kernels of ``here`` are cached; False when nowhere can be written.

    In order: the folder the user named by ``NUMBA_CACHE_DIR`` (never
    overridden), the package's ``__pycache__``, :func:`user_cache_dir` (set
    as ``numba.config.CACHE_DIR``).
    """
    from numba.core import config as numba_config

    config: Any = numba_config  # its settings are module attributes numba sets at import

    here = Path(__file__).parent if here is None else here
    user_set = bool(config.CACHE_DIR)
    if user_set and _writable(Path(config.CACHE_DIR)):
        return True
    if _writable(here / "__pycache__"):
        return True
    folder = None if user_set else user_cache_dir()
    if folder is not None and _writable(folder):
        config.CACHE_DIR = str(folder)
        return True
    tried = [str(here / "__pycache__")]
    if user_set:
        tried.insert(0, f"{config.CACHE_DIR} (NUMBA_CACHE_DIR)")
    elif folder is not None:
        tried.append(str(folder))
    print(
        f"drrs: cannot write a kernel cache in {', '.join(tried)}; the kernels are compiled "
        "uncached (set NUMBA_CACHE_DIR to a writable folder to keep them)",
        file=sys.stderr,
        flush=True,
    )
    return False


#: Whether numba caches the compiled kernels on disk (:func:`_choose_cache`).
CACHE = _choose_cache()
