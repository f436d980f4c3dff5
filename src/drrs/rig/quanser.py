"""A Quanser Aero 2 as a :class:`~drrs.rig.interface.Rig`, through Quanser's HIL API.

The rig is driven through ``quanser.hardware.HIL`` (Quanser's Python SDK, not
on the package index), with the calls of Quanser's own ``Aero2`` class: board
``"quanser_aero2_usb"``, motor voltages on analog outputs 0 and 1, the
amplifiers enabled on digital outputs 0 and 1, the LED on other outputs
11000-11002, encoders 0-3 (motors at 2048 counts/rev, pitch at 2880, yaw at
4096) and the motor speeds on other inputs 14000 and 14001 [counts/s].

Conventions: motor 0 is the front rotor, drrs's rotor ``a`` (its thrust
pitches the arm); motor 1 the back rotor, rotor ``b`` (it yaws the arm). A
positive voltage spins a motor at positive speed, and on motor 0 raises the
front (``phi_v`` grows). The pitch and yaw encoders count in the signs of
``phi_v`` and ``phi_h``, from zero where the board is opened.

drrs's controllers command rotor *speeds*; the Aero 2 takes *voltages*. The
adapter closes a rotor-speed loop on each motor, as Quanser's own examples do:
``V = V_ss(w_cmd) + Kp e + I``, with ``V_ss(w) = k_m w + R k_d w|w| / k_m``
the steady voltage of the speed (back-EMF and propeller drag), ``e = w_cmd -
w`` the error against the measured motor speed, the integral ``I`` frozen
while the voltage saturates (conditional integration, the anti-windup), and
``V`` clipped at ``+-voltage_limit``. The gains cancel the motor's mechanical pole and give the
speed loop a time constant of :data:`SPEED_LOOP_LAG`, the rotor lag the
controller is then told.

Reads are task-based by default: a reader task samples the board at the loop's
rate on its hardware clock. It is started at the first :meth:`Aero2Rig.read`,
not when the rig is built (a task started early fills its buffer, and later
reads return stale samples). Each read takes the next sample of the task, so
that the loop's sample ``k`` is the board's; :attr:`Aero2Rig.sample_age_max`
tells how old the samples were when read (a loop running late reads older
ones), :attr:`Aero2Rig.overflows` how many the board lost to a full buffer.

However the rig is released (:meth:`Aero2Rig.close`, also on an error or an
interrupt), it writes 0 V to both motors, disables the amplifiers, turns the
LED red, stops and deletes the task and closes the board, each step attempted
even when an earlier one fails.
"""

from __future__ import annotations

import importlib
import math
import time
from collections.abc import Callable
from types import ModuleType, TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.rig.interface import Measurement, Rig, RigError

FloatArray = NDArray[np.float64]

#: HIL board type of the Aero 2.
BOARD_TYPE = "quanser_aero2_usb"
#: Where Quanser Interactive Labs serves the virtual Aero 2.
VIRTUAL_URI = "tcpip://localhost:18950"
#: Encoder counts per revolution: motor 0, motor 1, pitch, yaw.
ENCODER_COUNTS = (2048, 2048, 2880, 4096)
#: Largest voltage written to a motor [V] (Quanser's library clips at 15 V;
#: the amplifier takes 18 V nominal, +-24 V at most).
VOLTAGE_LIMIT = 15.0
#: Motor constants, Aero 2 user manual Table 2: armature resistance [Ohm],
#: torque and back-EMF constant [N m/A = V s/rad].
MOTOR_RESISTANCE = 8.4
MOTOR_CONSTANT = 0.042
#: ASSUMED: rotor and propeller inertia [kg m^2]. Not published; the
#: identified 0.16 s rotor time constant with back-EMF alone,
#: ``tau = R J / k^2``, gives ``J = 0.16 * 0.042**2 / 8.4 = 3.36e-5``.
ROTOR_INERTIA = 0.16 * MOTOR_CONSTANT**2 / MOTOR_RESISTANCE
#: ASSUMED: propeller drag torque coefficient [N m s^2/rad^2], the torque
#: ``kd w|w|`` the motor holds at a steady speed: drrs's reaction-torque
#: coefficient ``ktau`` of the ``quanser_aero2`` preset.
PROPELLER_DRAG = 4e-7
#: Time constant of the closed rotor-speed loop [s]: the rotor lag a
#: controller on this rig is told. Twice as fast as the motor alone (0.16 s);
#: on the simulated board of drrs's tests both ``oracle`` and ``robust``
#: track the Aero 2 step with 0.08 s (and with 0.16 s), while ``robust``
#: does not with 0.04 s (docs/aero2.md).
SPEED_LOOP_LAG = 0.08

