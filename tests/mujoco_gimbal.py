"""A MuJoCo model of the DRRS gimbal, for cross-checks of ``drrs.model``.

Built from the geometric description of the rig, not from drrs' equations:

* one rigid body, the arm, with its centre of mass at the pivot and principal
  moments ``J1`` (about its own axis, body ``x`` = ``i_C``), ``J2`` (body
  ``y`` = ``j_C``) and ``J3`` (body ``z`` = ``k_C``); the mass is arbitrary;
* two hinges through the pivot, in this order: ``yaw`` about the world
  vertical ``z`` (``k_A``), then ``pitch`` about the arm's ``y`` (``j_C``).
  MuJoCo composes them as ``R = Rz(q_yaw) Ry(q_pitch)``, both right-handed;
* rotor ``a`` at ``-ell`` and rotor ``b`` at ``+ell`` along body ``x``, each a
  site whose ``z`` axis is the rotor axis ``cos(beta) k_C - sin(beta) j_C``;
  one actuator per rotor, driven by ``ctrl = p(w)``, applies the thrust
  ``kf p(w)`` along that axis at the site and the reaction torque
  ``+ktau p(w_a)`` (rotor ``a``) or ``-ktau p(w_b)`` (rotor ``b``) about it;
* gravity off, no damping, armature, friction, limits or contacts.

Sign convention: MuJoCo's joint angles are drrs' angles with no sign change,
``phi_h = q_yaw`` and ``phi_v = q_pitch``. Positive yaw turns the arm
counter-clockwise seen from above; positive pitch is right-handed about
``j_C``, which lowers rotor ``b`` (``+i_C``) and raises rotor ``a``. With both
rotors tilted at ``beta = 0`` a positive thrust of rotor ``a`` gives a
positive pitch moment ``M_v = ell kf p(w_a)``, as the allocation matrix says.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from drrs.params import PlantParams


def gimbal_xml(params: PlantParams, *, timestep: float = 1e-4, mass: float = 0.7) -> str:
    """MJCF text of the gimbal with the rotors of ``params``."""
    axes = {
        name: (0.0, -math.sin(beta), math.cos(beta))
        for name, beta in (("a", params.beta_a), ("b", params.beta_b))
    }

    def vec(v: tuple[float, ...]) -> str:
        return " ".join(repr(float(e)) for e in v)

    kf, kt, ell = params.kf, params.ktau, params.ell
    return f"""
<mujoco model="drrs_gimbal">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 0" integrator="RK4" timestep="{timestep!r}">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="arm" pos="0 0 0">
      <joint name="yaw" type="hinge" axis="0 0 1" pos="0 0 0"/>
      <joint name="pitch" type="hinge" axis="0 1 0" pos="0 0 0"/>
      <inertial pos="0 0 0" mass="{mass!r}"
                diaginertia="{vec((params.J1, params.J2, params.J3))}"/>
      <site name="rotor_a" pos="{vec((-ell, 0.0, 0.0))}" zaxis="{vec(axes["a"])}"/>
      <site name="rotor_b" pos="{vec((ell, 0.0, 0.0))}" zaxis="{vec(axes["b"])}"/>
    </body>
  </worldbody>
  <actuator>
    <general name="rotor_a" site="rotor_a" gear="0 0 {kf!r} 0 0 {kt!r}"/>
    <general name="rotor_b" site="rotor_b" gear="0 0 {kf!r} 0 0 {-kt!r}"/>
  </actuator>
