"""Checks made before any work starts: argument types, numbers, paths, budgets.

Every check raises a :class:`~drrs.errors.DrrsError` (one clear line) and
returns the checked value. The checks live in four modules, whose names are
all importable from here:

* :mod:`drrs.validate.arguments`: :func:`check_arguments` checks the types of
  a public function's arguments by name (``params``, ``command``,
  ``controller``, ``duration``, ...), so that ``simulate("paper",
  command=[0.3, 1])`` fails with one message naming the argument, what it must
  be and what it got;
* :mod:`drrs.validate.paths`: :func:`check_output_path`, an output file;
* :mod:`drrs.validate.budget`: :func:`estimate_run` with :func:`check_budget`,
  the time, memory and disk a run will take;
* :mod:`drrs.validate.scheduler`: :func:`check_scheduler`, a Dask scheduler
  address, tried before the computation starts.

:func:`parse_number` reads a number from the command line without ``eval``
(it lives in :mod:`drrs.parsing`, and is importable from here too).
"""

from __future__ import annotations

from drrs.checks import ArgumentTypeError as ArgumentTypeError
from drrs.checks import check_int as check_int
from drrs.checks import check_lag as check_lag
from drrs.checks import check_params as check_params
from drrs.checks import check_real as check_real
from drrs.parsing import MAX_MAGNITUDE as MAX_MAGNITUDE
from drrs.parsing import MAX_NUMBER_TEXT as MAX_NUMBER_TEXT
from drrs.parsing import parse_number as parse_number
from drrs.parsing import parse_vector as parse_vector
from drrs.validate.arguments import CHECKS as CHECKS
from drrs.validate.arguments import PLANTS as PLANTS
from drrs.validate.arguments import check_arguments as check_arguments
from drrs.validate.arguments import check_bool as check_bool
from drrs.validate.arguments import check_command_type as check_command_type
from drrs.validate.arguments import check_controller_type as check_controller_type
from drrs.validate.arguments import check_effects as check_effects
from drrs.validate.arguments import check_optional_real as check_optional_real
from drrs.validate.arguments import check_optional_str as check_optional_str
from drrs.validate.arguments import check_path_like as check_path_like
from drrs.validate.arguments import check_plant_name as check_plant_name
from drrs.validate.arguments import check_seed as check_seed
from drrs.validate.arguments import check_state as check_state
from drrs.validate.arguments import check_str as check_str
from drrs.validate.budget import ALWAYS_FITS as ALWAYS_FITS
from drrs.validate.budget import API_HINT as API_HINT
from drrs.validate.budget import BYTES_PER_ROW as BYTES_PER_ROW
from drrs.validate.budget import CSV_BYTES_PER_ROW as CSV_BYTES_PER_ROW
from drrs.validate.budget import MAX_ESTIMATED_SECONDS as MAX_ESTIMATED_SECONDS
from drrs.validate.budget import MAX_ROW_SPACING as MAX_ROW_SPACING
from drrs.validate.budget import PROGRESS_AFTER as PROGRESS_AFTER
from drrs.validate.budget import SAMPLED_API_HINT as SAMPLED_API_HINT
from drrs.validate.budget import SECONDS_PER_PERIOD as SECONDS_PER_PERIOD
from drrs.validate.budget import SECONDS_PER_PERIOD_REFERENCE as SECONDS_PER_PERIOD_REFERENCE
from drrs.validate.budget import SECONDS_PER_STEP_FAST as SECONDS_PER_STEP_FAST
from drrs.validate.budget import SECONDS_PER_STEP_REFERENCE as SECONDS_PER_STEP_REFERENCE
from drrs.validate.budget import SECONDS_PER_SUBSTEP as SECONDS_PER_SUBSTEP
from drrs.validate.budget import Estimate as Estimate
from drrs.validate.budget import available_memory as available_memory
from drrs.validate.budget import check_budget as check_budget
from drrs.validate.budget import check_run_budget as check_run_budget
from drrs.validate.budget import estimate_run as estimate_run
from drrs.validate.budget import human_bytes as human_bytes
from drrs.validate.budget import human_seconds as human_seconds
from drrs.validate.paths import check_output_path as check_output_path
from drrs.validate.scheduler import SCHEDULER_SCHEMES as SCHEDULER_SCHEMES
from drrs.validate.scheduler import check_scheduler as check_scheduler
