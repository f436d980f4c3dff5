"""Python side of the compiled sampled step: packing a sampled controller for its kernel.

:func:`compiled_step_supported` says which loops the compiled step covers;
:class:`_CompiledStep` packs a :class:`~drrs.sampled.SampledController`'s
settings once for :func:`drrs.fast.sampled_kernels.sampled_step`, and
:class:`FastState` is the flat state that kernel updates in place (the
controller's :meth:`~drrs.sampled.SampledController.step_fast`).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from drrs.commands import Command, Harmonic, Step
from drrs.control.base import Controller
from drrs.control.outer import JERK_STEP
from drrs.errors import ConfigError
from drrs.fast.engine import _encode_command, closed_loop, kernel_spec
from drrs.fast.sampled_kernels import (
    S_SEEN,
    S_SEENFROM,
    S_W,
    S_WACT,
    S_XFROM,
    S_Z,
    SampledLoop,
    Scratch,
    StepState,
    sampled_step,
)
from drrs.integrators import ETDRK4Coefficients
from drrs.sampled.rates import FilteredDifferentiator, RateEstimator, _foh_filter
from drrs.sampled.state import SampledState

FloatArray = NDArray[np.float64]


class _Settings(Protocol):
    """What :class:`_CompiledStep` packs: a :class:`~drrs.sampled.SampledController`'s settings."""

    @property
    def controller(self) -> Controller: ...
    @property
    def estimator(self) -> RateEstimator: ...
    @property
    def command(self) -> Command: ...
    @property
    def h(self) -> float: ...
    @property
    def rotor_limit(self) -> float: ...
    @property
    def anti_windup(self) -> bool: ...
    @property
    def servo_slice(self) -> slice | None: ...
    @property
    def actuator_lag(self) -> float: ...
    @property
    def filters_command(self) -> bool: ...
    @property
    def _rates(self) -> FloatArray: ...
    @property
    def _co(self) -> ETDRK4Coefficients: ...


def compiled_step_supported(
    controller: Controller, estimator: RateEstimator, command: Command
) -> bool:
    """True if the compiled step covers this loop (exact types, no subclasses).

    Covered: the controllers that describe their kernel (every built-in;
    ``robust`` and ``oracle`` with or without their rig law: a rotor lag,
    integral tracking, a disturbance observer) under
    :class:`~drrs.commands.Step` or :class:`~drrs.commands.Harmonic`, with a
    :class:`FilteredDifferentiator`.
    """
    spec = kernel_spec(controller)
    return (
        type(estimator) is FilteredDifferentiator
        and type(command) in (Step, Harmonic)
        and spec is not None
    )


class FastState:
    """Flat state of the compiled step (:meth:`SampledController.step_fast`).

    Its arrays are updated in place by every step. ``xz`` is ``x_hat`` (4)
    followed by ``z``; ``pending`` is a ring (``input_delay``, 2) of the
    commands not yet acting, the oldest at row ``head``; ``start`` is
    ``w_start`` (2), ``w_act`` (2), ``omega_seen`` (2), ``x_from`` (4),
    ``seen_from`` (2) and ``z_start`` of :class:`SampledState` (the offsets
    ``S_*`` of :mod:`drrs.fast.sampled_kernels`).
    """

    __slots__ = (
        "arrays",
        "est",
        "filters_command",
        "head",
        "k",
        "omega",
        "pending",
        "saturated",
        "start",
        "t_prev",
        "w_model",
        "xz",
    )

    def __init__(self, state: SampledState) -> None:
        # the rates' state, then the command filter's first six entries (its last
        # four, the input's low-pass, stay 0 on the command)
        ce = np.zeros(6) if state.command_est is None else np.asarray(state.command_est)[:6]
        self.filters_command = state.command_est is not None
        self.est = np.concatenate([state.est, ce], dtype=float)
        self.xz = np.concatenate([state.x_hat, state.z], dtype=float)
        self.omega = np.array(state.omega, dtype=float)
        self.w_model = np.array(state.w_model, dtype=float)
        self.pending = np.array(state.pending, dtype=float).reshape(len(state.pending), 2)
        self.head = 0
        self.k = int(state.k)
        self.saturated = bool(state.saturated)
        self.t_prev = state.t_prev
        z_start = state.z if state.z_start.size != state.z.size else state.z_start
        parts = [state.w_start, state.w_act, state.omega_seen, state.x_from, state.seen_from]
        self.start = np.concatenate([*parts, z_start], dtype=float)
        #: The same arrays as the kernels' bundle (updated in place, never replaced).
        self.arrays = StepState(
            self.est, self.xz, self.omega, self.w_model, self.start, self.pending
        )

    def to_state(self) -> SampledState:
        """The same state as a :class:`SampledState` (copies, shared by its fields)."""
        d = self.pending.shape[0]
        xz = self.xz.copy()
        start = self.start.copy()
        pending = self.pending.copy()
        command_est = None
        if self.filters_command:
            command_est = np.concatenate([self.est[10:16], np.zeros(4)])
        return SampledState(
            command_est=command_est,
            est=self.est[:10].copy(),
            z=xz[4:],
            x_hat=xz[:4],
            omega=self.omega.copy(),
            saturated=self.saturated,
            k=self.k,
            w_model=self.w_model.copy(),
            pending=tuple(pending[(self.head + i) % d] for i in range(d)),
            t_prev=self.t_prev,
            z_start=start[S_Z:],
            w_start=start[S_W : S_W + 2],
            w_act=start[S_WACT : S_WACT + 2],
            omega_seen=start[S_SEEN : S_SEEN + 2],
            x_from=start[S_XFROM : S_XFROM + 4],
            seen_from=start[S_SEENFROM : S_SEENFROM + 2],
        )


