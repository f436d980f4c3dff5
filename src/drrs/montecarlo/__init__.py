"""Monte-Carlo study of a controller over random plants of unknown geometry and scale.

Each draw is a plant and a step command; every plant is run under the step
and under the paper's harmonic command. A run succeeds when the simulation
neither diverges nor reaches the pitch singularity and

* step: ``|r - y| < 0.01 rad`` on both axes at ``t = 20 s``;
* harmonic: the RMS of ``r - y`` over ``t in [10, 20] s`` is below 0.01 rad on
  both axes.

A plant succeeds when both its runs do; the success rate is over plants, with a
Wilson 95 % interval (Wilson, 1927, "Probable inference, the law of succession,
and statistical inference", JASA 22(158), 209-212; computed by
:func:`scipy.stats.binomtest`).

The study lives in four modules, whose names are all importable from here:

* :mod:`drrs.montecarlo.distribution`: the plants and step commands
  (:class:`Draw`, :func:`sample_plant`, :func:`sample_draws`);
* :mod:`drrs.montecarlo.runs`: one run and its judgement (:func:`run_one`),
  payloads of runs, :func:`compare_table1`;
* :mod:`drrs.montecarlo.study`: the study (:func:`run_study`, payload
  sizes, :func:`warm_up`, :func:`study_config`);
* :mod:`drrs.montecarlo.report`: the criteria and the report
  (:func:`criteria`, :func:`wilson_interval`, :func:`build_report`).

The distribution (:func:`sample_plant`)
---------------------------------------
* ``beta_a, beta_b`` uniform on the circle, kept when ``|sin(beta_a - beta_b)| >= 0.25``;
* ``J2, J3`` log-uniform on ``[1e-3, 1] kg m^2`` (three decades each),
  ``J1`` log-uniform on ``[max(|J2 - J3|, 1e-3 (J2 + J3)), J2 + J3]``, so the
  rigid-body triangle inequalities hold and ``J1`` spans three decades;
* ``kf`` log-uniform on ``[4e-6, 4e-3] N s^2/rad^2`` (Quanser Aero 2 to the
  paper's Table 1), ``ktau`` log-uniform on ``[4e-7, 4e-4] N m s^2/rad^2``,
  ``ell`` log-uniform on ``[0.1, 1] m``;
* step command ``r_v`` uniform on ``[-pi/4, pi/4]``, ``r_h`` uniform on
  ``[-pi/2, pi/2]`` rad (safe angles: the pitch limit is 80 deg).

Same seed, same draws, same result: the draws come from one
:class:`numpy.random.Generator` in the parent process, and results are
collected in draw order whatever the number of workers.

Execution
---------
The runs go through :func:`drrs.batch.run_batch`: in this process, over a
pool of local processes, or on a Dask cluster. Plant ``i`` gives tasks
``2 i`` (step) and ``2 i + 1`` (harmonic); consecutive plants are bundled
into payloads of :func:`plants_per_chunk` plants, which depends on ``n``
only, so that cheap runs do not pay a process round trip (and a store commit)
each. With a :class:`~drrs.store.ResultStore` every payload is committed as it
finishes, keyed by its chunk index; the store's configuration
(:func:`study_config`) holds everything the records depend on, chunk size
included, so a resumed study neither loses nor repeats a run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drrs.atomic import write_json
from drrs.montecarlo.distribution import (
    DISTRIBUTION,
    MIN_GEOMETRY_SINE,
    Draw,
    sample_draws,
    sample_plant,
)
from drrs.montecarlo.distribution import _log_uniform as _log_uniform
from drrs.montecarlo.report import (
    DEFAULT_DT,
    DURATION,
    HARMONIC_TOL,
    RECORD_SCHEMA,
    RMS_FROM,
    STEP_ATOL,
    STEP_RTOL,
    STEP_TOL,
    STOP_UNRESOLVED,
    build_report,
    criteria,
    wilson_interval,
)
from drrs.montecarlo.report import _finite as _finite
from drrs.montecarlo.report import _finite_list as _finite_list
from drrs.montecarlo.runs import Task, check_assumption, compare_table1, run_one, table1_cases
from drrs.montecarlo.runs import _run_chunk as _run_chunk
from drrs.montecarlo.study import (
    MAX_PLANTS_PER_CHUNK,
    distribution_version,
    plants_per_chunk,
    run_study,
    study_config,
    warm_up,
)

__all__ = [
    "DEFAULT_DT",
    "DISTRIBUTION",
    "DURATION",
    "HARMONIC_TOL",
    "MAX_PLANTS_PER_CHUNK",
    "MIN_GEOMETRY_SINE",
    "RECORD_SCHEMA",
    "RMS_FROM",
    "STEP_ATOL",
    "STEP_RTOL",
    "STEP_TOL",
    "STOP_UNRESOLVED",
    "Draw",
    "Task",
    "build_report",
    "check_assumption",
    "compare_table1",
    "criteria",
    "distribution_version",
    "plants_per_chunk",
    "run_one",
    "run_study",
    "sample_draws",
    "sample_plant",
    "study_config",
    "table1_cases",
    "warm_up",
    "wilson_interval",
    "write_json_atomic",
]


def write_json_atomic(path: str | Path, data: dict[str, Any]) -> None:
    """Write ``data`` as JSON via a temporary file and rename."""
    write_json(path, data, indent=1, allow_nan=True)
