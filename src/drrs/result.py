"""A run's trajectory and how it ended: :class:`Result`, the status rules, the recorder.

Both loops, the continuous one (:func:`drrs.simulate`) and the sampled one
(:func:`drrs.sampled.simulate_sampled`), end a run by the same rules and
return the same :class:`Result`:

* the run stops when ``|phi_v|`` reaches the limit (:func:`past_limit`;
  status :data:`STATUS_LIMIT`: the Euler-angle model is singular at 90 deg)
  or when a value stops being finite (:func:`finite`; status
  :data:`STATUS_NONFINITE`), else it completes (:data:`STATUS_OK`);
* :func:`status_message` gives the account of how it ended;
* :class:`RunRecorder` keeps the rows as the loop goes and
  :func:`make_result` assembles them, with the labels, into a :class:`Result`;
* :func:`write_result_csv` (:meth:`Result.to_csv`) writes it as the CSV of
  :data:`CSV_HEADER`, its description beside it in :func:`metadata_path`
  (read back by :mod:`drrs.runio`).

Rows after the stop are never recorded, so a :class:`Result` holds no NaN.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drrs.atomic import write_csv_atomic, write_json
from drrs.commands import Command
from drrs.model import DEFAULT_PLANT
from drrs.version import __version__

FloatArray = NDArray[np.float64]

#: Header of a run CSV (:meth:`Result.table`'s columns).
CSV_HEADER = "t,phi_v,phi_h,dphi_v,dphi_h,omega_a,omega_b," + ",".join(
    f"theta_hat_{i}" for i in range(1, 7)
)

#: Values of :attr:`Result.status`.
STATUS_OK = "ok"
STATUS_LIMIT = "phi_v_limit"
STATUS_NONFINITE = "nonfinite"
#: The step control could not hold its tolerance at the smallest step
#: (``simulate(..., stop_unresolved=True)``): the run is stopped there.
STATUS_UNRESOLVED = "unresolved"

#: What stopped being finite, for the message of a :data:`STATUS_NONFINITE` run:
#: the closed loop's rotor input (continuous loop), the rotor command computed
#: at a sample, or the plant state between samples (sampled loop).
CAUSE_LOOP = "loop"
CAUSE_COMMAND = "command"
CAUSE_PLANT = "plant"


@dataclass(frozen=True)
class Result:
    """A sampled closed-loop trajectory.

    Attributes
    ----------
    t : (n,) time [s]
    x : (n, 4) state ``[phi_v, phi_h, dphi_v, dphi_h]`` [rad, rad/s]
    omega : (n, 2) rotor speeds ``[w_a, w_b]`` [rad/s]
    theta_hat : (n, 6) parameter vector used by the controller
    r : (n, 2) commanded angles [rad]
    status : ``"ok"``, ``"phi_v_limit"`` or ``"nonfinite"``
    message : human-readable account of ``status``
    theta_true : (6,) the plant's true ``Theta`` (in the parameters of ``plant``)
    controller, command : labels
    plant : the plant model that ran, ``"gimbal"`` or ``"paper"``

    """

    t: FloatArray
    x: FloatArray
    omega: FloatArray
    theta_hat: FloatArray
    r: FloatArray
    status: str
    message: str
    theta_true: FloatArray
    controller: str = ""
    command: str = ""
    meta: dict[str, object] = field(default_factory=dict)
    plant: str = DEFAULT_PLANT

    @property
    def ok(self) -> bool:
        """True if the run reached its full duration."""
        return self.status == STATUS_OK

    def table(self) -> FloatArray:
        """The columns of :data:`CSV_HEADER` as an (n, 13) array."""
        return np.column_stack([self.t, self.x, self.omega, self.theta_hat])

    def to_csv(self, path: str | Path, *, metadata: bool = True) -> None:
        """Write the CSV of :data:`CSV_HEADER` atomically (no partial file on failure).

        With ``metadata`` (default) the run's description is written next to it,
        as JSON in ``<path>.json`` (:meth:`metadata`): the CSV keeps its plain
        header for every reader, and the plant model, controller, command and
        status that produced it travel with it (:func:`write_result_csv`).
        """
        write_result_csv(self, path, metadata=metadata)

    def metadata(self) -> dict[str, object]:
        """JSON-ready description of the run: plant model, controller, command, status."""
        return {
            "drrs": __version__,
            "plant": self.plant,
            "controller": self.controller,
            "command": self.command,
            "status": self.status,
            "message": self.message,
            "theta_true": [float(v) for v in self.theta_true],
            "columns": CSV_HEADER.split(","),
            **{k: v for k, v in self.meta.items() if _plain(v)},
        }


def _plain(value: object) -> bool:
    """True for a value the description holds as it is: JSON's numbers, strings, lists, tables.

    Arrays (the sampled loop's measurements) stay out: they are the run's rows.
    """
    if value is None or isinstance(value, (bool, str)):
        return True
    if isinstance(value, (int, float)):
        return math.isfinite(value)
    if isinstance(value, (list, tuple)):
        return all(_plain(v) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    return False


# ---------------------------------------------------------------------------
# The status rules
# ---------------------------------------------------------------------------


def finite(values: ArrayLike) -> bool:
    """True if every value is finite (else the run ends :data:`STATUS_NONFINITE`)."""
    return bool(np.all(np.isfinite(values)))


def past_limit(x: FloatArray, phi_v_limit: float) -> bool:
    """True if the state's pitch ``|x[0]|`` has reached ``phi_v_limit`` (:data:`STATUS_LIMIT`)."""
    return bool(abs(x[0]) >= phi_v_limit)


def status_message(
    status: str,
    stop: float,
    duration: float,
    phi_v_limit: float,
    *,
    rate: float | None = None,
    cause: str = CAUSE_LOOP,
) -> str:
    """Human-readable account of a run's ``status`` (``stop``: when it ended [s]).

    ``rate`` [Hz] is the sample rate of a sampled loop (``None``: continuous);
    ``cause`` says what stopped being finite (:data:`CAUSE_LOOP`,
    :data:`CAUSE_COMMAND` or :data:`CAUSE_PLANT`).
    """
    if status == STATUS_OK:
        return f"completed {duration:g} s" + ("" if rate is None else f" at {rate:g} Hz")
    if status == STATUS_LIMIT:
        return f"|phi_v| reached the limit of {math.degrees(phi_v_limit):.1f} deg at t={stop:.3f} s"
    if status == STATUS_UNRESOLVED:
        return (
            f"stopped at t={stop:.3f} s: the step control could not hold its tolerance at "
            "its smallest step (violent closed-loop dynamics); the run is not resolved"
        )
    if cause == CAUSE_COMMAND:
        return f"rotor command stopped being finite at t={stop:.4f} s (singular estimate?)"
    if cause == CAUSE_PLANT:
        return f"plant state stopped being finite after t={stop:.4f} s"
    if stop == 0.0:
        return (
            "rotor input is not finite at t=0 (a singular Theta2_hat, or an initial state "
            "too large for the law: check x0)"
        )
    return (
        f"the loop stopped being finite after t={stop:.4f} s "
        "(rotor input unbounded: the estimated input matrix may be singular)"
    )


# ---------------------------------------------------------------------------
# Recording and assembling
# ---------------------------------------------------------------------------


def controller_label(controller: object) -> str:
    """The label of a controller in a :class:`Result`: its ``name``, else its type's."""
    return str(getattr(controller, "name", type(controller).__name__))


def make_result(
    t: FloatArray,
    x: FloatArray,
    omega: FloatArray,
    theta_hat: FloatArray,
    *,
    status: str,
    stop: float,
    duration: float,
    phi_v_limit: float,
    command: Command,
    theta_true: FloatArray,
    controller: object,
    plant: str,
    meta: dict[str, object],
    rate: float | None = None,
    cause: str = CAUSE_LOOP,
) -> Result:
    """The :class:`Result` of a run's rows and its end (see :func:`status_message`).

    The reference ``r`` is ``command`` at the rows' times; ``controller`` is
    labelled by :func:`controller_label`.
    """
    return Result(
        t=t,
        x=x,
        omega=omega,
        theta_hat=theta_hat,
        r=command.r_many(t),
        status=status,
        message=status_message(status, stop, duration, phi_v_limit, rate=rate, cause=cause),
        theta_true=theta_true,
        controller=controller_label(controller),
        command=command.describe(),
        meta=meta,
        plant=plant,
    )


class RunRecorder:
    """The rows of a run, kept as the loop goes, and how the run ended.

    Each row is a time, the plant state (4), the rotor speeds acting on the
    arm (2) and the ``Theta`` (6) the law used; ``extra`` names further
    per-row values (e.g. the sampled loop's measured angles), returned in
    ``meta`` by :meth:`result`. The run is :data:`STATUS_OK` until
    :meth:`stop` says otherwise.
    """

    def __init__(self, extra: Sequence[str] = ()) -> None:
        self.t: list[float] = []
        self.x: list[FloatArray] = []
        self.omega: list[FloatArray] = []
        self.theta_hat: list[FloatArray] = []
        self.extra: dict[str, list[FloatArray]] = {name: [] for name in extra}
        self.status = STATUS_OK
        self.stop_time: float | None = None
        self.cause = CAUSE_LOOP

    def __len__(self) -> int:
        return len(self.t)

    @property
    def last_t(self) -> float | None:
        """Time of the last row (``None``: no row yet)."""
        return self.t[-1] if self.t else None

    def add(
        self,
        t: float,
        x: FloatArray,
        omega: FloatArray,
        theta_hat: FloatArray,
        **extra: FloatArray,
    ) -> None:
        """Record one row (``x`` is copied); ``extra`` gives the named further values."""
        self.t.append(t)
        self.x.append(np.array(x[:4], dtype=float))
        self.omega.append(omega)
        self.theta_hat.append(theta_hat)
        for name, rows in self.extra.items():
            rows.append(extra[name])

    def stop(self, status: str, t: float, cause: str = CAUSE_LOOP) -> None:
        """The run ended at ``t`` [s] with ``status`` (``cause``: see :func:`status_message`)."""
        self.status, self.stop_time, self.cause = status, t, cause

    def result(
        self,
        *,
        duration: float,
        phi_v_limit: float,
        command: Command,
        theta_true: FloatArray,
        controller: object,
        plant: str,
        meta: dict[str, object],
        rate: float | None = None,
    ) -> Result:
        """The :class:`Result` of the rows (:func:`make_result`); ``meta`` then the extras."""
        tt = np.array(self.t)
        return make_result(
            tt,
            np.array(self.x).reshape(-1, 4),
            np.array(self.omega).reshape(-1, 2),
            np.array(self.theta_hat).reshape(-1, 6),
            status=self.status,
            stop=duration if self.stop_time is None else self.stop_time,
            duration=duration,
            phi_v_limit=phi_v_limit,
            command=command,
            theta_true=theta_true,
            controller=controller,
            plant=plant,
            meta={**meta, **{name: np.array(rows) for name, rows in self.extra.items()}},
            rate=rate,
            cause=self.cause,
        )


def metadata_path(csv_path: str | Path) -> Path:
    """Where :meth:`~drrs.result.Result.to_csv` writes the run's metadata: ``<csv_path>.json``."""
    return Path(f"{csv_path}.json")


def write_result_csv(result: Result, path: str | Path, *, metadata: bool = True) -> None:
    """Write ``result`` as the CSV of :data:`CSV_HEADER`, atomically.

    With ``metadata`` (default) the run's description
    (:meth:`~drrs.result.Result.metadata`) is written beside it as JSON, in
    :func:`metadata_path`.
    """
    write_csv_atomic(path, CSV_HEADER, result.table())
    if metadata:
        write_json(metadata_path(path), result.metadata())
