"""The leg's robot description (URDF) and its transforms, generated from :class:`LegParameters`.

The model (``docs/MODEL.md`` sections 1 and 8) in URDF terms, axes as REP 103 (x forward, y left,
z up; the paper's ``(x, y)`` plane is the URDF's ``(x, z)`` plane)::

    foot --foot_joint--> lower_link --knee_joint--> upper_link --hip_joint--> body

Every joint turns about ``+y``: a rotation by ``+a`` about ``+y`` takes the up axis
``(0, 0, 1)`` to ``(sin a, 0, cos a)``, so a positive link angle leans the link forward (``+x``),
as the paper's positive ``x1, x2`` do. Each link's frame sits at the link's lower end with its
``z`` axis along the link; the next joint is at ``(0, 0, b)`` of the link's frame.
``hip_joint`` is fixed (below).

The foot is pinned to the ground: ``foot`` is the root and fixed frame (the ground contact point,
the paper's origin).

Joint angles. ``/joint_states`` carries the ABSOLUTE link angles ``x = (x1, x2)`` [rad] (lower and
upper link from the vertical, positive forward); a URDF chain needs each joint's angle RELATIVE
to its parent link. :func:`joint_angles` maps one to the other::

    foot_joint = x1                  (lower link from the ground's up axis)
    knee_joint = x2 - x1 = -phi      (upper link from the lower link; phi in (0, pi): knee bent)

and ``hip_joint`` is fixed: the body, a point mass without inertia, rides on the upper link
(its orientation carries no energy, so the pole that keeps the real body upright is not
modelled). Composing the chain, the body sits at
``R_y(x1) (0, 0, b) + R_y(x2) (0, 0, b) = b (sin x1 + sin x2, 0, cos x1 + cos x2)``, the model's
``LegModel.body_position`` with the paper's ``y`` as ``z`` (``test/test_urdf.py`` checks it with
yourdfpy's forward kinematics).

Springs. A URDF has no springs and no series elastic actuators, so the description carries
them in the softleg extension (:mod:`softleg_control.models.description`): ``joint1`` on
``x1 = foot_joint`` and ``joint2`` on ``x2 = foot_joint + knee_joint`` (stiffness ``k``, at rest
at ``(phi0/2, -phi0/2)``), and the gravity; ``load_description`` reads the file as it is. The
knee itself is passive.

Inertials. The body is a point mass ``m`` (zero rotational inertia) at the hip. Each link of
mass ``ml`` and inertia ``Il`` gets an inertial at its centre (``LINK_CENTRE * b`` along the link)
with ``ixx = iyy = Il`` and ``izz = 0``: a thin rod along ``z`` whose inertia about the centre is
``Il`` about every axis normal to it; only ``iyy`` acts in the plane. The URDF convention for a
link without ``<inertial>`` is zero mass and inertia, so the paper's massless links and the foot
have none: no parser this project uses requires one (``robot_state_publisher``'s KDL even warns
about an inertial on the root link).

The geometry (cylinders for the links, a sphere for the body and one for the foot) is for display
only and has no physical meaning: :data:`LINK_RADIUS`, :data:`BODY_RADIUS`, :data:`FOOT_RADIUS`.

Nothing here imports ROS: :func:`transforms` returns plain records that a ROS node turns into a
``tf2_msgs/msg/TFMessage``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from softleg_control.errors import StateError
from softleg_control.models.description import NAMESPACE
from softleg_control.models.leg import LINK_CENTRE, LegParameters

__all__ = [
    'Transform',
    'LEG_LINKS',
    'LEG_JOINTS',
    'LINK_RADIUS',
    'BODY_RADIUS',
    'FOOT_RADIUS',
    'joint_angles',
    'transforms',
    'transform_values',
    'leg_urdf',
]

LEG_LINKS = ('foot', 'lower_link', 'upper_link', 'body')
"""Link (frame) names of the leg, root first."""

LEG_JOINTS = ('foot_joint', 'knee_joint', 'hip_joint')
"""URDF joint names, root first: two revolute about ``+y``, then the fixed ``hip_joint``."""

LINK_RADIUS = 0.015
"""Radius of the links' display cylinders [m]."""

BODY_RADIUS = 0.06
"""Radius of the body's display sphere [m]."""

FOOT_RADIUS = 0.02
"""Radius of the foot's display sphere [m]."""

_AXIS = (0.0, 1.0, 0.0)
_COLOURS = {'link': (0.25, 0.45, 0.85, 1.0), 'body': (0.85, 0.35, 0.2, 1.0),
            'foot': (0.2, 0.2, 0.2, 1.0)}


