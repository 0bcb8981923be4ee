"""MuJoCo engines: the soft leg in minimal coordinates and the planar quadruped in contact.

Both robots are generated as MJCF from their parameters (``<compiler angle="radian"/>``, z up,
the sagittal plane x-z, every hinge about the y axis) and stepped headless with MuJoCo's RK4.

The leg (``docs/MODEL.md`` sections 1, 2, 8). A foot hinge ``qf`` and a knee hinge ``qk`` (the
upper link relative to the lower one), so the absolute link angles are ``x1 = qf`` and
``x2 = qf + qk``: a rotation by ``x`` about +y tilts a link from the vertical towards +x, as
``p = b (sin x, cos x)``. The body is a point mass ``m`` in a joint-less child of the upper link
at the hip (no rotational inertia: the pole keeps it upright). The series springs act on the
ABSOLUTE link angles: fixed tendons ``x1 = qf`` and ``x2 = qf + qk`` with stiffness ``k`` and
spring length ``x_rest = (phi0/2, -phi0/2)``; the motor displacement ``d`` enters through an
actuator on each tendon of gain ``k`` (force ``k d``), so the joint torque is
``k (d - (x - x_rest))`` as in :mod:`softleg_sim.engines.native`. The actuator's activation is
the motor position: ``dyntype="filter"`` (``d_dot = (c - d) / tau_m``, integrated by RK4 with
the joints) for a motor lag, none (``d = c``) for an ideal motor. Springs written as position
actuators drop out of ``mjData.energy``; as tendons they stay in it (at ``d = 0``; the
``-k d (x - x_rest) + k/2 d^2`` of the displacement is added here). Minimal coordinates matter:
an equality-constraint foot pin is a soft constraint that dissipates the swing's energy; these
conserve it.

Effects (:class:`~softleg_sim.engines.native.PlantEffects`): link masses at the midpoints and
inertias (the leg's ``link_mass``, ``link_inertia`` plus the extras, as
:meth:`softleg_control.models.leg.LegBody.of`), viscous damping on the absolute angles (tendon
damping), the push (a force on the body's centre held over each substep whose midpoint lies in
the push window), the motor lag, and Coulomb friction as MuJoCo's tendon ``frictionloss`` (a
constraint: exact Coulomb, not the native ``tanh`` smoothing). The motor rate limit clips the
filter's command once per substep (``c_eff = d + clip(c - d, +-limit tau_m)``, exact while the
limit is not reached). MuJoCo refuses bodies without mass: a massless link gets
:data:`MIN_LINK_MASS` and :data:`MIN_LINK_INERTIA` (relative effect ~1e-10).

The quadruped (section 9): the body on a slide x, a slide z and a pitch hinge about -y (``psi``
positive nose-up), the hips at ``+-a`` along its axis; each leg a hip hinge (the upper link
relative to the body, so ``q_hip = y2``, the upper spring angle) and a knee hinge (the lower
link relative to the upper one, ``q_knee = y1 - y2``); the springs are tendons on ``y2 = q_hip``
and ``y1 = q_hip + q_knee``. The feet are spheres of radius :data:`FOOT_RADIUS` and mass
``foot_mass`` at the link ends, in frictional contact with a floor plane one radius below the
model's ground, so the foot centres (the model's foot points) rest at height 0. A pinned foot
does not move, so its mass does not change the model's equilibrium or modes; it gives the
contact its inertia (MuJoCo's contact softness is mass-normalized: a foot of mass ``m_f``
loaded by ``F`` sinks ``r = (F / m_f + g) (1 - d) timeconst^2`` with impedance
``d = CONTACT_IMPEDANCE`` and time constant ``CONTACT_TIMECONST``: a few micrometres for the
default quadruped). A spherical foot rolls with its link (its centre moves ``rho dx1``), hence
the small radius.

Foot slip. Each foot meets the floor through an explicit contact pair with an elliptic friction
cone. MuJoCo's friction dimensions have no position term: the solver sets the contact point's
tangential acceleration ``J qacc = -b v_t`` and leaves out the velocity-product term ``J_dot
q_dot`` (the legs' rotation, ``|x_dot|^2 b sin x1``, which does not average to zero), so a foot
creeps at ``v_t = (J_dot q_dot)_t / b``, with ``b = 2 / timeconst`` from ``solref``. The NoSlip
solver, ``impratio`` and the cone type do not change it (they act on the regularization, not on
this term). The pair's ``solreffriction`` gives the friction dimensions their own, larger
damping :data:`CONTACT_FRICTION_DAMPING` (the most an RK4 step of :data:`MAX_TIMESTEP` keeps
stable, ``b h < 2.785``), which divides the creep by as much.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from softleg_control.errors import ParameterError
from softleg_control.extras import require
from softleg_control.models.leg import LINK_CENTRE, LegParameters
from softleg_control.models.quadruped import LEG_NAMES, LEG_SIDES, QuadrupedParameters
from softleg_sim.engines.native import PlantEffects

mujoco = require('mujoco', 'the MuJoCo engine')

__all__ = ['MIN_LINK_MASS', 'MIN_LINK_INERTIA', 'FOOT_RADIUS', 'CONTACT_TIMECONST',
           'CONTACT_IMPEDANCE', 'CONTACT_FRICTION_DAMPING', 'MAX_TIMESTEP', 'FLOOR_PRELOAD',
           'leg_mjcf', 'foot_contact',
           'contact_forces', 'quadruped_mjcf', 'MujocoLeg', 'MujocoQuadruped', 'QuadrupedState']

MIN_LINK_MASS = 1e-10
"""Mass [kg] given to a massless link (MuJoCo needs mass on every moving body)."""

MIN_LINK_INERTIA = 1e-12
"""Inertia [kg m^2] given to a link without inertia."""

FOOT_RADIUS = 0.001
"""Radius of the quadruped's spherical feet [m]."""

