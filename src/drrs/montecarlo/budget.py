"""What a Monte-Carlo study costs, checked before it starts (the same rule for every door)."""

from __future__ import annotations

from drrs.montecarlo.report import DURATION
from drrs.montecarlo.rig import SAMPLED_MAX_SUBSTEP
from drrs.validate import SECONDS_PER_STEP_FAST, Estimate, check_budget, estimate_run

#: Memory a Monte-Carlo run's record and its draw hold until the report [bytes].
MONTECARLO_BYTES_PER_RUN = 4000.0


def check_study_budget(
    *,
    n: int,
    dt: float,
    rate: float | None,
    jobs: int,
    duration: float | None = None,
    hints: tuple[str, str] = ("lower --n or raise --dt", "lower --n or --rate"),
) -> Estimate:
    """Refuse a Monte-Carlo study too large for this machine's memory or a day's time.

    ``n`` plants of two runs each, of ``duration`` (default the study's) at
    step ``dt`` (continuous, ``rate`` ``None``) or sampled at ``rate``, over
    ``jobs`` processes; ``hints`` says what to change, continuous and sampled.

    Raises
    ------
    ConfigError
        As :func:`drrs.validate.check_budget`, with the estimate's numbers.
    """
    length = DURATION if duration is None else duration
    runs = 2 * n
    if rate is None:
        steps = runs * (length / dt)
        seconds = steps * SECONDS_PER_STEP_FAST / jobs
        hint = hints[0]
    else:
        # The controller's runs; the oracle's re-runs of failed ones come on
        # top (at most as many again), and stiff plants take smaller substeps.
        one = estimate_run(duration=length, dt=SAMPLED_MAX_SUBSTEP, output_dt=None, rate=rate)
        steps = runs * one.steps
        seconds = runs * one.seconds / jobs
        hint = hints[1]
    return check_budget(
        Estimate(
            steps=steps,
            rows=runs,
            seconds=seconds,
            memory=runs * MONTECARLO_BYTES_PER_RUN,
            csv_bytes=0.0,
            unit="runs",
        ),
        hint=hint,
    )
