"""The regressor of any fixed-base robot description, and the identified description it writes.

Parameters. Each moving link ``i`` (a MuJoCo body with mass) keeps its centre of mass and has
its mass and its inertia scaled by ``s_i`` (``mass_scale_<link>``, the prior's = 1); each spring
``j`` its stiffness ``k_j`` (``stiffness_<spring>`` [N m/rad]) and its moment ``k_j q0_j``
(``spring_moment_<spring>`` [N m], its reference times its stiffness); each joint ``l`` a
viscous damping ``c_l`` (``damping_<joint>`` [N m s/rad]) and a Coulomb friction ``F_l``
(``friction_<joint>`` [N m], its sign smoothed by ``tanh(q_dot / v_s)``). The equations of
motion are linear in them: a link's share of the inverse dynamics is linear in its inertial
parameters, so ``M(q) q_ddot + b(q, q_dot) = sum_i s_i tau_i(q, q_dot, q_ddot)`` with
``tau_i`` MuJoCo's recursive Newton-Euler (``mj_rne``: Coriolis, centrifugal and gravity
forces included) on a copy of the prior's model holding link ``i``'s mass and inertia alone,
and per joint ``l``::

    sum_i s_i tau_i,l = sum_j C_jl (k_j (d_j - y_j) + k_j q0_j) - c_l q_dot_l
                        - F_l tanh(q_dot_l / v_s)

with ``y = C q`` the spring angles (``/joint_states``), ``d`` the motor positions. The common
scale: the first link's mass is taken as known (weighed, as the leg's body mass; the prior's
unless given), its scale ``s_1`` fixed. The effective inertia whose error is bounded is the
trace of ``M`` at the prior's equilibrium.

Output. :func:`identified_urdf` writes the prior's URDF with each link's ``<mass>`` and
``<inertia>`` scaled, each joint's ``<dynamics damping friction>`` and every spring as a
``<softleg:spring>`` of the identified stiffness and reference (the prior's Gazebo springs and
springs YAML folded in, its gravity as ``<softleg:gravity>``): one file that
:func:`~softleg_control.models.description.load_description`, ``softleg-manifold
--robot-description`` and ``softleg-experiment --robot-description`` take alone. URDF priors
with a fixed base only.
"""

from __future__ import annotations

import copy
import math
import xml.etree.ElementTree as ET

import numpy as np

from softleg_control.errors import IdentificationError
from softleg_control.models.description import MASS_BOUND, NAMESPACE, DescriptionModel

__all__ = ['DescriptionRegressor', 'identified_urdf']

_INERTIA = ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')


