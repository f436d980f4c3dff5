"""Result files written whole or not at all.

Each writer writes to a temporary file beside the target and renames it over
the target, so an interrupted or failed write leaves no half-written file.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray


def atomic_write(path: str | Path, write: Callable[[str], None], *, suffix: str = ".tmp") -> None:
    """Call ``write(tmp_path)``, then move the file to ``path`` (mode 0644).

    ``suffix`` ends the temporary file's name, for writers that choose the
    format from it (e.g. ``path.suffix``).

    The parent folder is created if needed; on any failure the temporary file
    is removed and ``path`` is left as it was.

    Raises
    ------
    OSError
        If the file cannot be written (a full disk, a folder without write
        permission): a :class:`WriteError`, one line naming ``path`` and the
        cause, e.g. ``cannot write 'a.csv': No space left on device``.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise _write_error(path, exc) from None
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise _write_error(path, exc) from None
        raise


def write_json(path: str | Path, data: Any, *, indent: int = 2, allow_nan: bool = False) -> None:
    """Write ``data`` as JSON to ``path`` atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=indent, allow_nan=allow_nan)
            fh.write("\n")

    atomic_write(path, write)


def write_csv_atomic(path: str | Path, header: str, data: NDArray[Any]) -> None:
    """Write ``data`` under ``header`` to ``path`` via a temporary file and rename."""
    atomic_write(
        path,
        lambda tmp: np.savetxt(tmp, data, delimiter=",", header=header, comments="", fmt="%.10g"),
    )


class WriteError(OSError):
    """A file that could not be written: ``cannot write 'path': <cause>`` (one line).

    ``errno`` and ``strerror`` are the cause's, ``filename`` the target.
    """

    def __str__(self) -> str:
        return f"cannot write {self.filename!r}: {self.strerror}"


def _write_error(path: Path, exc: OSError) -> WriteError:
    """``exc`` as a :class:`WriteError` naming ``path``."""
    cause = " ".join((exc.strerror or str(exc) or type(exc).__name__).split())
    return WriteError(exc.errno, cause, str(path))