@dataclass(frozen=True)
class Transform:
    """Pose of a child frame in its parent frame, the content of one ``TransformStamped``.

    Attributes
    ----------
    parent, child : str
        Frame ids (``header.frame_id``, ``child_frame_id``).
    translation : tuple of float
        Child origin in the parent frame ``(x, y, z)`` [m].
    rotation : tuple of float
        Child orientation as a unit quaternion ``(x, y, z, w)``.
    """

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]

    def matrix(self) -> np.ndarray:
        """The homogeneous transform, shape ``(4, 4)``: parent coordinates of child points [m]."""
        x, y, z, w = self.rotation
        out = np.eye(4)
        out[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                       [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                       [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
        out[:3, 3] = self.translation
        return out


def _finite_angle(name: str, value) -> float:
    try:
        angle = float(value)
    except (TypeError, ValueError):
        raise StateError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(angle):
        raise StateError(f'{name} must be finite, got {value!r}')
    return angle


def joint_angles(x1: float, x2: float) -> dict[str, float]:
    """URDF joint angles [rad] of the absolute link angles ``x1, x2`` [rad] (module docstring).

    Returns
    -------
    dict
        ``{'foot_joint': x1, 'knee_joint': x2 - x1}`` (``hip_joint`` is fixed).

    Raises
    ------
    StateError
        If ``x1`` or ``x2`` is not a finite number.
    """
    x1 = _finite_angle('joint position x1', x1)
    x2 = _finite_angle('joint position x2', x2)
    return {'foot_joint': x1, 'knee_joint': x2 - x1}


def _about_y(angle: float) -> tuple[float, float, float, float]:
    """Quaternion ``(x, y, z, w)`` of a rotation by ``angle`` [rad] about ``+y``."""
    return (0.0, math.sin(0.5 * angle), 0.0, math.cos(0.5 * angle))


def transforms(leg: LegParameters, x1: float, x2: float) -> list[Transform]:
    """Parent-to-child transforms of the chain ``foot -> lower_link -> upper_link -> body``.

    Parameters
    ----------
    leg : LegParameters
        The leg; only its link length ``b`` [m] enters.
    x1, x2 : float
        Absolute link angles [rad], as on ``/joint_states``. Any finite angles: no polar map (and
        so no straight-leg singularity) is involved.

    Returns
    -------
    list of Transform
        Root first: ``foot -> lower_link`` (at the foot, ``R_y(x1)``), ``lower_link ->
        upper_link`` (``(0, 0, b)``, ``R_y(x2 - x1)``), ``upper_link -> body`` (``(0, 0, b)``,
        no rotation: the fixed ``hip_joint``), the URDF's joints at :func:`joint_angles`.

    Raises
    ------
    StateError
        If ``x1`` or ``x2`` is not a finite number.
    """
    angles = joint_angles(x1, x2) | {'hip_joint': 0.0}
    b = leg.link_length
    offsets = ((0.0, 0.0, 0.0), (0.0, 0.0, b), (0.0, 0.0, b))
    return [Transform(parent, child, offset, _about_y(angles[joint]))
            for parent, child, joint, offset in zip(LEG_LINKS[:-1], LEG_LINKS[1:], LEG_JOINTS,
                                                    offsets, strict=True)]


def transform_values(leg: LegParameters, x1, x2) -> np.ndarray:
    """:func:`transforms` of arrays of link angles ``x1, x2`` [rad] (n,), as numbers: (n, 21).

    Row ``i`` holds, root first, each transform's translation [m] and rotation (quaternion
    ``x, y, z, w``) of ``transforms(leg, x1[i], x2[i])``: the same float operations, so the same
    values (``test/test_bag_visuals.py``), without a :class:`Transform` per row.

    Raises
    ------
    StateError
        If an angle is not a finite number.
    """
    x1 = np.asarray(x1, dtype=float)
    x2 = np.asarray(x2, dtype=float)
    finite = np.isfinite(x1) & np.isfinite(x2)
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        joint_angles(x1[bad], x2[bad])   # raises
    out = np.zeros((len(x1), 7 * len(LEG_JOINTS)))
    out[:, [9, 16]] = leg.link_length   # (0, 0, b) into the upper link and the body
    for j, angle in enumerate((x1, x2 - x1, np.zeros_like(x1))):   # foot, knee, fixed hip
        halves = (0.5 * angle).tolist()
        out[:, 7 * j + 4] = [math.sin(h) for h in halves]   # _about_y's y and w
        out[:, 7 * j + 6] = [math.cos(h) for h in halves]
    return out


def _extension(tag: str) -> str:
    return f'{{{NAMESPACE}}}{tag}'


ET.register_namespace('softleg', NAMESPACE)


def _number(value: float) -> str:
    return repr(float(value))


def _vector(values) -> str:
    return ' '.join(_number(v) for v in values)


class _Builder:
    """URDF ``<robot>`` element under construction: links, joints, materials, comments."""

    def __init__(self, name: str, summary: str) -> None:
        self.robot = ET.Element('robot', name=name)
        self.robot.append(ET.Comment(summary))
        for colour, rgba in _COLOURS.items():
            ET.SubElement(ET.SubElement(self.robot, 'material', name=colour), 'color',
                          rgba=_vector(rgba))

    def comment(self, text: str) -> None:
        self.robot.append(ET.Comment(f' {text} '))

    def spring(self, name: str, stiffness: float, reference: float,
               coefficients: dict[str, float]) -> None:
        """A ``softleg:spring`` of ``k`` [N m/rad] at rest at ``reference`` [rad].

        Its angle is ``sum c_j q_j`` over ``coefficients`` (joint name -> ``c_j``)
        (:mod:`softleg_control.models.description`).
        """
        spring = ET.SubElement(self.robot, _extension('spring'), name=name,
                               stiffness=_number(stiffness), reference=_number(reference))
        for joint, c in coefficients.items():
            ET.SubElement(spring, _extension('joint'), name=joint, coefficient=_number(c))

    def gazebo_spring(self, joint: str, stiffness: float, reference: float) -> None:
        """A one-joint spring, Gazebo's ``springStiffness`` [N m/rad] and ``springReference``."""
        gazebo = ET.SubElement(self.robot, 'gazebo', reference=joint)
        ET.SubElement(gazebo, 'springStiffness').text = _number(stiffness)
        ET.SubElement(gazebo, 'springReference').text = _number(reference)

    def gravity(self, value: float) -> None:
        """The ``softleg:gravity`` [m/s^2] along -z."""
        ET.SubElement(self.robot, _extension('gravity'), value=_number(value))

    def foot(self, link: str) -> None:
        """A ``softleg:foot``: the link's origin, pinned where the rest pose puts it."""
        ET.SubElement(self.robot, _extension('foot'), link=link)

    def link(self, name: str, *, geometry: tuple[str, dict] | None = None,
             colour: str = 'link', visual_xyz=(0.0, 0.0, 0.0), mass: float = 0.0,
             inertia: tuple[float, float, float] = (0.0, 0.0, 0.0),
             inertial_xyz=(0.0, 0.0, 0.0)) -> None:
        """Add a link; an ``<inertial>`` only if ``mass`` [kg] or ``inertia`` [kg m^2] is > 0.

        ``geometry`` is a URDF shape and its attributes [m] (a tuple for a box's ``size``);
        ``inertia`` is ``(ixx, iyy, izz)`` about the inertial origin; products are zero.
        """
        link = ET.SubElement(self.robot, 'link', name=name)
        if mass > 0.0 or any(value > 0.0 for value in inertia):
            inertial = ET.SubElement(link, 'inertial')
            ET.SubElement(inertial, 'origin', xyz=_vector(inertial_xyz), rpy='0 0 0')
            ET.SubElement(inertial, 'mass', value=_number(mass))
            ixx, iyy, izz = inertia
            ET.SubElement(inertial, 'inertia', ixx=_number(ixx), ixy='0', ixz='0',
                          iyy=_number(iyy), iyz='0', izz=_number(izz))
        if geometry is not None:
            shape, size = geometry
            visual = ET.SubElement(link, 'visual')
            ET.SubElement(visual, 'origin', xyz=_vector(visual_xyz), rpy='0 0 0')
            ET.SubElement(ET.SubElement(visual, 'geometry'), shape,
                          {key: _vector(value) if isinstance(value, tuple) else _number(value)
                           for key, value in size.items()})
            ET.SubElement(visual, 'material', name=colour)

    def joint(self, name: str, kind: str, parent: str, child: str, xyz, *,
              axis=_AXIS, limits: tuple[float, float] | None = None) -> None:
        """Add a joint at ``xyz`` [m] of the parent frame; ``limits`` [rad] or [m] if bounded.

        Effort and velocity limits are not modelled: a bounded joint gets ``effort="0"
        velocity="0"`` (the URDF requires the attributes).
        """
        joint = ET.SubElement(self.robot, 'joint', name=name, type=kind)
        ET.SubElement(joint, 'parent', link=parent)
        ET.SubElement(joint, 'child', link=child)
        ET.SubElement(joint, 'origin', xyz=_vector(xyz), rpy='0 0 0')
        if kind not in ('fixed', 'floating'):
            ET.SubElement(joint, 'axis', xyz=_vector(axis))
        if limits is not None:
            lower, upper = limits
            ET.SubElement(joint, 'limit', lower=_number(lower), upper=_number(upper),
                          effort='0', velocity='0')

    def xml(self) -> str:
        ET.indent(self.robot, space='  ')
        return ('<?xml version="1.0"?>\n' + ET.tostring(self.robot, encoding='unicode')
                + '\n')


def _link_inertia(leg: LegParameters) -> dict:
    """Keyword arguments of :meth:`_Builder.link` for one link of the leg (module docstring)."""
    il = leg.link_inertia
    return {'mass': leg.link_mass, 'inertia': (il, il, 0.0),
            'inertial_xyz': (0.0, 0.0, LINK_CENTRE * leg.link_length)}


def _add_links(builder: _Builder, leg: LegParameters, prefix: str) -> None:
    """The two links of a leg, named ``<prefix>lower_link`` and ``<prefix>upper_link``."""
    b = leg.link_length
    for name in ('lower_link', 'upper_link'):
        builder.link(prefix + name, geometry=('cylinder', {'radius': LINK_RADIUS, 'length': b}),
                     visual_xyz=(0.0, 0.0, 0.5 * b), **_link_inertia(leg))


def _spring_note(leg: LegParameters, which: str, angle: str, prefix: str = '') -> str:
    rest = 0.5 * leg.rest_knee_bend * (1.0 if which == '1' else -1.0)
    return (f'spring {which} (stiffness k = {leg.stiffness!r} N m/rad, at rest at {rest!r} rad) '
            f'in series with motor {which}: acts on {angle} (softleg:spring '
            f'{prefix}joint{which})')


def leg_urdf(leg: LegParameters | None = None, name: str = 'softleg') -> str:
    """The leg's URDF (module docstring), complete: springs and gravity included.

    Parameters
    ----------
    leg : LegParameters, optional
        The leg (default: ``LegParameters()``).
    name : str
        Robot name.

    Returns
    -------
    str
        The URDF document (XML), ending in a newline; ``load_description`` reads it as it is.
    """
    leg = LegParameters() if leg is None else leg
    b = leg.link_length
    builder = _Builder(name, (
        f' softleg: 2-DoF soft segmented leg, generated from its parameters: mass m = '
        f'{leg.mass!r} kg, link_length b = {b!r} m, stiffness k = {leg.stiffness!r} N m/rad, '
        f'rest_knee_angle = {leg.rest_knee_angle!r} rad, gravity = {leg.gravity!r} m/s^2, '
        f'link_mass = {leg.link_mass!r} kg, link_inertia = {leg.link_inertia!r} kg m^2. '
        'Axes x forward, z up; every joint turns about +y (positive leans forward). '
        '/joint_states carries absolute link angles (x1 lower, x2 upper, from the vertical), '
        'the softleg:spring angles joint1 = foot_joint, joint2 = foot_joint + knee_joint; '
        'the joints here are relative: foot_joint = x1, knee_joint = x2 - x1; the point body '
        'is fixed to the upper link (hip_joint). Links without <inertial> are massless. '))
    builder.gravity(leg.gravity)
    half_bend = 0.5 * leg.rest_knee_bend
    builder.spring('joint1', leg.stiffness, half_bend, {'foot_joint': 1.0})
    builder.spring('joint2', leg.stiffness, -half_bend, {'foot_joint': 1.0, 'knee_joint': 1.0})
    builder.comment('the foot: pinned to the ground (revolute, infinite friction); the root frame')
    builder.link('foot', geometry=('sphere', {'radius': FOOT_RADIUS}), colour='foot')
    _add_links(builder, leg, '')
    builder.comment(f'the body: point mass m = {leg.mass!r} kg at the hip (no inertia: its '
                    'orientation does not matter, so it rides on the upper link)')
    builder.link('body', geometry=('sphere', {'radius': BODY_RADIUS}), colour='body',
                 mass=leg.mass)
    builder.comment(_spring_note(leg, '1', 'x1 = foot_joint, the lower link from the up axis'))
    builder.joint('foot_joint', 'revolute', 'foot', 'lower_link', (0.0, 0.0, 0.0),
                  limits=(-0.5 * math.pi, 0.5 * math.pi))
    builder.comment('the knee: passive; knee_joint = -phi, phi = x1 - x2 in (0, pi) rad')
    builder.joint('knee_joint', 'revolute', 'lower_link', 'upper_link', (0.0, 0.0, b),
                  limits=(-math.pi, 0.0))
    builder.comment(_spring_note(leg, '2', 'x2 = foot_joint + knee_joint, the upper link '
                                           'from the up axis'))
    builder.joint('hip_joint', 'fixed', 'upper_link', 'body', (0.0, 0.0, b))
    return builder.xml()
