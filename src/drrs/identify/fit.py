"""Identifying the plant from a recording: ``Theta``, the torques, the rotors' lag and delay.

:func:`identify` reads the angles and the commands of a recording
(:mod:`drrs.rig.recorder`) and fits, by least squares on the equations of
motion (:mod:`drrs.identify.regression`):

* ``Theta`` (6,) of the plant model (:func:`drrs.model.theta_true`);
* per joint, the gravity torque (pitch), viscous and Coulomb friction and the
  constant disturbance, each divided by the joint's inertia (``J2`` in
  pitch, ``J3`` in yaw): only these ratios move the arm;
* the rotors' first-order lag ``tau`` (a one-dimensional search, the fit of
  the angles being best at the true lag) and the input delay (whole samples,
  0 to :data:`MAX_DELAY`).

Each estimate has a 95 % interval from the Gauss-Newton linearization of the
whole fit (``Theta``, torques and ``tau`` together) with a Newey-West
covariance of the residuals (Bartlett kernel over twice the smoothing
kernel's support): the residuals of a smoothed, densely sampled regression are
correlated in time, and the ordinary ``sigma^2 (X'X)^-1`` would take every
sample as independent.

What a recording cannot determine: the inertias ``J1, J2, J3`` and the rotor
coefficients ``kf, ktau`` (and ``ell``, ``beta_a``, ``beta_b``) separately.
The motion depends on them only through ``Theta`` and the torque-to-inertia
ratios: scaling every inertia and both rotor coefficients by one factor
changes nothing measurable. :mod:`drrs.identify.physical` fixes that scale
by a stated convention.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter1d
from scipy.optimize import minimize_scalar

from drrs.errors import ConfigError
from drrs.identify.regression import (
    PITCH_NAMES,
    YAW_NAMES,
    Z95,
    Kernel,
    differentiate,
    regressors,
    rotor_speeds,
)
from drrs.model import PLANTS
from drrs.rig.recorder import Recording

FloatArray = NDArray[np.float64]

#: Support of the kernel that smooths the equations [s].
KERNEL_SECONDS = 0.8
#: Support of the kernel of the pointwise rates in the nonlinear terms [s].
RATE_KERNEL_SECONDS = 0.04
#: A window in which a joint's rate estimate comes below this [rad/s] is left
#: out of that joint's fit: near rest the Coulomb friction is stiction, whose
#: torque a noisy rate cannot tell.
MIN_RATE = 0.03
#: ... for more than this fraction of the window.
MAX_SLOW_FRACTION = 0.05
#: Bandwidth of the Newey-West covariance, in supports of the smoothing kernel.
HAC_SUPPORTS = 2
#: Largest input delay searched [samples].
MAX_DELAY = 3
#: Range of the rotor lag searched [s].
LAG_RANGE = (0.005, 2.0)
#: Longest interval between two samples [periods]: a longer one is a gap the
#: interpolation onto an even grid would bridge with a straight line.
MAX_GAP = 25
#: Shortest recording identified [s].
MIN_SECONDS = 10.0
#: Largest relative standard error of a ``Theta2`` entry before a joint
#: counts as not excited.
MAX_RELATIVE_ERROR = 0.25
#: The smoothed Coulomb friction's velocity scale when the recording has none [rad/s].
DEFAULT_COULOMB_VELOCITY = 5e-3

#: ``Theta``'s entries: (row, column of that row's fit).
_THETA_AT = ((0, 0), (1, 0), (0, 1), (0, 2), (1, 1), (1, 2))


@dataclass(frozen=True)
class Estimate:
    """A fitted value with its standard error and 95 % interval."""

    value: float
    std: float

    @property
    def low(self) -> float:
        """Lower end of the 95 % interval."""
        return self.value - Z95 * self.std

    @property
    def high(self) -> float:
        """Upper end of the 95 % interval."""
        return self.value + Z95 * self.std


@dataclass(frozen=True)
class Identification:
    """What a recording determined (:func:`identify`).

    Attributes
    ----------
    plant : the plant model fitted (``"gimbal"`` or ``"paper"``)
    theta, theta_std : (6,) ``Theta`` and its standard errors
    theta_cov : (6, 6) the covariance of ``theta``
    pitch, yaw : the torques over the joint's inertia, by name
        (``gravity_j2``, ``viscous_j2``, ``coulomb_j2``, ``disturbance_j2``;
        ``viscous_j3``, ``coulomb_j3``, ``disturbance_j3``) [1/s^2, 1/s]
    rotor_lag : the rotors' time constant [s]
    input_delay : the input delay [samples]
    rate : the recording's sample rate [Hz]
    samples : samples in the recording
    used : rows of each joint's fit (the smoothed equations at every ``step``-th sample)
    residual_rms : (2,) of the smoothed accelerations' fits [rad/s^2]
    coulomb_velocity : the velocity scale of the friction model [rad/s]
    notes : what the fit could not determine, one sentence each

    """

    plant: str
    theta: FloatArray
    theta_std: FloatArray
    theta_cov: FloatArray
    pitch: dict[str, Estimate]
    yaw: dict[str, Estimate]
    rotor_lag: Estimate
    input_delay: int
    rate: float
    samples: int
    used: tuple[int, int]
    residual_rms: FloatArray
    coulomb_velocity: float
    notes: tuple[str, ...] = field(default=())

    @property
    def theta_low(self) -> FloatArray:
        """Lower ends of ``Theta``'s 95 % intervals."""
        return self.theta - Z95 * self.theta_std

    @property
    def theta_high(self) -> FloatArray:
        """Upper ends of ``Theta``'s 95 % intervals."""
        return self.theta + Z95 * self.theta_std


