"""MuJoCo engine of any fixed-base robot description: the plant a URDF/MJCF model runs on.

The plant is built from the same text as the
:class:`~softleg_control.models.description.DescriptionModel` (:func:`description_spec`), so
its rigid bodies are the model's; on top of them it adds what the model leaves out:

- each spring ``s`` (stiffness ``k_s``, reference ``q0_s``, coefficients ``c_sj``) as a fixed
  tendon of length ``y_s = sum_j c_sj q_j`` with stiffness ``k_s`` and spring length ``q0_s +
  d_s``: the motor displacement ``d_s`` shifts the spring's reference, so the joints feel
  ``c_sj k_s (q0_s + d_s - y_s)`` and MuJoCo's spring energy is ``k_s/2 (y_s - q0_s - d_s)^2``
  (the model's at the motor position; the description's own MJCF stiffness is replaced by
  these tendons, not added to them);
- each joint's viscous damping [N m s/rad] and dry friction [N m] of the description (URDF
  ``<dynamics damping friction>``, MJCF ``damping``/``frictionloss``), MuJoCo's ``damping``
  and ``frictionloss`` (exact Coulomb, a constraint);
- the profile's viscous damping ``c_v`` [N m s/rad] on each spring angle, the tendon's
  ``damping`` (the force ``-c_v C^T C q_dot``: as the leg's ``effects.damping`` on its joints,
  which are its springs; :meth:`MujocoDescription.set_spring_damping`);
- gravity along -z, MuJoCo's RK4 integrator.

Contacts, joint limits and equality constraints stay off, as in the model (a fixed base has no
ground): a joint at or beyond a position limit ends the run instead
(:meth:`~softleg_control.models.description.DescriptionModel.check`).

MuJoCo is imported with this module (the MuJoCo engine's own dependency).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from softleg_control.errors import ParameterError
from softleg_control.extras import require
from softleg_control.models.description import DescriptionModel
from softleg_control.models.description.read import mujoco_source

mujoco = require('mujoco', 'the MuJoCo engine')

__all__ = ['TENDON_PREFIX', 'description_spec', 'MujocoDescription']

TENDON_PREFIX = 'softleg_spring_'
"""Name prefix of the plant's spring tendons (``softleg_spring_<spring name>``)."""


def description_spec(model: DescriptionModel, timestep: float = 1e-3) -> mujoco.MjSpec:
    """The plant's MuJoCo spec of a fixed-base description model (module docstring).

    Parameters
    ----------
    model : DescriptionModel
        The model; its description text is parsed again, its springs and joints' damping and
        friction are added.
    timestep : float
        MuJoCo time step [s] (the stepping class sets it per call).
    """
    spec = mujoco.MjSpec.from_string(mujoco_source(model.params))
    robot = model.robot
    joints = {j.name: j for j in robot.joints}
    for joint in spec.joints:
        joint.stiffness = (0.0, 0.0, 0.0)     # the springs are the tendons below
        described = joints[joint.name]
        joint.damping = (described.damping, 0.0, 0.0)   # linear term only
        joint.frictionloss = described.friction
    for tendon in spec.tendons:
        tendon.stiffness = (0.0, 0.0, 0.0)
    for spring in robot.springs:
        tendon = spec.add_tendon(name=f'{TENDON_PREFIX}{spring.name}',
                                 stiffness=(spring.stiffness, 0.0, 0.0))
        for joint, coefficient in spring.coefficients:
            tendon.wrap_joint(joint, coefficient)
    option = spec.option
    option.timestep = timestep
    option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    option.gravity = (0.0, 0.0, -robot.gravity)
    option.disableflags |= (mujoco.mjtDisableBit.mjDSBL_CONTACT
                            | mujoco.mjtDisableBit.mjDSBL_LIMIT
                            | mujoco.mjtDisableBit.mjDSBL_EQUALITY)
    return spec


