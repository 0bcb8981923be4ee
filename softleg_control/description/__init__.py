"""The robot descriptions (URDF) and their transforms, generated from the parameters (no ROS)."""

from collections.abc import Callable

from softleg_control.description.quadruped import (
    quadruped_joint_angles,
    quadruped_transforms,
    quadruped_urdf,
)
from softleg_control.description.spatial_quadruped import spatial_quadruped_urdf
from softleg_control.description.urdf import (
    LEG_JOINTS,
    LEG_LINKS,
    Transform,
    joint_angles,
    leg_urdf,
    transforms,
)

DESCRIPTIONS: dict[str, Callable[..., str]] = {'spatial_quadruped': spatial_quadruped_urdf}
"""Robots that are descriptions alone (no model class): name -> generator of the URDF (default
parameters; keyword ``name``, the robot's name in the URDF)."""

__all__ = ['DESCRIPTIONS', 'LEG_JOINTS', 'LEG_LINKS', 'Transform', 'joint_angles', 'leg_urdf',
           'transforms', 'quadruped_joint_angles', 'quadruped_transforms', 'quadruped_urdf',
           'spatial_quadruped_urdf']
