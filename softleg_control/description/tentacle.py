"""An n-link soft tentacle standing on series-elastic joints: its robot description (URDF).

A planar chain of ``n`` equal uniform rods standing upright on the ground, axes as REP 103
(x forward, z up)::

    base --joint1--> link1 --joint2--> link2 ... --jointN--> linkN

Each joint turns about ``+y`` (a positive angle leans the link forward); each link's frame sits
at its lower joint with ``z`` along the link, the next joint at ``(0, 0, L)``. Link ``i`` is a
rod of length :data:`LINK_LENGTH` ``L`` and mass :data:`LINK_MASS` ``m`` (centre at ``L/2``,
inertia ``m L^2 / 12`` about the axes normal to it). Every joint carries a spring in Gazebo's
convention (``springStiffness``, ``springReference`` 0: at rest upright), in series with a motor;
the model's joints are the joints themselves (``/joint_states`` names ``joint1`` ...).

Why it stands. At the upright pose, with ``mu_j`` the moment about joint ``j`` of every mass
above it, ``mu_j = m L (n - j + 1)^2 / 2``, the gravity part of the stiffness in the relative
joint angles is ``-g mu_max(a, b)`` (entry ``a, b``): a positive semi-definite matrix times
``-g``, whose largest eigenvalue is at most its trace ``g sum_j mu_j``. The springs' stiffness

    k = 2 g sum_j mu_j = g m L n (n + 1) (2 n + 1) / 6

therefore leaves the total stiffness ``k I - g [mu_max(a, b)]`` at least ``g sum_j mu_j`` in
every direction: the upright equilibrium is stable for every ``n``.
"""

from __future__ import annotations

import math

from softleg_control.description.urdf import LINK_RADIUS, _Builder
from softleg_control.errors import ParameterError

__all__ = ['LINK_LENGTH', 'LINK_MASS', 'JOINT_LIMIT', 'tentacle_stiffness', 'tentacle_urdf']

LINK_LENGTH = 0.1
"""Length ``L`` of each link [m]."""

LINK_MASS = 0.05
"""Mass ``m`` of each link [kg] (a uniform rod)."""

JOINT_LIMIT = 0.5 * math.pi
"""Each joint's position limit ``+-`` [rad]: a link may bend at most to the horizontal."""


def tentacle_stiffness(links: int, gravity: float = 9.81) -> float:
    """Spring stiffness ``k = g m L n (n + 1) (2 n + 1) / 6`` [N m/rad] (module docstring)."""
    return gravity * LINK_MASS * LINK_LENGTH * links * (links + 1) * (2 * links + 1) / 6.0


def tentacle_urdf(links: int, gravity: float = 9.81, name: str = 'softleg_tentacle') -> str:
    """The URDF of an ``links``-link tentacle (module docstring), springs included.

    Parameters
    ----------
    links : int
        Number of links ``n``, >= 1.
    gravity : float
        Gravity [m/s^2] along -z (the springs are sized for it).
    name : str
        Robot name.

    Raises
    ------
    ParameterError
        If ``links`` is not an integer >= 1.
    """
    if isinstance(links, bool) or not isinstance(links, int) or links < 1:
        raise ParameterError(f'tentacle links must be an integer >= 1, got {links!r}')
    length, mass = LINK_LENGTH, LINK_MASS
    inertia = mass * length * length / 12.0
    k = tentacle_stiffness(links, gravity)
    builder = _Builder(name, (
        f' softleg tentacle: {links} uniform links of length {length!r} m and mass {mass!r} kg '
        f'standing on revolute joints about +y, each with a series-elastic spring of stiffness '
        f'{k!r} N m/rad at rest upright (k = 2 g sum of the moments above each joint: stable '
        'upright). Axes x forward, z up. '))
    builder.gravity(gravity)
    builder.link('base', geometry=('sphere', {'radius': 2.0 * LINK_RADIUS}), colour='foot')
    parent = 'base'
    for i in range(1, links + 1):
        link, joint = f'link{i}', f'joint{i}'
        builder.link(link, geometry=('cylinder', {'radius': LINK_RADIUS, 'length': length}),
                     visual_xyz=(0.0, 0.0, 0.5 * length), mass=mass,
                     inertia=(inertia, inertia, 0.0), inertial_xyz=(0.0, 0.0, 0.5 * length))
        builder.joint(joint, 'revolute', parent, link, (0.0, 0.0, 0.0 if i == 1 else length),
                      limits=(-JOINT_LIMIT, JOINT_LIMIT))
        builder.gazebo_spring(joint, k, 0.0)
        parent = link
    return builder.xml()