CONTACT_TIMECONST = 0.002
"""Time constant of the foot contacts [s] (MuJoCo ``solref[0]``; at least two 1 ms steps)."""

CONTACT_IMPEDANCE = 0.9999
"""Constant impedance ``d`` of the foot contacts (MuJoCo's largest; ``solimp[0:2]``)."""

CONTACT_FRICTION_DAMPING = 2500.0
"""Damping ``b`` [1/s] of the foot contacts' friction dimensions (``solreffriction="-1 -b"``).

The tangential velocity of a contact point decays as ``exp(-b t)``; the creep is inversely
proportional to it (module docstring)."""

MAX_TIMESTEP = 1e-3
"""Longest quadruped step [s]: RK4 on the friction's ``exp(-b t)`` needs ``b h < 2.785``."""

FLOOR_PRELOAD = 1e-7
"""Height [m] of the floor above the model's ground: feet placed at height 0 start in contact.

Without it a foot at exactly zero distance is (by rounding) sometimes not in contact in the first
step, and the spring-loaded light foot is flung into the floor."""


_VELOCITY_STAGE = mujoco.mjtStage.mjSTAGE_VEL
"""Where :meth:`MujocoQuadruped.advance` resumes the forward dynamics of a new command."""


def _spring_angles(joints: list[float]) -> tuple[float, ...]:
    """Spring angles ``(y1, y2) = (q_hip + q_knee, q_hip)`` [rad] per leg of the quadruped.

    ``joints`` is its ``qpos`` (or ``qvel``, for the rates): the body's three, then ``(hip,
    knee)`` per leg.
    """
    hip, knee = joints[3::2], joints[4::2]
    return (hip[0] + knee[0], hip[0], hip[1] + knee[1], hip[1], hip[2] + knee[2], hip[2],
            hip[3] + knee[3], hip[3])


def _number(value: float) -> str:
    return repr(float(value))


def _inertial(mass: float, inertia: float, z: float) -> str:
    """An ``<inertial>`` of a link along its z axis: ``mass`` [kg], ``inertia`` [kg m^2]."""
    mass = max(mass, MIN_LINK_MASS)
    inertia = max(inertia, MIN_LINK_INERTIA)
    return (f'<inertial pos="0 0 {_number(z)}" mass="{_number(mass)}" '
            f'diaginertia="{_number(inertia)} {_number(inertia)} {_number(inertia)}"/>')


def _motor_actuators(tendons: Sequence[str], stiffness: float, effects: PlantEffects) -> str:
    """One actuator of gain ``k`` per spring tendon: the motor displacement ``d``."""
    lag = effects.motor_time_constant
    dynamics = f' dyntype="filter" dynprm="{_number(lag)}"' if lag else ''
    return ''.join(f'<general name="motor_{t}" tendon="{t}" gainprm="{_number(stiffness)}"'
                   f'{dynamics}/>' for t in tendons)


