"""The spatial soft quadruped: a 3D body on four legs of three series-elastic joints each (URDF).

An eBert-like quadruped (DLR's elastic quadruped; the numbers here are illustrative, not its
hardware's): a rigid box body on four legs, each of a hip abduction, a hip flexion and a knee
joint with a spring in series with a motor (12 springs, Gazebo's per-joint convention), the feet
pinned to the ground (``softleg:foot``); in simulation they stand on a floor whose contact the
description sets (``softleg:floor``). Axes as REP 103 (x forward, y left, z up). The body
floats on one URDF ``floating`` joint from the ground-fixed ``odom``::

    odom --base (floating)--> base_link

read by :mod:`softleg_control.models.description` as the coordinates ``base_x``, ``base_y``,
``base_z`` [m] (the body frame's origin from its rest position, the joint's origin at the rest
height :meth:`SpatialQuadrupedParameters.rest_height`) and ``base_roll``, ``base_pitch``,
``base_yaw`` [rad] (``R = Rz(yaw) Ry(pitch) Rx(roll)``). Gravity's potential is zero at the
ground, where the rest pose puts the feet.

Each leg, ``<leg>`` in :data:`LEG_NAMES`, hangs from its hip at ``(s_x a, s_y w, 0)`` of
``base_link`` (``s_x = +1`` front, ``-1`` hind; ``s_y = +1`` left, ``-1`` right)::

    base_link --<leg>_hip_abduction_joint (about +x)--> <leg>_hip_link
      --<leg>_hip_flexion_joint (about +y, at (0, s_y l, 0))--> <leg>_upper_link
      --<leg>_knee_joint (about +y, at (0, 0, -b))--> <leg>_lower_link
      --<leg>_foot_joint (fixed, at (0, 0, -b))--> <leg>_foot

Each leg link's frame sits at its upper joint with ``-z`` along the link. A positive flexion
angle ``h`` swings the upper link backwards (``Ry(h)`` takes ``(0, 0, -1)`` to ``(-sin h, 0,
-cos h)``). The springs are at rest at abduction 0, flexion ``s_x h0`` and knee ``-2 s_x h0``:
the foot right under its flexion joint, the front knees behind the hips and the hind knees in
front of theirs (``> <`` seen from the left), so the robot is mirror-symmetric fore and aft and
left and right. The knees are limited to one side of straight (front ``(-pi, 0)``, hind
``(0, pi)``): the straight leg, where the inverse kinematics is singular, is a limit.

Inertials: the body a uniform box (:attr:`SpatialQuadrupedParameters.body_size`), every leg link
a thin uniform rod (its inertia ``m L^2 / 12`` about the axes normal to it); the feet massless.
``/joint_states`` carries the twelve joint angles (the springs' names are their joints').
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from softleg_control.description.urdf import LINK_RADIUS, _Builder, _extension, _number
from softleg_control.errors import ParameterError

__all__ = ['LEG_NAMES', 'LEG_SIGNS', 'SpatialQuadrupedParameters', 'spatial_quadruped_urdf']

LEG_NAMES = ('front_left', 'front_right', 'hind_left', 'hind_right')
"""The legs, in the order of the description."""

LEG_SIGNS = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))
"""``(s_x, s_y)`` of each leg: front ``+1`` / hind ``-1``, left ``+1`` / right ``-1``."""

_FOOT_RADIUS = 0.02


@dataclass(frozen=True)
class SpatialQuadrupedParameters:
    """The spatial quadruped (module docstring); lengths [m], masses [kg], stiffness [N m/rad].

    Attributes
    ----------
    body_mass : float
        The body's mass [kg].
    body_size : tuple of float
        The body box's length, width, height [m] (its inertia: a uniform box).
    hip_offset : float
        ``a``: the hips' distance from the body's centre along x [m].
    hip_width : float
        ``w``: the abduction joints' distance from the body's centre along y [m].
    hip_length, hip_mass : float
        ``l``: the hip link, from the abduction to the flexion joint along y [m]; its mass [kg].
    link_length : float
        ``b``: the upper and the lower link's length [m].
    upper_mass, lower_mass : float
        The upper and the lower link's mass [kg].
    abduction_stiffness, flexion_stiffness, knee_stiffness : float
        The springs' stiffness [N m/rad].
    rest_flexion : float
        ``h0``: the front flexion springs' rest angle [rad] (the hind ones' ``-h0``; the knees'
        ``-+2 h0``), in (0, pi/2).
    gravity : float
        Gravity [m/s^2] along -z.
    floor_friction, floor_impedance : float
        The feet's contact with the floor in simulation (``<softleg:floor>``): the friction
        coefficient, > 0, and MuJoCo's contact impedance ``d`` in (0, 1) (softer than the
        engine's near-hard default, on which the light feet flicker off the floor).
    """

    body_mass: float = 2.5
    body_size: tuple[float, float, float] = (0.4, 0.16, 0.08)
    hip_offset: float = 0.18
    hip_width: float = 0.08
    hip_length: float = 0.04
    hip_mass: float = 0.1
    link_length: float = 0.16
    upper_mass: float = 0.15
    lower_mass: float = 0.08
    abduction_stiffness: float = 13.0
    flexion_stiffness: float = 6.5
    knee_stiffness: float = 6.5
    rest_flexion: float = 0.6
    gravity: float = 9.81
    floor_friction: float = 1.0
    floor_impedance: float = 0.99

    def __post_init__(self) -> None:
        for name in ('body_mass', 'hip_offset', 'hip_width', 'hip_length', 'hip_mass',
                     'link_length', 'upper_mass', 'lower_mass', 'abduction_stiffness',
                     'flexion_stiffness', 'knee_stiffness', 'gravity'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ParameterError(f'spatial quadruped {name} must be a finite number > 0, '
                                     f'got {value!r}')
        if len(self.body_size) != 3 or not all(math.isfinite(v) and v > 0.0
                                                for v in self.body_size):
            raise ParameterError(f'spatial quadruped body_size must be three lengths > 0, got '
                                 f'{self.body_size!r}')
        if not (isinstance(self.floor_friction, (int, float)) and self.floor_friction > 0.0
                and math.isfinite(self.floor_friction)):
            raise ParameterError(f'spatial quadruped floor_friction must be a finite number > '
                                 f'0, got {self.floor_friction!r}')
        if not (isinstance(self.floor_impedance, (int, float))
                and 0.0 < self.floor_impedance < 1.0):
            raise ParameterError(f'spatial quadruped floor_impedance must lie in (0, 1), got '
                                 f'{self.floor_impedance!r}')
        if not 0.0 < self.rest_flexion < 0.5 * math.pi:
            raise ParameterError(f'spatial quadruped rest_flexion must lie in (0, pi/2), got '
                                 f'{self.rest_flexion!r}')

    def rest_height(self) -> float:
        """Height of the hips (and the body frame) above the feet in the rest pose [m]."""
        return 2.0 * self.link_length * math.cos(self.rest_flexion)

    def body_inertia(self) -> tuple[float, float, float]:
        """The body box's principal inertia ``(ixx, iyy, izz)`` about its centre [kg m^2]."""
        length, width, height = self.body_size
        m = self.body_mass / 12.0
        return (m * (width ** 2 + height ** 2), m * (length ** 2 + height ** 2),
                m * (length ** 2 + width ** 2))