</mujoco>
"""


class Gimbal:
    """A compiled gimbal with drrs-ordered state access."""

    def __init__(self, params: PlantParams, *, timestep: float = 1e-4) -> None:
        self.params = params
        self.model = mujoco.MjModel.from_xml_string(gimbal_xml(params, timestep=timestep))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.q_yaw = int(m.joint("yaw").qposadr[0])
        self.q_pitch = int(m.joint("pitch").qposadr[0])
        self.v_yaw = int(m.joint("yaw").dofadr[0])
        self.v_pitch = int(m.joint("pitch").dofadr[0])
        self.act_a = int(m.actuator("rotor_a").id)
        self.act_b = int(m.actuator("rotor_b").id)

    def set_state(self, x: np.ndarray) -> None:
        """Load drrs' ``x = [phi_v, phi_h, dphi_v, dphi_h]`` into ``qpos``, ``qvel``."""
        d = self.data
        d.qpos[self.q_pitch], d.qpos[self.q_yaw] = x[0], x[1]
        d.qvel[self.v_pitch], d.qvel[self.v_yaw] = x[2], x[3]

    def state(self) -> np.ndarray:
        """drrs' state from ``qpos``, ``qvel``."""
        d = self.data
        return np.array(
            [d.qpos[self.q_pitch], d.qpos[self.q_yaw], d.qvel[self.v_pitch], d.qvel[self.v_yaw]]
        )

    def set_input(self, omega: np.ndarray) -> None:
        """Rotor inputs ``Omega = [p(w_a), p(w_b)]`` as the actuators' controls."""
        self.data.ctrl[self.act_a], self.data.ctrl[self.act_b] = omega[0], omega[1]

    def accelerations(self, x: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """``[ddphi_v, ddphi_h]`` from ``mj_forward`` at state ``x`` and input ``omega``."""
        self.set_state(x)
        self.set_input(omega)
        mujoco.mj_forward(self.model, self.data)
        qacc = self.data.qacc
        return np.array([qacc[self.v_pitch], qacc[self.v_yaw]])

    def generalized_force(self, x: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """``[Q_v, Q_h]`` exerted by the actuators (``qfrc_actuator``)."""
        self.accelerations(x, omega)
        q = self.data.qfrc_actuator
        return np.array([q[self.v_pitch], q[self.v_yaw]])

    def point_force_generalized_force(self, x: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """``[Q_v, Q_h]`` of the rotor forces applied at the rotor points with ``mj_applyFT``.

        A second route to the same generalized force, without the actuators: the
        thrust ``kf p(w)`` along each site's ``z`` axis at the site's world
        position, and the reaction torque about that axis.
        """
        m, d = self.model, self.data
        self.set_state(x)
        self.set_input(np.zeros(2))
        mujoco.mj_forward(m, d)
        body = int(m.body("arm").id)
        qfrc = np.zeros(m.nv)
        signs = {"rotor_a": 1.0, "rotor_b": -1.0}
        for k, name in enumerate(("rotor_a", "rotor_b")):
            site = d.site(name)
            axis = site.xmat.reshape(3, 3)[:, 2].copy()
            force = self.params.kf * omega[k] * axis
            torque = signs[name] * self.params.ktau * omega[k] * axis
            point = site.xpos.copy()
            mujoco.mj_applyFT(m, d, force, torque, point, body, qfrc)
        return np.array([qfrc[self.v_pitch], qfrc[self.v_yaw]])

    def simulate(
        self,
        x0: np.ndarray,
        omega_of_t: Callable[[float], np.ndarray],
        t_end: float,
        sample_every: int,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate with MuJoCo's RK4 from ``x0`` under the input ``omega_of_t(t)``.

        The input is set by a control callback, which MuJoCo calls at every
        Runge-Kutta stage with that stage's time, so the time-varying input
        is integrated exactly as the plant's (no hold). Returns the sample
        times and the states every ``sample_every`` steps (``x0`` first).
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self.set_state(x0)
        d.time = 0.0
        n = round(t_end / m.opt.timestep)

        def control(_m: mujoco.MjModel, _d: mujoco.MjData) -> None:
            self.set_input(omega_of_t(_d.time))

        times, states = [0.0], [self.state()]
        mujoco.set_mjcb_control(control)
        try:
            for i in range(1, n + 1):
                mujoco.mj_step(m, d)
                if i % sample_every == 0:
                    times.append(d.time)
                    states.append(self.state())
        finally:
            mujoco.set_mjcb_control(None)
        return np.array(times), np.array(states)