class DescriptionRegressor:
    """A fixed-base description's equations of motion, linear in its parameters (module docstring).

    Parameters
    ----------
    prior : DescriptionModel
        The prior: its links' masses, centres and inertias up to the scales, its kinematics and
        its springs' coefficients are taken as known, its other values are the prior only.
    coulomb_speed : float
        Speed ``v_s`` [rad/s] smoothing the Coulomb friction's sign.
    friction : bool
        Whether the joints' Coulomb friction is fitted (else zero).
    known_mass : float, optional
        The first link's (:attr:`links`) weighed mass [kg], > 0; the prior's when omitted.

    Raises
    ------
    IdentificationError
        If the prior has a floating base, is not a URDF, has no moving link, or
        ``known_mass`` is not a finite mass > 0.
    """

    def __init__(self, prior: DescriptionModel, coulomb_speed: float = 0.05,
                 friction: bool = True, known_mass: float | None = None) -> None:
        import mujoco

        robot = prior.robot
        if robot.legs.size:
            raise IdentificationError('the prior pins feet: only fixed-base descriptions are '
                                      'identified')
        if ET.fromstring(prior.params.description).tag != 'robot':
            raise IdentificationError('the prior is not a URDF: only URDF descriptions are '
                                      'identified (written back with the identified values)')
        self.prior = prior
        self.coulomb_speed = float(coulomb_speed)
        model = robot.model
        bodies = [b for b in range(1, model.nbody)
                  if model.body_weldid[b] != 0 and model.body_mass[b] > MASS_BOUND]
        if not bodies:
            raise IdentificationError('the prior has no moving link with a mass')
        self.links = tuple(model.body(b).name for b in bodies)
        """The moving links with a mass, MuJoCo's body order; the first one's mass is known."""
        first = float(model.body_mass[bodies[0]])
        if known_mass is not None and not (math.isfinite(known_mass) and known_mass > 0.0):
            raise IdentificationError(f'the known mass of link {self.links[0]!r} must be a '
                                      f'finite mass > 0 kg, got {known_mass!r}')
        self.scale = 1.0 if known_mass is None else float(known_mass) / first
        """The first link's mass scale, its known mass over the prior's."""
        self._models = []
        for b in bodies:
            alone = copy.copy(model)
            keep = np.arange(model.nbody) == b
            alone.body_mass[~keep] = 0.0
            alone.body_inertia[~keep] = 0.0
            self._models.append(alone)
        self._data = mujoco.MjData(model)
        self._qpos, self._dof = robot.qpos, robot.dof
        self._c = robot.spring_matrix
        self._pinv = np.linalg.pinv(self._c)
        self.joint_names = tuple(j.name for j in robot.joints)
        self.springs = tuple(s.name for s in robot.springs)
        self.friction = bool(friction)
        names, units = [], []
        for link in self.links[1:]:
            names.append(f'mass_scale_{link}')
            units.append('1')
        for spring in self.springs:
            names += [f'stiffness_{spring}', f'spring_moment_{spring}']
            units += ['N m/rad', 'N m']
        for joint in self.joint_names:
            names.append(f'damping_{joint}')
            units.append('N m s/rad')
        if self.friction:
            for joint in self.joint_names:
                names.append(f'friction_{joint}')
                units.append('N m')
        self.names, self.units = tuple(names), tuple(units)
        self.positive = tuple(n for n in names if n.startswith(('mass_scale_', 'damping_',
                                                                 'friction_')))
        self.bounded = tuple(n for n in names if n.startswith(('mass_scale_', 'stiffness_')))
        self._last: tuple[tuple[np.ndarray, ...], np.ndarray] | None = None

    # ------------------------------------------------------------------ dynamics

    def _rne(self, model, q, v, a) -> np.ndarray:
        """``M(q) a + b(q, v)`` [N m] of ``model`` at one state, description joint order."""
        import mujoco

        data = self._data
        data.qpos[self._qpos] = q
        data.qvel[self._dof] = v
        data.qacc[self._dof] = a
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_comVel(model, data)
        out = np.empty(model.nv)
        mujoco.mj_rne(model, data, 1, out)
        return out[self._dof]

    def link_torques(self, q, v, a) -> np.ndarray:
        """Each link's share ``tau_i`` [N m] of the inverse dynamics, shape (links, n, joints).

        Parameters
        ----------
        q, v, a : ndarray, shape (n, joints)
            Joint positions [rad], rates [rad/s] and accelerations [rad/s^2].
        """
        key = (q, v, a)
        if self._last is not None and all(np.array_equal(x, y)
                                          for x, y in zip(self._last[0], key, strict=True)):
            return self._last[1]
        out = np.empty((len(self._models), q.shape[0], q.shape[1]))
        for i, model in enumerate(self._models):
            for k in range(q.shape[0]):
                out[i, k] = self._rne(model, q[k], v[k], a[k])
        self._last = (tuple(x.copy() for x in key), out)
        return out

    def _joints(self, y):
        """Joint values of spring values ``y`` (n, springs): ``q = C^+ y``."""
        return y @ self._pinv.T

    def rows(self, x, v, a, d):
        """``(A, y)`` of the equations (module docstring); inputs shape (n, springs)."""
        q, qd, qdd = self._joints(x), self._joints(v), self._joints(a)
        tau = self.link_torques(q, qd, qdd)
        n, joints = q.shape
        columns = [tau[i] for i in range(1, len(self.links))]
        for j in range(len(self.springs)):
            stretch = (d[:, j] - x[:, j])[:, None]
            columns += [-stretch * self._c[j], -np.ones((n, 1)) * self._c[j]]
        eye = np.eye(joints)
        columns += [qd[:, [i]] * eye[i] for i in range(joints)]
        if self.friction:
            smooth = np.tanh(qd / self.coulomb_speed)
            columns += [smooth[:, [i]] * eye[i] for i in range(joints)]
        # column (n, joints) -> joint-major rows (joints n,)
        matrix = np.column_stack([c.T.reshape(-1) for c in columns])
        return matrix, -self.scale * tau[0].T.reshape(-1)

    def _mass_matrices(self, q) -> np.ndarray:
        """Each link's ``M_i(q)`` [kg m^2], shape (links, joints, joints): rne differences."""
        joints = q.size
        zero = np.zeros(joints)
        out = np.empty((len(self._models), joints, joints))
        for i, model in enumerate(self._models):
            bias = self._rne(model, q, zero, zero)
            for c in range(joints):
                out[i, :, c] = self._rne(model, q, zero, np.eye(joints)[c]) - bias
        return out

    def inertia_coefficients(self) -> tuple[float, np.ndarray]:
        """``trace M`` [kg m^2] at the prior's equilibrium as ``(part, coefficients)``."""
        q = np.asarray(self.prior.equilibrium(), dtype=float)   # a fixed base: every joint
        traces = np.trace(self._mass_matrices(q), axis1=1, axis2=2)
        coefficients = np.zeros(len(self.names))
        for i, link in enumerate(self.links[1:], start=1):
            coefficients[self.names.index(f'mass_scale_{link}')] = traces[i]
        return self.scale * float(traces[0]), coefficients

    def scales(self, values: dict[str, float]) -> np.ndarray:
        """Each link's mass scale, the first's :attr:`scale` (known), shape (links,)."""
        return np.array([self.scale] + [values[f'mass_scale_{link}']
                                        for link in self.links[1:]])

    def predicted_acceleration(self, values: dict[str, float], x, v, d) -> np.ndarray:
        """Spring-angle accelerations [rad/s^2] the fitted robot predicts at ``x, v, d``.

        MuJoCo's ``M`` (``mj_crb``) and bias forces (``mj_rne``) of the prior's model with the
        links' masses and inertias scaled.
        """
        import mujoco

        q, qd = self._joints(x), self._joints(v)
        model = copy.copy(self.prior.robot.model)
        for link, scale in zip(self.links, self.scales(values), strict=True):
            b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link)
            model.body_mass[b] *= scale
            model.body_inertia[b] *= scale
        joints = q.shape[1]
        k = np.array([values[f'stiffness_{j}'] for j in self.springs])
        moment = np.array([values[f'spring_moment_{j}'] for j in self.springs])
        damping = np.array([values[f'damping_{j}'] for j in self.joint_names])
        friction = (np.array([values[f'friction_{j}'] for j in self.joint_names])
                    if self.friction else np.zeros(joints))
        zero = np.zeros(joints)
        data, dof = self._data, self._dof
        full = np.empty((model.nv, model.nv))
        out = np.empty_like(q)
        for n in range(q.shape[0]):
            bias = self._rne(model, q[n], qd[n], zero)   # leaves the kinematics of q[n]
            mujoco.mj_crb(model, data)
            mujoco.mj_fullM(model, data, full)
            mass = full[np.ix_(dof, dof)]
            force = (self._c.T @ (k * (d[n] - x[n]) + moment) - damping * qd[n]
                     - friction * np.tanh(qd[n] / self.coulomb_speed))
            out[n] = np.linalg.solve(mass, force - bias)
        return out @ self._c.T

    # ------------------------------------------------------------------ result

    def identified(self, values: dict[str, float], errors: dict[str, float]
                   ) -> tuple[str, DescriptionModel]:
        """The identified description's URDF text and its model (:func:`identified_urdf`)."""
        from softleg_control.models.description import load_description

        text = identified_urdf(self, values)
        return text, load_description(text)


