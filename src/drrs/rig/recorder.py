"""Recording a run sample by sample, readable however the run ends.

Each sample is appended as one CSV line and flushed to the operating system
at once, so a process killed midway leaves every sample written so far in the
file (a power cut can still lose what the OS had not written to disk; pass
``fsync_every`` to bound that). The first line is a comment holding the run's
metadata as JSON, the second the column names; a run that ends normally or
is stopped by the supervisor appends a comment ``# end: ...``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO

import numpy as np
from numpy.typing import NDArray

from drrs.errors import ConfigError

FloatArray = NDArray[np.float64]

#: Columns of a recording: sample number, read time and write time on the rig's
#: clock [s], measured angles [rad], estimated rates [rad/s], rotor speed
#: command [rad/s], wake-up lateness and compute time of the sample [s].
RECORD_COLUMNS = (
    "k",
    "t",
    "t_write",
    "phi_v",
    "phi_h",
    "dphi_v_hat",
    "dphi_h_hat",
    "w_cmd_a",
    "w_cmd_b",
    "lateness",
    "compute",
)
_MAGIC = "# drrs-recording "


def check_record_path(path: str | Path, *, overwrite: bool = False) -> None:
    """Refuse to record over an existing file unless ``overwrite``.

    Raises
    ------
    ConfigError
        If ``path`` exists (and ``overwrite`` is false) or is a folder.

    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"recording path {str(path)!r} is a folder; give a file name")
    if path.exists() and not overwrite:
        raise ConfigError(
            f"recording {str(path)!r} already exists; choose another name or allow overwriting"
        )


class Recorder:
    """Append samples to a recording file, flushing each one.

    Parameters
    ----------
    path : str or Path
        The file, created with its folder.
    meta : dict
        JSON-serializable metadata of the run (rate, controller, command, ...).
    fsync_every : int
        Also force the data to disk every this many samples (0: never).
    overwrite : bool
        Replace an existing file; by default an existing recording is kept and
        :class:`~drrs.errors.ConfigError` raised.

    """

    def __init__(
        self,
        path: str | Path,
        meta: dict[str, object],
        *,
        fsync_every: int = 0,
        overwrite: bool = False,
    ) -> None:
        self.path = Path(path)
        check_record_path(self.path, overwrite=overwrite)
        try:
            header = _MAGIC + json.dumps(meta, sort_keys=True)
        except TypeError as exc:
            raise ConfigError(f"recording metadata is not JSON-serializable: {exc}") from None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: IO[str] = self.path.open("w" if overwrite else "x", encoding="ascii")
        self._fsync_every = int(fsync_every)
        self._n = 0
        self._fh.write(header + "\n" + ",".join(RECORD_COLUMNS) + "\n")
        self._fh.flush()

    def append(self, row: FloatArray | list[float]) -> None:
        """Write one sample (values in :data:`RECORD_COLUMNS` order) and flush it."""
        # repr() round-trips a float exactly, so a replay sees the same numbers.
        self._fh.write(",".join(repr(float(v)) for v in row) + "\n")
        self._fh.flush()
        self._n += 1
        if self._fsync_every and self._n % self._fsync_every == 0:
            os.fsync(self._fh.fileno())

    def close(self, note: str | None = None) -> None:
        """Append ``# end: note`` (if given) and close the file."""
        if self._fh.closed:
            return
        if note is not None:
            self._fh.write("# end: " + note.replace("\n", " ") + "\n")
        self._fh.flush()
        self._fh.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


@dataclass(frozen=True)
class Recording:
    """A recording read back.

    Attributes
    ----------
    meta : the run's metadata
    data : (n, len(RECORD_COLUMNS)) the samples
    end : the ``# end:`` note, or ``None`` if the run did not finish (killed)
    truncated : True if a partly written last line was dropped

    """

    meta: dict[str, object]
    data: FloatArray
    end: str | None
    truncated: bool = False
    columns: tuple[str, ...] = field(default=RECORD_COLUMNS)

    def column(self, name: str) -> FloatArray:
        """One column by name."""
        return self.data[:, self.columns.index(name)]

    @property
    def complete(self) -> bool:
        """True if the run ended on its own (normally or by the supervisor)."""
        return self.end is not None


def read_recording(path: str | Path) -> Recording:
    """Read a recording, also one whose run was killed midway.

    A last line cut short by the kill is dropped (``truncated``); any other
    malformed line is an error.

    Raises
    ------
    ConfigError
        If the file is missing, is not a drrs recording, or has a malformed line
        before its last one.

    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"recording {str(path)!r} does not exist")
    text = path.read_text(encoding="ascii", errors="replace")
    lines = text.split("\n")
    if not lines or not lines[0].startswith(_MAGIC):
        raise ConfigError(f"{path}: not a drrs recording (first line must start {_MAGIC!r})")
    try:
        meta = json.loads(lines[0][len(_MAGIC) :])
    except json.JSONDecodeError:
        raise ConfigError(f"{path}: the metadata line is not valid JSON") from None
    if len(lines) < 2 or lines[1].strip() != ",".join(RECORD_COLUMNS):
        raise ConfigError(f"{path}: the column line is missing or not {RECORD_COLUMNS}")
    ends_clean = text.endswith("\n")
    rows: list[list[float]] = []
    end: str | None = None
    truncated = False
    body = lines[2:]
    for i, line in enumerate(body):
        last = i == len(body) - 1
        if not line:
            continue
        if line.startswith("# end: "):
            end = line[len("# end: ") :]
            continue
        parts = line.split(",")
        try:
            vals = [float(v) for v in parts]
            ok = len(vals) == len(RECORD_COLUMNS)
        except ValueError:
            ok = False
        if not ok:
            if last and not ends_clean:
                truncated = True
                continue
            raise ConfigError(f"{path}:{i + 3}: malformed sample line {line[:60]!r}")
        if last and not ends_clean:
            # a line without its newline may be cut inside its last number
            truncated = True
            continue
        rows.append(vals)
    data = np.array(rows, dtype=float).reshape(-1, len(RECORD_COLUMNS))
    return Recording(meta=meta, data=data, end=end, truncated=truncated)
