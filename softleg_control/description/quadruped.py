"""The planar quadruped's robot description (URDF) and its transforms (``docs/MODEL.md`` sec. 9).

Four legs of :mod:`softleg_control.description.urdf` under one rigid body, axes as REP 103 (x
forward, y left, z up). The planar base is three joints from the ground-fixed ``odom``::

    odom --base_x (prismatic, x)--> base_x_link --base_z (prismatic, z)--> base_z_link
         --base_pitch (revolute about -y)--> base_link

at the body coordinates ``q = (x, z, psi)``: ``base_link`` at the centre of mass ``(x, 0, z)``
[m], turned by ``psi`` about ``-y`` (a rotation by ``-psi`` about ``+y``: positive ``psi`` is
nose-up, as on ``/body/odometry``). The prismatic joints' limits, +-100 m, are there because a
URDF prismatic joint needs limits; they bound nothing the model knows.

Each leg hangs from its hip on the body axis, at ``s a`` along ``x`` (``s = +1`` front, ``-1``
hind) and, for display only, ``+-HIP_SPACING / 2`` along ``y`` (left, right; the model is planar
and left and right legs move alike)::

    base_link --<leg>_hip_joint--> <leg>_upper_link --<leg>_knee_joint--> <leg>_lower_link
              --<leg>_foot_joint--> <leg>_foot

Each link's frame sits at its upper end with ``-z`` along the link; the next joint is at
``(0, 0, -b)``. All leg joints turn about ``+y``. ``/joint_states`` carries the spring angles
``y = x + psi`` [rad] (each link from the body's up axis, positive towards the front;
``<leg>_joint1`` lower, ``<leg>_joint2`` upper); the URDF's joints are relative
(:func:`quadruped_joint_angles`)::

    <leg>_hip_joint  = y2             (upper link from the body)
    <leg>_knee_joint = y1 - y2 = phi  (lower link from the upper link; phi in (0, pi))
    <leg>_foot_joint = psi - y1 = -x1 (foot from the lower link: the foot frame stays upright)

so the upper and the lower link lie at the absolute angles ``x2 = y2 - psi`` and ``x1 = y1 - psi``
and the foot at ``hip - b (sin x1 + sin x2, 0, cos x1 + cos x2)``. The springs, in series with
the motors, act on ``y1 = <leg>_hip_joint + <leg>_knee_joint`` (the lower link) and ``y2 =
<leg>_hip_joint``: the softleg extension's springs ``<leg>_joint1``, ``<leg>_joint2``
(:mod:`softleg_control.models.description`), with the gravity and the four feet
(``softleg:foot``, pinned where the rest pose puts them), so ``load_description`` reads the
file as it is: its coordinates are the base joints ``base_x``, ``base_z``, ``base_pitch``.

Inertials: the body, mass ``M`` at ``base_link``, as a thin rod along ``x`` with the pitch
inertia ``I`` (``ixx = 0``, ``iyy = izz = I``; only ``iyy`` acts in the plane); the links as in
the leg's description; the feet and the base's helper links are massless. The leg's own
``mass`` is not used: the body carries it.

The parameters and the leg order are the model's
(:mod:`softleg_control.models.quadruped`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from softleg_control.description.urdf import (
    LINK_RADIUS,
    Transform,
    _about_y,
    _Builder,
    _finite_angle,
    _link_inertia,
    _spring_note,
)
from softleg_control.errors import StateError
from softleg_control.models.leg import LINK_CENTRE
from softleg_control.models.quadruped import LEG_NAMES, LEG_SIDES, QuadrupedParameters

__all__ = [
    'JOINT_NAMES',
    'BASE_JOINTS',
    'HIP_SPACING',
    'quadruped_joint_angles',
    'quadruped_transforms',
    'quadruped_urdf',
]

JOINT_NAMES = tuple(f'{leg}_joint{i}' for leg in LEG_NAMES for i in (1, 2))
"""``/joint_states`` names: the spring angles ``y1`` (lower), ``y2`` (upper) of each leg."""

BASE_JOINTS = ('base_x', 'base_z', 'base_pitch')
"""The planar base's URDF joints, at ``x`` [m], ``z`` [m] and ``psi`` [rad]."""

HIP_SPACING = 0.2
"""Lateral distance of the left and right hips [m], for display only (the model is planar)."""

_BASE_LINKS = ('odom', 'base_x_link', 'base_z_link', 'base_link')
_BODY_HEIGHT = 0.06
"""Height of the body's display box [m]."""

_FOOT_RADIUS = 0.02


