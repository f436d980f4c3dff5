"""Non-ideal plant effects of a real rig, composable with the ideal model.

The ideal plant is :func:`drrs.model.dynamics`. A rig adds, each optionally:

* gravity from a centre-of-mass offset from the pivot (restoring in pitch,
  towards the arm's rest pitch);
* viscous and Coulomb friction in pitch and yaw;
* a constant disturbance torque;
* a first-order lag of each rotor speed;
* saturation of each rotor speed command (the amplifier's voltage limit);
* encoder quantization and seeded measurement noise of the angles;
* an input delay of a whole number of samples.

The first four change the continuous dynamics and live in
:func:`dynamics_with_effects` (its kernels in :mod:`drrs.effects.dynamics`);
the measurement effects are in :func:`measure` (:mod:`drrs.effects.sensor`);
the delay is a property of the sampled loop (:mod:`drrs.sampled`), stored here
so that one :class:`RigEffects` describes a rig completely.

Notes
-----
Extended plant state ``s = [phi_v, phi_h, dphi_v, dphi_h, w_a, w_b]`` [rad,
rad/s]; ``w`` are the rotor speeds. The input is the rotor speed *command*
``w_cmd`` [rad/s] (what a rig's amplifier is given), saturated to
``|w_cmd| <= rotor_limit``. With a lag ``tau > 0``::

    dw = (sat(w_cmd) - w) / tau

The lag acts on the rotor speed ``w``, not on ``Omega = w|w|``: it is the
mechanical time constant of the motor and propeller, a first-order system in
speed (Aero 2 identification; docs/model.md, "A real rig"). With ``tau = 0`` the rotors
follow ``sat(w_cmd)`` at once and ``w`` in the state is unused.

The effect torques are generalized torques on the two joints, added to the
plant's equations of :mod:`drrs.model`. Pitch torques act about the pitch
axis ``j_C``::

    tau_v = -M_b g D_m sin(phi_v - phi_r) - b_v dphi_v - c_v sgn(dphi_v) + d_v
    ddphi_v += tau_v / J2

``phi_v = 0`` is the arm level; ``phi_r`` (``rest_pitch``) is the pitch at
which the centre of mass hangs straight below the pivot, 0 for a balanced
arm. A centre of mass at distance ``D_m`` from the pivot, at angle ``phi_r``
from the downward vertical when the arm is level, gives exactly this torque,
restoring towards ``phi_r`` for either sign of ``phi_v - phi_r``. Yaw torques act
about the vertical yaw shaft::

    tau_h = -b_h dphi_h - c_h sgn(dphi_h) + d_h

On the physical gimbal they enter the yaw momentum balance, through the yaw
inertia about the shaft::

    d/dt[(J1 s^2 + J3 c^2) dphi_h] = c M_h + tau_h,
    i.e. ddphi_h += tau_h / (J1 s^2 + J3 c^2)

On the paper's model (``plant="paper"``, kept for reproduction) a yaw torque
counts as a ``k_C`` moment ``tau_h cos(phi_v)``, which its yaw row divides
by ``J3 cos(phi_v)``: ``ddphi_h += tau_h / J3``.

``sgn`` is smoothed as ``tanh(v / coulomb_velocity)`` so that the right-hand
side is Lipschitz and a fixed-step integrator stays accurate; below
``coulomb_velocity`` the friction acts as a stiff viscous drag (a model of
stiction).

"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from drrs.effects.dynamics import EFFECTS as EFFECTS
from drrs.effects.dynamics import extended_rates, saturated
from drrs.effects.rig import EFFECT_NAMES as EFFECT_NAMES
from drrs.effects.rig import EFFECT_RANGES as EFFECT_RANGES
from drrs.effects.rig import EFFECT_UNITS as EFFECT_UNITS
from drrs.effects.rig import ZERO_MEANS_NONE as ZERO_MEANS_NONE
from drrs.effects.rig import RigEffects as RigEffects
from drrs.effects.sensor import encoder_angles
from drrs.errors import ParameterError
from drrs.layout import STRUCTURE_CODES
from drrs.model import DEFAULT_PLANT, allocation_matrix, check_plant, theta_true
from drrs.params import PlantParams

FloatArray = NDArray[np.float64]

#: Standard gravity [m/s^2] (CGPM 1901).
G_STANDARD = 9.80665


def packed_effects(effects: RigEffects, params: PlantParams, plant: str) -> FloatArray:
    """The effects on ``params`` (plant model ``plant``) as the plant kernel's array.

    Laid out by :data:`EFFECTS` (:mod:`drrs.effects.dynamics`), the array the
    extended plant's kernels read.
    """
    e = effects
    return EFFECTS.pack(
        {
            "gravity": e.gravity_torque,
            "rest_pitch": e.rest_pitch,
            "viscous_v": e.viscous_v,
            "viscous_h": e.viscous_h,
            "coulomb_v": e.coulomb_v,
            "coulomb_h": e.coulomb_h,
            "disturbance_v": e.disturbance_v,
            "disturbance_h": e.disturbance_h,
            "inv_coulomb_velocity": 1.0 / e.coulomb_velocity,
            "lag": e.rotor_lag,
            "limit": e.rotor_limit,
            "inv_j2": 1.0 / params.J2,
            "inv_j3": 1.0 / params.J3,
            "plant": STRUCTURE_CODES[plant],
        }
    )


def effects_with_overrides(effects: RigEffects, overrides: dict[str, float]) -> RigEffects:
    """Return ``effects`` with some fields replaced, validating names and values.

    Raises
    ------
    ParameterError
        If a name is not an effect, or the result is invalid.

    """
    for name in overrides:
        if name not in EFFECT_NAMES:
            raise ParameterError(
                f"unknown effect {name!r}; settable names are {' '.join(EFFECT_NAMES)}"
            )
    return dataclasses.replace(effects, **overrides)  # type: ignore[arg-type]


def saturate(w_cmd: FloatArray | Sequence[float], effects: RigEffects) -> FloatArray:
    """The rotor speed command after the amplifier limit, ``clip(w_cmd, -lim, lim)`` [rad/s]."""
    w = np.asarray(w_cmd, dtype=float)
    if math.isinf(effects.rotor_limit):
        return w
    return np.clip(w, -effects.rotor_limit, effects.rotor_limit)


def applied_rotor_speed(
    s: FloatArray, w_cmd: FloatArray | Sequence[float], effects: RigEffects
) -> FloatArray:
    """The rotor speeds ``w`` (2,) acting on the arm in state ``s`` under ``w_cmd`` [rad/s]."""
    if effects.rotor_lag > 0:
        return np.asarray(s[4:6], dtype=float)
    return saturate(w_cmd, effects)


def dynamics_with_effects(
    s: FloatArray,
    w_cmd: FloatArray | Sequence[float],
    params: PlantParams,
    effects: RigEffects,
    *,
    theta: FloatArray | None = None,
    plant: str = DEFAULT_PLANT,
) -> FloatArray:
    """State derivative of the extended plant ``ds/dt = f(s, w_cmd)``.

    Parameters
    ----------
    s : array (6,)
        ``[phi_v, phi_h, dphi_v, dphi_h, w_a, w_b]`` [rad, rad/s].
    w_cmd : array (2,)
        Rotor speed command [rad/s], saturated here by ``effects.rotor_limit``.
    params : PlantParams
        The rigid body and rotors.
    effects : RigEffects
        The effects to include; ``RigEffects()`` gives :func:`drrs.model.dynamics`.
    theta : array (6,), optional
        ``theta_true(params, plant)``, precomputed by a caller that evaluates this often.
    plant : {"gimbal", "paper"}
        The plant model (:mod:`drrs.model`); default the physical gimbal.

    Returns
    -------
    array (6,)
        ``[dphi_v, dphi_h, ddphi_v, ddphi_h, dw_a, dw_b]``.

    Notes
    -----
    Pure: no integration, clipping of the state, logging or randomness. The
    equations are in the module notes; the kernel
    :func:`drrs.effects.dynamics.extended_rates` computes them.

    """
    th = np.ascontiguousarray(theta_true(params, plant) if theta is None else theta, dtype=float)
    e = packed_effects(effects, params, check_plant(plant))
    w = np.asarray(w_cmd, dtype=float)
    lim = effects.rotor_limit
    rates = extended_rates(
        float(s[0]),
        float(s[2]),
        float(s[3]),
        float(s[4]),
        float(s[5]),
        saturated(float(w[0]), lim),
        saturated(float(w[1]), lim),
        th,
        e,
    )
    return np.array([s[2], s[3], *rates], dtype=float)


def quantize(angles: FloatArray, effects: RigEffects) -> FloatArray:
    """Round angles to the encoder grid, ``res * round(phi / res)`` [rad].

    The error is at most half a count, ``res / 2``.
    """
    a = np.asarray(angles, dtype=float)
    res = effects.resolution
    if res == 0.0:
        return a
    flat = np.ascontiguousarray(a.ravel())
    out = np.empty_like(flat)
    encoder_angles(flat, 0.0, res, flat, out)
    return out.reshape(a.shape)


def measure(
    x: FloatArray, effects: RigEffects, rng: np.random.Generator | None = None
) -> FloatArray:
    """What the encoders report for the state ``x``: noisy, quantized angles (2,) [rad].

    Parameters
    ----------
    x : array (4,) or (6,)
        Plant state; only the angles are read.
    effects : RigEffects
        Noise level and encoder resolution.
    rng : numpy.random.Generator, optional
        Source of the noise; required when ``effects.noise_std > 0``.

    Raises
    ------
    ParameterError
        If noise is on and no generator is given.

    """
    angles = np.array(x[:2], dtype=float)
    noise = np.zeros(2)
    if effects.noise_std > 0:
        if rng is None:
            raise ParameterError("measurement noise is on: pass a numpy.random.Generator (seed)")
        noise = rng.standard_normal(2)
    y = np.empty(2)
    encoder_angles(angles, effects.noise_std, effects.resolution, noise, y)
    return y


# ---------------------------------------------------------------------------
# Presets
# ---------------------------------------------------------------------------

#: Quanser Aero 2 body mass M_b [kg] (Aero 2 user manual, Table 2.2).
AERO2_BODY_MASS = 1.07
#: Distance of the Aero 2 centre of mass below the pivot, D_m [m] (user manual,
#: Table 2.2; Quanser CAD files).
AERO2_CM_OFFSET = 0.0024

_EFFECTS: dict[str, RigEffects] = {
    "paper": RigEffects(),
    "quanser_aero2": RigEffects(
        # M_b g D_m = 1.07 * 9.80665 * 0.0024 = 0.0252 N m (docs/model.md;
        # M_b and D_m from the Aero 2 user manual, Table 2.2).
        gravity_torque=AERO2_BODY_MASS * G_STANDARD * AERO2_CM_OFFSET,
        # Viscous damping: pitch 0.002 to 0.008 N m s/rad in identification
        # reports, the middle taken; yaw about 0.0055 N m s/rad (same reports).
        viscous_v=0.005,
        viscous_h=0.0055,
        # Yaw kinetic Coulomb friction about 0.003 N m (identification report).
        # ASSUMED: no pitch Coulomb figure is published; a tenth of yaw's is used.
        coulomb_v=0.0003,
        coulomb_h=0.003,
        # ASSUMED: a small constant disturbance (cable drag, residual imbalance),
        # so that the integral servo has something to reject.
        disturbance_v=0.002,
        disturbance_h=-0.002,
        # Rotor speed lag, first order, about 0.16 s (identification report and
        # motor data sheet).
        rotor_lag=0.16,
        # Rotor speed at the +-24 V amplifier limit is about 270-410 rad/s; the
        # lower, conservative end is used.
        rotor_limit=270.0,
        # 2048 counts per revolution (Quanser Aero 2 examples / encoder spec).
        encoder_counts=2048,
        # ASSUMED: encoders are noise-free apart from quantization; a small
        # white noise stands for vibration of the arm on its mount.
        noise_std=2e-4,
        # ASSUMED: one sample of computation and output delay, typical of a
        # HIL loop that writes the command computed from the previous read.
        input_delay=1,
    ),
}


def effects_preset_names() -> tuple[str, ...]:
    """Names accepted by :func:`preset_effects`."""
    return tuple(_EFFECTS)


def preset_effects(name: str) -> RigEffects:
    """The :class:`RigEffects` of a named preset (``"paper"``: none).

    Raises
    ------
    ParameterError
        If the name has no effects preset.

    """
    try:
        return _EFFECTS[name]
    except KeyError:
        raise ParameterError(
            f"unknown effects preset {name!r}; choose one of {', '.join(_EFFECTS)}"
        ) from None


# ---------------------------------------------------------------------------
# Scaling a rig's effects to another plant
# ---------------------------------------------------------------------------

#: Version of the rule of :func:`scaled_to`; part of a study's store key.
SCALING_RULE = "authority-v2"

#: The effects :func:`scaled_to` scales with the pitch and with the yaw torque authority.
PITCH_TORQUE_EFFECTS = ("gravity_torque", "viscous_v", "coulomb_v", "disturbance_v")
YAW_TORQUE_EFFECTS = ("viscous_h", "coulomb_h", "disturbance_h")


def allocation_norms(params: PlantParams) -> FloatArray:
    """Row sums ``sum_j |C_ij|`` (2,) of the allocation matrix [N m s^2/rad^2].

    Row ``i`` times ``w_max^2`` is the largest torque about joint ``i``
    (pitch, yaw) that the two rotors give with ``|w| <= w_max``: each rotor
    at the limit with the sign that adds (:func:`torque_authority`).
    """
    return np.asarray(np.abs(allocation_matrix(params)).sum(axis=1), dtype=float)


def torque_authority(params: PlantParams, rotor_limit: float) -> FloatArray:
    """Torque authority ``[A_v, A_h]`` (2,) [N m] of ``params`` at a rotor speed limit.

    ``A_i = w_max^2 sum_j |C_ij|``, with ``C`` the allocation matrix
    (``[M_v, M_h] = C Omega``) and ``w_max = rotor_limit``: the largest pitch
    (yaw) torque the rotors can produce, reached with both rotors at the limit
    with the signs that add. It is a torque at level pitch, where the gimbal
    and the paper's model agree; ``inf`` without a limit.
    """
    return allocation_norms(params) * float(rotor_limit) ** 2


def scaled_to(effects: RigEffects, params: PlantParams, *, reference: PlantParams) -> RigEffects:
    """The effects of a rig built for ``reference``, transferred to a rig of ``params``' size.

    Rule :data:`SCALING_RULE` (``"authority-v2"``):

    1. **Rotor speed limit.** The new rig's motors are sized so that each
       joint has at least the reference rig's *acceleration authority*
       ``alpha_i = A_i / J_i`` (torque authority, :func:`torque_authority`,
       over the joint's inertia at level pitch: ``J2`` in pitch, ``J3`` in
       yaw), with equality on the weaker joint::

           w_max^2 = w_ref^2 max_i[(a_ref_i / J_ref_i) / (a_i / J_i)],
           a_i = sum_j |C_ij|

    2. **Torques.** Gravity torque, viscous and Coulomb friction and the
       constant disturbance keep the reference's *accelerations*: pitch
       effects (:data:`PITCH_TORQUE_EFFECTS`) are multiplied by ``J2 /
       J2_ref``, yaw effects (:data:`YAW_TORQUE_EFFECTS`) by ``J3 / J3_ref``.
       On the weaker joint, whose acceleration authority is the reference's,
       each effect is then the same fraction of the torque authority as on
       the reference rig; on the stronger joint it is a smaller fraction
       (that joint simply has more authority than the rig needs). Viscous
       friction [N m s/rad] takes the same factor, so the friction's time
       constant ``J / b`` is the reference's on both joints. Scaling the
       stronger joint's effects by its own authority instead (rule
       ``authority-v1``) made pendulums the rotors cannot follow: on a
       plant with ``J2`` a tenth of ``J3``, gravity alone gave 51 rad/s^2
       per rad, a natural frequency of 7 rad/s above the 0.16 s rotors'
       bandwidth.
    3. **Unchanged:** the rest pitch, the Coulomb velocity scale, the rotor
       time constant, the encoder resolution, the angle noise and the input
       delay (properties of the motors' dynamics, the sensors and the
       computer, not of the rig's size).

    Why scale the rotor limit: the plants of the Monte-Carlo distribution
    span decades in inertia and rotor coefficients. At the reference's fixed
    limit some would have a thousandth of the reference's acceleration
    authority (unable to follow the study's commands at all, whatever the
    controller) and others a thousand times more (never saturating); the
    study would then measure its distribution rather than the controller.
    Sized this way, every plant saturates, sags under gravity and sticks in
    friction about as much as the reference rig, on the same time scales.

    ``scaled_to(effects, reference, reference=reference)`` is ``effects``.
    Effects without a rotor limit are returned unchanged when their torque
    effects are all zero (the ideal plant).

    Raises
    ------
    ParameterError
        If ``effects`` has torque effects but no rotor limit (no authority
        to take fractions of).

    """
    torques = (*PITCH_TORQUE_EFFECTS, *YAW_TORQUE_EFFECTS)
    if math.isinf(effects.rotor_limit):
        if any(getattr(effects, name) for name in torques):
            raise ParameterError(
                "these effects have torques but no rotor_limit, so no torque authority to "
                "scale them by; give a finite rotor_limit"
            )
        return effects
    a_ref, a = allocation_norms(reference), allocation_norms(params)
    j_ref = np.array([reference.J2, reference.J3])
    j = np.array([params.J2, params.J3])
    ratio = float(np.max((a_ref / j_ref) / (a / j)))
    s = j / j_ref
    changes: dict[str, float] = {"rotor_limit": effects.rotor_limit * math.sqrt(ratio)}
    for name in PITCH_TORQUE_EFFECTS:
        changes[name] = getattr(effects, name) * float(s[0])
    for name in YAW_TORQUE_EFFECTS:
        changes[name] = getattr(effects, name) * float(s[1])
    return dataclasses.replace(effects, **changes)  # type: ignore[arg-type]
