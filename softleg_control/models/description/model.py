"""The description model: a compiled robot description as a :class:`MechanicalModel`.

See :mod:`softleg_control.models.description` for the springs, the coordinates and the
dynamics.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from typing import Any

import numpy as np

from softleg_control.errors import DescriptionError, SingularStateError, StateError
from softleg_control.models.base import MechanicalModel, RunDefaults
from softleg_control.models.description.read import (
    INERTIA_BOUND,
    JOINT_UNITS,
    MASS_BOUND,
    DescriptionParameters,
    Joint,
    compile_robot,
    read_text,
)

__all__ = ['DescriptionModel', 'FLOATING_ADAPTATION', 'load_description']

_IK_TOL = 1e-14        # foot position error of the inverse kinematics [m]
_IK_ITERATIONS = 50
_UNREACHABLE = 1e30    # potential [J] the equilibrium's start search gives unreachable states
_HESSIAN_STEP = 1e-4   # step [rad or m] of the start search's first Hessian

FLOATING_ADAPTATION = {'adaptation_kp': 50.0, 'adaptation_ki': 5.0}
"""A floating base's adaptive gains [N/J or N m/J, N/(J s) or N m/(J s)]
(:mod:`~softleg_control.control.adaptive`). Its body modes carry tens of mJ at their targets
and push with ``c = <|theta_dot|> ~ (2/pi) omega A``, 0.06-0.08 m/s for a few mm of heave:
the leg's 2 and 1.5 (``c ~ 0.33 rad/s``) leave the energy loop ``s^2 + c k_P s + c k_I`` at
0.35 rad/s with damping ratio 0.23 (the planar quadruped's 1 cm heave 20 % high after 15 s),
these at ``c k_P ~ 3-4 1/s``, still 3-8 times slower than the modes (12-31 rad/s)."""

# ----------------------------------------------------------------------- the model


class DescriptionModel(MechanicalModel):
    """A robot description as a mechanical model (module docstring).

    Coordinates, units and joints are the description's (instance attributes). A description
    names no modes: they are chosen by their 1-based index in ascending linear frequency
    (:meth:`MechanicalModel.mode`).

    Parameters
    ----------
    params : DescriptionParameters
        The description and springs texts.

    Raises
    ------
    DescriptionError
        If the description or the springs are malformed (one line naming the element).
    """

    name = 'description'
    Parameters = DescriptionParameters
    margin_name = 'distance to a joint limit'
    companions = {'visuals': 'softleg_control.bags.visuals:description_visuals',
                  'scene': 'softleg_control.bags.animation:ChainScene',
                  'simulation': 'softleg_sim.description:DescriptionSimulation',
                  'metrics': 'softleg_control.bags.description_metrics:bag_metrics',
                  'excitation': 'softleg_control.identification.excite:spring_excitation'}
    runs = RunDefaults('description.yaml', 15.0, True)

    def __init__(self, params: DescriptionParameters) -> None:
        import mujoco
        if not isinstance(params, DescriptionParameters):
            raise DescriptionError(f'description parameters must be DescriptionParameters, '
                                   f'got {params!r}')
        self.params = params
        self.robot = compile_robot(params)
        robot = self.robot
        self.coordinates = tuple(robot.joints[i].name for i in robot.base)
        self.units = tuple(JOINT_UNITS[robot.joints[i].kind] for i in robot.base)
        self.joints = tuple(s.name for s in robot.springs)
        self._data = mujoco.MjData(robot.model)
        self._floating = robot.legs.size > 0
        self.free_body = self._floating
        """A floating base stands on its feet: its simulation measures the base's pose too."""
        if not self._floating:
            self._pinv = np.linalg.pinv(robot.spring_matrix)
            self._torque_map = np.linalg.pinv(robot.spring_matrix.T)
        eye = np.eye(len(self.joints))
        self._springs_on_coordinates = (not self._floating and self._pinv.shape == eye.shape
                                        and np.array_equal(self._pinv, eye)
                                        and np.array_equal(self._torque_map, eye))
        """One spring on each coordinate, ``C = C^+ = I`` exactly: the fixed-base float paths
        (:meth:`from_joints`, :meth:`joint_torques`, :meth:`margin`) skip the products, whose
        result would be the same numbers."""
        nv = robot.model.nv
        self._mass = np.zeros((nv, nv))
        self._rates = np.zeros(nv)
        """A fixed base's joint rates for :meth:`energy` (every entry written there)."""
        self._momentum = np.zeros(nv)
        self._total_mass = float(robot.model.body_subtreemass[0])
        """Every body's mass [kg] (the world's subtree)."""
        self._last_q: tuple[np.ndarray, ...] | None = None
        """The last floating-base pose and :meth:`_pinned` of it."""
        self._last_pose: tuple[np.ndarray, np.ndarray] | None = None
        """The last spring angles and :meth:`_pose` of them."""
        self._foot_jac = np.zeros((3 * len(robot.feet), robot.model.nv))
        self._chains = _chains(robot) if self._floating else None
        if self._chains is not None:
            chains = np.array(self._chains)
            self._blocks = (3 * np.arange(len(chains))[:, None, None] + np.arange(3)[:, None],
                            robot.dof[robot.legs][chains][:, None, :],
                            robot.legs[chains])
            """Fancy indices of the feet's blocks in the feet's Jacobian, ``(rows (F, 3, 1),
            columns (F, 1, k))``, and of their joints, ``(F, k)`` into every joint."""
            self._kept: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
            try:
                self._pinned(robot.rest[robot.base])
            except SingularStateError:   # a rest pose the feet cannot reach: SVD throughout
                pass
            else:
                self._kept = _kept_blocks(self._foot_jac[self._blocks[0], self._blocks[1]])
            """The feet's blocks' rows and columns not zero at the rest pose, where these
            form square blocks invertible there, and the mask of the others (a planar leg's
            row across its plane, a foot pivot's column), else None (:func:`_block_inverses`)."""
            self._last_q = None
        self._lower = np.array([j.lower for j in robot.joints])
        self._upper = np.array([j.upper for j in robot.joints])
        self._lower_floats, self._upper_floats = self._lower.tolist(), self._upper.tolist()
        dof = robot.dof
        self._qpos_at, self._dof_at = _contiguous(robot.qpos), _contiguous(dof)
        """``robot.qpos`` and ``robot.dof`` as slices where they are contiguous (a chain's):
        the fixed-base float paths write MuJoCo's arrays through them."""
        self._dof_order = (None if np.array_equal(dof, np.arange(nv)) else np.ix_(dof, dof))
        """Rows and columns of MuJoCo's M in description order (None: the same order)."""
        self._last_mass: tuple[tuple[float, ...] | None, np.ndarray | None] = (None, None)
        """``(q, M(q))`` of the last fixed-base float state (:meth:`_fixed_mass_matrix`)."""
        if not self._floating:
            self._check_moving_mass()

    def __repr__(self) -> str:
        return f'DescriptionModel(coordinates={self.coordinates}, joints={self.joints})'

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> DescriptionModel:
        """The model of ``robot_description`` (text or path) and ``springs_file`` (optional).

        Raises
        ------
        DescriptionError
            If ``robot_description`` is missing or a text is malformed.
        """
        source = params.get('robot_description')
        if not source:
            raise DescriptionError('parameter robot_description (URDF/MJCF text or path) is '
                                   'required')
        springs = params.get('springs_file') or None
        return load_description(source, springs)

    # ------------------------------------------------------------------ exposed data

    @property
    def joint_stiffness(self) -> tuple[float, ...]:
        """Each spring's ``k`` [N m/rad], shape (m,)."""
        return tuple(float(k) for k in self.robot.stiffness)

    @property
    def spring_matrix(self) -> np.ndarray:
        """``C = dy/d(joints)``, shape (m, N) over every non-fixed joint."""
        return self.robot.spring_matrix.copy()

    @property
    def description_joints(self) -> tuple[Joint, ...]:
        """Every non-fixed joint of the description (limits, effort, damping, friction)."""
        return self.robot.joints

    @property
    def damping(self) -> dict[str, float]:
        """Viscous damping of each joint [N m s/rad] (exposed for simulators; not applied)."""
        return {j.name: j.damping for j in self.robot.joints}

    @property
    def friction(self) -> dict[str, float]:
        """Dry friction of each joint [N m] (exposed for simulators; not applied)."""
        return {j.name: j.friction for j in self.robot.joints}

    @property
    def gravity(self) -> float:
        """Gravity along -z [m/s^2]."""
        return self.robot.gravity

    def rest_guess(self) -> np.ndarray:
        """A start for the equilibrium search, shape (n,): the potential's nearby minimum.

        From the springs' rest pose (least squares ``C q = q0``; the base at its joints' zero),
        BFGS on ``V(q)`` to a gradient of 1e-6 (base poses the feet cannot reach count as
        :data:`_UNREACHABLE`), its first inverse Hessian that of ``V`` at the start where it is
        positive definite (central differences, step :data:`_HESSIAN_STEP`: a first step of
        Newton's size, not of the gradient's, which would leave the reachable poses);
        :meth:`equilibrium` then refines the root of ``q_ddot = 0``.
        """
        start = self.robot.rest[self.robot.base].copy()

        def energy(q):
            try:
                return float(self.potential(q))
            except StateError:
                return _UNREACHABLE

        # imported here, not with the module: scipy.optimize is most of a node's start-up
        from scipy.optimize import minimize

        options: dict[str, Any] = {'gtol': 1e-6}
        hessian = _hessian(energy, start, _HESSIAN_STEP)
        if np.all(np.isfinite(hessian)) and np.all(np.linalg.eigvalsh(hessian) > 0.0):
            inverse = np.linalg.inv(hessian)
            options['hess_inv0'] = 0.5 * (inverse + inverse.T)   # exactly symmetric
        result = minimize(energy, start, method='BFGS', options=options)
        return result.x if result.fun < _UNREACHABLE else start

    # ------------------------------------------------------------------ controller bounds

    @property
    def effort_limits(self) -> tuple[float, ...] | None:
        """Each spring's largest torque [N m], shape (m,): its joint's ``<limit effort>``.

        Defined where every spring acts on one joint with a finite effort; None otherwise (a
        spring over several joints has no single effort to take).
        """
        joints = self.robot.joints
        efforts = []
        for row in self.robot.spring_matrix:
            spanned = np.flatnonzero(row)
            if spanned.size != 1 or not math.isfinite(joints[spanned[0]].effort):
                return None
            efforts.append(float(joints[spanned[0]].effort / abs(row[spanned[0]])))
        return tuple(efforts)

    def controller_defaults(self) -> dict[str, Any]:
        """``max_joint_angle`` [rad] beyond the joint limits; a floating base's adaptive gains.

        The gains: :data:`FLOATING_ADAPTATION`. A spring's angle ``y_i = sum_j c_ij q_j``
        stays within ``sum_j |c_ij| max(|lower_j|, |upper_j|)``; the controller's garbage
        bound is the largest of these (at least the default 2 pi). Joints without limits keep
        the default.
        """
        reach = np.array([max(abs(j.lower), abs(j.upper)) for j in self.robot.joints])
        spans = np.abs(self.robot.spring_matrix)
        weighted = np.multiply(spans, reach, out=np.zeros_like(spans), where=spans > 0.0)
        bound = float(np.max(weighted.sum(axis=1)))   # inf * 0 never taken: no NaN
        defaults = dict(FLOATING_ADAPTATION) if self._floating else {}
        if math.isfinite(bound):
            defaults['max_joint_angle'] = max(2.0 * math.pi, bound)
        return defaults

    # ------------------------------------------------------------------ validation

    def _check_moving_mass(self) -> None:
        """Refuse a joint whose motion moves (next to) no mass: its M(q) row is singular."""
        import mujoco
        data, robot = self._data, self.robot
        data.qpos[robot.qpos] = robot.rest
        mujoco.mj_fwdPosition(robot.model, data)
        mujoco.mj_fullM(robot.model, data, self._mass)
        diagonal = np.diag(self._mass)[robot.dof]
        for joint, value in zip(robot.joints, diagonal, strict=True):
            if value < 1e3 * max(MASS_BOUND, INERTIA_BOUND):
                raise DescriptionError(f'joint {joint.name!r} moves no mass (its links and '
                                       'their children are massless)')

    def _vectors(self, name: str, value, n: int) -> np.ndarray:
        array = np.asarray(value, dtype=float)
        if array.shape[:1] != (n,):
            raise StateError(f'{name} must have {n} entries (axis 0), got shape {array.shape}')
        if not np.all(np.isfinite(array)):
            raise StateError(f'{name} must be finite, got {value!r}')
        return array

    def check(self, q) -> None:
        """Raise where ``q`` is non-finite, or a joint is at or beyond a limit.

        Raises
        ------
        StateError
            If an entry is not finite or ``q`` has the wrong length.
        SingularStateError
            If a joint (a coordinate, or a leg's joint by inverse kinematics) is at or beyond
            one of its position limits, or the inverse kinematics fail.
        """
        q = self._vectors('coordinates q', q, len(self.coordinates))
        for sample in q.reshape(q.shape[0], -1).T:
            if self._floating:   # the base's own limits first (a floating pitch of pi/2)
                self._check_limits(sample, self.robot.base)
            self._check_limits(self._all_joints(sample))

    def _check_limits(self, values: np.ndarray, indices=None) -> None:
        """Refuse ``values`` of the joints ``indices`` (default every joint) at a limit."""
        joints = self.robot.joints
        chosen = joints if indices is None else [joints[i] for i in indices]
        for joint, value in zip(chosen, values, strict=True):
            if not joint.lower < value < joint.upper:
                raise SingularStateError(
                    f'joint {joint.name!r} at {float(value)!r} '
                    f'{JOINT_UNITS[joint.kind]} is at or beyond its limits [{joint.lower!r}, '
                    f'{joint.upper!r}]')

    def margin(self, y) -> float:
        """Distance [rad or m] of spring angles ``y`` to the nearest joint limit (inf: none)."""
        if not self._floating and _floats(len(self.joints), y):
            if self._springs_on_coordinates:   # floats alone: no array for n values
                return float(min(min(map(operator.sub, y, self._lower_floats)),
                                 min(map(operator.sub, self._upper_floats, y))))
            joints = self._pinv @ np.array(y)
        else:
            q, _ = self.from_joints(y, np.zeros(len(self.joints)))
            joints = self._all_joints(np.asarray(q, dtype=float))
        return float(np.minimum(joints - self._lower, self._upper - joints).min())

    # ------------------------------------------------------------------ kinematics

    def _all_joints(self, q: np.ndarray) -> np.ndarray:
        """Every joint's position, shape (N,), of the coordinates ``q`` (n,)."""
        if not self._floating:
            return q
        return self._pinned(q)[0].copy()

    def _pinned(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Floating base at ``q`` (n,): ``(joints (N,), pinv(J_legs), J_base)``, state loaded.

        The legs' joints by Newton on the feet's positions (``mj_jacBody`` of each foot, least
        squares), from the last solution moved to first order, ``A (q - q_last)``, so that a
        nearby pose (the next control step, the next sample of a fit) starts within
        ``O(|q - q_last|^2)`` of its solution; ``J_legs``, ``J_base`` (3 feet, legs or n) the
        feet's Jacobians over the legs' and the base's joints at the solution, ``pinv(J_legs)``
        its pseudo-inverse (the least-squares solution of every system in ``J_legs``). Where
        each leg joint moves one foot alone (:attr:`_chains`), ``J_legs`` is block diagonal
        and each foot's block is solved and inverted on its own, all feet in one stacked call.
        The MjData holds the joints' kinematics and ``mj_comPos`` on return. The last call is
        kept.
        """
        import mujoco
        robot = self.robot
        model, data = robot.model, self._data
        last = self._last_q
        if last is not None and np.array_equal(last[0], q):
            data.qpos[robot.qpos] = last[1]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            return last[1:]
        if last is None:
            joints = robot.rest.copy()
        else:
            joints = last[1].copy()
            joints[robot.legs] -= last[2] @ (last[3] @ (q - last[0]))
        joints[robot.base] = q
        jac, legs, chains = self._foot_jac, robot.dof[robot.legs], self._chains
        if chains is not None:
            rows, columns, moved = self._blocks
        for _ in range(_IK_ITERATIONS):
            data.qpos[robot.qpos] = joints
            mujoco.mj_kinematics(model, data)
            error = data.xpos[robot.feet, :] - robot.foot_targets
            mujoco.mj_comPos(model, data)
            for i, b in enumerate(robot.feet):
                mujoco.mj_jacBody(model, data, jac[3 * i:3 * i + 3], None, b)
            converged = np.max(np.abs(error)) <= _IK_TOL
            if chains is None:
                if converged:
                    break
                step, *_ = np.linalg.lstsq(jac[:, legs], error.ravel(), rcond=None)
                joints[robot.legs] -= step
                continue
            inverses = _block_inverses(jac[rows, columns], self._kept)
            if converged:
                break
            joints[moved] -= np.einsum('fij,fj->fi', inverses, error)
        else:
            raise SingularStateError(f'no leg configuration pins the feet at the base pose '
                                     f'{q.tolist()} (inverse kinematics: foot error '
                                     f'{float(np.max(np.abs(error)))!r} m)')
        if chains is None:
            j_legs = jac[:, legs]
            inverse = np.linalg.pinv(j_legs, rcond=max(j_legs.shape) * np.finfo(float).eps)
        else:
            inverse = np.zeros((legs.size, jac.shape[0]))
            for i, chain in enumerate(chains):
                inverse[chain, 3 * i:3 * i + 3] = inverses[i]
        self._last_q = (q.copy(), joints, inverse, jac[:, robot.dof[robot.base]])
        return self._last_q[1:]

    def joint_state(self, q, q_dot) -> tuple[np.ndarray, np.ndarray]:
        """Every non-fixed joint's position and rate, shape (N,) each, at ``(q, q_dot)`` (n,).

        Fixed base: ``q``, ``q_dot``; floating base: the legs' joints by inverse kinematics
        (the feet where the model pins them) and their rates ``A q_dot``.
        """
        n = len(self.coordinates)
        q = self._vectors('coordinates q', q, n)
        q_dot = self._vectors('rates q_dot', q_dot, n)
        joints, a = self._joint_map(q)
        return joints.copy(), a @ q_dot

    def _joint_map(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every joint of ``q`` and ``A = d(joints)/dq`` (N, n): identity columns fixed-base.

        Floating: ``J_legs dlegs + J_base dbase = 0`` (the feet stay pinned), ``dlegs/dbase =
        -pinv(J_legs) J_base`` (:meth:`_pinned`; its state stays loaded).
        """
        robot = self.robot
        n, total = len(self.coordinates), len(robot.joints)
        a = np.zeros((total, n))
        a[robot.base, np.arange(n)] = 1.0
        if not self._floating:
            return q, a
        joints, inverse, j_base = self._pinned(q)
        a[robot.legs] = -inverse @ j_base
        return joints.copy(), a

    @property
    def links(self) -> tuple[str, ...]:
        """The description's links, root first (MuJoCo's bodies but its world)."""
        model = self.robot.model
        return tuple(model.body(b).name for b in range(1, model.nbody))

    @property
    def link_parents(self) -> tuple[int, ...]:
        """Each link's parent, an index into :attr:`links` (-1: on the world, a root)."""
        return tuple(int(p) - 1 for p in self.robot.model.body_parentid[1:])

    @property
    def link_centres(self) -> np.ndarray:
        """Each link's centre of mass in its own frame [m], shape (links, 3)."""
        return self.robot.model.body_ipos[1:].copy()

    def link_poses(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Each link's frame in the world at coordinates ``q`` (n,): ``(positions, rotations)``.

        Positions [m] shape (links, 3), rotations unit quaternions ``(w, x, y, z)`` shape
        (links, 4), in :attr:`links` order: MuJoCo's forward kinematics of every joint
        (a floating base's legs by :meth:`_all_joints`). A URDF link's frame is its joint's
        origin; the root link's is the world's.
        """
        import mujoco
        q = self._vectors('coordinates q', q, len(self.coordinates))
        if q.ndim != 1:
            raise StateError(f'link poses take one state, got coordinates of shape {q.shape}')
        self.check(q)
        robot = self.robot
        data = self._data
        data.qpos[robot.qpos] = self._all_joints(q)
        mujoco.mj_kinematics(robot.model, data)
        return data.xpos[1:].copy(), data.xquat[1:].copy()

    def to_joints(self, q, q_dot):
        """Spring angles and rates ``(y [rad], y_dot [rad/s])``, each shape (m, ...)."""
        n = len(self.coordinates)
        q = self._vectors('coordinates q', q, n)
        q_dot = self._vectors('rates q_dot', q_dot, n)
        q, q_dot = np.broadcast_arrays(q, q_dot)
        c = self.robot.spring_matrix
        if not self._floating:
            return (np.einsum('ij,j...->i...', c, q), np.einsum('ij,j...->i...', c, q_dot))
        shape = q.shape[1:]
        flat_q, flat_v = q.reshape(n, -1), q_dot.reshape(n, -1)
        y = np.empty((len(self.joints), flat_q.shape[1]))
        y_dot = np.empty_like(y)
        for s in range(flat_q.shape[1]):
            joints, a = self._joint_map(flat_q[:, s])
            y[:, s] = c @ joints
            y_dot[:, s] = c @ a @ flat_v[:, s]
        m = len(self.joints)
        return y.reshape((m,) + shape), y_dot.reshape((m,) + shape)

    def from_joints(self, y, y_dot):
        """``(q, q_dot)`` of spring angles ``y`` [rad] and rates [rad/s], shape (m, ...).

        Fixed base: ``q = C^+ y`` (exact: ``C`` has full column rank). Floating base: the base
        pose whose spring angles fit ``y`` best (Gauss-Newton from the rest pose), and
        ``q_dot`` the least-squares solution of ``C A q_dot = y_dot``.
        """
        m = len(self.joints)
        if not self._floating and _floats(m, y, y_dot):
            if self._springs_on_coordinates:
                return tuple(y), tuple(y_dot)
            return tuple((self._pinv @ y).tolist()), tuple((self._pinv @ y_dot).tolist())
        y = self._vectors('joint positions y', y, m)
        y_dot = self._vectors('joint rates y_dot', y_dot, m)
        y, y_dot = np.broadcast_arrays(y, y_dot)
        if not self._floating:
            return (np.einsum('ij,j...->i...', self._pinv, y),
                    np.einsum('ij,j...->i...', self._pinv, y_dot))
        n, shape = len(self.coordinates), y.shape[1:]
        flat_y, flat_v = y.reshape(m, -1), y_dot.reshape(m, -1)
        q = np.empty((n, flat_y.shape[1]))
        q_dot = np.empty_like(q)
        c = self.robot.spring_matrix
        for s in range(flat_y.shape[1]):
            q[:, s] = self._pose(flat_y[:, s])
            _, a = self._joint_map(q[:, s])
            q_dot[:, s], *_ = np.linalg.lstsq(c @ a, flat_v[:, s], rcond=None)
        return q.reshape((n,) + shape), q_dot.reshape((n,) + shape)

    def _pose(self, y: np.ndarray) -> np.ndarray:
        """The floating base pose (n,) whose spring angles fit ``y`` (m,) best.

        Gauss-Newton on ``C joints(q) = y`` until a step is below 1e-13, from the last answer
        (the last pinned pose, or the equilibrium search's start, before the first); the answer
        is the pose that step starts from (quadratic convergence: within ~1e-16 of it; it is
        the pose last pinned, so that ``from_joints``' map of it is kept), and is kept, so that
        the same ``y`` (:meth:`margin`, then the control law, at one step) is solved once.
        """
        last = self._last_pose
        if last is not None and np.array_equal(last[0], y):
            return last[1].copy()
        c = self.robot.spring_matrix
        if last is not None:
            guess = last[1].copy()
        else:
            guess = self.rest_guess() if self._last_q is None else self._last_q[0].copy()
        for _ in range(_IK_ITERATIONS):
            joints, a = self._joint_map(guess)
            step, *_ = np.linalg.lstsq(c @ a, y - c @ joints, rcond=None)
            if np.max(np.abs(step)) < 1e-13:
                break
            guess = guess + step
        self._last_pose = (y.copy(), guess.copy())
        return guess

    def joint_torques(self, q, tau_q):
        """Least-norm spring torques ``tau_y`` [N m], shape (m, ...): ``(C A)^T tau_y = tau_q``."""
        n = len(self.coordinates)
        if not self._floating and _floats(n, tau_q):
            if self._springs_on_coordinates:
                return tuple(tau_q)
            return tuple((self._torque_map @ tau_q).tolist())
        tau = self._vectors('generalized forces tau_q', tau_q, n)
        if not self._floating:
            return np.einsum('ij,j...->i...', self._torque_map, tau)
        q = self._vectors('coordinates q', q, n)
        q, tau = np.broadcast_arrays(q, tau)
        shape, c = q.shape[1:], self.robot.spring_matrix
        flat_q, flat_t = q.reshape(n, -1), tau.reshape(n, -1)
        out = np.empty((len(self.joints), flat_q.shape[1]))
        for s in range(flat_q.shape[1]):
            _, a = self._joint_map(flat_q[:, s])
            out[:, s] = np.linalg.pinv((c @ a).T) @ flat_t[:, s]
        return out.reshape((len(self.joints),) + shape)

    # ------------------------------------------------------------------ dynamics

    def _load(self, joints: np.ndarray, rates: np.ndarray | None = None) -> None:
        """Put every joint's position (and rate) into the MjData and run the position stage."""
        import mujoco
        robot, data = self.robot, self._data
        data.qpos[robot.qpos] = joints
        data.qvel[:] = 0.0
        if rates is not None:
            data.qvel[robot.dof] = rates
        mujoco.mj_fwdPosition(robot.model, data)

    def _full_mass(self) -> np.ndarray:
        """M over every joint in description order, shape (N, N), of the loaded state."""
        import mujoco
        mujoco.mj_fullM(self.robot.model, self._data, self._mass)
        if self._dof_order is None:
            return self._mass.copy()
        return self._mass[self._dof_order]

    def _spring_force(self, joints: np.ndarray) -> np.ndarray:
        """``C^T K (q0 - C q)`` [N m], the springs' generalized force on every joint (N,)."""
        robot = self.robot
        stretch = robot.reference - robot.spring_matrix @ joints
        return robot.spring_matrix.T @ (robot.stiffness * stretch)

    def _samples(self, arrays, names):
        n = len(self.coordinates)
        values = [self._vectors(name, value, n) for name, value in zip(names, arrays,
                                                                       strict=True)]
        values = np.broadcast_arrays(*values)
        shape = values[0].shape[1:]
        return [v.reshape(n, -1) for v in values], shape

    def mass_matrix(self, q):
        """Mass matrix ``M(q)`` [kg m^2, kg m, kg], shape (..., n, n) (``A^T M A`` floating).

        A fixed-base state of floats (the control loop) takes ``mj_kinematics``, ``mj_comPos``,
        ``mj_crb`` and ``mj_fullM`` alone and gives a read-only array, the last one's kept (the
        controller asks twice at one state).
        """
        import mujoco
        if not self._floating and _floats(len(self.coordinates), q):
            return self._fixed_mass_matrix(tuple(q))
        (flat,), shape = self._samples([q], ['coordinates q'])
        n = len(self.coordinates)
        out = np.empty((flat.shape[1], n, n))
        for s in range(flat.shape[1]):
            joints, a = self._joint_map(flat[:, s])
            if self._floating:
                mujoco.mj_crb(self.robot.model, self._data)   # positions loaded by _pinned
            else:
                self._load(joints)
            out[s] = a.T @ self._full_mass() @ a
        return out.reshape(shape + (n, n))

    def _fixed_mass_matrix(self, q: tuple[float, ...]) -> np.ndarray:
        """:meth:`mass_matrix` of one fixed-base state of floats: a read-only array (n, n)."""
        import mujoco
        last_q, last = self._last_mass
        if q == last_q:
            return last
        data, model = self._data, self.robot.model
        data.qpos[self._qpos_at] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_crb(model, data)
        mass = self._full_mass()
        mass.flags.writeable = False
        self._last_mass = (q, mass)
        return mass

    def kinetic_energy(self, q, q_dot):
        """Kinetic energy ``1/2 q_dot^T M(q) q_dot`` [J] (floats for a fixed-base float state)."""
        n = len(self.coordinates)
        if not self._floating and _floats(n, q, q_dot):
            v = np.array(q_dot, dtype=float)
            return 0.5 * float(v @ self._fixed_mass_matrix(tuple(q)) @ v)
        return super().kinetic_energy(q, q_dot)

    def energy(self, q, q_dot):
        """Total energy ``T + V`` [J] (a float for a fixed-base float state).

        A fixed-base state of floats (the controller's reference, every step) takes one
        ``mj_kinematics`` for both parts: ``V`` from the height of the centre of mass
        (``mj_comPos``), ``T = 1/2 q_dot . mj_mulM(q_dot)`` after ``mj_crb`` (no dense ``M``).
        """
        import mujoco
        n = len(self.coordinates)
        if self._floating or not _floats(n, q, q_dot):
            return super().energy(q, q_dot)
        robot, data, model = self.robot, self._data, self.robot.model
        data.qpos[self._qpos_at] = q
        position = data.qpos[self._qpos_at]   # q as floats (a view where it is a slice)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_crb(model, data)
        rates, momentum = self._rates, self._momentum
        rates[self._dof_at] = q_dot
        mujoco.mj_mulM(model, data, momentum, rates)
        if not self._springs_on_coordinates:
            position = robot.spring_matrix @ position
        stretch = position - robot.reference
        return (0.5 * float(rates @ momentum)   # mj_comPos's centre of mass: sum_b m_b z_b
                + robot.gravity * self._total_mass * float(data.subtree_com[0, 2])
                + 0.5 * float(robot.stiffness @ (stretch * stretch)))

    def potential(self, q):
        """``V = sum_b m_b g z_b + sum_s k_s/2 (y_s - q0_s)^2`` [J], shape (...)."""
        import mujoco
        if not self._floating and _floats(len(self.coordinates), q):
            robot, data = self.robot, self._data
            data.qpos[robot.qpos] = q
            mujoco.mj_kinematics(robot.model, data)
            stretch = robot.spring_matrix @ np.array(q) - robot.reference
            return (robot.gravity * float(robot.model.body_mass @ data.xipos[:, 2])
                    + 0.5 * float(robot.stiffness @ (stretch * stretch)))
        (flat,), shape = self._samples([q], ['coordinates q'])
        robot = self.robot
        masses = robot.model.body_mass
        out = np.empty(flat.shape[1])
        for s in range(flat.shape[1]):
            joints = self._all_joints(flat[:, s])
            self._data.qpos[robot.qpos] = joints
            mujoco.mj_kinematics(robot.model, self._data)
            stretch = robot.spring_matrix @ joints - robot.reference
            out[s] = (robot.gravity * float(masses @ self._data.xipos[:, 2])
                      + 0.5 * float(robot.stiffness @ (stretch * stretch)))
        return out.reshape(shape) if shape else float(out[0])

    def acceleration(self, q, q_dot, tau=None):
        """``q_ddot``, shape (n, ...): ``M_r^-1 A^T (Q_springs - bias - M A_dot q_dot) + tau``.

        Parameters
        ----------
        q, q_dot : array_like
            Coordinates [rad or m] and rates, shape (n, ...).
        tau : array_like, optional
            Generalized forces along the coordinates [N m or N], shape (n, ...).
        """
        import mujoco
        if not self._floating and _floats(len(self.coordinates), q, q_dot, tau):
            return self._fixed_acceleration(q, q_dot, tau)
        n = len(self.coordinates)
        arrays = [q, q_dot] + ([] if tau is None else [tau])
        flats, shape = self._samples(arrays, ['coordinates q', 'rates q_dot',
                                              'generalized forces tau'][:len(arrays)])
        if not self._floating:
            out = self._fixed_accelerations(*flats)
            return out.reshape((n,) + shape) if shape else out[:, 0]
        robot, data, model = self.robot, self._data, self.robot.model
        out = np.empty((n, flats[0].shape[1]))
        for s in range(flats[0].shape[1]):
            qs, vs = flats[0][:, s], flats[1][:, s]
            joints, a = self._joint_map(qs)   # positions and comPos loaded
            rates = a @ vs
            data.qvel[:] = 0.0
            data.qvel[robot.dof] = rates
            mujoco.mj_crb(model, data)
            mass = self._full_mass()
            mujoco.mj_comVel(model, data)
            mujoco.mj_rne(model, data, 0, data.qfrc_bias)   # Coriolis, centrifugal, gravity
            force = (self._spring_force(joints) - data.qfrc_bias[robot.dof]
                     - mass @ self._curvature(rates))
            generalized = a.T @ force
            if tau is not None:
                generalized = generalized + flats[2][:, s]
            out[:, s] = np.linalg.solve(a.T @ mass @ a, generalized)
        return out.reshape((n,) + shape) if shape else out[:, 0]

    def _fixed_acceleration(self, q, q_dot, tau) -> np.ndarray:
        """:meth:`acceleration` of one fixed-base state of floats, shape (n,).

        The springs' and the given forces go in as ``qfrc_applied``, and ``mj_forward`` (no
        contact, limit or equality constraint) solves ``M q_ddot = qfrc_applied - bias``.
        """
        import mujoco
        robot, data = self.robot, self._data
        data.qpos[robot.qpos] = q
        data.qvel[robot.dof] = q_dot
        force = self._spring_force(np.array(q, dtype=float))
        data.qfrc_applied[robot.dof] = force if tau is None else force + tau
        mujoco.mj_forward(robot.model, data)
        return data.qacc[robot.dof]

    def _fixed_accelerations(self, q, q_dot, tau=None) -> np.ndarray:
        """:meth:`_fixed_acceleration` of samples as columns, shape (n, S): one MjData in turn."""
        import mujoco
        robot, data = self.robot, self._data
        c = robot.spring_matrix
        force = c.T @ (robot.stiffness[:, None] * (robot.reference[:, None] - c @ q))
        if tau is not None:
            force = force + tau
        out = np.empty_like(force)
        qpos, dof, model = robot.qpos, robot.dof, robot.model
        for s in range(force.shape[1]):
            data.qpos[qpos] = q[:, s]
            data.qvel[dof] = q_dot[:, s]
            data.qfrc_applied[dof] = force[:, s]
            mujoco.mj_forward(model, data)
            out[:, s] = data.qacc[dof]
        return out

    def _curvature(self, rates: np.ndarray) -> np.ndarray:
        """``A_dot q_dot`` (N,): the joints' acceleration at ``q_ddot = 0`` (state loaded).

        The feet stay pinned, ``J q_dot_all = 0``, so ``J q_ddot_all + J_dot q_dot_all = 0``:
        with the base at rest in acceleration, the legs' joints accelerate by
        ``-pinv(J_legs) J_dot q_dot_all`` (``mj_jacDot`` of each foot's origin; least squares,
        as for ``A``). Needs the positions of :meth:`_pinned` and ``mj_comVel`` of the rates.
        """
        import mujoco
        robot, model, data = self.robot, self.robot.model, self._data
        jac_dot = np.zeros((3, model.nv))
        drift = np.empty(3 * len(robot.feet))
        for i, b in enumerate(robot.feet):
            mujoco.mj_jacDot(model, data, jac_dot, None, data.xpos[b], b)
            drift[3 * i:3 * i + 3] = jac_dot[:, robot.dof] @ rates
        out = np.zeros(len(robot.joints))
        out[robot.legs] = -self._last_q[2] @ drift
        return out


def _kept_blocks(blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(rows, columns, others)`` of stacked ``(F, 3, k)`` blocks (:func:`_block_inverses`).

    The rows and columns with an entry other than 0.0 in some block, where the blocks they
    keep are square and of full rank (smallest singular value above 1e-8 of the largest
    entry), and the ``(3, k)`` mask of the entries they leave out; None otherwise.
    """
    rows = np.flatnonzero(np.any(blocks != 0.0, axis=(0, 2)))
    columns = np.flatnonzero(np.any(blocks != 0.0, axis=(0, 1)))
    if rows.size != columns.size or rows.size == 0:
        return None
    kept = blocks[:, rows[:, None], columns]
    if not np.all(np.linalg.svd(kept, compute_uv=False)[:, -1] > 1e-8 * np.abs(kept).max()):
        return None
    others = np.ones(blocks.shape[1:], dtype=bool)
    others[rows[:, None], columns] = False
    return rows, columns, others


def _block_inverses(blocks: np.ndarray,
                    kept: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> np.ndarray:
    """Pseudo-inverses ``(F, k, 3)`` of stacked ``(F, 3, k)`` blocks.

    ``kept`` (:func:`_kept_blocks` at the rest pose): while the entries it leaves out are
    exactly 0.0, each block's pseudo-inverse is the inverse of its kept square block, by LU
    (``np.linalg.inv``), in the transposed places, zeros elsewhere (a block ``P^T [S 0; 0 0]
    Q`` of permutations ``P``, ``Q`` has the pseudo-inverse ``Q^T [S^-1 0; 0 0] P``): a
    spatial leg's whole 3 x 3 block, a planar leg's 2 x 2 of its 3 x 3 (a fraction of the
    SVD's cost, BENCHMARKS.md). Otherwise, or
    where a kept block turns exactly singular, SVD (``np.linalg.pinv``, singular values below
    ``max(3, k) eps`` of the largest cut).
    """
    if kept is not None:
        rows, columns, others = kept
        try:
            if rows.size == blocks.shape[1] == columns.size == blocks.shape[2]:
                return np.linalg.inv(blocks)
            if not blocks[:, others].any():
                out = np.zeros((blocks.shape[0], blocks.shape[2], blocks.shape[1]))
                out[:, columns[:, None], rows] = np.linalg.inv(
                    blocks[:, rows[:, None], columns])
                return out
        except np.linalg.LinAlgError:
            pass
    return np.linalg.pinv(blocks, rcond=max(blocks.shape[1:]) * np.finfo(float).eps)


def _chains(robot) -> tuple[np.ndarray, ...] | None:
    """Per foot the positions (into ``robot.legs``) of the joints that move it, or None.

    A tuple when every leg joint moves one foot alone and every foot has as many: the feet's
    Jacobian over the legs is then block diagonal, one ``(3, k)`` block per foot. None
    otherwise (a joint shared by two feet, or chains of unequal length).
    """
    model = robot.model
    chains = []
    for foot in robot.feet:
        ancestors, body = set(), foot
        while body > 0:
            ancestors.add(body)
            body = model.body_parentid[body]
        chains.append(np.array([k for k, i in enumerate(robot.legs)
                                if model.jnt_bodyid[model.dof_jntid[robot.dof[i]]]
                                in ancestors], dtype=int))
    moved = np.concatenate(chains)
    if (np.unique(moved).size != moved.size or moved.size != robot.legs.size
            or len({c.size for c in chains}) != 1):
        return None
    return tuple(chains)


def _hessian(function, x: np.ndarray, step: float) -> np.ndarray:
    """Central-difference Hessian of a scalar ``function`` at ``x`` (n,), shape (n, n)."""
    n = x.size
    out = np.empty((n, n))
    center = function(x)
    for i in range(n):
        for j in range(i, n):
            ei, ej = np.eye(n)[i] * step, np.eye(n)[j] * step
            if i == j:
                value = (function(x + ei) - 2.0 * center + function(x - ei)) / step ** 2
            else:
                value = (function(x + ei + ej) - function(x + ei - ej) - function(x - ei + ej)
                         + function(x - ei - ej)) / (4.0 * step ** 2)
            out[i, j] = out[j, i] = value
    return out


_FLOAT_TYPES = frozenset({float, np.float64})


_PASSED: list[tuple[float, ...] | None] = [None]
"""The last tuple :func:`_floats` passed: a tuple of floats cannot change, so the same object
passes again without a pass over its entries (the controller step hands the same ``y`` to
``margin``, ``from_joints`` and, as ``q`` of a chain, ``mass_matrix``)."""


def _floats(n: int, *vectors) -> bool:
    """Whether every vector (None aside) is a tuple or list of ``n`` finite floats.

    One pass over the types and one sum per vector (a sum of finite floats that overflows
    takes the array path, which refuses nothing it should not); none for :data:`_PASSED`.
    """
    for v in vectors:
        if v is None:
            continue
        if v is _PASSED[0] and len(v) == n:
            continue
        if not isinstance(v, (tuple, list)) or len(v) != n:
            return False
        if not _FLOAT_TYPES.issuperset(map(type, v)) or not math.isfinite(sum(v)):
            return False
        if type(v) is tuple:
            _PASSED[0] = v
    return True


def _contiguous(index: np.ndarray) -> slice | np.ndarray:
    """``index`` (ints) as the slice of the same entries where they run by one, else itself."""
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


def load_description(source, springs=None) -> DescriptionModel:
    """The model of a robot description (module docstring).

    Parameters
    ----------
    source : str or path
        A URDF (``.urdf``) or MJCF (``.xml``, ``.mjcf``) file, or the URDF/MJCF text itself.
    springs : str or path, optional
        A springs YAML file (or its text): springs, gravity and feet added to the
        description's.

    Raises
    ------
    DescriptionError
        If a file cannot be read or a text is malformed (one line naming the element).
    """
    text = read_text(source, 'robot description')
    springs_text = '' if springs is None else read_text(springs, 'springs file')
    return DescriptionModel(DescriptionParameters(text, springs_text))
