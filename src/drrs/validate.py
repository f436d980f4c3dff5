"""Checks made before any work starts: argument types, numbers, paths, budgets.

Every check raises a :class:`~drrs.errors.DrrsError` (one clear line) and
returns the checked value. Three groups:

* :func:`check_arguments` checks the types of a public function's arguments by
  name (``params``, ``command``, ``controller``, ``duration``, ...), so that
  ``simulate("paper", command=[0.3, 1])`` fails with one message naming the
  argument, what it must be and what it got;
* :func:`parse_number` reads a number from the command line without ``eval``
  (it lives in :mod:`drrs.parsing`, and is importable from here too);
* :func:`check_output_path`, :func:`estimate_run` with :func:`check_budget`,
  and :func:`check_scheduler` check an output file, the time and memory a run
  will take, and a Dask scheduler address before the computation starts.
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import tempfile
import unicodedata
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from drrs.checks import ArgumentTypeError as ArgumentTypeError
from drrs.checks import check_int as check_int
from drrs.checks import check_lag as check_lag
from drrs.checks import check_params as check_params
from drrs.checks import check_real as check_real
from drrs.checks import shown
from drrs.commands import Command
from drrs.control.base import Controller
from drrs.effects import RigEffects
from drrs.errors import ConfigError
from drrs.parsing import MAX_MAGNITUDE as MAX_MAGNITUDE
from drrs.parsing import MAX_NUMBER_TEXT as MAX_NUMBER_TEXT
from drrs.parsing import parse_number as parse_number
from drrs.parsing import parse_vector as parse_vector

# --- argument types --------------------------------------------------------------

# The checks of one value live in drrs.checks (the model's modules use them too);
# they are re-exported here.
_shown = shown


def check_command_type(name: str, value: object) -> object:
    """A :class:`~drrs.commands.Command` (``None`` allowed: the default)."""
    if value is not None and not isinstance(value, Command):
        hint = ""
        if isinstance(value, (list, tuple, np.ndarray)):
            hint = " (e.g. drrs.Step([0.3, 1.0]) for a constant command)"
        elif isinstance(value, str):
            hint = " (e.g. drrs.commands.parse_command('step:0.3,1.0'))"
        raise ArgumentTypeError(
            f"{name} must be a drrs.Command such as drrs.Step or drrs.Harmonic{hint}, "
            f"got {_shown(value)}"
        )
    return value


def check_controller_type(name: str, value: object) -> object:
    """A controller name (``str``) or a :class:`~drrs.control.base.Controller`."""
    if not isinstance(value, (str, Controller)):
        raise ArgumentTypeError(
            f"{name} must be a controller name such as 'paper' or a Controller, got {_shown(value)}"
        )
    return value


def check_effects(name: str, value: object) -> object:
    """A :class:`~drrs.effects.RigEffects` (``None`` allowed: no effects)."""
    if value is not None and not isinstance(value, RigEffects):
        raise ArgumentTypeError(
            f"{name} must be a drrs.effects.RigEffects (e.g. preset_effects('quanser_aero2')) "
            f"or None, got {_shown(value)}"
        )
    return value


def check_state(name: str, value: object) -> object:
    """Four finite numbers ``[phi_v, phi_h, dphi_v, dphi_h]`` (``None`` allowed)."""
    if value is None:
        return None
    if isinstance(value, (str, bytes)):
        raise ArgumentTypeError(f"{name} must be four numbers, got {_shown(value)}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentTypeError(
            f"{name} must be four numbers [phi_v, phi_h, dphi_v, dphi_h], got {_shown(value)}"
        ) from None
    if arr.shape != (4,) or not np.all(np.isfinite(arr)):
        raise ConfigError(
            f"{name} must be four finite numbers [phi_v, phi_h, dphi_v, dphi_h], got "
            f"{_shown(value)}"
        )
    return arr


def check_plant_name(name: str, value: object) -> object:
    """``"gimbal"`` or ``"paper"``."""
    if value not in PLANTS:
        raise ConfigError(f"{name}={value!r}: choose one of {', '.join(PLANTS)}")
    return value


def check_optional_real(name: str, value: object) -> object:
    """``None`` or a real number."""
    return None if value is None else check_real(name, value)


def check_str(name: str, value: object) -> object:
    """A string."""
    if not isinstance(value, str):
        raise ArgumentTypeError(f"{name} must be a string, got {_shown(value)}")
    return value


def check_optional_str(name: str, value: object) -> object:
    """``None`` or a string."""
    return None if value is None else check_str(name, value)


def check_path_like(name: str, value: object) -> object:
    """``None``, a string or a :class:`os.PathLike`."""
    if value is not None and not isinstance(value, (str, os.PathLike)):
        raise ArgumentTypeError(f"{name} must be a file path (str or Path), got {_shown(value)}")
    return value


def check_bool(name: str, value: object) -> object:
    """A ``bool``."""
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentTypeError(f"{name} must be True or False, got {_shown(value)}")
    return value


#: The plant models of ``plant=``: the physical gimbal, the paper's printed equations.
PLANTS = ("gimbal", "paper")

#: The checker of each argument name :func:`check_arguments` knows.
CHECKS: dict[str, Callable[[str, object], object]] = {
    "params": check_params,
    "controller_params": lambda n, v: None if v is None else check_params(n, v),
    "controller": check_controller_type,
    "command": check_command_type,
    "effects": check_effects,
    "x0": check_state,
    "plant": check_plant_name,
    "duration": check_real,
    "dt": check_optional_real,  # None: drrs.simulate's default step
    "output_dt": check_optional_real,
    "phi_v_limit": check_real,
    "rate": check_real,
    "max_substep": check_real,
    "max_step": check_real,
    "atol": check_real,
    "rtol": check_real,
    "actuator_lag": lambda n, v: None if v is None else check_lag(n, v),
    "max_lateness": check_real,
    "n": check_int,
    "seed": check_int,
    "jobs": check_int,
    "fsync_every": check_int,
    "engine": check_str,
    "initial": check_str,
    "scheduler": check_optional_str,
    "store": lambda n, v: v,  # a path or a ResultStore: checked where it is opened
    "record": check_path_like,
    "progress": check_bool,
    "anti_windup": check_bool,
    "overwrite": check_bool,
    "stop_unresolved": check_bool,
}


def check_arguments(**arguments: Any) -> None:
    """Check the types of a public function's arguments, by name.

    Call it first thing, with the function's own argument names, e.g.
    ``check_arguments(params=params, controller=controller, command=command,
    duration=duration, x0=x0)``. Each name must be a key of :data:`CHECKS`.

    Raises
    ------
    ArgumentTypeError
        For the first argument of the wrong type: one line naming it, what it
        must be, and the type and value it got.
    ConfigError
        For a value of the right type that no run can take (``x0`` of the
        wrong length, an unknown ``plant``).
    KeyError
        For a name this module does not know (a programming error).
    """
    for name, value in arguments.items():
        CHECKS[name](name, value)


# --- output files -----------------------------------------------------------------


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

#: Wall time of one integration step of the compiled continuous loop [s] (2-core
#: machine, paper/oracle/robust 2.9-3.8 us; rounded up).
SECONDS_PER_STEP_FAST = 4e-6
#: The same for the reference Python path [s].
SECONDS_PER_STEP_REFERENCE = 2.5e-4
#: One period of the compiled sampled-data loop [s] (measurement, controller
#: step, record: 0.5-1.5 us on a 2-core machine, the rig laws included), and
#: one plant substep (about 0.22 us); rounded up.
SECONDS_PER_PERIOD = 2e-6
SECONDS_PER_SUBSTEP = 3e-7
#: One period of the reference (Python) sampled-data loop [s]: 0.11-0.14 ms
#: for ``paper`` and the oracle, 1.2 ms for ``robust`` with a rig's torque
#: regression (2-core machine, plant substeps included); the lower end.
SECONDS_PER_PERIOD_REFERENCE = 1e-4
#: Memory held per returned row while a run is computed [bytes] (the whole
#: state of the loop, the result's arrays and their copies; measured 0.6-1 kB).
BYTES_PER_ROW = 1200
#: Size of one CSV row (13 columns at ``%.10g``) [bytes].
CSV_BYTES_PER_ROW = 190
#: Runs estimated to take longer than this are refused [s].
MAX_ESTIMATED_SECONDS = 24 * 3600.0
#: Runs estimated to take longer than this show progress [s].
PROGRESS_AFTER = 5.0


@dataclass(frozen=True)
class Estimate:
    """What a run will cost, before it starts.

    Attributes
    ----------
    steps : integration steps (continuous) or sample periods (sampled)
    rows : rows of the result and of its CSV
    seconds : estimated wall time [s] (a lower bound when steps are halved)
    memory : bytes held while it runs
    csv_bytes : size of the CSV [bytes]
    """

    steps: float
    rows: int
    seconds: float
    memory: float
    csv_bytes: float
    unit: str = "rows"

    def describe(self) -> str:
        """One phrase with the numbers."""
        files = f" and {human_bytes(self.csv_bytes)} of CSV" if self.csv_bytes else ""
        return (
            f"{self.steps:.3g} steps, {self.rows:.3g} {self.unit}: about "
            f"{human_seconds(self.seconds)}, {human_bytes(self.memory)} of memory{files}"
        )


def human_bytes(n: float) -> str:
    """``n`` bytes as ``"366 MB"``."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def human_seconds(s: float) -> str:
    """``s`` seconds as ``"62 s"``, ``"3.1 h"`` or ``"12 days"``."""
    if s < 120:
        return f"{s:.2g} s" if s < 10 else f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    if s < 3 * 86400:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:.3g} days"