def _rod(mass: float, length: float) -> float:
    return mass * length * length / 12.0


def spatial_quadruped_urdf(robot: SpatialQuadrupedParameters | None = None,
                           name: str = 'softleg_spatial_quadruped') -> str:
    """The spatial quadruped's URDF (module docstring), springs, gravity and feet included.

    Parameters
    ----------
    robot : SpatialQuadrupedParameters, optional
        The quadruped (default: ``SpatialQuadrupedParameters()``).
    name : str
        Robot name.

    Returns
    -------
    str
        The URDF document (XML), ending in a newline; ``load_description`` reads it as it is.
    """
    robot = SpatialQuadrupedParameters() if robot is None else robot
    b, h0 = robot.link_length, robot.rest_flexion
    builder = _Builder(name, (
        f' softleg spatial quadruped (eBert-like), generated from its parameters: {robot!r}. '
        'Axes x forward, y left, z up. The body floats on the floating joint base '
        '(coordinates base_x, base_y, base_z [m] from the rest pose and base_roll, '
        'base_pitch, base_yaw [rad], R = Rz(yaw) Ry(pitch) Rx(roll)); each leg has a hip '
        'abduction (about +x), a hip flexion and a knee joint (about +y), each with a '
        'series-elastic spring (Gazebo springStiffness, springReference), the feet pinned to '
        'the ground (softleg:foot). Links without <inertial> are massless. '))
    builder.gravity(robot.gravity)
    builder.comment('the ground; the body floats above it')
    builder.link('odom')
    ixx, iyy, izz = robot.body_inertia()
    builder.link('base_link', geometry=('box', {'size': tuple(robot.body_size)}),
                 colour='body', mass=robot.body_mass, inertia=(ixx, iyy, izz))
    builder.joint('base', 'floating', 'odom', 'base_link', (0.0, 0.0, robot.rest_height()))
    for leg, (sx, sy) in zip(LEG_NAMES, LEG_SIGNS, strict=True):
        hip, upper, lower, foot = (f'{leg}_{part}' for part in (
            'hip_link', 'upper_link', 'lower_link', 'foot'))
        builder.comment(f'leg {leg}: abduction, flexion and knee, each a series-elastic spring')
        hip_inertia = _rod(robot.hip_mass, robot.hip_length)
        builder.link(hip, geometry=('sphere', {'radius': 1.5 * LINK_RADIUS}), mass=robot.hip_mass,
                     inertia=(hip_inertia, 0.0, hip_inertia),
                     inertial_xyz=(0.0, 0.5 * sy * robot.hip_length, 0.0))
        for link, mass in ((upper, robot.upper_mass), (lower, robot.lower_mass)):
            builder.link(link, geometry=('cylinder', {'radius': LINK_RADIUS, 'length': b}),
                         visual_xyz=(0.0, 0.0, -0.5 * b), mass=mass,
                         inertia=(_rod(mass, b), _rod(mass, b), 0.0),
                         inertial_xyz=(0.0, 0.0, -0.5 * b))
        builder.link(foot, geometry=('sphere', {'radius': _FOOT_RADIUS}), colour='foot')
        abduction, flexion, knee = (f'{leg}_{part}_joint' for part in (
            'hip_abduction', 'hip_flexion', 'knee'))
        bend = (-math.pi, 0.0) if sx > 0.0 else (0.0, math.pi)
        builder.joint(abduction, 'revolute', 'base_link', hip,
                      (sx * robot.hip_offset, sy * robot.hip_width, 0.0), axis=(1.0, 0.0, 0.0),
                      limits=(-0.5 * math.pi, 0.5 * math.pi))
        builder.joint(flexion, 'revolute', hip, upper, (0.0, sy * robot.hip_length, 0.0),
                      limits=(-0.5 * math.pi, 0.5 * math.pi))
        builder.joint(knee, 'revolute', upper, lower, (0.0, 0.0, -b), limits=bend)
        builder.joint(f'{leg}_foot_joint', 'fixed', lower, foot, (0.0, 0.0, -b))
        builder.gazebo_spring(abduction, robot.abduction_stiffness, 0.0)
        builder.gazebo_spring(flexion, robot.flexion_stiffness, sx * h0)
        builder.gazebo_spring(knee, robot.knee_stiffness, -2.0 * sx * h0)
        builder.foot(foot)
    builder.comment('the feet\'s contact with the floor in simulation')
    ET.SubElement(builder.robot, _extension('floor'), friction=_number(robot.floor_friction),
                  impedance=_number(robot.floor_impedance))
    return builder.xml()