_ANALOG_OUT = (0, 1)
_DIGITAL_OUT = (0, 1)
_LED_OUT = (11000, 11001, 11002)
_ANALOG_IN = (0, 1)
_ENCODER_IN = (0, 1, 2, 3)
_OTHER_IN = (14000, 14001, 14002, 14003)
_GREEN = (0.0, 1.0, 0.0)
_RED = (1.0, 0.0, 0.0)

_INSTALL = (
    "the Aero 2 rig needs Quanser's Python SDK (module quanser.hardware), which is not on "
    "the package index: install Quanser's HIL SDK and the Python wheels it ships "
    "(they provide quanser.hardware), then run again"
)


def speed_loop_gains(lag: float = SPEED_LOOP_LAG) -> tuple[float, float]:
    """PI gains ``(Kp [V s/rad], Ki [V/rad])`` of the rotor-speed loop for time constant ``lag``.

    About rest, the motor is ``J dw/dt = (k/R) V - (k^2/R) w``: a gain
    ``b = k / (R J)`` and a pole ``a = k^2 / (R J)``. ``Kp = 1 / (b lag)``
    and ``Ki = a Kp`` put the PI's zero on the pole, leaving the closed loop
    ``1 / (lag s + 1)``.
    """
    b = MOTOR_CONSTANT / (MOTOR_RESISTANCE * ROTOR_INERTIA)
    a = MOTOR_CONSTANT**2 / (MOTOR_RESISTANCE * ROTOR_INERTIA)
    kp = 1.0 / (b * lag)
    return kp, a * kp


def _load_hardware() -> ModuleType:
    try:
        return importlib.import_module("quanser.hardware")
    except ImportError:
        raise RigError(_INSTALL) from None


def _explain(exc: BaseException, doing: str) -> str:
    """One line for a HIL error: what failed, Quanser's message, and a fix when one is known."""
    get = getattr(exc, "get_error_message", None)
    msg = str(get() if callable(get) else exc).strip().rstrip(".")
    code = getattr(exc, "error_code", None)
    line = f"the Aero 2 board failed while {doing}: {msg}" + (
        f" (HIL error {code})" if code is not None else ""
    )
    low = msg.lower()
    if "already" in low or "in use" in low:
        line += (
            "; the board is held open by another program or by a run that crashed: end that "
            "process (or restart Quanser Interactive Labs for the virtual Aero 2), unplug and "
            "replug the Aero 2's USB cable, then run again"
        )
    return line


