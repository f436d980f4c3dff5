"""What a run will cost in time, memory and disk, estimated and checked before it starts."""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass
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
    #: steps (or sample periods) between two output rows
    every: float = 1.0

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
        every=float(every),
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


#: The most steps (or sample periods) two output rows may be apart: counted exactly
#: by a float and by the compiled loops' 64-bit integers.
MAX_ROW_SPACING = 2.0**53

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
    if not est.every <= MAX_ROW_SPACING:
        raise ConfigError(
            f"the output rows would be {est.every:.3g} steps apart, more than can be counted "
            f"({MAX_ROW_SPACING:.3g}); give an output spacing (--output-dt, output_dt) of at "
            "most the run's duration"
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