@dataclass(frozen=True)
class _Data:
    t: FloatArray
    t_write: FloatArray
    y: FloatArray
    w: FloatArray
    h: float
    limit: float
    vc: float
    samples: int


def _data(rec: Recording) -> _Data:
    n = rec.data.shape[0]
    if n < 2:
        raise ConfigError(
            f"the recording holds {n} sample(s); identification needs a run of at least "
            f"{MIN_SECONDS:g} s"
        )
    t = rec.column("t")
    tw = rec.column("t_write")
    tw = np.where(np.isfinite(tw), tw, t)
    y = np.column_stack([rec.column("phi_v"), rec.column("phi_h")])
    w = np.column_stack([rec.column("w_cmd_a"), rec.column("w_cmd_b")])
    for name, arr in (("times", t), ("angles", y), ("rotor commands", w)):
        if not np.all(np.isfinite(arr)):
            raise ConfigError(
                f"the recording's {name} are not all finite; identify a recording of a run "
                "that completed"
            )
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ConfigError("the recording's read times do not increase; it is not one run")
    duration = float(t[-1] - t[0])
    if duration < MIN_SECONDS:
        raise ConfigError(
            f"the recording is too short: {duration:.3g} s ({n} samples); identification "
            f"needs at least {MIN_SECONDS:g} s of motion (60 s is a good length)"
        )
    h = float(np.median(dt))
    gap = float(np.max(dt))
    if gap > MAX_GAP * h:
        at = float(t[int(np.argmax(dt))])
        raise ConfigError(
            f"the recording has a gap of {gap:.3g} s at t = {at:.3g} s, more than {MAX_GAP} "
            f"periods of {h:.3g} s; identify a recording of a loop that kept its rate, or "
            "the part of it before or after the gap"
        )
    # the angles on an even grid of the median period (a loop's late samples are
    # moved to their due times by linear interpolation)
    grid = t[0] + h * np.arange(int(np.floor((t[-1] - t[0]) / h + 1e-9)) + 1)
    y = np.column_stack([np.interp(grid, t, y[:, 0]), np.interp(grid, t, y[:, 1])])
    meta_eff = rec.meta.get("effects")
    limit = rec.meta.get("rotor_limit")
    vc = DEFAULT_COULOMB_VELOCITY
    if isinstance(meta_eff, dict):
        limit = meta_eff.get("rotor_limit", limit)
        v = meta_eff.get("coulomb_velocity")
        if isinstance(v, (int, float)) and v > 0:
            vc = float(v)
    lim = float(limit) if isinstance(limit, (int, float)) else math.inf
    return _Data(t=grid, t_write=tw, y=y, w=w, h=h, limit=lim, vc=vc, samples=n)


