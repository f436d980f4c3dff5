"""Runs on disk: the CSV and JSON files of drrs, written whole and read back.

Writing (each file whole or not at all, through :func:`drrs.atomic.atomic_write`):

* :func:`write_result_csv`: a :class:`~drrs.result.Result` as the CSV of
  :data:`CSV_HEADER` and, beside it, the run's description as JSON in
  :func:`metadata_path` (what :meth:`drrs.result.Result.to_csv` does); these
  three live in :mod:`drrs.result`, beside the columns they write, and are
  importable from here;
* :func:`write_csv_atomic`: any array under a header (from :mod:`drrs.atomic`);
* :func:`write_json_atomic`: a JSON report (``NaN`` allowed, compact indent).

Reading: a ``drrs simulate`` CSV or a ``drrs run`` recording becomes one
:class:`Run`, the common input of ``drrs plot`` and ``drrs animate``:

* a simulate CSV (:data:`CSV_HEADER`): true angles and rates,
  the rotor speeds acting on the arm and ``theta_hat``; it holds no reference,
  which the caller may supply as a command. The run's description beside it,
  ``<file>.json`` (:meth:`drrs.result.Result.metadata`), gives the plant
  model, controller, command label and true ``Theta`` where present;
* a recording (:data:`drrs.rig.recorder.RECORD_COLUMNS`, first line
  ``# drrs-recording {json}``): measured angles, estimated rates and the rotor
  speed *command*; the reference is rebuilt from the metadata's
  ``command_spec`` where it can be.

Columns are found by name, so a CSV with extra columns (or a reference
``r_v, r_h``) is read as well.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.atomic import write_csv_atomic as write_csv_atomic
from drrs.atomic import write_json
from drrs.commands import Command, parse_command
from drrs.errors import ConfigError, DrrsError
from drrs.result import CSV_HEADER as CSV_HEADER
from drrs.result import Result
from drrs.result import metadata_path as metadata_path
from drrs.result import write_result_csv as write_result_csv
from drrs.rig.recorder import read_recording

FloatArray = NDArray[np.float64]

_MAGIC = "# drrs-recording "
#: Columns a simulate CSV must have; the others are used where present.
REQUIRED_COLUMNS = ("t", "phi_v", "phi_h")


# ---------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------


def write_json_atomic(path: str | Path, data: dict[str, Any]) -> None:
    """Write ``data`` as JSON via a temporary file and rename (``NaN`` allowed, indent 1)."""
    write_json(path, data, indent=1, allow_nan=True)


# ---------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Run:
    """A trajectory read from a file or taken from a :class:`~drrs.simulation.Result`.

    Attributes
    ----------
    t : (n,) time [s], increasing
    phi : (n, 2) angles ``[phi_v, phi_h]`` [rad] (measured ones for a recording)
    dphi : (n, 2) or None, rates [rad/s] (estimated ones for a recording)
    omega : (n, 2) or None, rotor speeds [rad/s] (the command for a recording)
    theta_hat : (n, 6) or None, the estimate the controller used
    r : (n, 2) or None, the reference [rad]
    kind : ``"simulation"`` or ``"recording"``
    label : a short description (file name, controller, command)
    meta : the recording's metadata, or the CSV's ``<file>.json`` (else empty)
    theta_true : (6,) or None
    controller, command, plant : labels, ``""`` when unknown

    """

    t: FloatArray
    phi: FloatArray
    dphi: FloatArray | None = None
    omega: FloatArray | None = None
    theta_hat: FloatArray | None = None
    r: FloatArray | None = None
    kind: str = "simulation"
    label: str = ""
    meta: dict[str, object] = field(default_factory=dict)
    theta_true: FloatArray | None = None
    controller: str = ""
    command: str = ""
    plant: str = ""

    @property
    def omega_label(self) -> str:
        """What :attr:`omega` holds, for an axis label."""
        return "rotor speed command" if self.kind == "recording" else "rotor speed"

    def with_command(self, command: Command) -> Run:
        """The run with its reference taken from ``command``."""
        return dataclasses.replace(self, r=command.r_many(self.t), command=command.describe())

    @classmethod
    def from_result(cls, res: Result, *, label: str = "") -> Run:
        """The :class:`Run` of a simulation result (with its reference)."""
        return cls(
            t=np.asarray(res.t, dtype=float),
            phi=np.asarray(res.x[:, :2], dtype=float),
            dphi=np.asarray(res.x[:, 2:4], dtype=float),
            omega=np.asarray(res.omega, dtype=float),
            theta_hat=np.asarray(res.theta_hat, dtype=float),
            r=np.asarray(res.r, dtype=float),
            kind="simulation",
            label=label or res.controller,
            theta_true=np.asarray(res.theta_true, dtype=float),
            controller=res.controller,
            command=res.command,
            plant=res.plant,
        )


def _check_input(path: Path) -> None:
    if path.is_dir():
        raise ConfigError(f"{str(path)!r} is a folder; give a run CSV or a recording")
    if not path.is_file():
        raise ConfigError(f"run file {str(path)!r} does not exist")


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (expected a run CSV or a recording)") from None


def read_run(path: str | Path) -> Run:
    """Read a simulate CSV or a ``drrs run`` recording.

    Raises
    ------
    ConfigError
        If the file is missing, a folder, not text, lacks the columns
        ``t, phi_v, phi_h``, holds a malformed or non-finite value, has no
        rows, or its times do not increase.

    """
    path = Path(path)
    _check_input(path)
    text = _read_text(path)
    if text.startswith(_MAGIC):
        return _read_recording(path)
    return _read_csv(path, text)


def _read_recording(path: Path) -> Run:
    rec = read_recording(path)
    if rec.data.shape[0] == 0:
        raise ConfigError(f"{path}: the recording holds no samples")
    t = rec.column("t")
    _check_times(path, t)
    r, command = _reference(rec.meta, t)
    return Run(
        t=t,
        phi=np.column_stack([rec.column("phi_v"), rec.column("phi_h")]),
        dphi=np.column_stack([rec.column("dphi_v_hat"), rec.column("dphi_h_hat")]),
        omega=np.column_stack([rec.column("w_cmd_a"), rec.column("w_cmd_b")]),
        r=r,
        kind="recording",
        label=path.name,
        meta=dict(rec.meta),
        controller=str(rec.meta.get("controller", "")),
        command=command,
        plant=str(rec.meta.get("plant", "")),
    )


def _read_csv(path: Path, text: str) -> Run:
    lines = text.splitlines()
    if not lines:
        raise ConfigError(f"{path}: empty file; expected a run CSV (drrs simulate) or a recording")
    names = [c.strip() for c in lines[0].split(",")]
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise ConfigError(
            f"{path}:1: not a drrs run CSV: missing column(s) {', '.join(missing)} "
            f"(expected a header like t,phi_v,phi_h,dphi_v,dphi_h,omega_a,omega_b,"
            "theta_hat_1..6)"
        )
    if len(set(names)) != len(names):
        raise ConfigError(f"{path}:1: repeated column name in the header")
    rows: list[list[float]] = []
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = line.split(",")
        if len(parts) != len(names):
            raise ConfigError(f"{path}:{lineno}: {len(parts)} values for {len(names)} columns")
        try:
            vals = [float(v) for v in parts]
        except ValueError:
            raise ConfigError(f"{path}:{lineno}: malformed number in {line[:60]!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"{path}:{lineno}: value is not finite in {line[:60]!r}")
        rows.append(vals)
    if not rows:
        raise ConfigError(f"{path}: the CSV has a header but no rows")
    data = np.array(rows, dtype=float)
    col = {n: data[:, i] for i, n in enumerate(names)}
    _check_times(path, col["t"])

    def pair(a: str, b: str) -> FloatArray | None:
        return np.column_stack([col[a], col[b]]) if a in col and b in col else None

    meta = _sidecar(path)
    r = pair("r_v", "r_h")
    if r is None:  # the reference, from the command the run's description names
        r, _ = _reference(meta, col["t"])
    th_names = [f"theta_hat_{i}" for i in range(1, 7)]
    theta_hat = (
        np.column_stack([col[n] for n in th_names]) if all(n in col for n in th_names) else None
    )
    return Run(
        t=col["t"],
        phi=np.column_stack([col["phi_v"], col["phi_h"]]),
        dphi=pair("dphi_v", "dphi_h"),
        omega=pair("omega_a", "omega_b"),
        theta_hat=theta_hat,
        r=r,
        kind="simulation",
        label=path.name,
        meta=meta,
        theta_true=_theta(meta.get("theta_true")),
        controller=str(meta.get("controller", "") or ""),
        command=str(meta.get("command", "") or ""),
        plant=str(meta.get("plant", "") or ""),
    )


def _reference(meta: dict[str, object], t: FloatArray) -> tuple[FloatArray | None, str]:
    """``r(t)`` and the label of the command ``meta["command_spec"]`` names, if it can be read."""
    spec = meta.get("command_spec")
    if not isinstance(spec, str):
        return None, ""
    try:
        cmd = parse_command(spec, interp=str(meta.get("interp", "linear")))
    except (DrrsError, OSError):
        return None, ""  # e.g. csv:PATH whose file is gone: draw no reference
    return cmd.r_many(t), cmd.describe()


def _sidecar(path: Path) -> dict[str, object]:
    """The run's description ``<path>.json`` written by ``Result.to_csv``, if readable."""
    side = metadata_path(path)
    if not side.is_file():
        return {}
    try:
        data = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return {}  # optional: a damaged description does not stop the plot
    return data if isinstance(data, dict) else {}


def _theta(value: object) -> FloatArray | None:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    return arr if arr.shape == (6,) and bool(np.all(np.isfinite(arr))) else None


def _check_times(path: Path, t: FloatArray) -> None:
    if t.size > 1 and np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise ConfigError(f"{path}: times must increase (row {i + 2} does not)")
