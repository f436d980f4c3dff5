"""The plant as python-control systems (``pip install drrs[control]``).

Two functions build python-control objects from a :class:`~drrs.params.PlantParams`:

* :func:`control_system` returns a :class:`control.NonlinearIOSystem` of the
  plant, ready for ``control.input_output_response``, interconnection with
  other python-control systems, or ``control.linearize``;
* :func:`linearize` returns the :class:`control.StateSpace` of the plant
  linearized about a state and input, from the closed-form Jacobian of the
  equations of :mod:`drrs.model` (no finite differences).

Signals
-------
Ideal plant (``effects=None``): states ``phi_v, phi_h, dphi_v, dphi_h``
[rad, rad/s], inputs ``Omega_a, Omega_b`` (``Omega = w|w|`` of each rotor,
[rad^2/s^2]), outputs ``phi_v, phi_h`` [rad].

With rig effects (``effects`` a :class:`~drrs.effects.RigEffects`): the
inputs are the rotor speed commands ``w_cmd_a, w_cmd_b`` [rad/s] (what a rig's
amplifier is given; saturated by ``effects.rotor_limit``), the continuous
effects (gravity, friction, disturbance torques) act on the arm, and when
``effects.rotor_lag > 0`` the rotor speeds ``w_a, w_b`` [rad/s] are two more
states. The sampled-loop effects (encoder quantization, measurement noise,
input delay) are not part of a continuous system: the outputs are the true
angles.

Linearization at hover
----------------------
At ``x = 0``, ``Omega = 0`` both plants reduce to two coupled double
integrators, ``A = [[0, I2], [0, 0]]``, ``B = [[0], [Theta2]]``,
``C = [I2, 0]``, ``D = 0``.
"""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

from drrs.effects import RigEffects, dynamics_with_effects
from drrs.errors import ConfigError
from drrs.model import check_plant, dynamics, theta_true
from drrs.params import PlantParams

FloatArray = NDArray[np.float64]

#: Names of the states of the ideal plant.
STATE_NAMES = ("phi_v", "phi_h", "dphi_v", "dphi_h")
#: Names of the inputs of the ideal plant (``Omega = w|w|``).
OMEGA_NAMES = ("Omega_a", "Omega_b")
#: Names of the inputs of the plant with rig effects (rotor speed commands).
COMMAND_NAMES = ("w_cmd_a", "w_cmd_b")
#: Names of the rotor speed states under a rotor lag.
ROTOR_NAMES = ("w_a", "w_b")
#: Names of the outputs.
OUTPUT_NAMES = ("phi_v", "phi_h")


def control_system(
    params: PlantParams,
    *,
    plant: str = "gimbal",
    effects: RigEffects | None = None,
    name: str = "drrs",
) -> Any:
    """The plant as a :class:`control.NonlinearIOSystem` with named signals.

    Parameters
    ----------
    params : PlantParams
        The plant.
    plant : {"gimbal", "paper"}
        The physical gimbal model (default) or the paper's printed equations.
    effects : RigEffects, optional
        ``None`` (default): the ideal plant, input ``Omega`` (2) [rad^2/s^2],
        state ``x`` (4). Given: the plant with these effects, input the rotor
        speed commands ``w_cmd`` (2) [rad/s], state ``x`` (4) plus the rotor
        speeds (2) [rad/s] when ``effects.rotor_lag > 0``.
    name : str
        Name of the system.

    Returns
    -------
    control.NonlinearIOSystem
        Continuous time; output the angles ``[phi_v, phi_h]`` [rad].

    """
    plant = check_plant(plant)
    if effects is None:

        def update(t: float, x: FloatArray, u: FloatArray, prm: dict[str, Any]) -> FloatArray:
            return dynamics(np.asarray(x, dtype=float), np.asarray(u, dtype=float), params, plant)

        return control.NonlinearIOSystem(
            update,
            _angles,
            inputs=list(OMEGA_NAMES),
            outputs=list(OUTPUT_NAMES),
            states=list(STATE_NAMES),
            name=name,
        )
    if not isinstance(effects, RigEffects):
        raise ConfigError("effects must be a drrs.effects.RigEffects (or None for the ideal plant)")
    theta = theta_true(params, plant)
    lag = effects.rotor_lag > 0
    states = [*STATE_NAMES, *ROTOR_NAMES] if lag else list(STATE_NAMES)

    def update_fx(t: float, x: FloatArray, u: FloatArray, prm: dict[str, Any]) -> FloatArray:
        s = np.zeros(6)
        s[: len(x)] = x
        ds = dynamics_with_effects(
            s, np.asarray(u, dtype=float), params, effects, theta=theta, plant=plant
        )
        return ds if lag else ds[:4]

    return control.NonlinearIOSystem(
        update_fx,
        _angles,
        inputs=list(COMMAND_NAMES),
        outputs=list(OUTPUT_NAMES),
        states=states,
        name=name,
    )


