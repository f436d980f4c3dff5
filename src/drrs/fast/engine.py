"""Python side of the compiled fast path: packing inputs, building the Result."""

from __future__ import annotations

import contextlib
import functools
import math
import signal
import threading
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command, Harmonic, Step
from drrs.errors import ConfigError
from drrs.fast.bundles import ClosedLoop, StepControl
from drrs.fast.kinds import kind_of
from drrs.fast.notice import compile_notice
from drrs.integrators import HO_FIELDS, HochbruckOstermannCoefficients
from drrs.layout import STRUCTURE_CODES, KernelSpec
from drrs.model import rotor_speed, theta_true
from drrs.params import PlantParams

if TYPE_CHECKING:
    # the controllers' modules hold kernels (drrs.fast.jit), whose import starts this package
    from drrs.control.base import Controller

FloatArray = NDArray[np.float64]

#: Deepest step halving, the same as :class:`drrs.integrators.DyadicETDRK4`'s default.
MAX_DEPTH = 14
#: Base steps per call of the compiled loop (control returns to Python between calls).
CHUNK_STEPS = 2000


#: Most samples of a tabulated command (six float64 columns: about 240 MB).
MAX_TABLE = 5_000_000
#: Largest spacing of a tabulated command's samples [s] (:func:`table_step`).
TABLE_DT = 1e-3


def fast_supported(controller: Controller, command: Command) -> bool:
    """True if the compiled path covers this controller and command.

    Covered: every controller whose :meth:`~drrs.control.base.Controller.kernel`
    describes it (the built-in ``oracle``, ``paper`` and ``robust``, any
    settings; their subclasses are not, unless they describe themselves),
    under any command: :class:`Step` and :class:`Harmonic` exactly, every
    other command through a table (:func:`encode_table`). A rig law
    (:class:`~drrs.layout.RigLaw`) is not: it needs the rotors' present
    input, which only a sampled loop models
    (:func:`drrs.fast.sampled_step.compiled_step_supported`).
    """
    spec = kernel_spec(controller)
    return spec is not None and spec.rig is None and isinstance(command, Command)


def joint_size(spec: KernelSpec) -> int:
    """Size of the joint state ``[x, z]`` of a kernel, as its kind gives it for its settings."""
    return kind_of(spec.kind).size(spec.gains)


def kernel_spec(controller: Controller) -> KernelSpec | None:
    """The controller's description for the kernels, or None if it has none."""
    return controller.kernel()


def encode_table(command: Command, duration: float, h: float) -> FloatArray:
    """A command other than a step or harmonic as the kernels' ``TABLE`` array.

    ``r, dr, ddr`` are sampled at ``t = 0, h, 2h, ...`` past ``duration``. A
    ``constant`` command (followed by the servo: :class:`~drrs.commands.Steps`,
    a ``previous``-interpolated :class:`~drrs.commands.SampledCommand`) holds
    each sample, so its switches are kept exactly when they fall on the grid
    and moved to the next grid point otherwise; any other command is
    interpolated linearly, whose error is at most ``h^2/8`` times the largest
    second derivative of ``r`` (and of ``dr``, ``ddr``) [rad, rad/s, rad/s^2].
    :func:`simulate_fast` uses :func:`table_step`.
    """
    from drrs.fast import kernels

    n = math.ceil(duration / h) + 2
    ts: FloatArray = np.arange(n, dtype=np.float64) * float(h)
    r = np.asarray(command.r_many(ts), dtype=np.float64).reshape(n, 2)
    if command.constant:
        dr = np.zeros((n, 2))
        ddr = np.zeros((n, 2))
    else:
        dr = np.asarray(command.dr_many(ts), dtype=np.float64).reshape(n, 2)
        ddr = np.asarray(command.ddr_many(ts), dtype=np.float64).reshape(n, 2)
    head = [float(kernels.TABLE), 1.0 if command.constant else 0.0, h, float(n)]
    cols = [r[:, 0], r[:, 1], dr[:, 0], dr[:, 1], ddr[:, 0], ddr[:, 1]]
    return np.concatenate([np.array(head), *cols])


