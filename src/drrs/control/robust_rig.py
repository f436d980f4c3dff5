"""``robust``'s settings on a rig: the rules a sampled loop applies, and their constants.

:meth:`drrs.control.robust.RobustController.for_sampled_loop` calls
:func:`rig_settings` with what the loop knows of the rig (the rate estimate's
noise, the rotors' lag, the loop's latency, the rotor limit). Each rule's
constant and the evidence it was chosen on are next to it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

from drrs.control.designs import RIG_Q_WEIGHT
from drrs.estimation.least_squares import LeastSquaresEstimator


class _Settings(Protocol):
    """The settings of ``robust`` the rig's rules read (a ``RobustController``)."""

    @property
    def frequency(self) -> float: ...
    @property
    def rho(self) -> float: ...
    @property
    def a_start(self) -> float: ...
    @property
    def a_max(self) -> float: ...
    @property
    def rate_measurable(self) -> float: ...
    @property
    def angle_safe(self) -> float: ...
    @property
    def yaw_bound(self) -> float: ...
    @property
    def yaw_rate_safe(self) -> float: ...
    @property
    def estimator(self) -> LeastSquaresEstimator: ...
    @property
    def t_hold(self) -> float: ...
    @property
    def pulse_ratio(self) -> float: ...
    @property
    def pulse_hold(self) -> float: ...
    @property
    def pulse_quiet(self) -> float: ...
    @property
    def t_warm(self) -> float: ...
    @property
    def moving_rate(self) -> float: ...
    @property
    def q_weight(self) -> float: ...


#: On a rig, the measurable rate in units of the rate estimate's noise
#: (:meth:`~drrs.control.robust.RobustController.for_sampled_loop`).
RIG_MEASURABLE_NOISE = 4.0
#: On a rig, the least rate noise [rad/s] the rules below allow for, whatever
#: the sensor: the rate estimate of exact angles is free of noise, but the
#: arm's response to the excitation is still measured against the motion the
#: rig's unmodelled torques (gravity, friction, disturbances) and the rotors'
#: lag give it, which a better encoder does not remove. With this floor a
#: sensor better than it gets the rules of a sensor at it, and only its
#: smaller noise. 1/30 rad/s is the default rate filter's (60 rad/s, damping
#: 0.9) amplification of a 1 mrad angle error. Measured on 100 plants (seed
#: 4444, Aero 2 effects scaled per plant, 500 Hz, both commands) with exact
#: angles (and a 65,536-count encoder with noise 2e-5 rad): without a floor
#: (the rules of a continuous loop with exact angles) 33 (91) held; a floor of
#: the rate noise of a 0.5 mrad angle error: 87 (91); 1 mrad: 100 (100); 2.13
#: mrad (the Aero 2's own): 99 (99).
RIG_RATE_NOISE_FLOOR = 1.0 / 30.0
#: On a rig, the excursion allowed while learning, in swings of an angle at
#: the measurable rate (:meth:`~drrs.control.robust.RobustController.for_sampled_loop`). With 4
#: and 8, on the Aero 2's effects at 500 Hz (rate noise 0.071 rad/s,
#: frequency 5 rad/s): 0.285 rad/s and 0.456 rad. Measured on 500 plants
#: (seed 0), both commands: 226 held with the former 2 and the fixed 0.1 rad,
#: 301 with 0.3 rad/s and 0.3 rad, 306 with 0.3 rad/s and 0.5 rad; with
#: today's other rules, at 500 and 100 Hz, 4 swings: 444, 405; 5: 454, 417;
#: 6: 459, 425; 7: 466, 423; 8: 462, 433; 10: 464, 419 (docs/robust.md,
#: "On a rig").
RIG_SAFE_SWINGS = 8.0
#: On a rig, the yaw's excursion allowed while learning [rad], where the
#: excitation grows until the pitch answers (``measure="pitch"``).
RIG_YAW_SAFE = math.pi
#: On a rig, the row ratio of ``Theta2_hat`` (pitch over yaw) from which the
#: identification ends with a pulse across the pitch's row
#: (:attr:`~drrs.control.robust.RobustController.pulse_ratio`). Measured on 500 plants (seed 0,
#: Aero 2 effects, 500 Hz, both commands, ``pulse_gain`` 16): 373 held
#: without, 410 with a pulse from a ratio of 7 lasting 0.7 s at the
#: excitation's phase, 413 with the half turn from its own zero phase.
RIG_PULSE_RATIO = 7.0
#: On a rig, the bandwidth [rad/s] of the pitch's hold during the pulse
#: (:attr:`~drrs.control.robust.RobustController.pulse_hold`). Measured on 500 plants (seed 0,
#: Aero 2 effects, both commands) at 500 and 100 Hz: none 462 and 433 held,
#: 2 rad/s 472 at 500 Hz, 4 and 6 rad/s 475 and 435.
RIG_PULSE_HOLD = 4.0
#: On a rig, the quiet start of the pulse in rotor time constants
#: (:attr:`~drrs.control.robust.RobustController.pulse_quiet`): the rotors, still spinning at the
#: rotating input's speeds, coast down before the pulse begins. Measured on
#: 500 plants (seed 0, Aero 2 effects, both commands) at 500 and 100 Hz
#: (with the lag 0.16 s): none 485 and 480 held; 0.3 s: 488, 482; 0.5 s:
#: 489, 482; 0.8 s: 486, 480.
RIG_PULSE_QUIET = 3.0
#: On a rig, the share of the pitch's measurable acceleration that the
#: centrifugal acceleration ``s c dphi_h^2`` of the yaw's rate may reach at
#: the pitch's bound while learning (:attr:`~drrs.control.robust.RobustController.yaw_rate_safe`).
#: On the Aero 2 effects at 500 Hz (measurable 0.285 rad/s, 5 rad/s, bound
#: 0.456 rad) it bounds the yaw's rate at 0.85 rad/s.
RIG_CENTRIFUGAL_SHARE = 0.2
#: On a rig, the dead zone of closed-loop learning in units of the noise's
#: energy over the forgetting window (:attr:`~drrs.control.robust.RobustController.noise_energy`).
#: Measured on 500 plants (seed 0, Aero 2 effects, both commands) at 500 and
#: 100 Hz: 100 (signals 10 times the noise in amplitude): 440 and 391 held;
#: 3: 451, 412; 1: 454, 417; 0.3: 455, 398 (docs/robust.md, "Dead zone");
#: since the filter pole at half the frequency, the pulse's quiet start and the
#: swings' test: 1: 491, 482; 2: 493, 485; 3: 495, 485; 5: 494, 486; 10: 492, 485.
RIG_DEAD_ZONE = 3.0
#: On a rig, the bandwidth of a moving start's baseline in units of the
#: excitation's frequency (:attr:`~drrs.control.robust.RobustController.moving_bandwidth`).
RIG_MOVING_BANDWIDTH = 0.5

