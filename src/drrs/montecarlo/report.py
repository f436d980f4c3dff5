"""How the Monte-Carlo study judges its runs and reports them (see :mod:`drrs.montecarlo`).

A run succeeds when the simulation neither diverges nor reaches the pitch
singularity and

* step: ``|r - y| < 0.01 rad`` on both axes at ``t = 20 s``;
* harmonic: the RMS of ``r - y`` over ``t in [10, 20] s`` is below 0.01 rad on
  both axes.

A plant succeeds when both its runs do; the success rate is over plants, with a
Wilson 95 % interval (Wilson, 1927, "Probable inference, the law of succession,
and statistical inference", JASA 22(158), 209-212; computed by
:func:`scipy.stats.binomtest`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.model import DEFAULT_PLANT
from drrs.montecarlo.distribution import DISTRIBUTION
from drrs.verdict import TRACK_TOL, TRACK_WINDOW

FloatArray = NDArray[np.float64]

#: Success thresholds [rad].
STEP_TOL = 0.01
HARMONIC_TOL = 0.01
#: With rig effects (noise, quantization, friction): the RMS of ``r - y`` over
#: the last :data:`RIG_WINDOW` seconds below :data:`RIG_TOL` on both axes, for
#: both commands (a final value alone would judge one noisy sample): the
#: default criterion of a single run (:data:`drrs.verdict.TRACK_TOL`).
RIG_TOL = TRACK_TOL
RIG_WINDOW = TRACK_WINDOW
DURATION = 20.0
RMS_FROM = 10.0
#: Base integration step [s] and step-halving tolerances on the plant state of
#: the study's runs (:class:`drrs.integrators.DyadicETDRK4`: a step is halved
#: until its embedded error estimate is below ``STEP_ATOL + STEP_RTOL |x|``).
#: With Hochbruck and Ostermann's scheme (stiff order 4) a 20 ms base step
#: integrates the estimators' filters as accurately as the plant: against the
#: former 5 ms step, the same verdicts on every run of seed 0 (500 robust
#: plants, 1000 runs, judged errors within 5.5e-4 rad) and of seed 1 (100
#: plants, step and harmonic, for each of robust, oracle, paper, pid and lqr;
#: every status the same but one violent failing paper run, plant 70's
#: harmonic, that ends nonfinite or ok as the step changes). With Cox and
#: Matthews' ETDRK4 it took 5 ms (180/200 robust plants at 20 ms).
DEFAULT_DT = 2e-2
STEP_ATOL = 1e-6
STEP_RTOL = 1e-4
#: Whether study runs stop when the step control cannot hold its tolerance at
#: the smallest step (:func:`drrs.simulate`'s ``stop_unresolved``). Off: such
#: a stop is not a certain verdict. On seed 0 it is 2.6 times cheaper for
#: ``paper`` (whose violent runs cost most of its study in halved steps) but
#: turns one success of 1000 runs into a failure (plant 374, step, on the
#: paper's model: one unresolved base step at 0.96 s, then a clean recovery).
STOP_UNRESOLVED = False

#: Version of the run records; bump it when :func:`drrs.montecarlo.run_one` changes what it records.
RECORD_SCHEMA = 4

#: The controller whose failure makes a run infeasible.
ORACLE = "oracle"
#: How the study tells an infeasible plant from a controller's failure, as in the report.
FEASIBILITY_RULE = (
    "a run the controller fails is run again with the oracle (the exact model's input-output "
    "linearization, told the true plant but not the rig's effects) on the same plant, command, "
    "initial state, rate, effects and noise; if the oracle fails too, the run is infeasible. A "
    "plant is infeasible when one of its runs is. When the controller studied is the oracle, "
    "its own failures are the infeasible runs."
)


def _finite(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _finite_list(a: FloatArray | Sequence[float]) -> list[float | None]:
    return [_finite(v) for v in np.asarray(a, dtype=float)]


def criteria(duration: float = DURATION, rig: bool = False) -> dict[str, str]:
    """The success criteria of a study of runs ``duration`` seconds long, as in the report.

    ``rig``: the criteria of a study with rig effects (:data:`RIG_TOL`).
    """
    if rig:
        window = (
            f"status ok and RMS(r - y) < {RIG_TOL} rad on both axes over "
            f"t in [{duration - RIG_WINDOW:g}, {duration:g}] s"
        )
        return {"step": window, "harmonic": window, "plant": "both runs succeed"}
    return {
        "step": f"status ok and |r - y| < {STEP_TOL} rad on both axes at t = {duration} s",
        "harmonic": (
            f"status ok and RMS(r - y) < {HARMONIC_TOL} rad on both axes over "
            f"t in [{RMS_FROM}, {duration}] s"
        ),
        "plant": "both runs succeed",
    }


def has_rig_effects(rig: dict[str, Any] | None) -> bool:
    """True if a study's rig configuration (``rig_config``) has effects other than the ideal."""
    if not rig or rig.get("effects") is None:
        return False
    eff = rig["effects"]
    return not (isinstance(eff, dict) and eff.get("ideal", False))