class MujocoDescription:
    """A fixed-base description on MuJoCo, stepped with the springs' displacements held.

    State: the model's coordinates ``q`` (the description's non-fixed joints, by name) [rad or
    m] and rates ``q_dot``; the motor displacements ``d`` [rad], shape (m,), one per spring.

    Parameters
    ----------
    model : DescriptionModel
        A fixed-base description model.

    Raises
    ------
    ParameterError
        If the description has a floating base (pinned feet).
    """

    def __init__(self, model: DescriptionModel) -> None:
        robot = model.robot
        if robot.legs.size:
            feet = [robot.model.body(b).name for b in robot.feet]
            raise ParameterError(f'the description pins feet {feet}: floating bases do not '
                                 'run in simulation yet (only fixed-base descriptions)')
        self.description = model
        self.model = description_spec(model).compile()   # (an MjSpec does not copy: not kept)
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = [j.name for j in robot.joints]
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name) for name in names]
        self._qpos = m.jnt_qposadr[ids].astype(int)
        self._dof = m.jnt_dofadr[ids].astype(int)
        self._tendons = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON,
                                                    f'{TENDON_PREFIX}{s.name}')
                                  for s in robot.springs])
        self._reference = robot.reference.copy()
        self._stiffness = robot.stiffness.copy()
        self._c = robot.spring_matrix.copy()
        self._timestep = m.opt.timestep
        self.motor = np.zeros(len(robot.springs))
        """Motor displacements ``d`` [rad] in force, shape (m,)."""
        self.set_motor(self.motor)

    def __repr__(self) -> str:
        return f'MujocoDescription({self.description!r})'

    def set_spring_damping(self, damping: float) -> None:
        """Viscous damping ``c_v`` [N m s/rad] >= 0 on every spring angle, from the next step."""
        self.model.tendon_damping[self._tendons] = damping

    def set_motor(self, displacement: Sequence[float]) -> None:
        """Hold the motor displacements ``d`` [rad], shape (m,): spring lengths ``q0 + d``."""
        self.motor = np.array(displacement, dtype=float)
        length = self._reference + self.motor
        self.model.tendon_lengthspring[self._tendons, 0] = length
        self.model.tendon_lengthspring[self._tendons, 1] = length

    def reset(self, q: Sequence[float], q_dot: Sequence[float]) -> None:
        """Set the state ``q`` [rad or m], ``q_dot`` (n,) at time 0 (the motor held)."""
        data = self.data
        mujoco.mj_resetData(self.model, data)
        data.qpos[self._qpos] = q
        data.qvel[self._dof] = q_dot
        mujoco.mj_forward(self.model, data)

    @property
    def q(self) -> np.ndarray:
        """Coordinates [rad or m], shape (n,)."""
        return self.data.qpos[self._qpos].copy()

    @property
    def q_dot(self) -> np.ndarray:
        """Rates [rad/s or m/s], shape (n,)."""
        return self.data.qvel[self._dof].copy()

    def advance(self, h: float, n: int) -> None:
        """Integrate ``n`` MuJoCo RK4 steps of length ``h`` [s], the motor held."""
        if h != self._timestep:
            self.model.opt.timestep = self._timestep = h
        model, data, step = self.model, self.data, mujoco.mj_step
        for _ in range(n):
            step(model, data)

    def spring_angles(self) -> tuple[np.ndarray, np.ndarray]:
        """Spring angles ``y = C q`` [rad] and rates ``C q_dot`` [rad/s], each shape (m,)."""
        return self._c @ self.q, self._c @ self.q_dot

    def spring_torque(self, y: np.ndarray) -> np.ndarray:
        """Spring torques ``k (q0 + d - y)`` [N m] at spring angles ``y``, shape (m,)."""
        return self._stiffness * (self._reference + self.motor - y)

    def energy(self) -> float:
        """Mechanical energy [J] of the current state (``mj_energyPos``, ``mj_energyVel``).

        Kinetic, gravity (zero at the world's z = 0) and the springs at the motor positions.
        """
        model, data = self.model, self.data
        mujoco.mj_forward(model, data)
        mujoco.mj_energyPos(model, data)
        mujoco.mj_energyVel(model, data)
        return float(data.energy[0] + data.energy[1])

    def substeps(self, period: float, max_substep: float) -> int:
        """Equal RK4 steps per control period [s], none longer than ``max_substep`` [s]."""
        return max(1, math.ceil(period / max_substep - 1e-9))
