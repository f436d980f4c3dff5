"""The real-time loop: a sampled-data controller on a rig at a fixed rate.

The loop runs on the monotonic clock. Sample ``k`` is due at ``t0 + k h``;
the loop sleeps until then, reads the sensors, lets the supervisor check the
reading, steps the controller, checks and writes the command, and appends the
sample to the recording. A late sample is run at once, and the controller is
given the time of the reading (:attr:`~drrs.rig.interface.Measurement.t`), so
that it integrates over the interval that actually passed since the previous
sample (:mod:`drrs.sampled.controller`, Measured intervals); a reading whose
time does not advance, or comes more than the controller's ``max_interval``
after the previous one, stops the loop, and so does a loop that falls more
than ``max_lateness`` behind. Whatever ends the loop (completion, the supervisor, an
interrupt or an error) the motors are stopped.

Timing figures of a :class:`LoopReport`:

* *lateness* of a sample: how long after its due time it started;
* *jitter*: the standard deviation of the lateness;
* a *deadline miss*: a sample whose command was written after the next
  sample's due time, ``t0 + (k + 1) h``.
"""

from __future__ import annotations

import contextlib
import gc
import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drrs.errors import ConfigError
from drrs.rig.interface import Rig
from drrs.rig.recorder import Recorder, check_record_path
from drrs.rig.supervisor import SafetyLimits, Supervisor
from drrs.sampled import SampledController
from drrs.validate import check_arguments

STATUS_COMPLETED = "completed"
STATUS_TRIPPED = "tripped"
STATUS_INTERRUPTED = "interrupted"
#: End note of a recording whose run an error stopped (the error propagates).
STATUS_ERROR = "error"


@contextlib.contextmanager
def _realtime_priority(priority: int | None) -> Iterator[None]:
    """Run the block under ``SCHED_FIFO`` at ``priority`` (Linux), then restore."""
    if priority is None:
        yield
        return
    if not hasattr(os, "sched_setscheduler"):
        raise ConfigError("real-time priority needs Linux (os.sched_setscheduler)")
    old_policy = os.sched_getscheduler(0)
    old_param = os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as exc:
        raise ConfigError(
            f"cannot run at real-time priority {priority} ({exc}); run with CAP_SYS_NICE "
            "(e.g. as root, or with an rtprio limit) or without a priority"
        ) from None
    try:
        yield
    finally:
        os.sched_setscheduler(0, old_policy, old_param)


@dataclass(frozen=True)
class LoopReport:
    """What a real-time run did.

    Attributes
    ----------
    status : ``"completed"``, ``"tripped"`` (the supervisor stopped it) or
        ``"interrupted"``
    reason : why it ended, one line
    samples : samples run
    rate : sample rate [Hz]
    misses : samples that missed their deadline
    lateness_mean, lateness_p99, lateness_max : wake-up lateness [s]
    jitter : standard deviation of the lateness [s]
    compute_mean, compute_max : time from wake-up to the command written [s]
    record : path of the recording, if any

    """

    status: str
    reason: str
    samples: int
    rate: float
    misses: int
    lateness_mean: float
    lateness_p99: float
    lateness_max: float
    jitter: float
    compute_mean: float
    compute_max: float
    record: str | None = None

    @property
    def miss_rate(self) -> float:
        """Fraction of samples that missed their deadline."""
        return self.misses / self.samples if self.samples else 0.0

    def summary(self) -> str:
        """One line for humans."""
        us = 1e6
        return (
            f"{self.status} ({self.reason}); {self.samples} samples at {self.rate:g} Hz, "
            f"{self.misses} deadline misses ({100 * self.miss_rate:.2f} %), lateness mean "
            f"{self.lateness_mean * us:.0f} us, p99 {self.lateness_p99 * us:.0f} us, max "
            f"{self.lateness_max * us:.0f} us, jitter {self.jitter * us:.0f} us; compute mean "
            f"{self.compute_mean * us:.0f} us, max {self.compute_max * us:.0f} us"
        )