def estimate_run(
    *,
    duration: float,
    dt: float,
    output_dt: float | None,
    rate: float | None = None,
    engine: str = "fast",
) -> Estimate:
    """Estimate steps, rows, time and memory of one run from its sizes alone.

    Parameters
    ----------
    duration, dt, output_dt : float
        As for :func:`drrs.simulate` (``dt``: the base step, or the largest
        plant substep of the sampled loop).
    rate : float, optional
        Sample rate of the sampled-data loop [Hz]; ``None``: continuous.
    engine : {"fast", "reference"}
        The compiled or the Python path (``"compiled"`` is taken for
        ``"fast"``, as the sampled loop names it).
    """
    if rate is None:
        steps = duration / dt
        every = max(1.0, round(output_dt / dt)) if output_dt else 1.0
        per = SECONDS_PER_STEP_REFERENCE if engine == "reference" else SECONDS_PER_STEP_FAST
        seconds = steps * per
    else:
        h = 1.0 / rate
        steps = duration * rate
        every = max(1.0, round(output_dt * rate)) if output_dt else 1.0
        substeps = max(1.0, math.ceil(h / dt - 1e-9))
        if engine == "reference":
            seconds = steps * SECONDS_PER_PERIOD_REFERENCE
        else:
            seconds = steps * (SECONDS_PER_PERIOD + substeps * SECONDS_PER_SUBSTEP)
    # Floats throughout: a huge duration or a tiny step gives inf, which the
    # budget refuses, never an OverflowError.
    rows = float(steps) / float(every) + 1.0
    if math.isfinite(rows):
        rows = float(math.floor(rows))
    return Estimate(
        steps=float(steps),
        rows=int(min(rows, 2.0**62)),
        seconds=float(seconds),
        memory=rows * BYTES_PER_ROW,
        csv_bytes=rows * CSV_BYTES_PER_ROW,
    )


