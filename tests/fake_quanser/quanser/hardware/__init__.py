"""A fake ``quanser.hardware``: an Aero 2 board simulated in wall-clock time, every call recorded.

Only what drrs's Aero 2 adapter calls is here, with the signatures of
Quanser's HIL API. A reader task samples the simulated rig (:mod:`.physics`)
on the host clock from ``task_start`` on: sample ``j`` is due at
``t_start + j / rate``, ``task_read`` waits for the samples it asks for, and
the physics is advanced one sample period per sample, with each voltage
applied from the moment it was written.

Set by environment variables, so that a test can drive a ``drrs`` subprocess:

* ``FAKE_QUANSER_LOG``: file that receives one JSON line per call;
* ``FAKE_QUANSER_FAIL_READ``: the task read (0, 1, ...) that raises
  :class:`HILError`, as a board unplugged mid-run;
* ``FAKE_QUANSER_BUSY``: ``open`` fails as for a board already open;
* ``FAKE_QUANSER_REACTION``: ``motor`` for the rotors' whole motor torque as
  their reaction on the arm (:mod:`.physics`), default ``drag``.
"""

from __future__ import annotations

import atexit
import json
import os
import time
from typing import Any

import numpy as np

from quanser.hardware.enumerations import BufferOverflowMode
from quanser.hardware.physics import Aero2Physics

__all__ = ["HIL", "BufferOverflowMode", "Clock", "HILError"]

#: Every card made in this process, for in-process tests.
CARDS: list[HIL] = []

_MESSAGES = {
    -1: "Invalid argument",
    -2: "The board is not open",
    -3: "The board has been disconnected",
    -4: "Channel out of range",
    -1001: "The HIL board is already in use by another process",
}


class HILError(Exception):
    """An error of the HIL API, with its (negative) error code."""

    def __init__(self, error_code: int) -> None:
        super().__init__(error_code)
        self.error_code = error_code

    def get_error_message(self) -> str:
        return _MESSAGES.get(self.error_code, f"HIL error {self.error_code}")


class Clock:
    """Clocks of a board."""

    HARDWARE_CLOCK_0 = 0
    SYSTEM_CLOCK_1 = -1


class _Task:
    def __init__(self, buffer: int, analog: list[int], encoder: list[int], other: list[int]):
        self.buffer = buffer
        self.analog, self.encoder, self.other = analog, encoder, other
        self.mode = BufferOverflowMode.ERROR_ON_OVERFLOW
        self.rate = 0.0
        self.t_start: float | None = None
        self.read = 0  # samples handed out
        self.overflows = 0
        self.deleted = False


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, _Task):
        return "task"
    if isinstance(v, (np.integer, np.floating)):
        return v.item()
    return v