def _spring_tendon(name: str, joints: Sequence[str], leg: LegParameters, rest: float,
                   effects: PlantEffects) -> str:
    coefs = ''.join(f'<joint joint="{j}" coef="1"/>' for j in joints)
    return (f'<fixed name="{name}" stiffness="{_number(leg.stiffness)}" '
            f'springlength="{_number(rest)}" damping="{_number(effects.damping)}" '
            f'frictionloss="{_number(effects.coulomb_friction)}">{coefs}</fixed>')


def leg_mjcf(leg: LegParameters, effects: PlantEffects, timestep: float = 1e-3) -> str:
    """MJCF of the single leg in minimal coordinates (module docstring).

    Parameters
    ----------
    leg : LegParameters
        The leg.
    effects : PlantEffects
        Link masses and inertias, damping, friction, motor lag.
    timestep : float
        MuJoCo time step [s] (the stepping class sets it per call).
    """
    b = leg.link_length
    c = LINK_CENTRE * b
    half = 0.5 * leg.rest_knee_bend
    lower = _inertial(leg.link_mass + effects.lower_link_mass,
                      leg.link_inertia + effects.lower_link_inertia, c)
    upper = _inertial(leg.link_mass + effects.upper_link_mass,
                      leg.link_inertia + effects.upper_link_inertia, c)
    return (
        '<mujoco model="softleg_leg"><compiler angle="radian"/>'
        f'<option timestep="{_number(timestep)}" gravity="0 0 {_number(-leg.gravity)}" '
        'integrator="RK4"><flag energy="enable"/></option>'
        '<worldbody><body name="lower">'
        '<joint name="foot" type="hinge" axis="0 1 0"/>' + lower
        + f'<body name="upper" pos="0 0 {_number(b)}">'
        '<joint name="knee" type="hinge" axis="0 1 0"/>' + upper
        + f'<body name="body" pos="0 0 {_number(b)}">'
        f'<inertial pos="0 0 0" mass="{_number(leg.mass)}" diaginertia="0 0 0"/>'
        '</body></body></body></worldbody><tendon>'
        + _spring_tendon('spring1', ['foot'], leg, half, effects)
        + _spring_tendon('spring2', ['foot', 'knee'], leg, -half, effects)
        + '</tendon><actuator>'
        + _motor_actuators(['spring1', 'spring2'], leg.stiffness, effects)
        + '</actuator></mujoco>')