def plant_code(plant: str) -> int:
    """The kernels' code of a plant model or law structure (``"gimbal"``, ``"paper"``)."""
    return STRUCTURE_CODES[plant]


def closed_loop(
    spec: KernelSpec, cmd: FloatArray, rates: FloatArray, theta_p: FloatArray, plant: str
) -> ClosedLoop:
    """The kernels' bundle of a described controller: its kind's ``ClosedLoop`` subclass.

    ``cmd`` is the encoded command, ``rates`` the linear part of the joint
    state, ``theta_p`` the plant's true ``Theta`` on the plant model ``plant``.
    """

    def f64(a: FloatArray | tuple[float, ...]) -> FloatArray:
        return np.ascontiguousarray(a, dtype=np.float64)

    return kind_of(spec.kind).bundle(
        law=int(STRUCTURE_CODES[spec.law]),
        plant=int(STRUCTURE_CODES[plant]),
        theta_p=f64(theta_p),
        theta_c=f64(spec.theta),
        k6=f64(spec.k6),
        k4=f64(spec.k4),
        cmd=f64(cmd),
        gains=f64(spec.gains),
        rates=f64(rates),
    )


def table_step(dt: float, duration: float) -> float:
    """Spacing of a tabulated command for the base step ``dt``: ``dt / k`` <= :data:`TABLE_DT`.

    The table's grid holds every base step, and its spacing does not grow with
    ``dt``; where ``k`` would make a table of more than :data:`MAX_TABLE`
    samples, ``k`` is the largest that does not (at least 1: ``h = dt``).
    """
    k = max(1, math.ceil(dt / TABLE_DT - 1e-9))
    k_max = max(1, math.floor((MAX_TABLE - 2) * dt / duration))
    return dt / min(k, k_max)


def encode_command(command: Command, duration: float, h: float) -> FloatArray:
    """``command`` as the kernels' command array (a table unless a step or harmonic).

    Raises
    ------
    ConfigError
        If a table would exceed :data:`MAX_TABLE` samples.

    """
    if isinstance(command, (Step, Harmonic)):
        return _encode_command(command)
    if math.ceil(duration / h) + 2 > MAX_TABLE:
        raise ConfigError(
            f"a tabulated command of {duration:g} s at dt={h:g} s needs more than "
            f"{MAX_TABLE} samples; use engine='reference' or a larger dt"
        )
    return encode_table(command, duration, h)


def _encode_command(command: Command) -> FloatArray:
    if isinstance(command, Step):
        return np.array([0.0, *command.value, 0.0, 0.0, 0.0])
    assert isinstance(command, Harmonic)
    return np.array([1.0, *command.amplitude, command.frequency, *command.phase])


def _coefficients(rates: FloatArray, dt: float) -> FloatArray:
    """Step coefficients of every halving level (10, MAX_DEPTH + 1, n), read-only.

    The fields of :class:`~drrs.integrators.HochbruckOstermannCoefficients` in
    the order of :data:`~drrs.integrators.HO_FIELDS`.

    Cached on ``(rates, dt)``: a batch of runs of one controller shares them.
    """
    return _coefficients_cached(np.ascontiguousarray(rates, dtype=float).tobytes(), float(dt))


@functools.lru_cache(maxsize=16)
def _coefficients_cached(rates_bytes: bytes, dt: float) -> FloatArray:
    rates = np.frombuffer(rates_bytes, dtype=float)
    co = np.empty((len(HO_FIELDS), MAX_DEPTH + 1, rates.size))
    for d in range(MAX_DEPTH + 1):
        c = HochbruckOstermannCoefficients.build(rates, dt / 2**d)
        for k, name in enumerate(HO_FIELDS):
            co[k, d] = getattr(c, name)
    co.flags.writeable = False
    return co