def run_realtime(
    rig: Rig,
    controller: SampledController,
    *,
    duration: float,
    record: str | Path | None = None,
    meta: dict[str, object] | None = None,
    supervisor: Supervisor | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    max_lateness: float = 0.1,
    fsync_every: int = 0,
    overwrite: bool = False,
    priority: int | None = None,
) -> LoopReport:
    """Run ``controller`` on ``rig`` for ``duration`` seconds in real time.

    Parameters
    ----------
    rig : Rig
        The rig (hardware or :class:`~drrs.rig.simulated.SimulatedRig`).
    controller : SampledController
        The controller; its ``rate`` is the loop's.
    duration : float
        Length of the run [s]; ``round(duration * rate)`` samples.
    record : str or Path, optional
        Recording file (:mod:`drrs.rig.recorder`), appended to sample by sample.
    meta : dict, optional
        Extra metadata for the recording.
    supervisor : Supervisor, optional
        Default: :class:`~drrs.rig.supervisor.Supervisor` with default limits
        and the controller's rotor limit.
    clock, sleep : callables
        Monotonic clock [s] and sleep [s]; injectable for deterministic tests.
    max_lateness : float
        Stop when a sample starts more than this late [s]; default 0.1 s,
        short against the 0.16 s rotor lag of an Aero 2, so the last command
        cannot act unsupervised for long.
    fsync_every : int
        Force the recording to disk every this many samples (0: never).
    overwrite : bool
        Replace an existing recording file (default: refuse).
    priority : int, optional
        Run the loop under Linux ``SCHED_FIFO`` at this priority (1-99), as a
        rig computer would; needs ``CAP_SYS_NICE``. Default: normal scheduling.

    Returns
    -------
    LoopReport

    Raises
    ------
    ConfigError
        For a non-positive duration, or a priority that cannot be set. Errors
        raised by the rig or the controller propagate after the motors are
        stopped.

    """
    check_arguments(
        duration=duration,
        record=record,
        max_lateness=max_lateness,
        fsync_every=fsync_every,
        overwrite=overwrite,
    )
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration={duration!r} must be a positive number of seconds")
    if not (isinstance(max_lateness, (int, float)) and max_lateness > 0):
        raise ConfigError(f"max_lateness={max_lateness!r} must be a positive number of seconds")
    if record is not None:
        check_record_path(record, overwrite=overwrite)
    if supervisor is None:
        supervisor = Supervisor(SafetyLimits(rotor_limit=controller.rotor_limit))
    h = controller.h
    n = max(1, round(duration * controller.rate))
    # Warm the controller up (caches, first-call costs) outside the timed loop;
    # a controller that cannot step fails here, before anything is started.
    warm = controller.init(np.zeros(2))
    for t_warm in (0.0, h, 2 * h, 3.5 * h, 3.75 * h):  # on time, late and early
        _, warm = controller.step(t_warm, np.zeros(2), warm)
    with _realtime_priority(priority):
        rec = None
        if record is not None:
            info: dict[str, object] = {
                "rate": controller.rate,
                "controller": getattr(controller.controller, "name", "controller"),
                "command": controller.command.describe(),
                "rotor_limit": controller.rotor_limit,
                # the controller was given the reading's time t, not k h
                "sample_times": "measured",
            }
            info.update(meta or {})
            rec = Recorder(record, info, fsync_every=fsync_every, overwrite=overwrite)
        lateness = np.zeros(n)
        compute = np.zeros(n)
        misses = 0
        k = 0
        status, reason = STATUS_COMPLETED, f"ran {n} samples"
        state = None
        gc.collect()
        gc_was_enabled = gc.isenabled()
        gc.disable()  # a collection pause inside the loop would be a missed deadline
        try:
            t0 = clock()
            for k in range(n):
                due = t0 + k * h
                now = clock()
                if now < due:
                    sleep(due - now)
                    now = clock()
                late = now - due
                if late > max_lateness:
                    status = STATUS_TRIPPED
                    reason = (
                        f"loop overrun: sample {k} started {1e3 * late:.1f} ms late "
                        f"(limit {1e3 * max_lateness:g} ms)"
                    )
                    break
                m = rig.read()
                why = supervisor.check_measurement(m, now - t0)
                if why is not None:
                    status, reason = STATUS_TRIPPED, f"{why} at t={m.t:.3f} s"
                    break
                if state is None:
                    state = controller.init(m.angles)
                try:
                    controller.interval(m.t, state.t_prev, state.k)
                except ConfigError as exc:
                    status, reason = STATUS_TRIPPED, f"bad sample time: {exc}"
                    break
                w, state = controller.step(m.t, m.angles, state)
                why = supervisor.check_command(w)
                if why is not None:
                    status, reason = STATUS_TRIPPED, f"{why} at t={m.t:.3f} s"
                    break
                t_write = rig.write(w)
                done = clock()
                lateness[k] = late
                compute[k] = done - now
                if done > due + h:
                    misses += 1
                if rec is not None:
                    rec.append(
                        [
                            k,
                            m.t,
                            math.nan if t_write is None else t_write,
                            m.angles[0],
                            m.angles[1],
                            state.x_hat[2],
                            state.x_hat[3],
                            w[0],
                            w[1],
                            late,
                            done - now,
                        ]
                    )
            else:
                k = n
        except KeyboardInterrupt:
            status, reason = STATUS_INTERRUPTED, f"interrupted at sample {k}"
        except Exception as exc:
            # The error propagates; the recording's end says what stopped it.
            status = STATUS_ERROR
            reason = " ".join(f"{type(exc).__name__} at sample {k}: {exc}".split())
            raise
        finally:
            rig.stop_motors()
            if rec is not None:
                rec.close(f"{status}: {reason}")
            if gc_was_enabled:
                gc.enable()
    done_n = k
    lt = lateness[:done_n]
    ct = compute[:done_n]
    return LoopReport(
        status=status,
        reason=reason,
        samples=done_n,
        rate=controller.rate,
        misses=misses,
        lateness_mean=float(np.mean(lt)) if done_n else 0.0,
        lateness_p99=float(np.percentile(lt, 99)) if done_n else 0.0,
        lateness_max=float(np.max(lt)) if done_n else 0.0,
        jitter=float(np.std(lt)) if done_n else 0.0,
        compute_mean=float(np.mean(ct)) if done_n else 0.0,
        compute_max=float(np.max(ct)) if done_n else 0.0,
        record=None if record is None else str(record),
    )