def available_memory() -> float:
    """Memory available to a new computation [bytes] (Linux ``MemAvailable``)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return math.inf


#: Memory [bytes] a run may need without being checked against what the
#: machine has available: every machine drrs runs on has it.
ALWAYS_FITS = 64.0 * 2**20


def check_budget(
    est: Estimate,
    *,
    out: str | Path | None = None,
    memory: float | None = None,
    max_seconds: float = MAX_ESTIMATED_SECONDS,
    hint: str = "shorten --duration, raise --output-dt or lower --rate",
) -> Estimate:
    """Refuse a run that cannot fit in memory, on disk or in reasonable time.

    Raises
    ------
    ConfigError
        With the estimate's numbers and what is available.
    """
    if not (math.isfinite(est.steps) and math.isfinite(est.seconds)):
        raise ConfigError(f"this run has more steps than can be counted ({est.describe()}); {hint}")
    # a small run always fits: reading the machine's memory would cost more than
    # the run's own checks (the studies ask this once per run)
    if memory is None and est.memory <= ALWAYS_FITS:
        mem = math.inf
    else:
        mem = available_memory() if memory is None else memory
    if est.memory > 0.8 * mem:
        raise ConfigError(
            f"this run needs about {human_bytes(est.memory)} of memory ({est.describe()}) "
            f"but {human_bytes(mem)} is available; {hint}"
        )
    if out is not None:
        folder = Path(out).parent
        while not folder.exists() and folder.parent != folder:
            folder = folder.parent
        try:
            free = float(shutil.disk_usage(folder).free)
        except OSError:
            free = math.inf
        if est.csv_bytes > free:
            raise ConfigError(
                f"the CSV would take about {human_bytes(est.csv_bytes)} ({est.describe()}) "
                f"but {str(folder)!r} has {human_bytes(free)} free; {hint}"
            )
    if est.seconds > max_seconds:
        raise ConfigError(
            f"this run would take about {human_seconds(est.seconds)} ({est.describe()}), "
            f"more than the {human_seconds(max_seconds)} allowed; {hint}"
        )
    return est


#: What to change, in the words of the Python API, when :func:`check_run_budget` refuses.
API_HINT = "shorten duration or raise output_dt or dt"
SAMPLED_API_HINT = "shorten duration, raise output_dt or max_substep, or lower rate"


def check_run_budget(
    *,
    duration: float,
    dt: float,
    output_dt: float | None,
    rate: float | None = None,
    engine: str = "fast",
    memory: float | None = None,
) -> Estimate:
    """The command line's budget rules, for a run asked through the Python API.

    :func:`estimate_run` and :func:`check_budget` (memory, a day's time,
    countable steps) on the run's own numbers, with a hint in the API's
    argument names. :func:`drrs.simulate` and
    :func:`drrs.sampled.simulate_sampled` call it before any work starts.

    Raises
    ------
    ConfigError
        With the estimate's numbers, what is available, and what to change.
    """
    est = estimate_run(duration=duration, dt=dt, output_dt=output_dt, rate=rate, engine=engine)
    return check_budget(est, memory=memory, hint=API_HINT if rate is None else SAMPLED_API_HINT)


# --- Dask scheduler addresses -------------------------------------------------------

#: Schemes of Dask scheduler addresses.
SCHEDULER_SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")


def check_scheduler(address: str | None, *, connect_timeout: float = 2.0) -> str | None:
    """Check a ``--scheduler`` value before any work starts.

    ``None``, ``"none"`` (local processes) and ``"local"`` (a Dask
    LocalCluster) are accepted as they are; anything else must be a Dask
    scheduler address ``tcp://host:port`` (or ``tls://``, or ``host:port``,
    read as ``tcp://``) that accepts a connection within ``connect_timeout``.

    Returns
    -------
    str or None
        ``None`` for local processes, ``"local"``, or the full address.

    Raises
    ------
    ConfigError
        For an address that is malformed, is a dashboard (``http://``), or
        cannot be reached; one line naming the address.
    """
    if address is None or address.strip().lower() == "none":
        return None
    a = address.strip()
    if a.lower() == "local":
        return "local"
    usage = "give 'local' or a scheduler address such as tcp://127.0.0.1:8786"
    if "://" not in a:
        a = "tcp://" + a
    try:
        parts = urlsplit(a)
        port = parts.port
    except ValueError:
        raise ConfigError(f"--scheduler {address!r} is not a scheduler address; {usage}") from None
    if parts.scheme in ("http", "https"):
        raise ConfigError(
            f"--scheduler {address!r} is a web address (the Dask dashboard?); the scheduler "
            f"listens on tcp://, by default port 8786: {usage}"
        )
    if parts.scheme not in SCHEDULER_SCHEMES:
        raise ConfigError(f"--scheduler {address!r}: unknown scheme {parts.scheme!r}; {usage}")
    host = parts.hostname
    if not host or port is None or parts.path not in ("", "/") or parts.query:
        raise ConfigError(f"--scheduler {address!r} is not a scheduler address; {usage}")
    if parts.scheme in ("tcp", "tls"):
        try:
            with socket.create_connection((host, port), timeout=connect_timeout):
                pass
        except OSError as exc:
            raise ConfigError(
                f"cannot reach the Dask scheduler at {address!r} "
                f"({exc.strerror or exc or 'timed out'}); is it running?"
            ) from None
    return a
