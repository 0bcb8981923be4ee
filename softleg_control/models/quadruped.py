"""The planar soft quadruped: four soft legs under one rigid body (``docs/MODEL.md`` section 9).

Body coordinates ``q = (x, z, psi)``: the body's centre of mass forward and up [m] and its pitch
[rad], positive nose-up. The body (mass ``M``, pitch inertia ``I`` about its centre of mass)
carries the hips on its axis at ``+a`` (front legs) and ``-a`` (hind legs); left and right legs
of a pair move alike in the sagittal plane. With ``s = +1`` for a front and ``-1`` for a hind
leg, the hip and the foot, pinned under the hip of the rest pose, are::

    hip  = (x + s a cos psi, z + s a sin psi),   foot = (s a, 0)

Each leg is the two-link leg of section 1 between foot and hip: the hip relative to its foot,
``p = hip - foot = b (sin x1 + sin x2, cos x1 + cos x2)``, gives the absolute link angles by the
knee-forward inverse kinematics (``phi = x1 - x2`` in (0, pi))::

    theta = atan2(px, pz),  phi = 2 arccos(|p| / (2 b)),  x1 = theta + phi/2,  x2 = theta - phi/2
    x_dot = Jp^-1 p_dot,    Jp = dp/dx = b [[cos x1, cos x2], [-sin x1, -sin x2]],
    det Jp = b^2 sin(phi)   (the straight and the folded leg are singular)

The series springs act on the link angles measured from the body's up axis, positive towards its
front: the spring (joint) angles ``y = x + psi``, at rest at ``(phi0/2, -phi0/2)``::

    V = M g z + sum_legs [ g ml (c1z + c2z) + k/2 |y - y_rest|^2 ]       (zero at the ground)
    T = 1/2 M (x_dot^2 + z_dot^2) + 1/2 I psi_dot^2
        + sum_legs sum_links [ 1/2 ml |c_dot|^2 + 1/2 Il x_i_dot^2 ]

with the link centres ``c1 = c (sin x1, cos x1)``, ``c2 = b (sin x1, cos x1) + c (sin x2,
cos x2)`` above the foot, ``c = b / 2`` (``ml``, ``Il`` the leg's ``link_mass``,
``link_inertia``; zero: massless links, ``M(q) = diag(M, M, I)``). The equations of motion are
Kane's: with ``J_b = d(point or angle)/dq`` of every mass and ``a0_b`` its acceleration at
``q_ddot = 0`` (the velocity-product terms)::

    (sum_b m_b J_b^T J_b) q_ddot = -dV/dq + tau - sum_b m_b J_b^T a0_b

The leg's own ``mass`` is not used: the body carries the mass (``body_mass``, 12 kg = 4 x the
leg's 3 kg by default, so that each leg carries what the single leg carries).

Joints: ``<leg>_joint1`` (lower link), ``<leg>_joint2`` (upper link) for ``<leg>`` in
``front_left, front_right, hind_left, hind_right``; their positions are the spring angles
``y``. The measurement map :meth:`QuadrupedModel.from_joints` is a least-squares fit over the
legs (the eight angles over-determine the three body coordinates).

Every function takes floats or numpy arrays (broadcast together, coordinate axis first) and is
evaluated with numpy; sequences of plain floats (the control loop) take the float path, the
functions of :mod:`softleg_control.models.quadruped_kernels` (compiled once loaded), for
:meth:`~QuadrupedModel.from_joints`, :meth:`~QuadrupedModel.joint_torques`,
:meth:`~QuadrupedModel.potential`, :meth:`~QuadrupedModel.kinetic_energy` and, for massless
links, :meth:`~QuadrupedModel.energy` and :meth:`~QuadrupedModel.mass_matrix` (floats and tuples
out; tested equal to the numpy path). States at or beyond a leg's straight-leg singularity, with
a fully folded knee or non-finite raise :class:`~softleg_control.errors.StateError`. For
massless links the same functions make the controller's compiled step
(:meth:`~QuadrupedModel.control_kernel`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from softleg_control.errors import ParameterError, SingularStateError, StateError
from softleg_control.jit import python_calls
from softleg_control.models.base import MechanicalModel, ParameterGroup, RunDefaults
from softleg_control.models.knee import MIN_KNEE_BEND
from softleg_control.models.leg import (
    LEG_GROUP,
    LINK_CENTRE,
    LegModel,
    LegParameters,
    _backend,
    leg_parameters,
)
from softleg_control.validation import finite_parameter

__all__ = ['LEG_NAMES', 'LEG_SIDES', 'QuadrupedParameters', 'QuadrupedModel',
           'quadruped_parameters']

LEG_NAMES = ('front_left', 'front_right', 'hind_left', 'hind_right')
"""The legs, in the order of the joints (two joints per leg: lower link, upper link)."""

LEG_SIDES = (1.0, 1.0, -1.0, -1.0)
"""``s`` of each leg of :data:`LEG_NAMES`: hip at ``s a`` along the body axis (+1 front)."""

PREFIX = 'quadruped.'
"""Prefix of the body's flat parameters (``quadruped.body_mass`` ...)."""