class Aero2Rig(Rig):
    """A Quanser Aero 2 (USB, or virtual in Quanser Interactive Labs) as a drrs rig.

    Parameters
    ----------
    rate : float
        Sample rate of the reader task [Hz]; the real-time loop's rate.
    board_id : str
        Board identifier, ``"0"`` for the first Aero 2.
    virtual : bool
        The virtual Aero 2 of Quanser Interactive Labs
        (``board_id@tcpip://localhost:18950``) instead of the USB board.
    reads : {"task", "immediate"}
        Task-based reads on the board's clock (default), or an immediate read
        at each :meth:`read` timed on the host clock.
    voltage_limit : float
        Largest voltage written to a motor [V], at most 24 V.
    lag : float
        Time constant of the rotor-speed loop [s] (:func:`speed_loop_gains`).
    clock : callable
        Host monotonic clock [s], for the samples' age.
    hardware : module, optional
        The ``quanser.hardware`` module; default imported on first use.

    Raises
    ------
    RigError
        If Quanser's SDK is missing, or the board cannot be opened (the
        message says why and, for a board left open by a crash, what to do).

    """

    def __init__(
        self,
        rate: float,
        *,
        board_id: str = "0",
        virtual: bool = False,
        reads: str = "task",
        voltage_limit: float = VOLTAGE_LIMIT,
        lag: float = SPEED_LOOP_LAG,
        clock: Callable[[], float] = time.monotonic,
        hardware: ModuleType | None = None,
    ) -> None:
        if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
            raise RigError(f"rate={rate!r} must be a positive number of samples per second")
        if reads not in ("task", "immediate"):
            raise RigError(f"reads={reads!r} must be 'task' or 'immediate'")
        if not (0 < voltage_limit <= 24.0):
            raise RigError(f"voltage_limit={voltage_limit!r} must lie in (0, 24] V")
        if not (isinstance(lag, (int, float)) and math.isfinite(lag) and lag > 0):
            raise RigError(f"lag={lag!r} must be a positive time constant [s]")
        if not isinstance(board_id, str) or not board_id or "@" in board_id:
            raise RigError(f"board_id={board_id!r} must be a board number such as '0'")
        self.rate = float(rate)
        self.h = 1.0 / self.rate
        self.reads = reads
        self.voltage_limit = float(voltage_limit)
        self.lag = float(lag)
        self.kp, self.ki = speed_loop_gains(self.lag)
        self.identifier = f"{board_id}@{VIRTUAL_URI}" if virtual else board_id
        self.virtual = virtual
        self._clock = clock
        self._hw = _load_hardware() if hardware is None else hardware
        self._hil_error: type[BaseException] = getattr(self._hw, "HILError", Exception)
        self.stopped = False
        self.closed = False
        self.started = False
        self.shutdown_errors: list[str] = []
        self.voltages = np.zeros(2)
        self._w_meas = np.zeros(2)
        self._integral = np.zeros(2)
        self._n_read = 0
        self._t_start = 0.0
        self._task: Any = None
        self.sample_age_max = 0.0
        self.sample_age_sum = 0.0
        self.overflows: int | None = 0
        self._chan = {
            "analog_out": np.array(_ANALOG_OUT, dtype=np.uint32),
            "digital_out": np.array(_DIGITAL_OUT, dtype=np.uint32),
            "led": np.array(_LED_OUT, dtype=np.uint32),
            "analog_in": np.array(_ANALOG_IN, dtype=np.uint32),
            "encoder_in": np.array(_ENCODER_IN, dtype=np.uint32),
            "other_in": np.array(_OTHER_IN, dtype=np.uint32),
        }
        # One second of samples: a loop that falls this far behind has long
        # been stopped by its lateness limit.
        self._buffer = max(1, round(self.rate))
        self._bufs = {
            "analog": np.zeros(len(_ANALOG_IN), dtype=np.float64),
            "encoder": np.zeros(len(_ENCODER_IN), dtype=np.int32),
            "other": np.zeros(len(_OTHER_IN), dtype=np.float64),
        }
        self.card: Any = self._hw.HIL()
        try:
            self.card.open(BOARD_TYPE, self.identifier)
        except self._hil_error as exc:
            raise RigError(_explain(exc, f"opening {BOARD_TYPE} {self.identifier!r}")) from None
        try:
            # The encoders count from zero where the run starts: the arm at
            # rest, level, before the first read.
            self.card.set_encoder_counts(
                self._chan["encoder_in"], len(_ENCODER_IN), np.zeros(4, dtype=np.int32)
            )
            self._write_voltages(np.zeros(2))
            if reads == "task":
                self._task = self.card.task_create_reader(
                    self._buffer,
                    self._chan["analog_in"],
                    len(_ANALOG_IN),
                    self._chan["encoder_in"],
                    len(_ENCODER_IN),
                    None,
                    0,
                    self._chan["other_in"],
                    len(_OTHER_IN),
                )
                mode = importlib.import_module(
                    self._hw.__name__ + ".enumerations"
                ).BufferOverflowMode
                self.card.task_set_buffer_overflow_mode(
                    self._task,
                    mode.WAIT_ON_OVERFLOW if virtual else mode.OVERWRITE_ON_OVERFLOW,
                )
        except self._hil_error as exc:
            line = _explain(exc, "setting the board up")
            self.close(raise_errors=False)
            raise RigError(line) from None

    # -- I/O ---------------------------------------------------------------

    def _write_voltages(self, v: FloatArray) -> None:
        v = np.clip(np.asarray(v, dtype=np.float64), -self.voltage_limit, self.voltage_limit)
        self.card.write_analog(self._chan["analog_out"], 2, v)
        self.voltages = v

    def _write_amplifiers(self, on: bool) -> None:
        self.card.write_digital(self._chan["digital_out"], 2, np.full(2, int(on), dtype=np.int8))

    def _write_led(self, rgb: tuple[float, float, float]) -> None:
        self.card.write_other(self._chan["led"], 3, np.array(rgb, dtype=np.float64))

    def _start(self) -> None:
        """Enable the amplifiers at 0 V and start sampling: the run begins."""
        self._write_voltages(np.zeros(2))
        self._write_amplifiers(True)
        self._write_led(_GREEN)
        if self._task is not None:
            self.card.task_start(
                self._task, self._hw.Clock.HARDWARE_CLOCK_0, self.rate, self._hw.HIL.INFINITE
            )
        self._t_start = self._clock()
        self.started = True

    def _read_task(self) -> tuple[dict[str, Any], int, float, float]:
        """The next sample of the task; its buffers, index, board time and age [s].

        One sample per read, oldest first: the loop's sample ``k`` is the
        board's sample ``k`` (after any lost to overflow), so a loop that runs
        late reads the samples it missed, each older than it would have been,
        and catches up.
        """
        b = self._bufs
        self.card.task_read(self._task, 1, b["analog"], b["encoder"], None, b["other"])
        self._n_read += 1
        get = getattr(self.card, "task_get_buffer_overflows", None)
        if get is not None and self.overflows is not None:
            self.overflows = int(get(self._task))
        else:
            self.overflows = None
        j = self._n_read - 1 + (self.overflows or 0)
        age = self._clock() - (self._t_start + j * self.h)
        return b, j, j * self.h, max(age, 0.0)

    def _read_immediate(self) -> tuple[dict[str, Any], int, float, float]:
        b = self._bufs
        t = self._clock() - self._t_start
        self.card.read(
            self._chan["analog_in"],
            len(_ANALOG_IN),
            self._chan["encoder_in"],
            len(_ENCODER_IN),
            None,
            0,
            self._chan["other_in"],
            len(_OTHER_IN),
            b["analog"],
            b["encoder"],
            None,
            b["other"],
        )
        self._n_read += 1
        return b, self._n_read - 1, t, 0.0

    def read(self) -> Measurement:
        """Read the encoders and motor speeds; the first read starts the run.

        Raises
        ------
        RigError
            If the rig is stopped, or the board fails (the motors are then stopped).

        """
        if self.stopped:
            raise RigError("the Aero 2 rig is stopped; build a new one for another run")
        try:
            if not self.started:
                self._start()
            read = self._read_task if self._task is not None else self._read_immediate
            b, j, t, age = read()
        except self._hil_error as exc:
            line = _explain(exc, f"reading sample {self._n_read}")
            self.stop_motors()
            raise RigError(line) from None
        self.sample_age_max = max(self.sample_age_max, age)
        self.sample_age_sum += age
        enc = b["encoder"]
        angles = np.array(
            [
                2.0 * math.pi * float(enc[2]) / ENCODER_COUNTS[2],
                2.0 * math.pi * float(enc[3]) / ENCODER_COUNTS[3],
            ]
        )
        w = 2.0 * math.pi * np.asarray(b["other"][:2], dtype=float) / ENCODER_COUNTS[0]
        self._w_meas = w
        return Measurement(t=t, angles=angles, rotor_speed=w.copy(), seq=j + 1)

    def speed_loop(self, w_cmd: FloatArray) -> FloatArray:
        """The motor voltages [V] for the speed command, advancing the PI's integral one period."""
        w_cmd = np.asarray(w_cmd, dtype=float)
        e = w_cmd - self._w_meas
        ff = MOTOR_CONSTANT * w_cmd + (
            MOTOR_RESISTANCE * PROPELLER_DRAG / MOTOR_CONSTANT
        ) * w_cmd * np.abs(w_cmd)
        v = ff + self.kp * e + self._integral
        lim = self.voltage_limit
        # Conditional integration: the integral moves only while its move
        # does not push a saturated voltage further into saturation.
        free = (np.abs(v) < lim) | (np.sign(e) != np.sign(v))
        self._integral = np.where(free, self._integral + self.ki * self.h * e, self._integral)
        self._integral = np.clip(self._integral, -lim, lim)
        return np.clip(v, -lim, lim)

    def write(self, w_cmd: FloatArray) -> float | None:
        """Command the rotor speeds [rad/s] through the speed loop; the board time of the write."""
        if self.stopped:
            return None
        w = np.asarray(w_cmd, dtype=float)
        if w.shape != (2,) or not np.all(np.isfinite(w)):
            self.stop_motors()
            raise RigError(f"rotor command {w.tolist()} must be two finite speeds [rad/s]")
        v = self.speed_loop(w)
        try:
            self._write_voltages(v)
        except self._hil_error as exc:
            line = _explain(exc, "writing the motor voltages")
            self.stop_motors()
            raise RigError(line) from None
        return self._clock() - self._t_start if self.started else None

    # -- shutdown ------------------------------------------------------------

    def _attempt(self, what: str, call: Callable[[], object]) -> None:
        try:
            call()
        except Exception as exc:
            self.shutdown_errors.append(
                _explain(exc, what) if isinstance(exc, self._hil_error) else f"{what}: {exc}"
            )

    def stop_motors(self) -> None:
        """0 V on both motors, amplifiers disabled, LED red; later writes are ignored.

        Never raises: a step that fails is noted in :attr:`shutdown_errors`
        and the next is still tried.
        """
        if self.closed:
            return
        self.stopped = True
        self._attempt("writing 0 V", lambda: self._write_voltages(np.zeros(2)))
        self._attempt("disabling the amplifiers", lambda: self._write_amplifiers(False))
        self._attempt("turning the LED red", lambda: self._write_led(_RED))

    def close(self, *, raise_errors: bool = True) -> None:
        """Stop the motors, stop and delete the task, close the board.

        Raises
        ------
        RigError
            If a step failed (every step is still attempted), unless
            ``raise_errors`` is false.

        """
        if self.closed:
            return
        self.stop_motors()
        task = self._task
        if task is not None:
            if self.started:
                self._attempt("stopping the read task", lambda: self.card.task_stop(task))
            self._attempt("deleting the read task", lambda: self.card.task_delete(task))
            self._task = None
        self._attempt("closing the board", self.card.close)
        self.closed = True
        if raise_errors and self.shutdown_errors:
            raise RigError("; ".join(self.shutdown_errors))

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        # An error already on its way out is the one to report.
        self.close(raise_errors=exc_type is None)

    def timing(self) -> str:
        """One line: the samples' age and those the board lost to a full buffer."""
        n = max(self._n_read, 1)
        lost = "unknown" if self.overflows is None else str(self.overflows)
        return (
            f"sample age mean {1e3 * self.sample_age_sum / n:.2f} ms, max "
            f"{1e3 * self.sample_age_max:.2f} ms; {lost} samples lost to buffer overflow"
        )