#: On a rig, the largest pole ``gamma`` of the regression's filters in units of
#: the excitation's frequency (:meth:`~drrs.control.robust.RobustController.for_sampled_loop`). The
#: filtered output ``s / (s + gamma)`` of a rate passes the rate estimate's
#: noise (near the differentiator's 60 rad/s) whatever ``gamma``, and the
#: arm's motion at ``w`` with gain ``w / gamma`` below ``gamma``: the default
#: 50 rad/s gave the excitation's 5 rad/s a tenth of the noise's gain.
#: Measured on 500 plants (seed 0, Aero 2 effects, both commands) at 500 and
#: 100 Hz: ``gamma`` 50 rad/s: 475 and 435 held; 20: 469 at 100 Hz; 10: 486, 472;
#: 7: 488, 477; 5 (the frequency): 489, 478; 3: 485, 481; 2.5 (half the
#: frequency): 485, 480. Half, not the whole: told a rotor lag half the true
#: one, the Aero 2's step (four noise seeds) held 1 of 4 runs with a pole at
#: the excitation's frequency (then 10 rad/s), 4 of 4 at half of it.
RIG_FILTER_POLE = 0.5

#: On a rig, the bandwidth [rad/s] of ``robust``'s disturbance observer
#: (:attr:`~drrs.control.robust.RobustController.disturbance_bandwidth`), below the oracle's
#: :data:`~drrs.control.designs.RIG_OBSERVER_BANDWIDTH` (10 rad/s): it observes
#: the torques left out of the estimated model, whose errors it also sees,
#: through the rate noise. Measured on 500 plants (seed 0, Aero 2 effects,
#: both commands) at 500 and 100 Hz: 10 rad/s: 495 and 485 held; 7: 497, 491;
#: 5: 492, 490; 3: 493, 490; 20: 388 at 100 Hz.
RIG_ROBUST_OBSERVER_BANDWIDTH = 7.0