def wilson_interval(k: int, n: int) -> tuple[float, float]:
    """Wilson 95 % interval of a binomial proportion ``k / n``."""
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def _rate_and_ci(k: int, n: int) -> tuple[float | None, list[float] | None]:
    if n == 0:
        return None, None
    return k / n, list(wilson_interval(k, n))


def build_report(
    records: Sequence[dict[str, Any]],
    *,
    controller: str,
    n: int,
    seed: int,
    dt: float,
    duration: float = DURATION,
    plant: str = DEFAULT_PLANT,
    rig: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The study's report from its run records in task order (step, harmonic per plant).

    ``rig`` (the study's ``rate``, ``effects`` and ``initial`` as in its
    store key) is copied into the report; default the continuous study at rest.
    Successes are counted over all plants (``successes``, ``success_rate``,
    ``ci95``) and over the feasible ones (``success_rate_feasible``,
    ``ci95_feasible``; ``None`` when no plant is feasible).
    """
    by_plant = [records[2 * i]["success"] and records[2 * i + 1]["success"] for i in range(n)]
    infeasible = [
        bool(records[2 * i].get("infeasible") or records[2 * i + 1].get("infeasible"))
        for i in range(n)
    ]
    k = int(sum(by_plant))
    n_inf = int(sum(infeasible))
    per_command = {}
    for kind in ("step", "harmonic"):
        kk = sum(1 for r in records if r["command"] == kind and r["success"])
        ki = sum(1 for r in records if r["command"] == kind and r.get("infeasible"))
        rate_f, ci_f = _rate_and_ci(kk, n - ki)
        per_command[kind] = {
            "successes": kk,
            "success_rate": kk / n,
            "ci95": wilson_interval(kk, n),
            "infeasible": ki,
            "success_rate_feasible": rate_f,
            "ci95_feasible": ci_f,
        }
    reasons = [
        {"index": int(r["index"]), "command": r["command"], "reason": r["infeasible_reason"]}
        for r in records
        if r.get("infeasible")
    ]
    by_status: dict[str, int] = {}
    for r in records:
        if r.get("infeasible"):
            key = str((r.get("oracle") or r)["status"])
            by_status[key] = by_status.get(key, 0) + 1
    rate_f, ci_f = _rate_and_ci(k, n - n_inf)
    rig = {"rate": None, "effects": None, "initial": {"mode": "rest"}} if rig is None else rig
    return {
        "controller": controller,
        "plant": plant,
        "n": n,
        "seed": seed,
        "dt": dt,
        "step_tolerances": {"atol": STEP_ATOL, "rtol": STEP_RTOL},
        "successes": k,
        "success_rate": k / n,
        "ci95": list(wilson_interval(k, n)),
        "per_command": per_command,
        "criteria": criteria(duration, rig=has_rig_effects(rig)),
        "distribution": DISTRIBUTION,
        "plant_success": by_plant,
        **rig,
        "feasibility_rule": FEASIBILITY_RULE,
        "infeasible": n_inf,
        "feasible": n - n_inf,
        "success_rate_feasible": rate_f,
        "ci95_feasible": ci_f,
        "plant_infeasible": infeasible,
        "infeasible_runs": reasons,
        "infeasible_by_status": by_status,
        "runs": list(records),
    }


#: Why a run failed, the most severe first: it diverged, it reached the pitch
#: limit, or it ended with an error above the criterion.
FAILURE_REASONS = ("nonfinite", "phi_v_limit", "error")


def failure_reason(record: Mapping[str, Any]) -> str | None:
    """Why a Monte-Carlo run failed: ``nonfinite``, ``phi_v_limit``, ``error`` or None (success)."""
    if record.get("success"):
        return None
    status = str(record.get("status", ""))
    return status if status in ("nonfinite", "phi_v_limit") else "error"


def plant_failure_reason(runs: Sequence[Mapping[str, Any]]) -> str | None:
    """The reason of a plant's failure from its runs, the most severe first."""
    reasons = {failure_reason(r) for r in runs} - {None}
    for key in FAILURE_REASONS:
        if key in reasons:
            return key
    return None