class HIL:
    """A fake Aero 2 board."""

    INFINITE = -1

    def __init__(self) -> None:
        self.calls: list[dict[str, Any]] = []
        self._log = None
        path = os.environ.get("FAKE_QUANSER_LOG")
        if path:
            self._log = open(path, "a", encoding="ascii")  # noqa: SIM115
            atexit.register(self._log.close)
        fail = os.environ.get("FAKE_QUANSER_FAIL_READ")
        self.fail_read = int(fail) if fail else None
        self.busy = bool(os.environ.get("FAKE_QUANSER_BUSY"))
        self.physics = Aero2Physics(reaction=os.environ.get("FAKE_QUANSER_REACTION", "drag"))
        self.is_open = False
        self.volts = (0.0, 0.0)
        self.amps = [0, 0]
        self.led = [0.0, 0.0, 0.0]
        self._pending: list[tuple[float, tuple[float, float]]] = []
        self._tasks: list[_Task] = []
        self._task_reads = 0
        self._t_open = 0.0
        self._offset = [0, 0, 0, 0]
        self._prev = list(self.physics.counts())
        self._last_sample: tuple[list[float], list[int], list[float]] | None = None
        CARDS.append(self)

    # -- bookkeeping ----------------------------------------------------------

    def _note(self, name: str, *args: Any) -> None:
        entry = {"call": name, "t": time.monotonic(), "args": [_plain(a) for a in args]}
        self.calls.append(entry)
        if self._log is not None:
            self._log.write(json.dumps(entry) + "\n")
            self._log.flush()

    def _need_open(self) -> None:
        if not self.is_open:
            raise HILError(-2)

    # -- the board ------------------------------------------------------------

    def open(self, card_type: str, card_identifier: str) -> None:
        self._note("open", card_type, card_identifier)
        if card_type != "quanser_aero2_usb":
            raise HILError(-1)
        if self.busy:
            raise HILError(-1001)
        self.is_open = True
        self._t_open = time.monotonic()

    def is_valid(self) -> bool:
        return self.is_open

    def close(self) -> None:
        self._note("close")
        self.is_open = False

    def set_encoder_counts(self, channels: Any, num_channels: int, buffer: Any) -> None:
        self._note("set_encoder_counts", channels, num_channels, buffer)
        self._need_open()
        now = self.physics.counts()
        for ch, value in zip(list(channels)[:num_channels], buffer, strict=True):
            self._offset[int(ch)] = now[int(ch)] - int(value)

    def _physics_time(self) -> float:
        task = next((t for t in self._tasks if t.t_start is not None and not t.deleted), None)
        if task is None:
            return self.physics.t
        return time.monotonic() - task.t_start

    def write_analog(self, channels: Any, num_channels: int, buffer: Any) -> None:
        self._note("write_analog", channels, num_channels, buffer)
        self._need_open()
        v = [0.0, 0.0]
        v[: len(buffer)] = [float(x) for x in buffer]
        # an amplifier that is off puts no voltage on its motor
        self._pending.append((self._physics_time(), (v[0], v[1])))

    def write_digital(self, channels: Any, num_channels: int, buffer: Any) -> None:
        self._note("write_digital", channels, num_channels, buffer)
        self._need_open()
        for ch, value in zip(list(channels)[:num_channels], buffer, strict=True):
            self.amps[int(ch)] = int(value)

    def write_other(self, channels: Any, num_channels: int, buffer: Any) -> None:
        self._note("write_other", channels, num_channels, buffer)
        self._need_open()
        for ch, value in zip(list(channels)[:num_channels], buffer, strict=True):
            if 11000 <= int(ch) <= 11002:
                self.led[int(ch) - 11000] = float(value)

    # -- the simulated rig ------------------------------------------------------

    def _applied(self) -> tuple[float, float]:
        v = self.volts
        return (v[0] if self.amps[0] else 0.0, v[1] if self.amps[1] else 0.0)

    def _advance_to(self, t: float) -> None:
        """Advance the physics to time ``t``, switching voltage at each write's time."""
        while self.physics.t < t - 1e-12:
            if self._pending and self._pending[0][0] <= self.physics.t + 1e-12:
                self.volts = self._pending.pop(0)[1]
                continue
            end = t
            if self._pending:
                end = min(end, self._pending[0][0])
            self.physics.advance(end - self.physics.t, self._applied())
        while self._pending and self._pending[0][0] <= t + 1e-12:
            self.volts = self._pending.pop(0)[1]

    def _sample(self, h: float) -> tuple[list[float], list[int], list[float]]:
        c = self.physics.counts()
        counts = [c[j] - self._offset[j] for j in range(4)]
        speeds = [(c[j] - self._prev[j]) / h for j in range(4)]
        self._prev = list(c)
        return list(self.physics.i), counts, speeds

    def _channels(self, task: _Task, sample: tuple[list[float], list[int], list[float]]) -> tuple:
        currents, counts, speeds = sample
        analog = [currents[int(ch)] for ch in task.analog]
        encoder = [counts[int(ch)] for ch in task.encoder]
        other = []
        for ch in task.other:
            ch = int(ch)
            if not 14000 <= ch <= 14003:
                raise HILError(-4)
            other.append(speeds[ch - 14000])
        return analog, encoder, other

    # -- reader tasks -----------------------------------------------------------

    def task_create_reader(
        self,
        samples_in_buffer: int,
        analog_channels: Any,
        num_analog_channels: int,
        encoder_channels: Any,
        num_encoder_channels: int,
        digital_channels: Any,
        num_digital_channels: int,
        other_channels: Any,
        num_other_channels: int,
    ) -> _Task:
        self._note(
            "task_create_reader",
            samples_in_buffer,
            analog_channels,
            num_analog_channels,
            encoder_channels,
            num_encoder_channels,
            digital_channels,
            num_digital_channels,
            other_channels,
            num_other_channels,
        )
        self._need_open()
        task = _Task(
            int(samples_in_buffer),
            list(analog_channels[:num_analog_channels]),
            list(encoder_channels[:num_encoder_channels]),
            list(other_channels[:num_other_channels]),
        )
        self._tasks.append(task)
        return task

    def task_set_buffer_overflow_mode(self, task: _Task, mode: BufferOverflowMode) -> None:
        self._note("task_set_buffer_overflow_mode", task, int(mode))
        task.mode = mode

    def task_start(self, task: _Task, clock: int, frequency: float, num_samples: int) -> None:
        self._note("task_start", task, clock, frequency, num_samples)
        self._need_open()
        task.rate = float(frequency)
        task.t_start = time.monotonic()
        self.physics.t = 0.0

    def task_read(
        self,
        task: _Task,
        num_samples: int,
        analog_buffer: Any,
        encoder_buffer: Any,
        digital_buffer: Any,
        other_buffer: Any,
    ) -> int:
        self._note("task_read", task, num_samples)
        self._need_open()
        k = self._task_reads
        self._task_reads += 1
        if self.fail_read is not None and k >= self.fail_read:
            raise HILError(-3)
        if task.t_start is None or task.deleted:
            raise HILError(-1)
        h = 1.0 / task.rate
        last = task.read + task.overflows + num_samples - 1  # index of the last sample asked
        due = task.t_start + last * h
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        # samples the board has taken by now, beyond those read: a full buffer overflows
        taken = int((time.monotonic() - task.t_start) * task.rate) + 1
        backlog = taken - (task.read + task.overflows)
        if backlog > task.buffer and task.mode == BufferOverflowMode.OVERWRITE_ON_OVERFLOW:
            lost = backlog - task.buffer
            first = task.read + task.overflows
            for j in range(first, first + lost):  # the board did take them
                self._advance_to(j * h)
                self._sample(h)
            task.overflows += lost
        rows = []
        for j in range(task.read + task.overflows, task.read + task.overflows + num_samples):
            self._advance_to(j * h)
            rows.append(self._channels(task, self._sample(h)))
        task.read += num_samples
        for buf, width, col in (
            (analog_buffer, len(task.analog), 0),
            (encoder_buffer, len(task.encoder), 1),
            (other_buffer, len(task.other), 2),
        ):
            if buf is None or width == 0:
                continue
            flat = [v for row in rows for v in row[col]]
            if len(buf) < len(flat):
                raise HILError(-1)  # a buffer too small for the samples asked
            buf[: len(flat)] = flat
        return num_samples

    def task_get_buffer_overflows(self, task: _Task) -> int:
        return task.overflows

    def task_stop(self, task: _Task) -> None:
        self._note("task_stop", task)
        task.t_start = None

    def task_delete(self, task: _Task) -> None:
        self._note("task_delete", task)
        task.deleted = True

    def read(
        self,
        analog_channels: Any,
        num_analog_channels: int,
        encoder_channels: Any,
        num_encoder_channels: int,
        digital_channels: Any,
        num_digital_channels: int,
        other_channels: Any,
        num_other_channels: int,
        analog_buffer: Any,
        encoder_buffer: Any,
        digital_buffer: Any,
        other_buffer: Any,
    ) -> None:
        """Immediate read: the physics advanced to the host clock since the board opened."""
        self._note("read")
        self._need_open()
        t = time.monotonic() - self._t_open
        dt = max(t - self.physics.t, 1e-6)
        self._advance_to(t)
        task = _Task(
            1,
            list(analog_channels[:num_analog_channels]),
            list(encoder_channels[:num_encoder_channels]),
            list(other_channels[:num_other_channels]),
        )
        analog, encoder, other = self._channels(task, self._sample(dt))
        analog_buffer[: len(analog)] = analog
        encoder_buffer[: len(encoder)] = encoder
        other_buffer[: len(other)] = other