class _CompiledStep:
    """The packed settings of a :class:`SampledController` for the compiled step."""

    def __init__(self, sc: _Settings) -> None:
        ctrl = sc.controller
        est = sc.estimator
        assert isinstance(est, FilteredDifferentiator)
        spec = kernel_spec(ctrl)
        assert spec is not None
        self.spec = spec
        rig = spec.rig
        self._fn = sampled_step
        rates = np.ascontiguousarray(sc._rates, dtype=float)
        nz = rates.size
        # the plant model is not integrated here: theta_p and plant are unused
        joint_rates = np.concatenate([np.zeros(4), rates])
        cmd = _encode_command(sc.command)
        self.lp = closed_loop(spec, cmd, joint_rates, np.zeros(6), spec.law)
        if sc.servo_slice is None:
            lo, hi = 0, 0
        else:
            lo, hi, stride = sc.servo_slice.indices(nz)
            if stride != 1:
                raise ConfigError("the compiled step needs a servo_slice of stride 1")
            hi = max(lo, hi)
        ad, b0, b1 = _foh_filter(float(est.bandwidth), float(est.damping), float(sc.h))
        co = sc._co
        values, index = np.unique(rates, return_inverse=True)

        def f64(a: FloatArray) -> FloatArray:
            return np.ascontiguousarray(a, dtype=np.float64)

        self.sl = SampledLoop(
            h=float(sc.h),
            rate_filter=f64(np.column_stack([ad, b0, b1])),
            co=f64(np.stack([co.e, co.e2, co.q, co.f1, co.f2, co.f3])),
            rotor_limit=float(sc.rotor_limit),
            anti_windup=bool(sc.anti_windup),
            servo_lo=int(lo),
            servo_hi=int(hi),
            lag=float(sc.actuator_lag),
            bandwidth=float(est.bandwidth),
            damping=float(est.damping),
            rate_values=f64(values),
            rate_index=np.ascontiguousarray(index, dtype=np.int64),
            law_lag=0.0 if rig is None else float(rig.lag),
            k8=f64(np.zeros((2, 8)) if rig is None else rig.k8),
            integral_tracking=rig is not None and bool(rig.integral_tracking),
            observer=0.0 if rig is None else float(rig.observer),
            jerk_step=float(JERK_STEP),
            filter_command=bool(sc.filters_command),
        )
        # work: rows 0-8 the joint state, its derivative and the ETDRK4 stages; row 9
        # the law's Omega (columns 6-7); row 10 the rig law's Theta (0-5), a (18-19)
        # and the rotors' Omega (20-21)
        self.scratch = Scratch(
            work=np.zeros((11, max(nz + 4, 22))),
            # a command's r, dr, ddr at t and t +- JERK_STEP; at t with the filtered rate
            refs=np.zeros((4, 3, 2)),
            co=np.zeros((6, nz)),
            tab=np.zeros((6, values.size)),
            rf=np.zeros((2, 4)),
            mats=np.zeros((4, 4, 4)),
        )

    def step_fast(self, t: float, dt: float | None, y: FloatArray, fs: FastState) -> FloatArray:
        """One sample at ``t``, ``dt`` after the last (``None``: the first), on ``fs``.

        ``fs`` is updated in place; returns ``w_cmd`` (2,). ``dt`` is checked by
        :meth:`SampledController.interval`.
        """
        w_cmd = np.empty(2)
        finite, saturated, head = self._fn(
            self.lp,
            self.sl,
            t,
            self.sl.h if dt is None else dt,
            np.asarray(y, dtype=float),
            fs.k == 0,
            fs.saturated,
            fs.arrays,
            fs.head,
            w_cmd,
            self.scratch,
        )
        fs.k += 1
        fs.t_prev = t
        if finite:
            fs.saturated = bool(saturated)
            fs.head = int(head)
        return w_cmd

    def step(
        self, t: float, dt: float | None, y: FloatArray, state: SampledState
    ) -> tuple[FloatArray, SampledState]:
        fs = FastState(state)
        w_cmd = self.step_fast(t, dt, y, fs)
        return w_cmd, fs.to_state()
