"""The leg's compiled control step: :class:`LegModel`'s float maps in numba, and the step on them.

The compiled twins of :meth:`LegModel.from_joints`, :meth:`LegModel.energy`,
:meth:`LegModel.mass_matrix`, :meth:`LegModel.joint_torques` and :meth:`LegModel.margin` on
their float path (the same IEEE operations in the same order, ``@njit``, no ``fastmath``), on
the leg's constants (:func:`constants`), and :data:`control_step`, the controller's normal path
on them (:func:`softleg_control.control.kernels.control_step_of`: the contract and the step
every model shares). Where the Python maps raise (a knee bend outside ``[MIN_KNEE_BEND, pi)``,
a leg length outside ``(0, r_max)``, a non-finite value) these return False and the step is
declined, so the Python path raises and reports it.
"""

from __future__ import annotations

import math

import numpy as np

from softleg_control.control.kernels import control_step_of, output_slices
from softleg_control.jit import njit
from softleg_control.models.knee import MIN_KNEE_BEND

__all__ = ['constants', 'from_joints', 'energy', 'mass_matrix', 'joint_torques', 'margin',
           'control_step', 'COMMAND']

(LINK, R_MAX, M11, M22, H, GRAVITY_1, GRAVITY_2, STIFFNESS, REST_1, REST_2, BEND) = range(11)
"""Places in :func:`constants`."""

COMMAND = output_slices(2, 2)['command'].start
"""Where the command starts in the step's output (the compiled loop reads it)."""


def constants(model) -> np.ndarray:
    """The constants of a :class:`~softleg_control.models.leg.LegModel` the kernels read.

    ``[b, r_max, M11, M22, h, G1, G2, k, rest1, rest2, MIN_KNEE_BEND]`` (read-only float64).
    """
    body = model.body
    values = np.array([model.params.link_length, model._r_max, body.m11, body.m22, body.h,
                       body.gravity_1, body.gravity_2, body.stiffness, *body.rest, MIN_KNEE_BEND],
                      dtype=np.float64)
    values.flags.writeable = False
    return values


@njit(cache=True)
def _radius_ok(c, r):
    return 0.0 < r < c[R_MAX]


@njit(cache=True)
def from_joints(c, y, y_dot, q, q_dot):
    """:meth:`LegModel.from_joints`: polar ``q = (theta, r)``, ``q_dot`` of joint angles, rates."""
    x1 = y[0]
    x2 = y[1]
    x1_dot = y_dot[0]
    x2_dot = y_dot[1]
    if not (math.isfinite(x1) and math.isfinite(x2) and math.isfinite(x1_dot)
            and math.isfinite(x2_dot)):
        return False
    phi = x1 - x2
    if not c[BEND] <= phi < math.pi:
        return False
    b = c[LINK]
    q[0] = 0.5 * (x1 + x2)
    q[1] = 2.0 * b * math.cos(0.5 * phi)
    s = b * math.sin(0.5 * phi)
    q_dot[0] = 0.5 * (x1_dot + x2_dot)
    q_dot[1] = s * (x2_dot - x1_dot)
    return True


@njit(cache=True)
def energy(c, q, q_dot):
    """:meth:`LegModel.energy` [J] of the polar state; NaN where the Python map raises."""
    theta = q[0]
    r = q[1]
    theta_dot = q_dot[0]
    r_dot = q_dot[1]
    if not (math.isfinite(theta) and _radius_ok(c, r) and math.isfinite(theta_dot)
            and math.isfinite(r_dot)):
        return math.nan
    b = c[LINK]
    half_phi = math.acos(r / (2.0 * b))
    x1 = theta + half_phi
    x2 = theta - half_phi
    half = r_dot / (2.0 * math.sqrt(b * b - 0.25 * r * r))
    v1 = theta_dot - half
    v2 = theta_dot + half
    m12 = c[H] * math.cos(x1 - x2)
    kinetic = 0.5 * (c[M11] * v1 * v1 + 2.0 * m12 * v1 * v2 + c[M22] * v2 * v2)
    e1 = x1 - c[REST_1]   # LegBody.potential's ``x1 - rest1 - d1`` at d1 = 0.0: the same value
    e2 = x2 - c[REST_2]
    potential = (c[GRAVITY_1] * math.cos(x1) + c[GRAVITY_2] * math.cos(x2)
                 + 0.5 * c[STIFFNESS] * (e1 * e1 + e2 * e2))
    return kinetic + potential


@njit(cache=True)
def mass_matrix(c, q, mass):
    """:meth:`LegModel.mass_matrix` into ``mass`` (2, 2); False where the Python map raises."""
    r = q[1]
    if not _radius_ok(c, r):
        return False
    b = c[LINK]
    s = math.sqrt(b * b - 0.25 * r * r)
    h_cos = c[H] * (r * r / (2.0 * b * b) - 1.0)
    m_tr = (c[M22] - c[M11]) / (2.0 * s)
    mass[0, 0] = c[M11] + 2.0 * h_cos + c[M22]
    mass[0, 1] = m_tr
    mass[1, 0] = m_tr
    mass[1, 1] = (c[M11] - 2.0 * h_cos + c[M22]) / (4.0 * s * s)
    return True


@njit(cache=True)
def joint_torques(c, q, tau_q, tau_joints):
    """:meth:`LegModel.joint_torques` ``J^T tau_q`` [N m] into ``tau_joints``; False if refused."""
    r = q[1]
    if not _radius_ok(c, r):
        return False
    b = c[LINK]
    s = math.sqrt(b * b - 0.25 * r * r)
    tau_theta = tau_q[0]
    tau_r = tau_q[1]
    tau_joints[0] = 0.5 * tau_theta - s * tau_r
    tau_joints[1] = 0.5 * tau_theta + s * tau_r
    return True


@njit(cache=True)
def margin(y):
    """:meth:`LegModel.margin`: the knee bend ``x1 - x2`` [rad]."""
    return y[0] - y[1]


control_step = control_step_of(__name__, n=2, m=2, stiffness=STIFFNESS, margin=margin,
                               from_joints=from_joints, energy=energy, mass_matrix=mass_matrix,
                               joint_torques=joint_torques)
"""The controller's normal path on the leg (:func:`.control_step_of`)."""