def _state(q: Sequence[float], y: Sequence[float]) -> tuple[list[float], list[float]]:
    if len(q) != 3:
        raise StateError(f'body coordinates q must be (x, z, psi), got {q!r}')
    if len(y) != len(JOINT_NAMES):
        raise StateError(f'spring angles y must be {len(JOINT_NAMES)} values in the order '
                         f'{list(JOINT_NAMES)}, got {y!r}')
    return ([_finite_angle(f'body coordinate {name}', v) for name, v in zip(
                ('x', 'z', 'psi'), q, strict=True)],
            [_finite_angle(f'joint position {name}', v) for name, v in zip(
                JOINT_NAMES, y, strict=True)])


def quadruped_joint_angles(q: Sequence[float], y: Sequence[float]) -> dict[str, float]:
    """URDF joint positions of the body coordinates and the spring angles (module docstring).

    Parameters
    ----------
    q : sequence of float
        Body coordinates ``(x [m], z [m], psi [rad])``.
    y : sequence of float
        Spring angles [rad] in the order of :data:`JOINT_NAMES`.

    Returns
    -------
    dict
        ``base_x: x``, ``base_z: z``, ``base_pitch: psi`` and, per leg, ``<leg>_hip_joint: y2``,
        ``<leg>_knee_joint: y1 - y2``, ``<leg>_foot_joint: psi - y1``.

    Raises
    ------
    StateError
        If ``q`` or ``y`` has the wrong length or a non-finite entry.
    """
    (x, z, psi), y = _state(q, y)
    angles = dict(zip(BASE_JOINTS, (x, z, psi), strict=True))
    for i, leg in enumerate(LEG_NAMES):
        y1, y2 = y[2 * i], y[2 * i + 1]
        angles |= {f'{leg}_hip_joint': y2, f'{leg}_knee_joint': y1 - y2,
                   f'{leg}_foot_joint': psi - y1}
    return angles


def _hip(body: QuadrupedParameters, index: int) -> tuple[float, float, float]:
    """Hip of leg ``index`` in ``base_link`` [m]."""
    lateral = 0.5 * HIP_SPACING * (1.0 if LEG_NAMES[index].endswith('left') else -1.0)
    return (LEG_SIDES[index] * body.hip_offset, lateral, 0.0)


def quadruped_transforms(body: QuadrupedParameters, q: Sequence[float],
                         y: Sequence[float]) -> list[Transform]:
    """Parent-to-child transforms of every URDF joint, root first.

    Parameters
    ----------
    body : QuadrupedParameters
        The quadruped (only ``hip_offset`` and the leg's ``link_length`` enter).
    q, y
        As for :func:`quadruped_joint_angles`.

    Returns
    -------
    list of Transform
        ``odom -> base_x_link -> base_z_link -> base_link`` (translations ``(x, 0, 0)``,
        ``(0, 0, z)``, rotation ``R_y(-psi)``), then per leg, in the order of ``LEG_NAMES``,
        ``base_link -> <leg>_upper_link`` (at the hip, ``R_y(y2)``), ``-> <leg>_lower_link``
        (``(0, 0, -b)``, ``R_y(y1 - y2)``), ``-> <leg>_foot`` (``(0, 0, -b)``,
        ``R_y(psi - y1)``).

    Raises
    ------
    StateError
        If ``q`` or ``y`` has the wrong length or a non-finite entry.
    """
    angles = quadruped_joint_angles(q, y)
    identity = (0.0, 0.0, 0.0, 1.0)
    out = [Transform('odom', 'base_x_link', (angles['base_x'], 0.0, 0.0), identity),
           Transform('base_x_link', 'base_z_link', (0.0, 0.0, angles['base_z']), identity),
           Transform('base_z_link', 'base_link', (0.0, 0.0, 0.0),
                     _about_y(-angles['base_pitch']))]
    down = (0.0, 0.0, -body.leg.link_length)
    for i, leg in enumerate(LEG_NAMES):
        out += [Transform('base_link', f'{leg}_upper_link', _hip(body, i),
                          _about_y(angles[f'{leg}_hip_joint'])),
                Transform(f'{leg}_upper_link', f'{leg}_lower_link', down,
                          _about_y(angles[f'{leg}_knee_joint'])),
                Transform(f'{leg}_lower_link', f'{leg}_foot', down,
                          _about_y(angles[f'{leg}_foot_joint']))]
    return out