def identified_urdf(regressor: DescriptionRegressor, values: dict[str, float]) -> str:
    """The prior's URDF with the identified values of ``regressor`` (module docstring).

    Raises
    ------
    IdentificationError
        If a scaled link has no ``<inertial>`` in the prior's URDF.
    """
    ET.register_namespace('softleg', NAMESPACE)
    prior = regressor.prior
    root = ET.fromstring(prior.params.description)
    scales = dict(zip(regressor.links, regressor.scales(values), strict=True))
    for link in root.findall('link'):
        scale = scales.get(link.get('name'))
        if scale is None:
            continue
        inertial = link.find('inertial')
        if inertial is None or inertial.find('mass') is None:
            raise IdentificationError(f'link {link.get("name")!r}: no <inertial><mass> in the '
                                      'prior to scale')
        mass = inertial.find('mass')
        mass.set('value', repr(float(mass.get('value')) * float(scale)))
        inertia = inertial.find('inertia')
        if inertia is not None:
            for name in _INERTIA:
                if inertia.get(name) is not None:
                    inertia.set(name, repr(float(inertia.get(name)) * float(scale)))
    for joint in root.findall('joint'):
        name = joint.get('name')
        if name not in regressor.joint_names:
            continue
        dynamics = joint.find('dynamics')
        if dynamics is None:
            dynamics = ET.SubElement(joint, 'dynamics')
        dynamics.set('damping', repr(max(float(values[f'damping_{name}']), 0.0)))
        friction = values.get(f'friction_{name}', 0.0)
        dynamics.set('friction', repr(max(float(friction), 0.0)))
    for gazebo in root.findall('gazebo'):
        for tag in ('springStiffness', 'springReference'):
            for child in gazebo.findall(tag):
                gazebo.remove(child)
        if len(gazebo) == 0:
            root.remove(gazebo)
    for tag in ('spring', 'gravity'):
        for element in root.findall(f'{{{NAMESPACE}}}{tag}'):
            root.remove(element)
    ET.SubElement(root, f'{{{NAMESPACE}}}gravity', value=repr(prior.robot.gravity))
    for spring in prior.robot.springs:
        k = values[f'stiffness_{spring.name}']
        element = ET.SubElement(root, f'{{{NAMESPACE}}}spring', name=spring.name,
                                stiffness=repr(k),
                                reference=repr(values[f'spring_moment_{spring.name}'] / k))
        for joint, c in spring.coefficients:
            ET.SubElement(element, f'{{{NAMESPACE}}}joint', name=joint, coefficient=repr(c))
    ET.indent(root)
    return ET.tostring(root, encoding='unicode') + '\n'
