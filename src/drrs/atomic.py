"""Result files written whole or not at all.

Each writer writes to a temporary file beside the target and renames it over
the target, so an interrupted or failed write leaves no half-written file.
"""

from __future__ import annotations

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
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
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