def quadruped_urdf(body: QuadrupedParameters | None = None,
                   name: str = 'softleg_quadruped') -> str:
    """The planar quadruped's URDF (module docstring), with the parameters as comments.

    Parameters
    ----------
    body : QuadrupedParameters, optional
        The quadruped (default: ``QuadrupedParameters()``).
    name : str
        Robot name.

    Returns
    -------
    str
        The URDF document (XML), ending in a newline.
    """
    body = QuadrupedParameters() if body is None else body
    leg = body.leg
    b, a = leg.link_length, body.hip_offset
    builder = _Builder(name, (
        f' softleg planar quadruped, generated from its parameters: body_mass M = '
        f'{body.body_mass!r} kg, pitch_inertia I = {body.pitch_inertia!r} kg m^2, hip_offset '
        f'a = {a!r} m; legs: link_length b = {b!r} m, stiffness k = {leg.stiffness!r} N m/rad, '
        f'rest_knee_angle = {leg.rest_knee_angle!r} rad, link_mass = {leg.link_mass!r} kg, '
        f'link_inertia = {leg.link_inertia!r} kg m^2. Axes x forward, y left, z up; base '
        'joints base_x = x, base_z = z, base_pitch = psi (nose-up, about -y). /joint_states '
        'carries spring angles y = x_abs + psi (each link from the body up axis); the joints '
        'here are relative: <leg>_hip_joint = y2, <leg>_knee_joint = y1 - y2, '
        '<leg>_foot_joint = psi - y1. Left and right hips are offset in y for display only. '
        'Links without <inertial> are massless. '))
    builder.gravity(leg.gravity)
    builder.comment('the planar base: odom is the ground; x, z and pitch of the body')
    for link in _BASE_LINKS[:-1]:
        builder.link(link)
    builder.comment(f'the body: mass M at its centre of mass, pitch inertia I; hips at +-{a!r} m')
    builder.link('base_link', geometry=('box', {'size': (2.0 * a, HIP_SPACING, _BODY_HEIGHT)}),
                 colour='body', mass=body.body_mass,
                 inertia=(0.0, body.pitch_inertia, body.pitch_inertia))
    travel = (-100.0, 100.0)  # a prismatic joint needs limits (module docstring)
    builder.joint('base_x', 'prismatic', 'odom', 'base_x_link', (0.0, 0.0, 0.0),
                  axis=(1.0, 0.0, 0.0), limits=travel)
    builder.joint('base_z', 'prismatic', 'base_x_link', 'base_z_link', (0.0, 0.0, 0.0),
                  axis=(0.0, 0.0, 1.0), limits=travel)
    builder.joint('base_pitch', 'continuous', 'base_z_link', 'base_link', (0.0, 0.0, 0.0),
                  axis=(0.0, -1.0, 0.0))
    for i, leg_name in enumerate(LEG_NAMES):
        upper, lower, foot = (f'{leg_name}_{part}' for part in ('upper_link', 'lower_link',
                                                                 'foot'))
        builder.comment(f'leg {leg_name}: /joint_states {leg_name}_joint1 (y1, lower link), '
                        f'{leg_name}_joint2 (y2, upper link)')
        inertia = _link_inertia(leg) | {
            'inertial_xyz': (0.0, 0.0, -(1.0 - LINK_CENTRE) * b)}
        for link in (upper, lower):
            builder.link(link, geometry=('cylinder', {'radius': LINK_RADIUS, 'length': b}),
                         visual_xyz=(0.0, 0.0, -0.5 * b), **inertia)
        builder.link(foot, geometry=('sphere', {'radius': _FOOT_RADIUS}), colour='foot')
        builder.comment(_spring_note(leg, '2', f'y2 = {leg_name}_hip_joint', f'{leg_name}_'))
        half_bend = 0.5 * leg.rest_knee_bend
        builder.spring(f'{leg_name}_joint1', leg.stiffness, half_bend,
                       {f'{leg_name}_hip_joint': 1.0, f'{leg_name}_knee_joint': 1.0})
        builder.spring(f'{leg_name}_joint2', leg.stiffness, -half_bend,
                       {f'{leg_name}_hip_joint': 1.0})
        builder.foot(foot)
        builder.joint(f'{leg_name}_hip_joint', 'revolute', 'base_link', upper, _hip(body, i),
                      limits=(-math.pi, math.pi))
        builder.comment(_spring_note(leg, '1', f'y1 = {leg_name}_hip_joint + '
                                               f'{leg_name}_knee_joint, the lower link from '
                                               'the body up axis', f'{leg_name}_'))
        builder.joint(f'{leg_name}_knee_joint', 'revolute', upper, lower, (0.0, 0.0, -b),
                      limits=(0.0, math.pi))
        builder.comment('the foot on the ground: a point contact; the frame stays upright')
        builder.joint(f'{leg_name}_foot_joint', 'revolute', lower, foot, (0.0, 0.0, -b),
                      limits=(-math.pi, math.pi))
    return builder.xml()