def simulate_fast(
    params: PlantParams,
    ctrl: Controller,
    command: Command,
    *,
    duration: float,
    x0: FloatArray,
    dt: float,
    output_dt: float,
    phi_v_limit: float,
    atol: float = 1e-7,
    rtol: float = 1e-5,
    plant: str = "gimbal",
    stop_unresolved: bool = False,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, str, float, int]:
    """Run the compiled closed loop; inputs already validated by :func:`drrs.simulate`.

    Returns
    -------
    t, x, omega, theta_hat, status (as :attr:`drrs.Result.status`), stop time [s],
    finest step level

    """
    from drrs.fast import kernels

    spec = kernel_spec(ctrl)
    assert spec is not None
    layout = kind_of(spec.kind).layout
    size = joint_size(spec)
    z0 = ctrl.init(x0, command)
    y0 = np.concatenate([x0, z0])
    if y0.size != size:
        raise ConfigError(
            f"{spec.kind!r} kernel expects a joint state of {size}, the controller gives {y0.size}"
        )
    rates = np.concatenate([np.zeros(4), ctrl.linear_rates()])
    n_steps = round(duration / dt)
    cmd = encode_command(command, duration, table_step(dt, duration))
    lp = closed_loop(spec, cmd, rates, theta_true(params, plant), plant)
    sc = StepControl(
        co=_coefficients(rates, dt),
        dt=float(dt),
        every=int(max(1, round(output_dt / dt))),
        phi_lim=float(phi_v_limit),
        atol=float(atol),
        rtol=float(rtol),
        max_depth=int(MAX_DEPTH),
        check=np.arange(4),  # the plant state, as in drrs.simulation
        stop_unresolved=bool(stop_unresolved),
    )
    y = y0.copy()
    parts: list[tuple[FloatArray, FloatArray, FloatArray]] = []
    level, finest, t_last, i = 0, 0, 0.0, 0
    status, stop = kernels.OK, n_steps * dt
    # The run goes in chunks of CHUNK_STEPS base steps, so that an interrupt
    # (Ctrl-C) is seen between two of them, within a fraction of a second.
    with _interrupts_between_chunks() as interrupted:
        while True:
            if interrupted:
                raise KeyboardInterrupt
            i_end = min(n_steps, i + CHUNK_STEPS)
            with compile_notice(kernels.run, "the continuous loop's kernels"):
                tc, yc, omc, rows_c, status, stop, fin, level = kernels.run(
                    y, i, i_end, level, t_last, sc, lp
                )
            finest = max(finest, int(fin))
            if rows_c:
                parts.append((tc[:rows_c], yc[:rows_c], omc[:rows_c]))
                t_last = float(tc[rows_c - 1])
            if status != kernels.OK or i_end >= n_steps:
                break
            i = i_end
        if interrupted:
            raise KeyboardInterrupt
    rows = sum(p[0].size for p in parts)
    if parts:
        t = np.concatenate([p[0] for p in parts])
        y = np.concatenate([p[1] for p in parts])
        om = np.concatenate([p[2] for p in parts])
    else:
        t, y, om = np.empty(0), np.empty((0, y0.size)), np.empty((0, 2))
    if "est.theta" in layout.names(nested=True):
        theta_hat = y[:, layout.slice("est.theta")].copy()
    else:
        theta_hat = np.tile(spec.theta, (rows, 1))
    names = {
        kernels.OK: "ok",
        kernels.LIMIT: "phi_v_limit",
        kernels.NONFINITE: "nonfinite",
        kernels.NONFINITE_AT_START: "nonfinite",
        kernels.UNRESOLVED: "unresolved",
    }
    return (
        t,
        y[:, :4].copy(),
        rotor_speed(om),
        theta_hat,
        names[int(status)],
        float(stop),
        int(finest),
    )


@contextlib.contextmanager
def _interrupts_between_chunks() -> Iterator[list[int]]:
    """Hold SIGINT during the compiled calls; the caller raises it between two of them.

    A compiled kernel may call back into Python (numba does, to build some
    objects), and an interrupt raised there surfaces as a ``SystemError`` from
    deep inside the kernel. While this context is active (in the main thread
    only), SIGINT only records itself in the yielded list.
    """
    seen: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield seen
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is None or previous == signal.SIG_IGN:
        yield seen  # SIGINT ignored, or set outside Python: leave it so
        return

    def note(signum: int, frame: object) -> None:
        seen.append(signum)

    signal.signal(signal.SIGINT, note)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGINT, previous)