def rig_settings(
    ctl: _Settings,
    *,
    rate_noise: float,
    actuator_lag: float,
    latency: float = 0.0,
    rotor_limit: float = math.inf,
) -> dict[str, float | str | LeastSquaresEstimator]:
    """The changes a sampled loop on a rig makes to ``ctl``'s settings (see the module).

    Parameters
    ----------
    ctl : RobustController
        The controller's settings as given (each rule keeps a setting that is
        already stricter).
    rate_noise : float
        Size of the errors of the estimated rates [rad/s] (from the encoder
        resolution, the noise and the rate filter; see
        :class:`drrs.sampled.SampledController`).
    actuator_lag : float
        Time constant of the rotors [s] (0: none).
    latency : float
        Time from a change of the arm's motion to the controller's answer
        acting on the rotors [s]: sample period, input delay and the rate
        estimator's delay.
    rotor_limit : float
        Largest rotor speed command [rad/s] (``inf``: none).

    Returns
    -------
    dict
        The settings to change (none: an empty dict), by name:

        * ``frequency`` at most ``0.8 / actuator_lag``: the excitation stays
          within the rotors' bandwidth, where they pass 78 % of it;
        * ``a_max`` at most ``rotor_limit^2``: the excitation asks for no
          rotor speed beyond the limit;
        * ``rho`` at most ``ln 2 / latency``: the excitation at most doubles
          before its response is seen, instead of overshooting the
          measurable level by a factor ``exp(rho latency)`` (the rate
          filter and a lagging rotor answer late even without noise: at
          100 Hz with exact angles the default growth, 138 /s, grew the
          excitation 250 times within the loop's 0.04 s and threw the
          pitch to its limit in 55 of 1000 Monte-Carlo runs);

        and on a rig (the rotors lag or the measurements are noisy):

        * ``lag = actuator_lag``, ``integral_tracking``, ``q_weight`` at
          least :data:`~drrs.control.designs.RIG_Q_WEIGHT` and a disturbance
          observer (:data:`RIG_ROBUST_OBSERVER_BANDWIDTH`):
          the closed-loop law accounts for the rotors' lag, and rejects the
          rig's unmodelled torques (gravity, friction, disturbances);

        and with them, on the noise ``noise = max(rate_noise,
        RIG_RATE_NOISE_FLOOR)`` (:data:`RIG_RATE_NOISE_FLOOR`: a better
        sensor than the floor gets the rules of one at it, so that it can
        only help):

        * ``rate_measurable`` at least :data:`RIG_MEASURABLE_NOISE`
          ``noise``: the response counts as measured only well
          above the noise;
        * ``angle_safe`` at least :data:`RIG_SAFE_SWINGS` times
          ``rate_measurable / frequency``, the swing of an angle whose
          rate just reached the measurable level: the angle that answers
          first may go on swinging while the other's answer grows;
        * ``measure="pitch"`` and ``yaw_safe`` at least
          :data:`RIG_YAW_SAFE` (half a turn): the excitation grows until
          the pitch answers, the yaw (which has no stop) swinging wider;
          a pitch much weaker than the yaw is otherwise left below the
          noise;
        * ``yaw_rate_safe`` at most ``sqrt(RIG_CENTRIFUGAL_SHARE
          rate_measurable frequency / (sin(b) cos(b)))``, ``b`` the
          pitch's ``angle_safe`` (at most 45 deg, where ``sin cos`` is
          largest; :data:`RIG_CENTRIFUGAL_SHARE`): within its bound the
          pitch is driven by the yaw's rate with at most that share of
          the acceleration ``rate_measurable frequency`` at which it
          answers;
        * an estimator with ``torques=True``: the rig's gravity, friction
          and constant torques as known structure of the regression
          (:class:`~drrs.estimation.least_squares.LeastSquaresEstimator`),
          which otherwise bias the strong row by a few percent, an error
          the weak row's inverse multiplies in the law;
        * the estimator's filter pole ``gamma`` at most
          :data:`RIG_FILTER_POLE` ``frequency``: the filtered output
          ``s / (s + gamma)`` passes the rate noise (far above the
          excitation) at any ``gamma``, and the arm's motion at the
          excitation's frequency ``w`` with gain ``w / hypot(w, gamma)``,
          a tenth with the default 50 rad/s against 0.89 here;
        * ``t_hold`` at least one period ``2 pi / frequency`` of the
          excitation: both rotors' inputs in every direction before the
          loop closes;
        * ``pulse_ratio`` at most :data:`RIG_PULSE_RATIO`: a yaw that much
          weaker than the pitch is made to answer by a pulse across the
          pitch's row before the loop closes, and ``pulse_hold``
          :data:`RIG_PULSE_HOLD`: the pitch is held during it, and
          ``pulse_quiet`` :data:`RIG_PULSE_QUIET` ``actuator_lag``: the
          rotors coast down before it;
        * ``t_warm`` at least ``latency``: the rate estimates, which
          start from zero, have settled before a response counts;
        * ``moving_rate`` at most ``noise`` and ``moving_bandwidth``
          :data:`RIG_MOVING_BANDWIDTH` ``frequency``: a start whose rates
          are above the noise is measured from a baseline that follows
          the arm's own motion;
        * a dead zone ``noise_energy = RIG_DEAD_ZONE noise^2 / lam``
          on closed-loop learning. The filtered output ``xi_f = s/(s +
          gamma)`` of the rate estimate (unit gain at high frequency)
          carries errors of size about ``noise``, whose energy over
          the forgetting window ``1 / lam`` is ``noise^2 / lam``;
          learning continues only while the measured energy is at least
          :data:`RIG_DEAD_ZONE` (3) times that.

        Unchanged for exact measurements, rotors without lag and no
        latency (a continuous loop).
    """
    changes: dict[str, float | str | LeastSquaresEstimator] = {}
    freq = ctl.frequency
    if actuator_lag > 0.0 and ctl.frequency > 0.8 / actuator_lag:
        freq = 0.8 / actuator_lag
        changes["frequency"] = freq
    if latency > 0.0 and ctl.rho > math.log(2.0) / latency:
        changes["rho"] = math.log(2.0) / latency
    if math.isfinite(rotor_limit) and ctl.a_max > rotor_limit**2 > ctl.a_start:
        changes["a_max"] = float(rotor_limit) ** 2
    if actuator_lag > 0.0 or rate_noise > 0.0:
        changes["lag"] = float(actuator_lag)
        changes["integral_tracking"] = True
        changes["disturbance_bandwidth"] = RIG_ROBUST_OBSERVER_BANDWIDTH
        changes["q_weight"] = max(ctl.q_weight, RIG_Q_WEIGHT)
        # the noise the rules allow for: the rate estimate's, at least the floor
        noise = max(rate_noise, RIG_RATE_NOISE_FLOOR)
        measurable = max(ctl.rate_measurable, RIG_MEASURABLE_NOISE * noise)
        changes["rate_measurable"] = measurable
        bound = max(ctl.angle_safe, RIG_SAFE_SWINGS * measurable / freq)
        changes["angle_safe"] = bound
        changes["yaw_safe"] = max(ctl.yaw_bound, RIG_YAW_SAFE)
        changes["measure"] = "pitch"
        # the largest centrifugal factor s c of a pitch within its bound
        sc = 0.5 * math.sin(2.0 * min(bound, math.pi / 4.0))
        share = RIG_CENTRIFUGAL_SHARE * measurable * freq / sc
        changes["yaw_rate_safe"] = min(ctl.yaw_rate_safe, math.sqrt(share))
        gamma = min(ctl.estimator.gamma, RIG_FILTER_POLE * freq)
        if not ctl.estimator.torques or gamma != ctl.estimator.gamma:
            changes["estimator"] = dataclasses.replace(ctl.estimator, torques=True, gamma=gamma)
        changes["t_hold"] = max(ctl.t_hold, 2.0 * math.pi / freq)
        changes["pulse_ratio"] = min(ctl.pulse_ratio, RIG_PULSE_RATIO)
        if ctl.pulse_hold == 0.0:
            changes["pulse_hold"] = RIG_PULSE_HOLD
        changes["pulse_quiet"] = max(ctl.pulse_quiet, RIG_PULSE_QUIET * actuator_lag)
        changes["t_warm"] = max(ctl.t_warm, latency)
        changes["moving_rate"] = min(ctl.moving_rate, noise)
        changes["moving_bandwidth"] = RIG_MOVING_BANDWIDTH * freq
        changes["noise_energy"] = RIG_DEAD_ZONE * noise**2 / ctl.estimator.lam
    return changes