def _angles(t: float, x: FloatArray, u: FloatArray, prm: dict[str, Any]) -> FloatArray:
    return np.array([x[0], x[1]], dtype=float)


def jacobians(
    params: PlantParams, x0: FloatArray, omega0: FloatArray, *, plant: str = "gimbal"
) -> tuple[FloatArray, FloatArray]:
    """Closed-form Jacobians ``(A, B) = (df/dx, df/dOmega)`` of :func:`drrs.model.dynamics`.

    Notes
    -----
    With ``s = sin(phi_v)``, ``c = cos(phi_v)``, ``u = Theta2 Omega`` and
    ``Theta = [theta_1, theta_2, Theta2]`` (:func:`drrs.model.theta_true`), the
    pitch row of both plants is ``ddphi_v = theta_1 s c dphi_h^2 + u_1``::

        d/dphi_v = theta_1 cos(2 phi_v) dphi_h^2,  d/ddphi_h = 2 theta_1 s c dphi_h

    Gimbal yaw row ``ddphi_h = N / D``, ``N = c u_2 - 2 (rho - 1) s c dphi_v dphi_h``,
    ``D = c^2 + rho s^2``::

        d/dphi_v  = (N' D - N D') / D^2,  N' = -s u_2 - 2 (rho - 1) cos(2 phi_v) dphi_v dphi_h,
                                          D' = 2 (rho - 1) s c
        d/ddphi_v = -2 (rho - 1) s c dphi_h / D,  d/ddphi_h = -2 (rho - 1) s c dphi_v / D
        d/dOmega  = c Theta2[1] / D

    Paper yaw row ``ddphi_h = (1 + Theta1_2) tan(phi_v) dphi_v dphi_h + u_2 / c``::

        d/dphi_v  = (1 + Theta1_2) dphi_v dphi_h / c^2 + u_2 s / c^2
        d/ddphi_v = (1 + Theta1_2) tan(phi_v) dphi_h,  d/ddphi_h = (1 + Theta1_2) tan(phi_v) dphi_v
        d/dOmega  = Theta2[1] / c

    """
    plant = check_plant(plant)
    x = np.asarray(x0, dtype=float).reshape(4)
    om = np.asarray(omega0, dtype=float).reshape(2)
    th = theta_true(params, plant)
    t2 = th[2:].reshape(2, 2)
    u = t2 @ om
    s, c = math.sin(x[0]), math.cos(x[0])
    c2 = math.cos(2.0 * x[0])
    dv, dh = x[2], x[3]
    a = np.zeros((4, 4))
    b = np.zeros((4, 2))
    a[0, 2] = a[1, 3] = 1.0
    a[2, 0] = th[0] * c2 * dh * dh
    a[2, 3] = 2.0 * th[0] * s * c * dh
    b[2] = t2[0]
    if plant == "gimbal":
        r1 = th[1] - 1.0
        n = c * u[1] - 2.0 * r1 * s * c * dv * dh
        d = c * c + th[1] * s * s
        dn = -s * u[1] - 2.0 * r1 * c2 * dv * dh
        dd = 2.0 * r1 * s * c
        a[3, 0] = (dn * d - n * dd) / (d * d)
        a[3, 2] = -2.0 * r1 * s * c * dh / d
        a[3, 3] = -2.0 * r1 * s * c * dv / d
        b[3] = c * t2[1] / d
    else:
        g = 1.0 + th[1]
        tn = s / c
        a[3, 0] = (g * dv * dh + u[1] * s) / (c * c)
        a[3, 2] = g * tn * dh
        a[3, 3] = g * tn * dv
        b[3] = t2[1] / c
    return a, b


def linearize(
    params: PlantParams, x0: FloatArray, Omega0: FloatArray, *, plant: str = "gimbal"
) -> Any:
    """The plant linearized about ``(x0, Omega0)`` as a :class:`control.StateSpace`.

    ``A, B`` are the closed-form Jacobians of :func:`jacobians` (the point need
    not be an equilibrium); ``C = [I2, 0]`` (the angles), ``D = 0``. Signals
    are named as in :func:`control_system` (ideal plant, input ``Omega``).
    """
    a, b = jacobians(params, x0, Omega0, plant=plant)
    cc = np.hstack([np.eye(2), np.zeros((2, 2))])
    return control.StateSpace(
        a,
        b,
        cc,
        np.zeros((2, 2)),
        inputs=list(OMEGA_NAMES),
        outputs=list(OUTPUT_NAMES),
        states=list(STATE_NAMES),
        name="drrs_linearized",
    )
