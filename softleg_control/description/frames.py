"""``/tf`` of any robot description: each link in its parent link's frame, at a joint state.

The links are the description's (URDF links, MJCF bodies), their poses MuJoCo's forward
kinematics of the model (:meth:`~softleg_control.models.description.DescriptionModel.link_poses`):
a link's frame is its joint's origin (URDF), so the transforms are the ones
``robot_state_publisher`` computes from the same description and joint angles.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from softleg_control.description.urdf import Transform
from softleg_control.models.description import DescriptionModel

__all__ = ['description_transforms']


def description_transforms(model: DescriptionModel, y: Sequence[float]) -> list[Transform]:
    """The transforms of every non-root link at spring angles ``y`` [rad] (the joint state).

    Parents before children (:attr:`~DescriptionModel.links` order); the child ``c`` of ``p``
    at ``t = R_p^T (x_c - x_p)``, ``r = conj(r_p) r_c`` of their world poses.

    Raises
    ------
    StateError, SingularStateError
        If ``y`` is not a finite state of the model's length, or lies at a joint limit.
    """
    import mujoco

    q, _ = model.from_joints(np.asarray(y, dtype=float), np.zeros(len(model.joints)))
    positions, rotations = model.link_poses(np.asarray(q, dtype=float))
    names = model.links
    out = []
    relative, inverse, offset = np.zeros(4), np.zeros(4), np.zeros(3)
    for child, parent in enumerate(model.link_parents):
        if parent < 0:
            continue   # a root: on the world
        mujoco.mju_negQuat(inverse, rotations[parent])
        mujoco.mju_mulQuat(relative, inverse, rotations[child])
        mujoco.mju_rotVecQuat(offset, positions[child] - positions[parent], inverse)
        w, x, y_axis, z = relative.tolist()
        out.append(Transform(names[parent], names[child], tuple(offset.tolist()),
                             (x, y_axis, z, w)))
    return out