class MujocoLeg:
    """The leg on MuJoCo, with the interface of :class:`~softleg_sim.engines.native.JointPlant`.

    States are ``(x1, x2, x1_dot, x2_dot, d1, d2, dissipated)`` (absolute link angles [rad],
    rates [rad/s], motor positions [rad], dissipated work [J]). The dissipated work is the
    trapezoidal integral of the damping and friction power ``c_v |x_dot|^2 + F_c |x_dot|``
    over each substep (error O(h^2), unlike the native plant's RK4 quadrature).

    Parameters
    ----------
    leg : LegParameters
        The leg.
    effects : PlantEffects
        Plant effects (module docstring for how each one is modelled).
    """

    def __init__(self, leg: LegParameters, effects: PlantEffects | None = None) -> None:
        self.leg = leg
        self.effects = effects if effects is not None else PlantEffects()
        half = 0.5 * leg.rest_knee_bend
        self.rest = (half, -half)
        """Joint angles ``x_rest = (phi0/2, -phi0/2)`` [rad] at which the springs are at rest."""
        self.mjcf = leg_mjcf(leg, self.effects)
        """The generated MJCF text."""
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        self._lag = self.effects.motor_time_constant

    def __repr__(self) -> str:
        return f'MujocoLeg({self.leg!r}, {self.effects!r})'

    # ----------------------------------------------------------------- state exchange

    def _load(self, data, x1, x2, v1, v2, d1, d2) -> None:
        data.qpos[0], data.qpos[1] = x1, x2 - x1
        data.qvel[0], data.qvel[1] = v1, v2 - v1
        if self._lag:
            data.act[0], data.act[1] = d1, d2
        else:
            data.ctrl[0], data.ctrl[1] = d1, d2

    def _forward(self, x1, x2, v1=0.0, v2=0.0, d1=0.0, d2=0.0):
        data = self._scratch
        self._load(data, x1, x2, v1, v2, d1, d2)
        data.ctrl[:] = (d1, d2)
        data.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, data)
        return data

    # ----------------------------------------------------------------- energy

    def mass_matrix(self, x1: float, x2: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Mass matrix ``M(x)`` [kg m^2] in the absolute angles, from MuJoCo's ``M_q``.

        With ``q = (qf, qk) = (x1, x2 - x1)``: ``M_x = T^T M_q T``, ``T = [[1, 0], [-1, 1]]``.
        """
        data = self._forward(x1, x2)
        dense = np.zeros((2, 2))
        mujoco.mj_fullM(self.model, data, dense)
        t = np.array([[1.0, 0.0], [-1.0, 1.0]])
        m = t.T @ dense @ t
        return (float(m[0, 0]), float(m[0, 1])), (float(m[1, 0]), float(m[1, 1]))

    def kinetic_energy(self, x1: float, x2: float, x1_dot: float, x2_dot: float) -> float:
        """Kinetic energy [J] (MuJoCo's ``mjData.energy[1]``)."""
        return float(self._forward(x1, x2, x1_dot, x2_dot).energy[1])

    def potential(self, x1: float, x2: float, d1: float = 0.0, d2: float = 0.0) -> float:
        """Gravity plus spring potential ``V(x, delta)`` [J] (zero gravity at foot height).

        MuJoCo's ``mjData.energy[0]`` (gravity, tendon springs at ``d = 0``) plus
        ``sum_i k (d_i^2 / 2 - d_i (x_i - x_rest_i))``.
        """
        k = self.leg.stiffness
        shift = sum(k * (0.5 * d * d - d * (x - r))
                    for x, d, r in zip((x1, x2), (d1, d2), self.rest, strict=True))
        return float(self._forward(x1, x2).energy[0]) + shift

    def energy(self, x1: float, x2: float, x1_dot: float, x2_dot: float,
               d1: float = 0.0, d2: float = 0.0) -> float:
        """Total mechanical energy ``T + V`` [J] at joint state and motor displacements."""
        return self.kinetic_energy(x1, x2, x1_dot, x2_dot) + self.potential(x1, x2, d1, d2)

    def spring_torque(self, x1: float, x2: float, d1: float, d2: float) -> tuple[float, float]:
        """Joint torques of the springs ``k (delta - (x - x_rest))`` [N m]."""
        k = self.leg.stiffness
        return k * (d1 - (x1 - self.rest[0])), k * (d2 - (x2 - self.rest[1]))

    # ----------------------------------------------------------------- dynamics

    def rates(self, pushed: bool, x1: float, x2: float, v1: float, v2: float,
              d1: float, d2: float, c1: float, c2: float):
        """Time derivatives of the plant state, from ``mj_forward``.

        Same parameters and returns as :meth:`JointPlant.rates
        <softleg_sim.engines.native.JointPlant.rates>`: ``(x1_ddot, x2_ddot)`` [rad/s^2], the
        motor speeds [rad/s] and the dissipated power [W].
        """
        data = self._scratch
        self._load(data, x1, x2, v1, v2, d1, d2)
        if self._lag:
            data.ctrl[:] = self._effective_command(c1, c2, d1, d2)
        self._push(data, pushed)
        mujoco.mj_forward(self.model, data)
        a1 = float(data.qacc[0])
        w1, w2 = (float(v) for v in data.act_dot) if self._lag else (0.0, 0.0)
        return a1, a1 + float(data.qacc[1]), w1, w2, self._power(v1, v2)

    def _power(self, v1: float, v2: float) -> float:
        e = self.effects
        return e.damping * (v1 * v1 + v2 * v2) + e.coulomb_friction * (abs(v1) + abs(v2))

    def _effective_command(self, c1: float, c2: float, d1: float, d2: float):
        limit = self.effects.motor_rate_limit
        if not limit:
            return c1, c2
        step = limit * self._lag
        return (d1 + min(max(c1 - d1, -step), step), d2 + min(max(c2 - d2, -step), step))

    def _push(self, data, pushed: bool) -> None:
        e = self.effects
        data.xfrc_applied[3, 0] = e.push_force_x if pushed else 0.0
        data.xfrc_applied[3, 2] = e.push_force_y if pushed else 0.0

    def substeps(self, period: float, max_substep: float) -> int:
        """Number of equal RK4 substeps per control period [s] (as the native plant)."""
        n = math.ceil(period / max_substep - 1e-9)
        if self._lag:
            n = max(n, math.ceil(period / self._lag - 1e-9))
        return max(n, 1)

    def advance(self, t: float, state: tuple, command: tuple[float, float], h: float, n: int,
                check=None) -> tuple:
        """Integrate ``n`` MuJoCo RK4 steps of length ``h`` [s] from ``t`` [s], command held.

        Same arguments and result as :meth:`JointPlant.advance
        <softleg_sim.engines.native.JointPlant.advance>`: ``state`` is ``(x1, x2, x1_dot,
        x2_dot, d1, d2, dissipated)``; with an ideal motor the motor positions are set to the
        command; ``check(x1, x2)`` is called after every substep.
        """
        model, data = self.model, self.data
        c1, c2 = command
        x1, x2, v1, v2, d1, d2, w = state
        if not self._lag:
            d1, d2 = c1, c2
        self._load(data, x1, x2, v1, v2, d1, d2)
        model.opt.timestep = h
        e = self.effects
        power = self._power(v1, v2)
        for i in range(n):
            tm = t + (i + 0.5) * h
            self._push(data, e.push_time <= tm < e.push_end)
            if self._lag:
                data.ctrl[:] = self._effective_command(c1, c2, data.act[0], data.act[1])
            mujoco.mj_step(model, data)
            v1 = float(data.qvel[0])
            v2 = v1 + float(data.qvel[1])
            end_power = self._power(v1, v2)
            w += 0.5 * h * (power + end_power)
            power = end_power
            if check is not None:
                x1 = float(data.qpos[0])
                check(x1, x1 + float(data.qpos[1]))
        x1 = float(data.qpos[0])
        x2 = x1 + float(data.qpos[1])
        if self._lag:
            d1, d2 = float(data.act[0]), float(data.act[1])
        return x1, x2, v1, v2, d1, d2, w


# ===================================================================== the quadruped


def foot_contact(friction: float) -> dict[str, int | tuple[float, ...]]:
    """The parameters of a foot's contact pair with the floor (module docstring: foot slip).

    ``condim`` 3 (sliding friction ``friction`` > 0, the torsional and rolling coefficients
    MuJoCo's defaults), ``solref`` of :data:`CONTACT_TIMECONST`, ``solimp`` of
    :data:`CONTACT_IMPEDANCE`, ``solreffriction`` of :data:`CONTACT_FRICTION_DAMPING`: the
    attributes of an MJCF ``<pair>`` (and of :meth:`mujoco.MjSpec.add_pair`).
    """
    return {'condim': 3,
            'friction': (friction, friction, 0.005, 0.0001, 0.0001),
            'solref': (CONTACT_TIMECONST, 1.0),
            'solimp': (CONTACT_IMPEDANCE, CONTACT_IMPEDANCE, 0.001, 0.5, 2.0),
            'solreffriction': (-1.0, -CONTACT_FRICTION_DAMPING)}


def contact_forces(data: mujoco.MjData, slot_of: Sequence[int], count: int) -> list[float]:
    """The floor's force on each foot in the world ``(F_x, F_y, F_z)`` [N], flat (3 count,).

    ``slot_of[g]`` is the foot index of geom ``g`` (-1: not a foot). With elliptic cones
    ``efc_force[efc_address:+3]`` is a contact's force in its frame (normal, tangent 1, tangent
    2, as ``mj_contactForce`` returns it), on ``geom2`` (the foot) from ``geom1`` (the floor);
    the frame's rows are those axes in the world, so the world force is ``sum_i f_i
    frame_i``. A foot in the air has zero force.
    """
    forces = [0.0] * (3 * count)
    if data.ncon:
        contact = data.contact
        efc = data.efc_force.tolist()
        for a, f, g in zip(contact.efc_address.tolist(), contact.frame.tolist(),
                           contact.geom2.tolist(), strict=True):
            i = slot_of[g]
            if i < 0:
                continue
            normal, t1, t2 = efc[a], efc[a + 1], efc[a + 2]
            forces[3 * i] = normal * f[0] + t1 * f[3] + t2 * f[6]
            forces[3 * i + 1] = normal * f[1] + t1 * f[4] + t2 * f[7]
            forces[3 * i + 2] = normal * f[2] + t1 * f[5] + t2 * f[8]
    return forces


def quadruped_mjcf(params: QuadrupedParameters, effects: PlantEffects, *,
                   foot_mass: float = 0.01, friction: float = 1.0,
                   timestep: float = 1e-3) -> str:
    """MJCF of the planar quadruped in contact with the floor (module docstring).

    Parameters
    ----------
    params : QuadrupedParameters
        The quadruped.
    effects : PlantEffects
        Link masses and inertias, damping, friction, motor lag of every leg.
    foot_mass : float
        Mass of each foot sphere [kg], > 0.
    friction : float
        Sliding friction coefficient of the feet on the floor, > 0.
    timestep : float
        MuJoCo time step [s].
    """
    leg = params.leg
    b = leg.link_length
    c = LINK_CENTRE * b
    half = 0.5 * leg.rest_knee_bend
    lower = _inertial(leg.link_mass + effects.lower_link_mass,
                      leg.link_inertia + effects.lower_link_inertia, -c)
    upper = _inertial(leg.link_mass + effects.upper_link_mass,
                      leg.link_inertia + effects.upper_link_inertia, -c)
    contact = ' '.join(f'{key}="{value}"' if isinstance(value, int) else
                       f'{key}="{" ".join(_number(v) for v in value)}"'
                       for key, value in foot_contact(friction).items())
    legs, tendons, pairs = [], [], []
    for name, side in zip(LEG_NAMES, LEG_SIDES, strict=True):
        lateral = 0.1 if name.endswith('left') else -0.1
        legs.append(
            f'<body name="{name}_upper" pos="{_number(side * params.hip_offset)} '
            f'{_number(lateral)} 0"><joint name="{name}_hip" type="hinge" axis="0 1 0"/>'
            + upper + f'<body name="{name}_lower" pos="0 0 {_number(-b)}">'
            f'<joint name="{name}_knee" type="hinge" axis="0 1 0"/>' + lower
            + f'<geom name="{name}_foot" type="sphere" size="{_number(FOOT_RADIUS)}" '
            f'pos="0 0 {_number(-b)}" mass="{_number(foot_mass)}"/></body></body>')
        pairs.append(f'<pair geom1="floor" geom2="{name}_foot" {contact}/>')
        tendons.append(_spring_tendon(f'{name}_spring1', [f'{name}_hip', f'{name}_knee'], leg,
                                      half, effects))
        tendons.append(_spring_tendon(f'{name}_spring2', [f'{name}_hip'], leg, -half,
                                      effects))
    names = [f'{name}_spring{i}' for name in LEG_NAMES for i in (1, 2)]
    return (
        '<mujoco model="softleg_quadruped"><compiler angle="radian"/>'
        f'<option timestep="{_number(timestep)}" gravity="0 0 {_number(-leg.gravity)}" '
        'integrator="RK4" cone="elliptic"/>'
        '<default><geom contype="0" conaffinity="0"/></default>'
        '<worldbody>'
        f'<geom name="floor" type="plane" size="0 0 1" '
        f'pos="0 0 {_number(FLOOR_PRELOAD - FOOT_RADIUS)}"/>'
        '<body name="body">'
        '<joint name="x" type="slide" axis="1 0 0"/>'
        '<joint name="z" type="slide" axis="0 0 1"/>'
        '<joint name="psi" type="hinge" axis="0 -1 0"/>'
        f'<inertial pos="0 0 0" mass="{_number(params.body_mass)}" '
        f'diaginertia="{_number(params.pitch_inertia)} {_number(params.pitch_inertia)} '
        f'{_number(params.pitch_inertia)}"/>'
        + ''.join(legs) + '</body></worldbody><contact>' + ''.join(pairs) + '</contact>'
        '<tendon>' + ''.join(tendons) + '</tendon><actuator>'
        + _motor_actuators(names, leg.stiffness, effects) + '</actuator></mujoco>')


@dataclass(frozen=True, slots=True)
class QuadrupedState:
    """What the simulated quadruped reports at one instant, in plain floats.

    Attributes
    ----------
    time : float
        Simulated time [s].
    q, q_dot : tuple of float
        Body pose ``(x [m], z [m], psi [rad])`` and its rates [m/s, m/s, rad/s].
    y, y_dot : tuple of float
        Spring angles [rad] and rates [rad/s] of the eight joints.
    effort : tuple of float
        Spring joint torques ``k (d - (y - y_rest))`` [N m], (8,).
    foot_force : tuple of float
        Floor force on each foot ``(tangential forward [N], normal up [N])`` per leg in
        ``LEG_NAMES`` order, flat (8,); zero for a foot in the air.
    foot_position : tuple of float
        Foot centres ``(x, z)`` [m] per leg, flat (8,).
    """

    time: float
    q: tuple[float, float, float]
    q_dot: tuple[float, float, float]
    y: tuple[float, ...]
    y_dot: tuple[float, ...]
    effort: tuple[float, ...]
    foot_force: tuple[float, ...]
    foot_position: tuple[float, ...]


class MujocoQuadruped:
    """The planar quadruped on MuJoCo, stepped with a held eight-displacement command.

    Parameters
    ----------
    params : QuadrupedParameters
        The quadruped.
    effects : PlantEffects
        Plant effects of every leg (as for :class:`MujocoLeg`; the push acts on the body).
    foot_mass : float
        Mass of each foot [kg] (module docstring).
    friction : float
        Friction coefficient of the feet on the floor.

    Raises
    ------
    ParameterError
        If ``foot_mass`` or ``friction`` is not a positive number.
    """

    def __init__(self, params: QuadrupedParameters, effects: PlantEffects | None = None, *,
                 foot_mass: float = 0.01, friction: float = 1.0) -> None:
        for name, value in (('foot_mass', foot_mass), ('friction', friction)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0.0:
                raise ParameterError(f'{name} must be a finite number > 0, got {value!r}')
        self.params = params
        self.effects = effects if effects is not None else PlantEffects()
        self.mjcf = quadruped_mjcf(params, self.effects, foot_mass=foot_mass,
                                   friction=friction)
        """The generated MJCF text."""
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        self.data = mujoco.MjData(self.model)
        half = 0.5 * params.leg.rest_knee_bend
        self.rest = np.tile([half, -half], 4)
        """Spring angles [rad] at which the springs are at rest, shape (8,)."""
        self._rest = self.rest.tolist()
        e = self.effects
        self._lag = e.motor_time_constant
        self._rate_step = e.motor_rate_limit * self._lag
        """Largest motor move per substep [rad] (0: no rate limit)."""
        self._pushes = e.push_duration > 0.0 and bool(e.push_force_x or e.push_force_y)
        self._timestep = self.model.opt.timestep
        self._body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, 'body')
        self._feet = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f'{n}_foot')
                      for n in LEG_NAMES]
        self._slot_of = [-1] * self.model.ngeom
        """Per geom, its leg's index in ``LEG_NAMES`` (-1: the floor)."""
        for leg, geom in enumerate(self._feet):
            self._slot_of[geom] = leg
        self._stiffness = params.leg.stiffness
        self._command = np.zeros(8)

    def __repr__(self) -> str:
        return f'MujocoQuadruped({self.params!r}, {self.effects!r})'

    def reset(self, y: Sequence[float], q: Sequence[float], q_dot: Sequence[float] = (0, 0, 0),
              y_dot: Sequence[float] | None = None, command: Sequence[float] | None = None
              ) -> None:
        """Set the state: body pose ``q`` [m, m, rad], spring angles ``y`` [rad] (8,).

        Use :meth:`QuadrupedModel.to_joints
        <softleg_control.models.quadruped.QuadrupedModel.to_joints>` for the angles of a pose
        with the feet where the model pins them.

        Parameters
        ----------
        y, q : sequence of float
            Spring angles (8,) and body pose (3,).
        q_dot, y_dot : sequence of float
            Body rates (3,) and spring-angle rates (8,) (zero when omitted).
        command : sequence of float, optional
            Motor displacements [rad] (8,), also the motor positions; zero when omitted.
        """
        y = np.asarray(y, dtype=float)
        y_dot = np.zeros(8) if y_dot is None else np.asarray(y_dot, dtype=float)
        data = self.data
        mujoco.mj_resetData(self.model, data)
        data.qpos[:3] = q
        data.qvel[:3] = q_dot
        data.qpos[3::2], data.qpos[4::2] = y[1::2], y[0::2] - y[1::2]
        data.qvel[3::2], data.qvel[4::2] = y_dot[1::2], y_dot[0::2] - y_dot[1::2]
        self._command = np.zeros(8) if command is None else np.asarray(command, dtype=float)
        data.ctrl[:] = self._command
        if self._lag:
            data.act[:] = self._command
        mujoco.mj_forward(self.model, data)

    @property
    def time(self) -> float:
        """Simulated time [s] since :meth:`reset`."""
        return float(self.data.time)

    @property
    def motor(self) -> np.ndarray:
        """Motor positions [rad], shape (8,)."""
        return np.array(self.data.act if self._lag else self.data.ctrl)

    def advance(self, command: Sequence[float], h: float, n: int) -> None:
        """Integrate ``n`` RK4 steps of length ``h`` [s] with the displacements held [rad] (8,).

        The push of the effects acts on the body over the substeps whose midpoint lies in its
        window. Each step is ``mj_step``'s RK4 without its checks: the inputs' share of the
        forward dynamics (``mj_forwardSkip`` from the velocity stage: actuation, acceleration,
        constraints), ``mj_RungeKutta``, then ``mj_forward`` of the new state, which
        :meth:`state` reads (no second forward).

        Raises
        ------
        ParameterError
            If ``h`` is not in ``(0, MAX_TIMESTEP]``.
        """
        if not 0.0 < h <= MAX_TIMESTEP:
            raise ParameterError(f'quadruped step must be in (0, {MAX_TIMESTEP!r}] s (the '
                                 f'friction damping of the contacts), got {h!r}')
        model, data = self.model, self.data
        self._command = command = np.asarray(command, dtype=float)
        if h != self._timestep:
            model.opt.timestep = self._timestep = h
        limit = self._rate_step
        forward_skip, runge_kutta, forward = (mujoco.mj_forwardSkip, mujoco.mj_RungeKutta,
                                              mujoco.mj_forward)
        for _ in range(n):
            if self._pushes:
                self._push(data.time + 0.5 * h)
            if limit:
                data.ctrl[:] = data.act + np.clip(command - data.act, -limit, limit)
            else:
                data.ctrl[:] = command
            forward_skip(model, data, _VELOCITY_STAGE, 1)
            runge_kutta(model, data, 4)
            forward(model, data)

    def _push(self, tm: float) -> None:
        """The push on the body for a substep of midpoint ``tm`` [s] (its force or zero)."""
        e = self.effects
        pushed = e.push_time <= tm < e.push_end
        push = self.data.xfrc_applied[self._body]
        push[0] = e.push_force_x if pushed else 0.0
        push[2] = e.push_force_y if pushed else 0.0

    def take_state(self, other: MujocoQuadruped) -> None:
        """Continue from ``other``'s state: time, joints, motor positions (its command held)."""
        data, old = self.data, other.data
        data.qpos[:], data.qvel[:], data.time = old.qpos, old.qvel, old.time
        self._command = other._command.copy()
        data.ctrl[:] = self._command
        if data.act.size:
            data.act[:] = old.act if old.act.size else old.ctrl
        mujoco.mj_forward(self.model, data)

    def state(self) -> QuadrupedState:
        """The current :class:`QuadrupedState` (from the forward dynamics of the last step).

        The spring angles are ``y1 = q_hip + q_knee``, ``y2 = q_hip`` per leg; the foot forces
        the contacts' constraint forces (:func:`contact_forces`, their x and z).
        """
        data = self.data
        qpos, qvel = data.qpos.tolist(), data.qvel.tolist()
        motor = (data.act if self._lag else data.ctrl).tolist()
        y, y_dot = _spring_angles(qpos), _spring_angles(qvel)
        k, rest = self._stiffness, self._rest
        world = contact_forces(data, self._slot_of, 4)
        forces = [world[i] for leg in range(4) for i in (3 * leg, 3 * leg + 2)]
        xpos = data.geom_xpos.tolist()
        feet = []
        for g in self._feet:
            feet += (xpos[g][0], xpos[g][2])
        return QuadrupedState(
            data.time, tuple(qpos[:3]), tuple(qvel[:3]), y, y_dot,
            tuple([k * (d + r - v) for d, r, v in zip(motor, rest, y, strict=True)]),
            tuple(forces), tuple(feet))

    def energy(self) -> float:
        """Mechanical energy [J]: body, links, feet, gravity, springs at the motor positions.

        MuJoCo's ``mjData.energy`` (springs at ``d = 0``) plus ``sum k (d^2/2 - d (y -
        y_rest))``; the contacts' deformation energy is not counted. The energy is computed
        here (``mj_energyPos``, ``mj_energyVel`` on the last forward dynamics), not in every
        forward of every step: the model leaves MuJoCo's energy flag off.
        """
        model, data = self.model, self.data
        mujoco.mj_energyPos(model, data)
        mujoco.mj_energyVel(model, data)
        y = np.array(self.state().y)
        d = self.motor
        shift = self.params.leg.stiffness * np.sum(0.5 * d * d - d * (y - self.rest))
        return float(data.energy[0] + data.energy[1] + shift)