@dataclass(frozen=True)
class QuadrupedParameters:
    """Physical parameters of the planar quadruped, validated at construction.

    Attributes
    ----------
    leg : LegParameters or mapping
        The four legs' parameters (a mapping of :class:`LegParameters` fields is converted, as
        in saved embeddings; link length, stiffness, rest knee angle, gravity, link mass
        and inertia; the leg's ``mass`` is not used).
    body_mass : float
        Body mass ``M`` [kg], > 0.
    pitch_inertia : float
        Body inertia ``I`` about its centre of mass for pitch [kg m^2], > 0.
    hip_offset : float
        Distance ``a`` of the hips from the centre of mass along the body axis [m], > 0.
    """

    leg: LegParameters = field(default_factory=LegParameters)
    body_mass: float = 12.0
    pitch_inertia: float = 0.4
    hip_offset: float = 0.3

    def __post_init__(self) -> None:
        if isinstance(self.leg, Mapping):
            # The nested form of ``dataclasses.asdict`` (saved embeddings).
            try:
                object.__setattr__(self, 'leg', LegParameters(**self.leg))
            except TypeError as err:
                raise ParameterError(f'quadruped leg parameters {self.leg!r}: {err}') from None
        if not isinstance(self.leg, LegParameters):
            raise ParameterError(f'quadruped leg must be LegParameters, got {self.leg!r}')
        for f in fields(self):
            if isinstance(getattr(self, f.name), LegParameters):   # the legs, checked above
                continue
            value = finite_parameter(PREFIX + f.name, getattr(self, f.name))
            if value <= 0.0:
                raise ParameterError(f'{PREFIX}{f.name} must be > 0, got {value!r}')
            object.__setattr__(self, f.name, value)

    @property
    def leg_load(self) -> LegParameters:
        """The single leg carrying a quarter of the body (``mass = body_mass / 4``)."""
        return replace(self.leg, mass=0.25 * self.body_mass)



QUADRUPED_GROUP = ParameterGroup(PREFIX[:-1], QuadrupedParameters(), {
    # (unit, low, high); QuadrupedParameters checks > 0
    'body_mass': ('kg', 0.0, 1e3),
    'pitch_inertia': ('kg m^2', 0.0, 1e3),
    'hip_offset': ('m', 0.0, 10.0),
}, 'quadruped')
"""The body's node parameters ``quadruped.*`` (its legs are the ``leg.*``)."""

def quadruped_parameters(params: Mapping[str, Any]) -> QuadrupedParameters:
    """:class:`QuadrupedParameters` from flat parameters (missing ones take defaults).

    ``leg.*`` keys as for the leg (:func:`~softleg_control.models.leg.leg_parameters`);
    ``quadruped.body_mass`` [kg], ``quadruped.pitch_inertia`` [kg m^2] and
    ``quadruped.hip_offset`` [m] for the body. Other keys are ignored.

    Raises
    ------
    ParameterError
        If a ``leg.*`` or ``quadruped.*`` key is unknown or a value is out of range.
    """
    known = {f.name for f in fields(QuadrupedParameters)} - {'leg'}
    values = {}
    for name, value in params.items():
        if not name.startswith(PREFIX):
            continue
        key = name[len(PREFIX):]
        if key not in known:
            raise ParameterError(f'unknown quadruped parameter {name!r}; known: '
                                 f'{sorted(PREFIX + k for k in known)}')
        values[key] = value
    return QuadrupedParameters(leg=leg_parameters(params), **values)


