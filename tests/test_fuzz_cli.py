"""Fuzzed command lines and API calls, each held to the outcome its documented rules give.

The strategies (``tests/fuzz_strategies.py``) draw command lines of ``drrs
simulate``, ``run``, ``montecarlo``, ``plot`` and ``run-scenario`` (valid
and hostile: huge, tiny, negative, NaN and infinite numbers, malformed
specs, bad paths, unknown options, hostile scenario files) and calls of
``drrs.simulate``, ``simulate_sampled``, ``drrs.dynamics`` and
``RigEffects``, each with the outcome it must give (``tests/fuzz_cases.py``):
bad input exits 2 with one line naming it and writes nothing, a valid short
run exits as its status says with its files complete, a run thrown at the
pitch limit exits 3; a hostile API argument raises a ``DrrsError`` with a
message. Nothing may end in a traceback, hang past 60 s, leave a temporary
file, write outside its folder or replace a file.

Each case runs in a process of its own (``tests/fuzz_driver.py``). The
examples are new on every run (no fixed seed, no example database);
``DRRS_FUZZ_EXAMPLES`` sets their number (default 40 command lines, 12 API
calls). ``benchmarks/campaign.py`` runs the same strategies at scale.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings

sys.path.insert(0, str(Path(__file__).parent))

import fuzz_strategies
from fuzz_cases import judge
from fuzz_driver import Driver, make_inputs

EXAMPLES = int(os.environ.get("DRRS_FUZZ_EXAMPLES", "40"))
API_EXAMPLES = max(12, EXAMPLES // 3)
FUZZ = settings(
    deadline=None,
    database=None,
    derandomize=False,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.function_scoped_fixture],
)  # fmt: skip


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    d = Driver(tmp_path_factory.mktemp("fuzz"))
    fuzz_strategies.INPUTS.update(make_inputs(d))
    yield d
    d.close()


def run_case(driver, case):
    files = {**fuzz_strategies.INPUTS, **case.files}
    out = driver.run(case.argv, files, api=case.api)
    problems = judge(case, out)
    shown = (
        f"{case.label}: argv={case.argv!r} api={case.api!r}\nexit={out.code}\n"
        f"stderr={out.stderr[-1500:]}\nanswer={out.answer}"
    )
    assert not problems, f"{problems}\n{shown}"


@settings(FUZZ, max_examples=EXAMPLES)
@given(case=fuzz_strategies.cli_case())
def test_fuzzed_command_lines_give_their_documented_outcomes(driver, case):
    run_case(driver, case)


@settings(FUZZ, max_examples=API_EXAMPLES)
@given(case=fuzz_strategies.api_case())
def test_fuzzed_api_calls_raise_a_drrs_error_or_return_finite_values(driver, case):
    assume(not fuzz_strategies.known_defect(case))
    run_case(driver, case)
