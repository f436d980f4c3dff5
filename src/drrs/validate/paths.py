"""Output files, checked before any work (a folder, a control character, no write access)."""

from __future__ import annotations

import os
import tempfile
import unicodedata
from pathlib import Path

from drrs.checks import ArgumentTypeError as ArgumentTypeError
from drrs.checks import check_int as check_int
from drrs.checks import check_lag as check_lag
from drrs.checks import check_params as check_params
from drrs.checks import check_real as check_real
from drrs.errors import ConfigError
from drrs.parsing import MAX_MAGNITUDE as MAX_MAGNITUDE
from drrs.parsing import MAX_NUMBER_TEXT as MAX_NUMBER_TEXT
from drrs.parsing import parse_number as parse_number
from drrs.parsing import parse_vector as parse_vector


def check_output_path(path: str | Path, option: str, *, suffix: str | None = None) -> Path:
    """Check that ``path`` can be written, before any work starts.

    The folder must exist (or be creatable) and accept a new file; an existing
    ``path`` must be a writable file; the name must hold no control character
    (a newline, a tab, an escape: Unicode category ``Cc``). The check creates and removes a probe
    file in the folder.

    Raises
    ------
    ConfigError
        Naming ``option`` and the user's path.
    """
    p = Path(path)
    shown = str(path)
    if not shown.strip():
        raise ConfigError(f"{option}: the path is empty")
    bad = next((c for c in shown if unicodedata.category(c) == "Cc"), None)
    if bad is not None:
        raise ConfigError(
            f"{option} {shown!r} holds the control character {bad!r}; give a name without "
            "control characters (newlines, tabs, escapes)"
        )
    if p.is_dir():
        raise ConfigError(f"{option} {shown!r} is a folder; give a file path")
    if suffix is not None and p.suffix.lower() != suffix:
        raise ConfigError(f"{option} {shown!r} must name a {suffix} file")
    folder = p.parent
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(f"{option} {shown!r}: {str(probe)!r} is not a folder")
    if p.exists() and not p.is_file():
        raise ConfigError(f"{option} {shown!r} exists and is not a regular file")
    if p.exists() and not os.access(p, os.W_OK):
        raise ConfigError(f"{option} {shown!r}: the file exists and is not writable")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".drrs-probe.", dir=probe)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise ConfigError(
            f"{option} {shown!r}: cannot write in folder {str(probe)!r} ({exc.strerror or exc})"
        ) from None
    return p


# --- time and memory -----------------------------------------------------------------