def _vector(values) -> np.ndarray:
    """A float sequence as the float64 array the kernels take (one compiled signature)."""
    return np.array(values, dtype=np.float64)


@dataclass(frozen=True)
class _Legs:
    """Kinematics of the four legs at a batch of body states (leg axis after the batch axes).

    Attributes
    ----------
    x1, x2 : ndarray
        Absolute link angles [rad], shape (..., 4).
    jacobian : ndarray
        ``dx/dq`` [rad/m, rad/m, -], shape (..., 4, 2, 3).
    """

    x1: np.ndarray
    x2: np.ndarray
    jacobian: np.ndarray


class QuadrupedModel(MechanicalModel):
    """The planar quadruped in body coordinates ``q = (x [m], z [m], psi [rad])``.

    Modes ``sway`` (modal coordinate ``x``: surge with pitch), ``heave`` (``z``) and ``pitch``
    (``psi``); joints the eight spring angles (module docstring).

    Parameters
    ----------
    params : QuadrupedParameters
        The quadruped; the defaults of ``docs/MODEL.md`` section 9 when omitted.
    """

    name = 'quadruped'
    Parameters = QuadrupedParameters
    coordinates = ('x', 'z', 'psi')
    units = ('m', 'm', 'rad')
    joints = tuple(f'{leg}_joint{i}' for leg in LEG_NAMES for i in (1, 2))
    modes = {'sway': 0, 'heave': 1, 'pitch': 2}
    companions = {'visuals': 'softleg_control.bags.visuals:quadruped_visuals',
                  'scene': 'softleg_control.bags.animation:QuadrupedScene',
                  'urdf': 'softleg_control.description.quadruped:quadruped_urdf',
                  'simulation': 'softleg_sim.quadruped:QuadrupedSimulation',
                  'metrics': 'softleg_control.bags.quadruped_metrics:bag_metrics'}
    margin_name = 'knee bend'
    free_body = True
    parameter_groups = (LEG_GROUP, QUADRUPED_GROUP)
    runs = RunDefaults('quadruped.yaml', 35.0, True, {'sway': 0.05, 'heave': 0.01, 'pitch': 0.02})
    """The slowest mode, sway (period 3.67 s at its default amplitude), reaches its target in
    about 10 s; the analysis's steady state, the last third of a 35 s run, then spans three of
    its periods, which its period needs (two upward crossings at least). The amplitudes are x
    [m] for sway, z [m] for heave, psi [rad] for pitch."""

    def __init__(self, params: QuadrupedParameters | None = None) -> None:
        self.params = params if params is not None else QuadrupedParameters()
        p = self.params
        leg = p.leg
        self._b = leg.link_length
        self._c = LINK_CENTRE * leg.link_length
        self._k = leg.stiffness
        self._g = leg.gravity
        half_bend = 0.5 * leg.rest_knee_bend
        self._rest = (half_bend, -half_bend)
        self._sides = np.array(LEG_SIDES)
        self._feet = np.array(LEG_SIDES) * p.hip_offset
        self._hip_offsets = tuple(side * p.hip_offset for side in LEG_SIDES)
        """``s a`` of each leg [m] (the kernels' constants)."""
        self._mean_foot = sum(self._hip_offsets) / len(LEG_SIDES)
        self._feet_centred = tuple((f, f - self._mean_foot) for f in self._hip_offsets)
        """Per leg the pinned foot ``s a`` [m] and its offset from the feet's mean."""
        self._massless = leg.link_mass == 0.0 and leg.link_inertia == 0.0
        self._r_max = 2.0 * leg.link_length * math.cos(MIN_KNEE_BEND / 2.0)
        self._body_mass = np.diag([p.body_mass, p.body_mass, p.pitch_inertia])
        from softleg_control.models.quadruped_kernels import constants

        self._constants = constants(self)
        """What the float path's kernels read."""

    def __repr__(self) -> str:
        return f'QuadrupedModel({self.params!r})'

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> QuadrupedModel:
        """The quadruped of flat ``leg.*`` and ``quadruped.*`` parameters.

        See :func:`quadruped_parameters` for the keys.
        """
        return cls(quadruped_parameters(params))

    @property
    def symmetry(self) -> tuple[int, ...] | None:
        """``(-1, +1, -1)`` for legs without link mass, None otherwise.

        The fore-aft mirror ``(x, z, psi) -> (-x, z, -psi)`` maps the front legs onto the hind
        legs; each leg's hip goes to ``(-px, pz)``, so ``theta -> -theta`` at the same knee
        bend, and its spring energy ``k/2 [(theta + psi + (phi - phi0)/2)^2 + (theta + psi -
        (phi - phi0)/2)^2]`` is unchanged. Link masses make the lower and upper links unlike
        (``M11 != M22``), which breaks it, as for the single leg.
        """
        return (-1, 1, -1) if self.params.leg.link_mass == 0.0 else None

    def control_kernel(self):
        """The compiled control step of :mod:`softleg_control.models.quadruped_kernels`.

        None with link masses (the float maps it compiles are those of massless links).
        """
        if not self._massless:
            return None
        from softleg_control.models.quadruped_kernels import constants, control_step

        return control_step, constants(self)

    @property
    def joint_stiffness(self) -> tuple[float, ...]:
        """``k`` of each of the eight joints [N m/rad]."""
        return (self._k,) * len(self.joints)

    def rest_guess(self) -> np.ndarray:
        """``(0, r*, 0)`` with ``r*`` the upright single leg carrying a quarter of the body."""
        return np.array([0.0, LegModel(self.params.leg_load).equilibrium_radius(), 0.0])

    # ----------------------------------------------------------------- float path: the kernels

    def _kernel(self, name: str, *args):
        """The kernel ``name`` on ``args``: compiled once built, else its Python text.

        Built where something compiled it (the controller's compiled step loads these
        kernels); a float map alone never imports numba nor compiles (the controller builds
        its model before the compiled code loads in a thread).
        """
        from softleg_control.models import quadruped_kernels

        kernel = getattr(quadruped_kernels, name)
        if getattr(kernel, 'built', True):   # without numba a plain function
            return kernel(self._constants, *args)
        with python_calls():
            return kernel(self._constants, *args)

    def _refused(self, q, name='', values=()) -> StateError:
        """The error of a float state ``q`` (and ``values``) a kernel refused.

        Raised here when ``values`` (``name``: generalized forces, body rates) are not finite
        or :meth:`check` raises, naming the coordinate or the leg; returned for the caller to
        raise otherwise.
        """
        if not math.isfinite(sum(values)):
            raise StateError(f'{name} must be finite, got {values!r}')
        self.check(q)
        return StateError(f'body state {q!r} refused by the float path')

    @staticmethod
    def _floats(*vectors) -> bool:
        """Whether every vector is a sequence of plain floats (the control loop's input)."""
        for v in vectors:
            if not isinstance(v, (tuple, list)) or _backend(*v) is not math:
                return False
        return True

    # ----------------------------------------------------------------- validation

    def _coordinates(self, q):
        x, z, psi = (np.asarray(v, dtype=float) for v in q)
        for name, value in (('x', x), ('z', z), ('psi', psi)):
            if not np.all(np.isfinite(value)):
                raise StateError(f'body coordinate {name} must be finite, got {value!r}')
        return np.broadcast_arrays(x, z, psi)

    def _hip_vectors(self, x, z, psi):
        """Hips relative to their feet ``(px, pz)`` [m], each shape (..., 4), checked."""
        a = self.params.hip_offset
        sa = self._sides * a
        px = x[..., None] + sa * np.cos(psi)[..., None] - self._feet
        pz = z[..., None] + sa * np.sin(psi)[..., None]
        r = np.hypot(px, pz)
        if not np.all(r < self._r_max):
            i = np.unravel_index(np.argmax(r), r.shape)[-1]
            raise SingularStateError(
                f'{LEG_NAMES[i]} leg length {float(np.max(r))!r} m reaches the straight-leg '
                f'singularity 2 b = {2.0 * self._b!r} m')
        if not np.all(r > 0.0):
            i = np.unravel_index(np.argmin(r), r.shape)[-1]
            raise SingularStateError(f'{LEG_NAMES[i]} leg length 0 m: the knee is fully folded')
        return px, pz, r

    def check(self, q) -> None:
        """Raise where ``q`` is non-finite or a leg is straight or folded.

        Raises
        ------
        StateError
            If a coordinate is not finite.
        SingularStateError
            If a leg's knee bend is below ``MIN_KNEE_BEND`` or its knee fully folded.
        """
        self._hip_vectors(*self._coordinates(q))

    def survey_amplitudes(self, mode) -> tuple[float, tuple[float, ...]]:
        """Each named mode's range [m, rad for pitch]; another mode the base class's."""
        ranges = {'sway': (0.1, (0.02, 0.05, 0.08)), 'heave': (0.02, (0.005, 0.01, 0.02)),
                  'pitch': (0.04, (0.01, 0.02, 0.04))}
        return ranges.get(mode.name) or super().survey_amplitudes(mode)

    def margin(self, y) -> float:
        """Smallest knee bend ``y1 - y2 = x1 - x2`` [rad] of the four legs (0: a straight leg)."""
        if self._floats(y) and len(y) == 8:
            return min(y[0] - y[1], y[2] - y[3], y[4] - y[5], y[6] - y[7])
        y = np.asarray(y, dtype=float)
        return float(np.min(y[0::2] - y[1::2]))

    # ----------------------------------------------------------------- kinematics

    def _legs(self, x, z, psi) -> _Legs:
        """Link angles and ``dx/dq`` of the four legs (module docstring)."""
        px, pz, r = self._hip_vectors(x, z, psi)
        b = self._b
        theta = np.arctan2(px, pz)
        half = np.arccos(r / (2.0 * b))
        x1, x2 = theta + half, theta - half
        inverse = self._inverse_jacobian(x1, x2)
        sa = self._sides * self.params.hip_offset
        ones, zeros = np.ones_like(px), np.zeros_like(px)
        hip = np.stack([np.stack([ones, zeros, -sa * np.sin(psi)[..., None]], -1),
                        np.stack([zeros, ones, sa * np.cos(psi)[..., None]], -1)], -2)
        return _Legs(x1, x2, inverse @ hip)

    def _inverse_jacobian(self, x1, x2):
        """``Jp^-1 = dx/dp`` [rad/m], shape (..., 4, 2, 2)."""
        bs = self._b * np.sin(x1 - x2)
        return np.stack([np.stack([-np.sin(x2), -np.cos(x2)], -1),
                         np.stack([np.sin(x1), np.cos(x1)], -1)], -2) / bs[..., None, None]

    def _joint_jacobian(self, legs: _Legs):
        """``A = dy/dq`` of the eight joints, shape (..., 8, 3): ``dx/dq + (0, 0, 1)``."""
        a = legs.jacobian + np.array([0.0, 0.0, 1.0])
        return a.reshape(a.shape[:-3] + (8, 3))

    def link_angles(self, q):
        """Absolute link angles ``(x1, x2)`` [rad] of the four legs, each shape (4, ...)."""
        legs = self._legs(*self._coordinates(q))
        return np.moveaxis(legs.x1, -1, 0), np.moveaxis(legs.x2, -1, 0)

    def to_joints(self, q, q_dot):
        """Spring angles and rates ``(y [rad], y_dot [rad/s])``, each shape (8, ...).

        ``y = x + psi`` per leg and ``y_dot = A q_dot`` with ``A = dy/dq``.
        """
        legs = self._legs(*self._coordinates(q))
        v = np.stack(self._coordinates(q_dot), -1)
        y = np.stack([legs.x1, legs.x2], -1) + self._coordinates(q)[2][..., None, None]
        y_dot = np.einsum('...ij,...j->...i', self._joint_jacobian(legs), v)
        shape = y.shape[:-2] + (8,)
        return np.moveaxis(y.reshape(shape), -1, 0), np.moveaxis(y_dot, -1, 0)

    def from_joints(self, y, y_dot):
        """Body state ``(q, q_dot)`` of the eight spring angles [rad] and rates [rad/s].

        Each leg's angles place its foot in the body frame, ``f = (s a, 0) - b (sin y1 +
        sin y2, cos y1 + cos y2)`` (forward, up); the body pose is the rigid motion taking these
        to the pinned feet ``(s a, 0)`` with the least sum of squared foot errors (2-D
        Procrustes: ``psi = atan2(sum P x Q, sum P . Q)`` over the centred foot sets ``P``
        (body) and ``Q`` (world), then the position from the centroids). The rates are the
        least-squares solution of the pinned-foot velocity equations in the body frame,
        ``w + psi_dot (-fz, fx) = p_dot`` per leg, ``w = R(psi)^T (x_dot, z_dot)``. Exact when
        the angles are those of a body state (:meth:`to_joints`).

        Parameters
        ----------
        y, y_dot : array_like
            Joint positions [rad] and rates [rad/s], shape (8, ...), in :attr:`joints` order.

        Raises
        ------
        StateError
            If an entry is not finite or there are not eight joints.
        """
        if self._floats(y, y_dot) and len(y) == len(y_dot) == 8:
            q, q_dot = np.empty(3), np.empty(3)
            if self._kernel('from_joints', _vector(y), _vector(y_dot), q, q_dot):
                return tuple(q.tolist()), tuple(q_dot.tolist())
        y = np.moveaxis(np.asarray(y, dtype=float), 0, -1)
        y_dot = np.moveaxis(np.asarray(y_dot, dtype=float), 0, -1)
        for name, value in (('joint positions', y), ('joint rates', y_dot)):
            if value.shape[-1:] != (8,):
                raise StateError(f'{name} must have 8 entries, got shape {value.shape[-1:]}')
            if not np.all(np.isfinite(value)):
                raise StateError(f'{name} must be finite, got {value!r}')
        y1, y2 = y[..., 0::2], y[..., 1::2]
        v1, v2 = y_dot[..., 0::2], y_dot[..., 1::2]
        b = self._b
        fx = self._feet - b * (np.sin(y1) + np.sin(y2))
        fz = -b * (np.cos(y1) + np.cos(y2))
        mx, mz = fx.mean(-1, keepdims=True), fz.mean(-1, keepdims=True)
        px, pz = fx - mx, fz - mz
        qx = self._feet - self._feet.mean()
        psi = np.arctan2(np.sum(-pz * qx, -1), np.sum(px * qx, -1))
        cos, sin = np.cos(psi), np.sin(psi)
        mx, mz = mx[..., 0], mz[..., 0]
        x = self._feet.mean() - (cos * mx - sin * mz)
        z = -(sin * mx + cos * mz)
        # Body-frame rate of the hip over the foot, p_dot = -f_dot.
        pdx = b * (np.cos(y1) * v1 + np.cos(y2) * v2)
        pdz = -b * (np.sin(y1) * v1 + np.sin(y2) * v2)
        zeros, ones = np.zeros_like(fx), np.ones_like(fx)
        design = np.stack([np.stack([ones, zeros, -fz], -1),
                           np.stack([zeros, ones, fx], -1)], -2)
        design = design.reshape(design.shape[:-3] + (8, 3))
        rhs = np.stack([pdx, pdz], -1).reshape(pdx.shape[:-1] + (8,))
        normal = np.einsum('...ki,...kj->...ij', design, design)
        wx, wz, psi_dot = np.moveaxis(
            np.linalg.solve(normal, np.einsum('...ki,...k->...i', design, rhs)[..., None])[..., 0],
            -1, 0)
        return (x, z, psi), (cos * wx - sin * wz, sin * wx + cos * wz, psi_dot)

    def joint_torques(self, q, tau_q):
        """Least-norm joint torques [N m], shape (8, ...), whose virtual work gives ``tau_q``.

        ``tau_y = A (A^T A)^-1 tau_q`` with ``A = dy/dq`` (8 x 3): the smallest ``|tau_y|`` with
        ``A^T tau_y = tau_q``.

        Parameters
        ----------
        q : array_like
            Body coordinates ``(x [m], z [m], psi [rad])``, shape (3, ...).
        tau_q : array_like
            Generalized forces ``(F_x [N], F_z [N], tau_psi [N m])``, shape (3, ...).
        """
        if self._floats(q, tau_q):
            tau = np.empty(8)
            if not self._kernel('joint_torques', _vector(q), _vector(tau_q), tau):
                raise self._refused(q, 'generalized forces', tau_q)
            return tuple(tau.tolist())
        coordinates = self._coordinates(q)
        a = self._joint_jacobian(self._legs(*coordinates))
        tau = np.moveaxis(np.broadcast_to(np.asarray(tau_q, dtype=float),
                                          (3,) + coordinates[0].shape), 0, -1)
        if not np.all(np.isfinite(tau)):
            raise StateError(f'generalized forces must be finite, got {tau_q!r}')
        normal = np.einsum('...ki,...kj->...ij', a, a)
        weights = np.linalg.solve(normal, tau[..., None])
        return np.moveaxis((a @ weights)[..., 0], -1, 0)

    # ----------------------------------------------------------------- energy and dynamics

    def kinetic_energy(self, q, q_dot):
        """Kinetic energy ``1/2 q_dot^T M(q) q_dot`` [J] (float fast path for massless links)."""
        if self._massless and self._floats(q, q_dot):
            if not self._kernel('check', _vector(q)):
                raise self._refused(q)
            return float(self._kernel('kinetic_energy', _vector(q_dot)))
        return super().kinetic_energy(q, q_dot)

    def energy(self, q, q_dot):
        """Total energy ``T + V`` [J] (float fast path for massless links: one state check)."""
        if self._massless and self._floats(q, q_dot):
            energy = float(self._kernel('energy', _vector(q), _vector(q_dot)))
            if math.isnan(energy):
                raise self._refused(q, 'body rates', q_dot)
            return energy
        return super().energy(q, q_dot)

    def _link_terms(self, legs: _Legs, psi=None, w=None):
        """Link-centre Jacobians and velocity-product accelerations.

        Returns ``dc/dq`` of the link centres, shape (..., 4 legs, 2 links, 2, 3) and, given the
        pitch ``psi`` [rad] (...) and the body rates ``w`` (..., 3), the accelerations at
        ``q_ddot = 0`` of the centres [m/s^2] (..., 4, 2, 2) and of the link angles [rad/s^2]
        (..., 4, 2); None for these without ``w``.
        """
        b, c = self._b, self._c
        x1, x2 = legs.x1, legs.x2
        s1, c1, s2, c2 = np.sin(x1), np.cos(x1), np.sin(x2), np.cos(x2)
        zeros = np.zeros_like(x1)
        # dc/dx per link: c1 = c (sin x1, cos x1), c2 = b (sin x1, cos x1) + c (sin x2, cos x2).
        lower = np.stack([np.stack([c * c1, zeros], -1), np.stack([-c * s1, zeros], -1)], -2)
        upper = np.stack([np.stack([b * c1, c * c2], -1), np.stack([-b * s1, -c * s2], -1)], -2)
        dc_dx = np.stack([lower, upper], -3)
        centre_jacobian = dc_dx @ legs.jacobian[..., None, :, :]
        if w is None:
            return centre_jacobian, None, None
        rates = np.einsum('...lij,...j->...li', legs.jacobian, w)
        w1, w2 = rates[..., 0], rates[..., 1]
        # Hip acceleration at q_ddot = 0 and Jp_dot x_dot, then x_ddot0 = Jp^-1 (difference).
        sa = self._sides * self.params.hip_offset
        psi_dot_sq = (w[..., 2] ** 2)[..., None]
        hip_x = -sa * np.cos(psi)[..., None] * psi_dot_sq
        hip_z = -sa * np.sin(psi)[..., None] * psi_dot_sq
        jd_x = -b * (s1 * w1 * w1 + s2 * w2 * w2)
        jd_z = -b * (c1 * w1 * w1 + c2 * w2 * w2)
        angle_acc = np.einsum('...ij,...j->...i', self._inverse_jacobian(x1, x2),
                              np.stack([hip_x - jd_x, hip_z - jd_z], -1))
        lower_0 = np.stack([-c * s1 * w1 * w1, -c * c1 * w1 * w1], -1)
        upper_0 = np.stack([-b * s1 * w1 * w1 - c * s2 * w2 * w2,
                            -b * c1 * w1 * w1 - c * c2 * w2 * w2], -1)
        centre_acc = (np.einsum('...kij,...j->...ki', dc_dx, angle_acc)
                      + np.stack([lower_0, upper_0], -2))
        return centre_jacobian, centre_acc, angle_acc

    def _mass_matrix(self, legs: _Legs, centre_jacobian):
        shape = legs.x1.shape[:-1] + (3, 3)
        mass = np.broadcast_to(self._body_mass, shape)
        if self._massless:
            return mass
        leg = self.params.leg
        return (mass + leg.link_mass * np.einsum('...lkia,...lkib->...ab', centre_jacobian,
                                                 centre_jacobian)
                + leg.link_inertia * np.einsum('...lia,...lib->...ab', legs.jacobian,
                                               legs.jacobian))

    def mass_matrix(self, q):
        """Mass matrix ``M(q)`` [[kg, kg, kg m], [kg, kg, kg m], [kg m, kg m, kg m^2]].

        Shape (..., 3, 3); ``diag(M, M, I)`` for massless links (nested tuples for a float
        state).
        """
        if self._massless and self._floats(q):
            mass = np.empty((3, 3))
            if not self._kernel('mass_matrix', _vector(q), mass):
                raise self._refused(q)
            return tuple(map(tuple, mass.tolist()))
        coordinates = self._coordinates(q)
        legs = self._legs(*coordinates)
        jacobian = None if self._massless else self._link_terms(legs)[0]
        return np.array(self._mass_matrix(legs, jacobian))

    def potential(self, q):
        """Potential ``V = M g z + sum (link gravity + k/2 |y - y_rest|^2)`` [J], shape (...)."""
        if self._floats(q):
            v = float(self._kernel('potential', _vector(q)))
            if math.isnan(v):
                raise self._refused(q)
            return v
        x, z, psi = self._coordinates(q)
        legs = self._legs(x, z, psi)
        e1 = legs.x1 + psi[..., None] - self._rest[0]
        e2 = legs.x2 + psi[..., None] - self._rest[1]
        v = self.params.body_mass * self._g * z + 0.5 * self._k * np.sum(e1 * e1 + e2 * e2, -1)
        leg = self.params.leg
        if leg.link_mass:
            b, c = self._b, self._c
            heights = (c + b) * np.cos(legs.x1) + c * np.cos(legs.x2)
            v = v + leg.link_mass * self._g * np.sum(heights, -1)
        return v

    def acceleration(self, q, q_dot, tau=None):
        """``q_ddot = (x_ddot [m/s^2], z_ddot [m/s^2], psi_ddot [rad/s^2])``, shape (3, ...).

        Kane's equations of the module docstring: ``M(q) q_ddot = -dV/dq + tau - bias`` with
        ``dV/dq = (0, M g, 0) + sum_legs [k A^T (y - y_rest) + ml g (dc1z/dq + dc2z/dq)]``.

        Parameters
        ----------
        q, q_dot : array_like
            Body state ``(x, z, psi)`` [m, m, rad] and rates [m/s, m/s, rad/s].
        tau : array_like, optional
            Generalized forces ``(F_x [N], F_z [N], tau_psi [N m])``.
        """
        x, z, psi = self._coordinates(q)
        legs = self._legs(x, z, psi)
        shape = legs.x1.shape[:-1]
        v = np.broadcast_to(np.stack(self._coordinates(q_dot), -1), shape + (3,))
        a = self._joint_jacobian(legs)
        e = np.stack([legs.x1 + psi[..., None] - self._rest[0],
                      legs.x2 + psi[..., None] - self._rest[1]], -1).reshape(shape + (8,))
        force = -self._k * np.einsum('...ki,...k->...i', a, e)
        force[..., 1] -= self.params.body_mass * self._g
        if tau is not None:
            t = np.moveaxis(np.broadcast_to(np.asarray(tau, dtype=float), (3,) + shape), 0, -1)
            if not np.all(np.isfinite(t)):
                raise StateError(f'generalized forces must be finite, got {tau!r}')
            force = force + t
        if self._massless:
            return np.moveaxis(force / np.diag(self._body_mass), -1, 0)
        leg = self.params.leg
        centre_jacobian, centre_acc, angle_acc = self._link_terms(legs, psi, v)
        force = force - leg.link_mass * (
            self._g * np.sum(centre_jacobian[..., :, :, 1, :], (-3, -2))
            + np.einsum('...lkia,...lki->...a', centre_jacobian, centre_acc))
        force = force - leg.link_inertia * np.einsum('...lia,...li->...a', legs.jacobian,
                                                     angle_acc)
        mass = self._mass_matrix(legs, centre_jacobian)
        return np.moveaxis(np.linalg.solve(mass, force[..., None])[..., 0], -1, 0)