class _Problem:
    """The fit of one recording at a given rotor lag and delay."""

    def __init__(self, d: _Data, plant: str, kernel_seconds: float, min_rate: float) -> None:
        self.d = d
        self.plant = plant
        self.kernel = Kernel.make(d.h, kernel_seconds)
        short = Kernel.make(d.h, RATE_KERNEL_SECONDS)
        if len(d.t) < 4 * (self.kernel.half + short.half):
            raise ConfigError(
                f"the recording is too short for the {kernel_seconds:g} s smoothing; record "
                f"at least {MIN_SECONDS:g} s"
            )
        self.sig = differentiate(d.y, short)
        m = self.kernel.half
        # the smoothed equations change little over a sixteenth of the kernel:
        # every step-th sample carries their information
        self.step = max(1, m // 8)
        keep = []
        for i in range(2):
            r = np.abs(self.sig.rates[:, i])
            slow = uniform_filter1d((r < min_rate).astype(float), 2 * m + 1)[m : len(r) - m]
            keep.append(slow[:: self.step] <= MAX_SLOW_FRACTION)
        self.keep = (keep[0], keep[1])
        self.lags = math.ceil(HAC_SUPPORTS * (2 * m + 1) / self.step)

    def columns(
        self, lag: float, delay: int
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        d = self.d
        w = rotor_speeds(d.t, d.t_write, d.w, lag=lag, delay=delay, limit=d.limit)
        xv, yv, xh, yh = regressors(
            self.sig, w * np.abs(w), self.kernel, plant=self.plant, coulomb_velocity=d.vc
        )
        kv, kh = self.keep
        q = self.step
        return xv[::q][kv], yv[::q][kv], xh[::q][kh], yh[::q][kh]

    def rss(self, lag: float, delay: int, scale: tuple[float, float]) -> float:
        xv, yv, xh, yh = self.columns(lag, delay)
        total = 0.0
        for x, y, s in ((xv, yv, scale[0]), (xh, yh, scale[1])):
            e = _lstsq(x, y)[1]
            total += float(e @ e) / (s * s * len(y))
        return total


def _norms(x: FloatArray) -> FloatArray:
    n = np.sqrt(np.mean(x * x, axis=0))
    return np.where(n > 0, n, 1.0)


def _lstsq(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    s = _norms(x)
    b, *_ = np.linalg.lstsq(x / s, y, rcond=None)
    coef = np.asarray(b / s, dtype=float)
    return coef, np.asarray(y - x @ coef, dtype=float)


def identify(
    rec: Recording,
    *,
    plant: str | None = None,
    kernel_seconds: float = KERNEL_SECONDS,
    min_rate: float = MIN_RATE,
    rotor_lag: float | None = None,
    input_delay: int | None = None,
) -> Identification:
    """Fit the plant of a recording (module notes).

    Parameters
    ----------
    rec : Recording
        From :func:`drrs.rig.read_recording`; at least :data:`MIN_SECONDS`
        long. Its angles are interpolated onto an even grid of its median
        sample period (a late sample moved to its due time); the commands act
        from their recorded write times.
    plant : {"gimbal", "paper"}, optional
        The plant model fitted; default the recording's, else the gimbal.
    kernel_seconds : float
        Support of the smoothing kernel [s].
    min_rate : float
        Windows where a joint's rate comes below this are left out [rad/s].
    rotor_lag, input_delay : optional
        Known values to use instead of fitting them.

    Raises
    ------
    ConfigError
        For a recording too short, with a gap (:data:`MAX_GAP`), not finite,
        or one that does not excite a joint (the message names the joint).

    """
    plant = str(rec.meta.get("plant", "gimbal")) if plant is None else plant
    if plant not in PLANTS:
        raise ConfigError(f"unknown plant {plant!r}; choose 'gimbal' or 'paper'")
    d = _data(rec)
    prob = _Problem(d, plant, kernel_seconds, min_rate)
    _check_moving(prob)
    delays = range(MAX_DELAY + 1) if input_delay is None else [int(input_delay)]
    lag, delay = (0.1 if rotor_lag is None else float(rotor_lag)), delays[0]
    # each row weighed by its residual scale at the current fit; twice, since
    # the scales of a poor first guess weigh the rows' own biases unevenly
    for _ in range(2 if rotor_lag is None else 1):
        xv, yv, xh, yh = prob.columns(lag, delay)
        scale = (
            float(np.std(_lstsq(xv, yv)[1])) or 1.0,
            float(np.std(_lstsq(xh, yh)[1])) or 1.0,
        )
        best: tuple[float, float, int] | None = None
        for dl in delays:
            lg, val = _best_lag(prob, dl, scale, rotor_lag)
            if best is None or val < best[0]:
                best = (val, lg, dl)
        assert best is not None
        _, lag, delay = best
    return _result(prob, lag, delay, fit_lag=rotor_lag is None)


def _best_lag(
    prob: _Problem, delay: int, scale: tuple[float, float], known: float | None
) -> tuple[float, float]:
    if known is not None:
        return float(known), prob.rss(float(known), delay, scale)
    res = minimize_scalar(
        lambda u: prob.rss(math.exp(u), delay, scale),
        bounds=(math.log(LAG_RANGE[0]), math.log(LAG_RANGE[1])),
        method="bounded",
        options={"xatol": 1e-3},
    )
    return math.exp(float(res.x)), float(res.fun)


def _check_moving(prob: _Problem) -> None:
    for i, (name, keep) in enumerate(zip(("pitch", "yaw"), prob.keep, strict=True)):
        y = prob.sig.angles[:, i]
        span = float(np.max(y) - np.min(y))
        seconds = float(np.sum(keep)) * prob.step * prob.d.h
        if seconds < MIN_SECONDS / 2:
            raise ConfigError(
                f"the recording does not excite the {name} axis: its angle spans {span:.3g} rad "
                f"and only {seconds:.3g} s of it move faster than {MIN_RATE:g} rad/s through a "
                f"{prob.kernel.seconds:.2g} s window (at least {MIN_SECONDS / 2:g} s needed); "
                "record a command that moves it back and forth (e.g. --command harmonic)"
            )


def _result(prob: _Problem, lag: float, delay: int, *, fit_lag: bool) -> Identification:
    xv, yv, xh, yh = prob.columns(lag, delay)
    bv, ev = _lstsq(xv, yv)
    bh, eh = _lstsq(xh, yh)
    nv, nh = len(PITCH_NAMES), len(YAW_NAMES)
    # the joint Gauss-Newton system: both rows on the full time axis (zero
    # where a row is left out), plus the lag's column
    m = len(prob.keep[0])
    kv, kh = prob.keep
    sv, sh = float(np.std(ev)), float(np.std(eh))
    p = nv + nh + (1 if fit_lag else 0)
    gv = np.zeros((m, p))
    gh = np.zeros((m, p))
    gv[kv, :nv] = xv / sv
    gh[kh, nv : nv + nh] = xh / sh
    if fit_lag:
        dl = 1e-3 * lag
        up = prob.columns(lag + dl, delay)
        dn = prob.columns(lag - dl, delay)
        gv[kv, -1] = ((up[0] - dn[0]) @ bv) / (2 * dl) / sv
        gh[kh, -1] = ((up[2] - dn[2]) @ bh) / (2 * dl) / sh
    e_v = np.zeros(m)
    e_h = np.zeros(m)
    e_v[kv] = ev / sv
    e_h[kh] = eh / sh
    x = np.vstack([gv, gh])
    # Newey-West on the sum of both rows' scores at each time
    g = gv * e_v[:, None] + gh * e_h[:, None]
    cov = hac_covariance_scores(x, g, prob.lags)
    coef = np.concatenate([bv, bh, [lag] if fit_lag else []])
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    theta_idx = [r * nv + c if r == 0 else nv + c for r, c in _THETA_AT]
    theta = coef[theta_idx]
    theta_std = std[theta_idx]
    theta_cov = cov[np.ix_(theta_idx, theta_idx)]
    pitch = {nm: Estimate(float(coef[i]), float(std[i])) for i, nm in enumerate(PITCH_NAMES)}
    yaw = {nm: Estimate(float(coef[nv + i]), float(std[nv + i])) for i, nm in enumerate(YAW_NAMES)}
    lag_est = Estimate(lag, float(std[-1]) if fit_lag else 0.0)
    rel = np.abs(theta_std[2:] / np.where(theta[2:] != 0, theta[2:], 1.0))
    for name, r in (("pitch", rel[:2]), ("yaw", rel[2:])):
        # a joint is excited if at least one rotor's gain on it is determined
        if float(np.min(r)) > MAX_RELATIVE_ERROR:
            raise ConfigError(
                f"the recording does not excite the {name} axis: the rotors' gains on it are "
                f"known only to {100 * float(np.min(r)):.0f} % (standard error); record a "
                "command that moves it back and forth (e.g. --command harmonic)"
            )
    notes = list(_NOTES)
    for k, nm in ((0, "theta_v"), (1, "rho" if prob.plant == "gimbal" else "Theta1[1]")):
        if theta_std[k] > MAX_RELATIVE_ERROR * max(abs(theta[k]), 1e-12):
            notes.append(
                f"{nm} is poorly determined ({theta[k]:.4g} +- {Z95 * theta_std[k]:.2g}): it "
                "needs the yaw to turn fast while the pitch is far from level"
            )
    return Identification(
        plant=prob.plant,
        theta=theta,
        theta_std=theta_std,
        theta_cov=theta_cov,
        pitch=pitch,
        yaw=yaw,
        rotor_lag=lag_est,
        input_delay=int(delay),
        rate=1.0 / prob.d.h,
        samples=prob.d.samples,
        used=(int(np.sum(kv)), int(np.sum(kh))),
        residual_rms=np.array([float(np.sqrt(np.mean(ev**2))), float(np.sqrt(np.mean(eh**2)))]),
        coulomb_velocity=prob.d.vc,
        notes=tuple(notes),
    )


def hac_covariance_scores(x: FloatArray, g: FloatArray, lags: int) -> FloatArray:
    """Newey-West covariance ``(X'X)^-1 S (X'X)^-1`` from the scores ``g`` (m, p) per time."""
    s = g.T @ g
    for lag in range(1, lags + 1):
        gam = g[lag:].T @ g[:-lag]
        s += (1.0 - lag / (lags + 1.0)) * (gam + gam.T)
    inv = np.linalg.pinv(x.T @ x)
    return np.asarray(inv @ s @ inv, dtype=float)


_NOTES = (
    "J1, J2, J3, kf, ktau, ell, beta_a and beta_b are not determined separately: the motion "
    "depends on them only through Theta and the torques over the inertias",
    "the rest pitch is not separated from the pitch disturbance (both act as a constant "
    "torque near level): it is taken as 0",
)

__all__ = ["Estimate", "Identification", "identify"]
