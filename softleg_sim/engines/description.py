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
- gravity along -z, MuJoCo's RK4 integrator (semi-implicit Euler where the simulation asks
  for it: :meth:`MujocoDescription.use_euler`, a stiff fixed base).

A fixed base has no ground: contacts, joint limits and equality constraints stay off, as in
the model; a joint at or beyond a position limit ends the run instead
(:meth:`~softleg_control.models.description.DescriptionModel.check`).

A floating base (pinned feet in the model) stands on a floor instead of its pins: its base
joints are free as in the description, and each foot is a sphere of radius
:data:`~softleg_sim.engines.mujoco.FOOT_RADIUS` at the foot link's origin, in frictional
contact with a floor plane one radius below the feet's rest height (on the link that moves
the foot: MuJoCo's contact softness weighs the body a geometry is on; the contact pair of the
quadruped's feet, :func:`~softleg_sim.engines.mujoco.foot_contact`: elliptic cone, friction
coefficient ``friction``); every other geometry of the description collides with nothing.
A URDF may set the floor's contact itself with ``<softleg:floor friction="mu"
impedance="d"/>`` (:func:`floor_contact`; the simulation's concern, not the model's, which has
no floor): ``friction`` the coefficient instead of the simulation's, ``impedance`` MuJoCo's
constant ``solimp[0:2]`` instead of :data:`~softleg_sim.engines.mujoco.CONTACT_IMPEDANCE`. A
light foot on the near-hard default rests nanometres deep, so a leg's motion can lift it off
the floor for a step and drop it back; a softer ``d`` (0.99) rests it micrometres deep.
What only the pins needed goes: a foot link's own joints that no spring acts on (a revolute
"ankle" turns the foot about its origin, which the contact holds) are welded. Each link a leg's
joint moves weighs at least :data:`~softleg_sim.stepping.CONTACT_LINK_MASS` (inertia
:data:`~softleg_sim.stepping.CONTACT_LINK_INERTIA`) at the middle of the link (its frame and
its one child's origin; its frame with several children): the quadruped's plant links, so the
planar quadruped's description simulates the quadruped's own plant. The feet's rest positions
must lie in one level plane.

MuJoCo is imported with this module (the MuJoCo engine's own dependency).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence

import numpy as np

from softleg_control.errors import ParameterError
from softleg_control.extras import require
from softleg_control.models.description import DescriptionModel
from softleg_control.models.description.read import NAMESPACE, mujoco_source
from softleg_sim.engines.mujoco import (
    FLOOR_PRELOAD,
    FOOT_RADIUS,
    MAX_TIMESTEP,
    contact_forces,
    foot_contact,
)
from softleg_sim.stepping import CONTACT_LINK_INERTIA, CONTACT_LINK_MASS

mujoco = require('mujoco', 'the MuJoCo engine')

__all__ = ['TENDON_PREFIX', 'FLOOR', 'FOOT_PREFIX', 'FOOT_FRICTION', 'LEVEL_TOLERANCE',
           'floor_contact', 'welded_joints', 'description_spec', 'MujocoDescription']

TENDON_PREFIX = 'softleg_spring_'
"""Name prefix of the plant's spring tendons (``softleg_spring_<spring name>``)."""

FLOOR = 'softleg_floor'
"""Name of a floating base's floor plane."""

FOOT_PREFIX = 'softleg_foot_'
"""Name prefix of a floating base's foot spheres (``softleg_foot_<foot link>``)."""

FOOT_FRICTION = 1.0
"""Default sliding friction coefficient of the feet on the floor (the quadruped's)."""

LEVEL_TOLERANCE = 1e-9
"""Largest height difference [m] between the feet's rest positions on one floor plane."""


def welded_joints(model: DescriptionModel) -> tuple[str, ...]:
    """The joints a floating base's plant welds: a foot link's own joints without a spring."""
    robot = model.robot
    sprung = {joint for spring in robot.springs for joint, c in spring.coefficients if c}
    mj = robot.model
    return tuple(mj.joint(j).name for b in robot.feet
                 for j in range(mj.body_jntadr[b], mj.body_jntadr[b] + mj.body_jntnum[b])
                 if mj.joint(j).name not in sprung)


def floor_contact(model: DescriptionModel) -> dict[str, float]:
    """The floor's contact a URDF asks for: ``{'friction': mu, 'impedance': d}`` as given.

    From its ``<softleg:floor>`` element (module docstring); empty without one (an MJCF too).

    Raises
    ------
    ParameterError
        If an attribute is not a number, ``friction <= 0`` or ``impedance`` not in (0, 1).
    """
    root = ET.fromstring(model.params.description)
    element = root.find(f'{{{NAMESPACE}}}floor') if root.tag == 'robot' else None
    out: dict[str, float] = {}
    for name, low, high in (('friction', 0.0, math.inf), ('impedance', 0.0, 1.0)):
        text = None if element is None else element.get(name)
        if text is None:
            continue
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not low < value < high:
            raise ParameterError(f'<softleg:floor> {name} must be a number in ({low}, {high}), '
                                 f'got {text!r}')
        out[name] = value
    return out


def _floor(spec: mujoco.MjSpec, model: DescriptionModel, friction: float) -> None:
    """A floating base's floor, foot spheres, contact pairs and least link masses (module doc)."""
    robot = model.robot
    heights = robot.foot_targets[:, 2]
    if float(np.ptp(heights)) > LEVEL_TOLERANCE:
        raise ParameterError(f'the feet rest at heights {heights.tolist()} m: one floor plane '
                             'needs them level (within 1e-9 m)')
    mj = robot.model
    welded = welded_joints(model)
    for name in welded:
        spec.delete(spec.joint(name))
    legs = {mj.jnt_bodyid[mj.joint(robot.joints[i].name).id] for i in robot.legs
            if robot.joints[i].name not in welded}
    for b in sorted(legs):
        if mj.body_mass[b] >= CONTACT_LINK_MASS:
            continue
        body = spec.body(mj.body(b).name)
        children = [c for c in range(1, mj.nbody) if mj.body_parentid[c] == b]
        body.ipos = 0.5 * mj.body_pos[children[0]] if len(children) == 1 else np.zeros(3)
        body.mass = CONTACT_LINK_MASS
        body.inertia = (CONTACT_LINK_INERTIA,) * 3
        body.iquat = (1.0, 0.0, 0.0, 0.0)
        body.explicitinertial = True
    for geom in spec.geoms:
        geom.contype = geom.conaffinity = 0
    spec.worldbody.add_geom(name=FLOOR, type=mujoco.mjtGeom.mjGEOM_PLANE, size=(0.0, 0.0, 1.0),
                            pos=(0.0, 0.0, float(heights[0]) + FLOOR_PRELOAD - FOOT_RADIUS),
                            contype=0, conaffinity=0)
    asked = floor_contact(model)
    contact = foot_contact(asked.get('friction', friction))
    if 'impedance' in asked:
        contact['solimp'] = (asked['impedance'],) * 2 + tuple(contact['solimp'][2:])
    data = mujoco.MjData(mj)
    data.qpos[robot.qpos] = robot.rest
    mujoco.mj_kinematics(mj, data)
    for b in robot.feet:
        name = f'{FOOT_PREFIX}{mj.body(b).name}'
        carrier = b   # the foot link, or the nearest link above it that keeps a joint
        while not any(mj.joint(j).name not in welded for j in
                      range(mj.body_jntadr[carrier], mj.body_jntadr[carrier]
                            + mj.body_jntnum[carrier])):
            carrier = mj.body_parentid[carrier]
        offset = data.xmat[carrier].reshape(3, 3).T @ (data.xpos[b] - data.xpos[carrier])
        spec.body(mj.body(carrier).name).add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(FOOT_RADIUS, 0.0, 0.0),
            pos=offset, contype=0, conaffinity=0)
        spec.add_pair(geomname1=FLOOR, geomname2=name, **contact)
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC


def description_spec(model: DescriptionModel, timestep: float = 1e-3, *,
                     friction: float = FOOT_FRICTION) -> mujoco.MjSpec:
    """The plant's MuJoCo spec of a description model (module docstring).

    Parameters
    ----------
    model : DescriptionModel
        The model; its description text is parsed again, its springs and joints' damping and
        friction are added (a floating base's floor and feet too).
    timestep : float
        MuJoCo time step [s] (the stepping class sets it per call).
    friction : float
        A floating base's friction coefficient of the feet on the floor, > 0 (the
        description's ``<softleg:floor friction>`` instead where it gives one).

    Raises
    ------
    ParameterError
        If a floating base's feet do not rest level.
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
    option.disableflags |= (mujoco.mjtDisableBit.mjDSBL_LIMIT
                            | mujoco.mjtDisableBit.mjDSBL_EQUALITY)
    if robot.legs.size:
        _floor(spec, model, friction)
    else:
        option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return spec


class MujocoDescription:
    """A description on MuJoCo, stepped with the springs' displacements held.

    State: the model's coordinates ``q`` (the description's non-fixed joints, by name; a
    floating base's base joints) [rad or m] and rates ``q_dot``; the motor displacements ``d``
    [rad], shape (m,), one per spring. A floating base's legs move on their own, held by the
    floor (module docstring): :meth:`joints` are all the plant's joints.

    Parameters
    ----------
    model : DescriptionModel
        A description model.
    friction : float
        A floating base's friction coefficient of the feet on the floor, > 0 (the
        description's ``<softleg:floor friction>`` instead where it gives one).

    Raises
    ------
    ParameterError
        If ``friction`` is not a positive number, or a floating base's feet do not rest level.
    """

    def __init__(self, model: DescriptionModel, *, friction: float = FOOT_FRICTION) -> None:
        if isinstance(friction, bool) or not isinstance(friction, (int, float)) \
                or not math.isfinite(friction) or friction <= 0.0:
            raise ParameterError(f'friction must be a finite number > 0, got {friction!r}')
        robot = model.robot
        self.description = model
        self.floating = bool(robot.legs.size)
        """Whether the base stands on its feet (a floor, contacts) rather than being fixed."""
        self.model = description_spec(model, friction=friction).compile()   # (not kept: an
        self.data = mujoco.MjData(self.model)                               # MjSpec's no copy)
        m = self.model
        welded = set(welded_joints(model)) if self.floating else set()
        self._kept = np.array([i for i, j in enumerate(robot.joints) if j.name not in welded],
                              dtype=int)
        """Indices (into the description's joints) of the plant's joints."""
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, robot.joints[i].name)
               for i in self._kept]
        self._joint_qpos = m.jnt_qposadr[ids].astype(int)
        self._joint_dof = m.jnt_dofadr[ids].astype(int)
        where = {int(i): k for k, i in enumerate(self._kept)}
        self._qpos = self._joint_qpos[[where[int(i)] for i in robot.base]]
        self._dof = self._joint_dof[[where[int(i)] for i in robot.base]]
        self._tendons = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON,
                                                    f'{TENDON_PREFIX}{s.name}')
                                  for s in robot.springs])
        self._reference = robot.reference.copy()
        self._stiffness = robot.stiffness.copy()
        self._c = robot.spring_matrix[:, self._kept].copy()
        self._lower = np.array([robot.joints[i].lower for i in self._kept])
        self._upper = np.array([robot.joints[i].upper for i in self._kept])
        self._timestep = m.opt.timestep
        self.feet = tuple(robot.model.body(b).name for b in robot.feet)
        """The foot links standing on the floor (none for a fixed base)."""
        self._feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f'{FOOT_PREFIX}{f}')
                      for f in self.feet]
        self._slot_of = [-1] * m.ngeom
        """Per geom, its foot's index in :attr:`feet` (-1: not a foot)."""
        for i, g in enumerate(self._feet):
            self._slot_of[g] = i
        base_bodies = [m.jnt_bodyid[m.dof_jntid[d]] for d in self._dof]
        self.base_link = m.body(int(max(base_bodies))).name if self.floating else None
        """The link the base joints move (the deepest body on them; None for a fixed base)."""
        self._base_body = int(max(base_bodies)) if self.floating else -1
        self._lengthspring = m.tendon_lengthspring
        """The model's ``tendon_lengthspring`` (ntendon, 2) [rad], a view kept: the bindings
        make a new one per attribute read."""
        self.motor = np.zeros(len(robot.springs))
        """Motor displacements ``d`` [rad] in force, shape (m,)."""
        self.set_motor(self.motor)
        self._push = (0.0, 0.0, 0.0, 0.0)   # (start [s], end [s], F_x [N], F_z [N])
        self.integrator = 'rk4'
        """``'rk4'`` (MuJoCo's RK4), or ``'euler'`` (semi-implicit Euler: :meth:`use_euler`)."""

    def __repr__(self) -> str:
        return f'MujocoDescription({self.description!r})'

    def set_push(self, start: float, end: float, force_x: float, force_z: float) -> None:
        """Push a floating base's base link with ``(force_x, 0, force_z)`` [N] (world axes).

        Over the RK4 steps whose midpoint lies in ``[start, end)`` [s] of simulated time, at the
        base link's centre of mass (MuJoCo's ``xfrc_applied``), as the quadruped's body is
        pushed; ``end <= start``: no push.
        """
        self._push = (float(start), float(end), float(force_x), float(force_z))

    def use_euler(self) -> None:
        """Step a fixed base by MuJoCo's semi-implicit Euler (``mj_Euler``) from now on.

        Raises
        ------
        ParameterError
            For a floating base (its contacts keep RK4).
        """
        if self.floating:
            raise ParameterError('a floating base steps by RK4 (its contacts)')
        self.model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        self.integrator = 'euler'

    def set_spring_damping(self, damping: float) -> None:
        """Viscous damping ``c_v`` [N m s/rad] >= 0 on every spring angle, from the next step."""
        self.model.tendon_damping[self._tendons] = damping

    def set_motor(self, displacement: Sequence[float]) -> None:
        """Hold the motor displacements ``d`` [rad], shape (m,): spring lengths ``q0 + d``."""
        self.motor = np.array(displacement, dtype=float)
        self._lengthspring[self._tendons] = (self._reference + self.motor)[:, None]

    def reset(self, q: Sequence[float], q_dot: Sequence[float]) -> None:
        """Set the state ``q`` [rad or m], ``q_dot`` (n,) at time 0 (the motor held).

        A floating base's legs start where the model pins the feet (its
        :meth:`~softleg_control.models.description.DescriptionModel.joint_state`).

        Raises
        ------
        StateError
            If no leg configuration pins the feet at the base pose ``q``.
        """
        data = self.data
        mujoco.mj_resetData(self.model, data)
        joints, rates = self.description.joint_state(q, q_dot)
        data.qpos[self._joint_qpos] = joints[self._kept]
        data.qvel[self._joint_dof] = rates[self._kept]
        mujoco.mj_forward(self.model, data)

    @property
    def q(self) -> np.ndarray:
        """Coordinates [rad or m], shape (n,)."""
        return self.data.qpos[self._qpos].copy()

    @property
    def q_dot(self) -> np.ndarray:
        """Rates [rad/s or m/s], shape (n,)."""
        return self.data.qvel[self._dof].copy()

    def joints(self) -> np.ndarray:
        """Positions [rad or m] of the plant's joints (the description's but the welded ones)."""
        return self.data.qpos[self._joint_qpos].copy()

    def joint_limits(self) -> list[str]:
        """The plant's joints at or beyond a position limit, as ``name = value`` texts."""
        x = self.joints()
        inside = (self._lower < x) & (x < self._upper)
        if inside.all():
            return []
        out = np.flatnonzero(~inside)
        joints = self.description.robot.joints
        return [f'{joints[self._kept[i]].name} = {x[i]!r}' for i in out]

    def advance(self, h: float, n: int) -> None:
        """Integrate ``n`` MuJoCo steps of length ``h`` [s] (:attr:`integrator`), the motor held.

        ``mj_step`` without its checks (which would reset a blown-up state instead of letting
        the simulation end the run). RK4: the data end at the forward dynamics of the new
        state (the feet's forces are the new state's, no second forward to read them): the
        forward dynamics from the velocity stage on (the motor shifts the springs' lengths,
        passive forces), then per step ``mj_RungeKutta`` and ``mj_forward`` of its end. Euler
        (a fixed base, whose positions and rates alone are read): per step ``mj_forward`` and
        ``mj_Euler``, one force evaluation each.

        Raises
        ------
        ParameterError
            If a floating base's step is not in ``(0, MAX_TIMESTEP]`` (the friction damping of
            the contacts, :data:`~softleg_sim.engines.mujoco.MAX_TIMESTEP`).
        """
        if h != self._timestep:
            if self.floating and not 0.0 < h <= MAX_TIMESTEP:
                raise ParameterError(f'a floating base\'s step must be in (0, {MAX_TIMESTEP!r}] '
                                     f's (the friction damping of the contacts), got {h!r}')
            self.model.opt.timestep = self._timestep = h
        model, data = self.model, self.data
        forward = mujoco.mj_forward
        if self.integrator == 'euler':   # a fixed base: no push, no forces read after a step
            euler = mujoco.mj_Euler
            for _ in range(n):
                forward(model, data)
                euler(model, data)
            return
        runge_kutta = mujoco.mj_RungeKutta
        start, end, force_x, force_z = self._push
        pushing = end > start and data.time + n * h > start and data.time < end
        if pushing:
            force = data.xfrc_applied[self._base_body]
            force[0], force[2] = self._pushed(h, force_x, force_z)
        mujoco.mj_forwardSkip(model, data, mujoco.mjtStage.mjSTAGE_POS, 1)
        for _ in range(n):
            runge_kutta(model, data, 4)
            if pushing:
                force[0], force[2] = self._pushed(h, force_x, force_z)
            forward(model, data)

    def _pushed(self, h: float, force_x: float, force_z: float) -> tuple[float, float]:
        """The push's force ``(F_x, F_z)`` [N] over the step of length ``h`` from now."""
        start, end, _, _ = self._push
        middle = self.data.time + 0.5 * h
        return (force_x, force_z) if start <= middle < end else (0.0, 0.0)

    def spring_angles(self) -> tuple[np.ndarray, np.ndarray]:
        """Spring angles ``y = C q`` [rad] and rates ``C q_dot`` [rad/s], each shape (m,)."""
        data = self.data
        return self._c @ data.qpos[self._joint_qpos], self._c @ data.qvel[self._joint_dof]

    def spring_torque(self, y: np.ndarray) -> np.ndarray:
        """Spring torques ``k (q0 + d - y)`` [N m] at spring angles ``y``, shape (m,)."""
        return self._stiffness * (self._reference + self.motor - y)

    def odometry(self) -> tuple[float, ...]:
        """The base link's pose and twist as on ``/body/odometry`` (13,) (floating base).

        Position [m] (3), orientation quaternion ``(x, y, z, w)`` (4), linear [m/s] (3) and
        angular [rad/s] (3) velocity in the base link's frame (``mj_objectVelocity`` of its
        frame, local),
        as ``nav_msgs/Odometry`` carries them (frames ``odom`` -> the base link).
        """
        data, b = self.data, self._base_body
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_XBODY, b, velocity, 1)
        w, x, y, z = data.xquat[b].tolist()
        return (*data.xpos[b].tolist(), x, y, z, w, *velocity[3:].tolist(),
                *velocity[:3].tolist())

    def foot_values(self) -> list[float]:
        """Per foot the floor's force ``(F_x, F_y, F_z)`` [N] and its centre ``(x, y, z)`` [m].

        In the world, flat (6 feet,); the forces by
        :func:`~softleg_sim.engines.mujoco.contact_forces`.
        """
        forces = contact_forces(self.data, self._slot_of, len(self._feet))
        xpos = self.data.geom_xpos
        return [v for i, g in enumerate(self._feet)
                for v in (*forces[3 * i:3 * i + 3], *xpos[g].tolist())]

    def energy(self) -> float:
        """Mechanical energy [J] of the current state (``mj_energyPos``, ``mj_energyVel``).

        Kinetic, gravity (zero at the world's z = 0) and the springs at the motor positions;
        not the contacts' deformation.
        """
        model, data = self.model, self.data
        mujoco.mj_forward(model, data)
        mujoco.mj_energyPos(model, data)
        mujoco.mj_energyVel(model, data)
        return float(data.energy[0] + data.energy[1])

    def substeps(self, period: float, max_substep: float) -> int:
        """Equal RK4 steps per control period [s], none longer than ``max_substep`` [s]."""
        return max(1, math.ceil(period / max_substep - 1e-9))
