"""The 2-DoF soft segmented leg, with or without link masses (``docs/MODEL.md`` sections 1-3, 8).

One rigid-body description, :class:`LegBody`, in joint coordinates ``x = (x1, x2)`` [rad] (the
absolute angles of the lower and upper link from the vertical): the controller's
:class:`LegModel` and the simulator's plant both build on it. With ``c = b / 2`` the link
centres, link masses ``m1, m2`` and inertias ``I1, I2`` about the centres, the body a point mass
``m`` kept upright, and ``phi = x1 - x2``::

    T = 1/2 (M11 x1_dot^2 + 2 h cos(phi) x1_dot x2_dot + M22 x2_dot^2)
        M11 = m b^2 + m1 c^2 + I1 + m2 b^2,   M22 = m b^2 + m2 c^2 + I2,   h = m b^2 + m2 b c
    V = G1 cos x1 + G2 cos x2 + k/2 (x1 - phi0/2 - d1)^2 + k/2 (x2 + phi0/2 - d2)^2
        G1 = g (m b + m1 c + m2 b),           G2 = g (m b + m2 c)

and Lagrange's equations ``M(x) x_ddot = Q``::

    Q1 = G1 sin x1 - h sin(phi) x2_dot^2 + k (phi0/2 - x1) + tau1
    Q2 = G2 sin x2 + h sin(phi) x1_dot^2 + k (-phi0/2 - x2) + tau2

The model's coordinates are the paper's polar ones, ``q = (theta, r)``: ``theta = (x1 + x2) / 2``
[rad], ``r = 2 b cos(phi / 2)`` [m], with ``s = b sin(phi / 2) = sqrt(b^2 - r^2 / 4)``::

    x1 = theta + phi/2,  x2 = theta - phi/2,   theta_dot = (x1_dot + x2_dot) / 2,
    r_dot = s (x2_dot - x1_dot),               J = d(theta, r)/dx = [[1/2, 1/2], [-s, s]]
    M_q = G^T M_x G,  G = dx/dq = [[1, -1/(2 s)], [1, 1/(2 s)]]:
        M_tt = M11 + 2 h cos(phi) + M22,  M_tr = (M22 - M11) / (2 s),
        M_rr = (M11 - 2 h cos(phi) + M22) / (4 s^2)
    theta_ddot = (x1_ddot + x2_ddot) / 2,  r_ddot = -s phi_ddot - r/4 phi_dot^2
    tau_x = J^T tau_q = (tau_theta/2 - s tau_r, tau_theta/2 + s tau_r)

With massless links ``M_q = m diag(r^2, 1)`` and the equations are exactly the paper's
(``test/test_model.py`` checks them against the paper's polar formulas). With ``m1 = 0`` the leg
is symmetric under ``theta -> -theta`` (``M11 = M22``, ``G1 = G2``); link masses break it.

Every function takes floats (evaluated with :mod:`math`, for the control loop) or numpy arrays
(vectorized, broadcast together). States at or beyond the straight-leg singularity
(``r >= 2 b``), with a fully folded knee (``r <= 0``) or non-finite raise
:class:`~softleg_control.errors.StateError`; nothing returns NaN silently.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from softleg_control.errors import ParameterError, SingularStateError, StateError
from softleg_control.models.base import LinearModes, MechanicalModel, ParameterGroup
from softleg_control.models.knee import MIN_KNEE_BEND
from softleg_control.validation import finite_parameter

__all__ = ['LegParameters', 'LegBody', 'LegModel', 'LINK_CENTRE', 'LEG_GROUP', 'leg_parameters']

LINK_CENTRE = 0.5
"""Position of each link's centre of mass along the link, as a fraction of ``b`` (uniform bar)."""


@dataclass(frozen=True)
class LegParameters:
    """Physical parameters of the leg, validated at construction.

    Attributes
    ----------
    mass : float
        Body mass ``m`` [kg], > 0.
    link_length : float
        Length ``b`` of each link [m], > 0.
    stiffness : float
        Stiffness ``k`` of each joint spring [N m/rad], > 0.
    rest_knee_angle : float
        Inner knee angle ``Upsilon0`` at which the springs are at rest [rad], in (0, pi).
    gravity : float
        Gravity acceleration ``g`` [m/s^2], > 0.
    link_mass : float
        Mass ``ml`` of each link at its midpoint [kg], >= 0 (0: the paper's massless links).
    link_inertia : float
        Inertia ``Il`` of each link about its centre [kg m^2], >= 0.
    """

    mass: float = 3.0
    link_length: float = 0.35
    stiffness: float = 25.0
    rest_knee_angle: float = 2.7
    gravity: float = 9.81
    link_mass: float = 0.0
    link_inertia: float = 0.0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = finite_parameter(f'leg.{field.name}', getattr(self, field.name))
            object.__setattr__(self, field.name, value)
        for name in ('mass', 'link_length', 'stiffness', 'gravity'):
            value = getattr(self, name)
            if value <= 0.0:
                raise ParameterError(f'leg.{name} must be > 0, got {value!r}')
        for name in ('link_mass', 'link_inertia'):
            value = getattr(self, name)
            if value < 0.0:
                raise ParameterError(f'leg.{name} must be >= 0, got {value!r}')
        if not 0.0 < self.rest_knee_angle < math.pi:
            raise ParameterError(
                f'leg.rest_knee_angle must be in (0, pi) rad, got {self.rest_knee_angle!r}')

    @property
    def gamma(self) -> float:
        """Stiffness over mass ``k / m`` [N m/(rad kg)]."""
        return self.stiffness / self.mass

    @property
    def rest_knee_bend(self) -> float:
        """Knee bend ``phi0 = pi - Upsilon0`` at which the springs are at rest [rad]."""
        return math.pi - self.rest_knee_angle


def leg_parameters(params: Mapping[str, Any]) -> LegParameters:
    """:class:`LegParameters` from flat ``leg.*`` parameters (missing ones take defaults).

    Raises
    ------
    ParameterError
        If a ``leg.*`` key is unknown or a value is out of range.
    """
    known = set(LegParameters.__dataclass_fields__)
    values = {}
    for name, value in params.items():
        if not name.startswith('leg.'):
            continue
        field = name[len('leg.'):]
        if field not in known:
            raise ParameterError(f'unknown leg parameter {name!r}; known: {sorted(known)}')
        values[field] = value
    return LegParameters(**values)


_SCALAR_TYPES = (float, int, np.floating, np.integer)


def _backend(*values):
    """``math`` for Python/numpy scalars (fast path of the control loop), ``numpy`` otherwise."""
    for v in values:
        # Plain floats (the control loop) decide on the first test; bools are not numbers here.
        if type(v) is not float and (not isinstance(v, _SCALAR_TYPES) or isinstance(v, bool)):
            return np
    return math


def _finite(name: str, value, xp=np):
    """Return ``value`` as float (scalar backend) or float array, refusing non-finite entries."""
    if xp is math:
        value = float(value)
        if not math.isfinite(value):
            raise StateError(f'{name} must be finite, got {value!r}')
        return value
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise StateError(f'{name} must be finite, got {value!r}')
    return array


def _all(xp, condition) -> bool:
    return bool(np.all(condition)) if xp is np else condition


def _extreme(xp, value, pick):
    return value if xp is math else float(pick(value))


def _arccos(xp, value):
    return math.acos(value) if xp is math else np.arccos(value)



LEG_GROUP = ParameterGroup('leg', LegParameters(), {
    # (unit, low, high); LegParameters checks the open bounds (link_mass, link_inertia >= 0:
    # 0 is the paper's massless links)
    'mass': ('kg', 0.0, 1e3),
    'link_length': ('m', 0.0, 10.0),
    'stiffness': ('N m/rad', 0.0, 1e5),
    'rest_knee_angle': ('rad', 0.0, math.pi),
    'gravity': ('m/s^2', 0.0, 100.0),
    'link_mass': ('kg', 0.0, 1e3),
    'link_inertia': ('kg m^2', 0.0, 1e3),
}, 'leg')
"""The leg's node parameters ``leg.*`` (the four legs of the quadruped too)."""

@dataclass(frozen=True)
class LegBody:
    """The leg's rigid-body constants in joint coordinates (module docstring).

    Attributes
    ----------
    m11, m22, h : float
        Mass-matrix constants [kg m^2]: ``M = [[m11, h cos(phi)], [h cos(phi), m22]]``.
    gravity_1, gravity_2 : float
        Gravity torque amplitudes ``G1, G2`` [N m]: ``V_g = G1 cos x1 + G2 cos x2``.
    stiffness : float
        Spring stiffness ``k`` of both joints [N m/rad].
    rest : tuple of float
        Joint angles ``(phi0/2, -phi0/2)`` [rad] at which the springs are at rest.
    """

    m11: float
    m22: float
    h: float
    gravity_1: float
    gravity_2: float
    stiffness: float
    rest: tuple[float, float]

    @classmethod
    def of(cls, leg: LegParameters, lower_mass: float = 0.0, lower_inertia: float = 0.0,
           upper_mass: float = 0.0, upper_inertia: float = 0.0) -> LegBody:
        """The body of ``leg``, with extra mass [kg] / inertia [kg m^2] on the lower, upper link.

        The leg's own ``link_mass``, ``link_inertia`` sit on both links; the extras (a
        simulated leg's unmodelled links) add to them.
        """
        m, b, g = leg.mass, leg.link_length, leg.gravity
        c = LINK_CENTRE * b
        m1, m2 = leg.link_mass + lower_mass, leg.link_mass + upper_mass
        i1, i2 = leg.link_inertia + lower_inertia, leg.link_inertia + upper_inertia
        half_bend = 0.5 * leg.rest_knee_bend
        return cls(m11=m * b * b + m1 * c * c + i1 + m2 * b * b, m22=m * b * b + m2 * c * c + i2,
                   h=m * b * b + m2 * b * c, gravity_1=(m * b + m1 * c + m2 * b) * g,
                   gravity_2=(m * b + m2 * c) * g, stiffness=leg.stiffness,
                   rest=(half_bend, -half_bend))

    def joint_acceleration(self, x1, x2, v1, v2, tau1=0.0, tau2=0.0, xp=math):
        """``(x1_ddot, x2_ddot)`` [rad/s^2] under extra joint torques ``tau1, tau2`` [N m].

        Springs at zero motor displacement; ``xp`` is :mod:`math` for floats, numpy for arrays.
        """
        phi = x1 - x2
        h_cos = self.h * xp.cos(phi)
        h_sin = self.h * xp.sin(phi)
        k = self.stiffness
        q1 = (self.gravity_1 * xp.sin(x1) - h_sin * v2 * v2 + k * (self.rest[0] - x1) + tau1)
        q2 = (self.gravity_2 * xp.sin(x2) + h_sin * v1 * v1 + k * (self.rest[1] - x2) + tau2)
        det = self.m11 * self.m22 - h_cos * h_cos
        return (self.m22 * q1 - h_cos * q2) / det, (self.m11 * q2 - h_cos * q1) / det

    def kinetic_energy(self, x1, x2, v1, v2, xp=math):
        """Kinetic energy ``1/2 x_dot^T M(x) x_dot`` [J]."""
        m12 = self.h * xp.cos(x1 - x2)
        return 0.5 * (self.m11 * v1 * v1 + 2.0 * m12 * v1 * v2 + self.m22 * v2 * v2)

    def potential(self, x1, x2, d1=0.0, d2=0.0, xp=math):
        """Gravity plus spring potential ``V(x, delta)`` [J] at motor displacements [rad]."""
        e1 = x1 - self.rest[0] - d1
        e2 = x2 - self.rest[1] - d2
        return (self.gravity_1 * xp.cos(x1) + self.gravity_2 * xp.cos(x2)
                + 0.5 * self.stiffness * (e1 * e1 + e2 * e2))


class LegModel(MechanicalModel):
    """The leg in the paper's polar coordinates ``q = (theta [rad], r [m])``.

    Joints ``y = x = (x1, x2)``, the absolute link angles; modes ``swing`` (modal coordinate
    ``theta``) and ``radial`` (``r``).

    Parameters
    ----------
    params : LegParameters
        The leg; the defaults of ``docs/MODEL.md`` section 3 when omitted.
    """

    name = 'leg'
    Parameters = LegParameters
    coordinates = ('theta', 'r')
    units = ('rad', 'm')
    joints = ('joint1', 'joint2')
    modes = {'swing': 0, 'radial': 1}
    companions = {'visuals': 'softleg_control.bags.visuals:leg_visuals',
                  'scene': 'softleg_control.bags.animation:LegScene',
                  'urdf': 'softleg_control.description.urdf:leg_urdf',
                  'simulation': 'softleg_sim.simulation:Simulation',
                  'metrics': 'softleg_control.bags.leg_metrics:bag_metrics',
                  'excitation': 'softleg_control.identification.excite:prior_excitation'}
    margin_name = 'knee bend'
    parameter_groups = (LEG_GROUP,)

    def __init__(self, params: LegParameters | None = None) -> None:
        self.params = params if params is not None else LegParameters()
        self.body = LegBody.of(self.params)
        b = self.params.link_length
        self._r_max = 2.0 * b * math.cos(MIN_KNEE_BEND / 2.0)

    def __repr__(self) -> str:
        return f'LegModel({self.params!r})'

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> LegModel:
        """The leg of the flat ``leg.*`` parameters (:func:`leg_parameters`)."""
        return cls(leg_parameters(params))

    @property
    def symmetry(self) -> tuple[int, ...] | None:
        """``(-1, +1)`` (``theta -> -theta``) for massless links, None with link masses."""
        return (-1, 1) if self.params.link_mass == 0.0 else None

    def control_kernel(self):
        """The compiled control step of :mod:`softleg_control.models.leg_kernels`."""
        from softleg_control.models.leg_kernels import constants, control_step

        return control_step, constants(self)

    @property
    def joint_stiffness(self) -> tuple[float, float]:
        """``(k, k)`` [N m/rad]."""
        k = self.params.stiffness
        return k, k

    # ----------------------------------------------------------------- validation

    def check_radius(self, r, xp=None):
        """Return ``r`` [m] after checking it lies strictly inside (0, 2 b).

        Raises
        ------
        StateError
            If ``r`` is not finite.
        SingularStateError
            If the knee bend implied by ``r`` is below :data:`MIN_KNEE_BEND` (straight leg) or
            the knee is fully folded (``r <= 0``).
        """
        if type(r) is float and xp is not np and 0.0 < r < self._r_max:
            return r   # fast path of the control loop's floats (a NaN takes the checks below)
        xp = xp or _backend(r)
        r = _finite('leg length r', r, xp)
        if _all(xp, r < self._r_max):
            if _all(xp, r > 0.0):
                return r
            raise SingularStateError(
                f'leg length r = {_extreme(xp, r, np.min)!r} m: the knee is fully folded')
        raise SingularStateError(
            f'leg length r = {_extreme(xp, r, np.max)!r} m reaches the straight-leg singularity '
            f'2 b = {2.0 * self.params.link_length!r} m')

    def check(self, q) -> None:
        """Raise where ``q = (theta, r)`` is non-finite or singular (:meth:`check_radius`)."""
        theta, r = q
        _finite('swing angle theta', theta, _backend(theta))
        self.check_radius(r)

    def survey_amplitudes(self, mode) -> tuple[float, tuple[float, ...]]:
        """The paper's swing range: the fit to 0.5 rad, the table 0.1 .. 0.5 rad (any mode)."""
        return 0.5, (0.1, 0.2, 0.3, 0.4, 0.5)

    def margin(self, y) -> float:
        """Knee bend ``x1 - x2`` [rad] of joint angles ``y = (x1, x2)``: 0 is the straight leg."""
        x1, x2 = y
        return x1 - x2

    def _check_knee_bend(self, phi, xp):
        if xp is math and MIN_KNEE_BEND <= phi < math.pi:
            return   # fast path of the control loop's floats
        if not _all(xp, phi >= MIN_KNEE_BEND):
            raise SingularStateError(
                f'knee bend phi = x1 - x2 = {_extreme(xp, phi, np.min)!r} rad: the leg is '
                f'straight or bent backwards (phi must be in (0, pi))')
        if not _all(xp, phi < math.pi):
            raise SingularStateError(
                f'knee bend phi = x1 - x2 = {_extreme(xp, phi, np.max)!r} rad: the knee is fully '
                f'folded')

    # ----------------------------------------------------------------- kinematics

    def knee_angle(self, r):
        """Inner knee angle ``Upsilon(r) = arccos(1 - r^2 / (2 b^2))`` [rad] of r [m]."""
        xp = _backend(r)
        r = self.check_radius(r, xp)
        b = self.params.link_length
        return _arccos(xp, 1.0 - r * r / (2.0 * b * b))

    def knee_angle_derivative(self, r):
        """``dUpsilon/dr = 2 / sqrt(4 b^2 - r^2)`` [rad/m] at leg length r [m]."""
        xp = _backend(r)
        r = self.check_radius(r, xp)
        b = self.params.link_length
        return 2.0 / xp.sqrt(4.0 * b * b - r * r)

    def joint_to_polar(self, x1, x2):
        """Polar coordinates ``(theta [rad], r [m])`` of joint angles ``x1, x2`` [rad]."""
        xp = _backend(x1, x2)
        x1 = _finite('joint angle x1', x1, xp)
        x2 = _finite('joint angle x2', x2, xp)
        phi = x1 - x2
        self._check_knee_bend(phi, xp)
        return 0.5 * (x1 + x2), 2.0 * self.params.link_length * xp.cos(0.5 * phi)

    def polar_to_joint(self, theta, r):
        """Joint angles ``(x1, x2)`` [rad] of swing angle ``theta`` [rad] and leg length r [m]."""
        xp = _backend(theta, r)
        theta = _finite('swing angle theta', theta, xp)
        r = self.check_radius(r, xp)
        half_phi = _arccos(xp, r / (2.0 * self.params.link_length))
        return theta + half_phi, theta - half_phi

    def _half_knee_sine(self, x1, x2, xp):
        """``b sin(phi / 2)`` [m], the non-trivial entry of the Jacobian, after validation."""
        x1 = _finite('joint angle x1', x1, xp)
        x2 = _finite('joint angle x2', x2, xp)
        phi = x1 - x2
        self._check_knee_bend(phi, xp)
        return self.params.link_length * xp.sin(0.5 * phi)

    def _half_knee_sine_of_radius(self, r, xp):
        """``s = b sin(phi / 2) = sqrt(b^2 - r^2 / 4)`` [m] of a checked leg length r [m]."""
        b = self.params.link_length
        return xp.sqrt(b * b - 0.25 * r * r)

    def jacobian(self, x1, x2):
        """Jacobian ``J = d(theta, r)/d(x1, x2)`` [[-, -], [m/rad, m/rad]], shape (..., 2, 2)."""
        s = np.asarray(self._half_knee_sine(x1, x2, np), dtype=float)
        half = np.full_like(s, 0.5)
        return np.stack([np.stack([half, half], -1), np.stack([-s, s], -1)], -2)

    def joint_to_polar_velocity(self, x1, x2, x1_dot, x2_dot):
        """Polar velocities ``(theta_dot [rad/s], r_dot [m/s])`` from joint rates [rad/s]."""
        xp = _backend(x1, x2, x1_dot, x2_dot)
        x1_dot = _finite('joint rate x1_dot', x1_dot, xp)
        x2_dot = _finite('joint rate x2_dot', x2_dot, xp)
        s = self._half_knee_sine(x1, x2, xp)
        return 0.5 * (x1_dot + x2_dot), s * (x2_dot - x1_dot)

    def polar_to_joint_torque(self, x1, x2, tau_theta, tau_r):
        """Joint torques ``J(x)^T (tau_theta, tau_r)`` [N m] of polar torques [N m], [N]."""
        xp = _backend(x1, x2, tau_theta, tau_r)
        s = self._half_knee_sine(x1, x2, xp)
        return 0.5 * tau_theta - s * tau_r, 0.5 * tau_theta + s * tau_r

    def body_position(self, theta, r):
        """Body (hip) position ``(px, py)`` [m] relative to the foot, y up."""
        xp = _backend(theta, r)
        theta = _finite('swing angle theta', theta, xp)
        r = self.check_radius(r, xp)
        return r * xp.sin(theta), r * xp.cos(theta)

    # ----------------------------------------------------------------- protocol maps

    def from_joints(self, y, y_dot):
        """Polar state ``((theta, r), (theta_dot, r_dot))`` of joint angles and rates."""
        x1, x2 = y
        x1_dot, x2_dot = y_dot
        return self.joint_to_polar(x1, x2), self.joint_to_polar_velocity(x1, x2, x1_dot, x2_dot)

    def to_joints(self, q, q_dot):
        """Joint state ``((x1, x2), (x1_dot, x2_dot))`` of the polar state.

        ``x_dot = G q_dot``: ``x1_dot = theta_dot - r_dot / (2 s)``,
        ``x2_dot = theta_dot + r_dot / (2 s)``.
        """
        theta, r = q
        theta_dot, r_dot = q_dot
        xp = _backend(theta, r, theta_dot, r_dot)
        x1, x2 = self.polar_to_joint(theta, r)
        theta_dot = _finite('theta_dot', theta_dot, xp)
        r_dot = _finite('r_dot', r_dot, xp)
        half = r_dot / (2.0 * self._half_knee_sine_of_radius(self.check_radius(r, xp), xp))
        return (x1, x2), (theta_dot - half, theta_dot + half)

    def joint_torques(self, q, tau_q):
        """Joint torques ``J^T (tau_theta, tau_r)`` [N m] at ``q = (theta, r)``."""
        _, r = q
        tau_theta, tau_r = tau_q
        xp = _backend(r, tau_theta, tau_r)
        s = self._half_knee_sine_of_radius(self.check_radius(r, xp), xp)
        return 0.5 * tau_theta - s * tau_r, 0.5 * tau_theta + s * tau_r

    def rest_guess(self) -> np.ndarray:
        """``(0, r0)`` with ``r0`` the upright root of the massless leg's radial balance."""
        return np.array([0.0, self._upright_radius()])

    # ----------------------------------------------------------------- energy

    def mass_matrix(self, q):
        """Polar mass matrix ``M_q`` [[kg m^2, kg m], [kg m, kg]].

        ``m diag(r^2, 1)`` for massless links (module docstring for the general form). Nested
        tuples ``((M_tt, M_tr), (M_tr, M_rr))`` for a float ``r`` (the control loop), else an
        array of shape (..., 2, 2).
        """
        _, r = q
        xp = _backend(r)
        r = self.check_radius(r, xp)
        body = self.body
        b = self.params.link_length
        s = self._half_knee_sine_of_radius(r, xp)
        h_cos = body.h * (r * r / (2.0 * b * b) - 1.0)
        m_tt = body.m11 + 2.0 * h_cos + body.m22
        m_tr = (body.m22 - body.m11) / (2.0 * s)
        m_rr = (body.m11 - 2.0 * h_cos + body.m22) / (4.0 * s * s)
        if xp is math:
            return (m_tt, m_tr), (m_tr, m_rr)
        m_tt, m_tr, m_rr = np.broadcast_arrays(m_tt, m_tr, m_rr)
        return np.stack([np.stack([m_tt, m_tr], -1), np.stack([m_tr, m_rr], -1)], -2)

    def potential(self, q):
        """Potential ``V = G1 cos x1 + G2 cos x2 + springs`` [J].

        ``m g r cos(theta) + k theta^2 + k/4 (Upsilon(r) - Upsilon0)^2`` for massless links.
        """
        theta, r = q
        xp = _backend(theta, r)
        x1, x2 = self.polar_to_joint(theta, r)
        return self.body.potential(x1, x2, xp=xp)

    def kinetic_energy(self, q, q_dot):
        """Kinetic energy ``T = 1/2 q_dot^T M_q q_dot`` [J].

        ``m/2 (r^2 theta_dot^2 + r_dot^2)`` for massless links.
        """
        (x1, x2), (v1, v2) = self.to_joints(q, q_dot)
        return self.body.kinetic_energy(x1, x2, v1, v2, xp=_backend(x1, x2, v1, v2))

    def energy(self, q, q_dot):
        """Total energy ``E = T + V`` [J] of polar state ``q = (theta, r)``, ``q_dot``.

        Parameters
        ----------
        q : tuple of float or array
            ``(theta [rad], r [m])``.
        q_dot : tuple of float or array
            ``(theta_dot [rad/s], r_dot [m/s])``.
        """
        (x1, x2), (v1, v2) = self.to_joints(q, q_dot)
        xp = _backend(x1, x2, v1, v2)
        body = self.body
        return body.kinetic_energy(x1, x2, v1, v2, xp=xp) + body.potential(x1, x2, xp=xp)

    # ----------------------------------------------------------------- dynamics

    def acceleration(self, q, q_dot, tau=None):
        """Polar accelerations ``(theta_ddot [rad/s^2], r_ddot [m/s^2])``.

        Through the joint-space equations (module docstring). For massless links these are the
        paper's equations with generalized torques::

            theta_ddot = -2 r_dot theta_dot / r + g sin(theta) / r - 2 gamma theta / r^2
                         + tau_theta / (m r^2)
            r_ddot     = r theta_dot^2 - g cos(theta)
                         - gamma (Upsilon(r) - Upsilon0) / sqrt(4 b^2 - r^2) + tau_r / m

        Parameters
        ----------
        q, q_dot : tuple of float or array
            Polar state ``(theta [rad], r [m])``, ``(theta_dot [rad/s], r_dot [m/s])``.
        tau : tuple of float or array, optional
            Generalized forces ``(tau_theta [N m], tau_r [N])``.
        """
        theta, r = q
        theta_dot, r_dot = q_dot
        tau_theta, tau_r = (0.0, 0.0) if tau is None else tau
        xp = _backend(theta, r, theta_dot, r_dot, tau_theta, tau_r)
        theta = _finite('swing angle theta', theta, xp)
        theta_dot = _finite('theta_dot', theta_dot, xp)
        r_dot = _finite('r_dot', r_dot, xp)
        r = self.check_radius(r, xp)
        b = self.params.link_length
        half_phi = _arccos(xp, r / (2.0 * b))
        s = self._half_knee_sine_of_radius(r, xp)
        phi_dot = -r_dot / s
        x1, x2 = theta + half_phi, theta - half_phi
        v1, v2 = theta_dot + 0.5 * phi_dot, theta_dot - 0.5 * phi_dot
        a1, a2 = self.body.joint_acceleration(x1, x2, v1, v2, 0.5 * tau_theta - s * tau_r,
                                              0.5 * tau_theta + s * tau_r, xp)
        return 0.5 * (a1 + a2), -s * (a1 - a2) - 0.25 * r * phi_dot * phi_dot

    def state_derivative(self, state, tau=(0.0, 0.0)):
        """Time derivative of ``state = (theta, r, theta_dot, r_dot)`` for ODE solvers."""
        theta, r, theta_dot, r_dot = state
        theta_ddot, r_ddot = self.acceleration((theta, r), (theta_dot, r_dot), tau)
        return np.array([theta_dot, r_dot, theta_ddot, r_ddot])

    # ----------------------------------------------------------------- equilibrium

    def _radial_balance(self, r: float) -> float:
        """``g sqrt(4 b^2 - r^2) - gamma (Upsilon0 - Upsilon(r))`` [m^2/s^2].

        Zero at the upright equilibrium of the massless leg.
        """
        p = self.params
        b = p.link_length
        upsilon = math.acos(1.0 - r * r / (2.0 * b * b))
        return p.gravity * math.sqrt(4.0 * b * b - r * r) - p.gamma * (p.rest_knee_angle - upsilon)

    def _upright_radius(self) -> float:
        """Root of :meth:`_radial_balance` in (0, 2 b) [m] (:func:`_upright_radius`, cached)."""
        return _upright_radius(self.params)

    def _search_upright_radius(self) -> float:
        """Root of :meth:`_radial_balance` in (0, 2 b) [m].

        The first sign change on a 4001-point grid, refined by bisection to adjacent floats
        (the end with the smaller balance; no scipy: its import is most of a node's start-up).

        Raises
        ------
        ParameterError
            If the springs cannot carry the body (no root).
        """
        b = self.params.link_length
        # At the straight leg the balance tends to gamma (pi - Upsilon0) > 0; at r -> 0 it is
        # 2 b g - gamma Upsilon0, negative for any leg stiff enough to stand.
        grid = np.linspace(1e-9 * b, self._r_max, 4001)
        values = np.array([self._radial_balance(float(r)) for r in grid])
        signs = np.nonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0]
        if signs.size == 0:
            raise ParameterError(
                f'the leg has no upright equilibrium: stiffness {self.params.stiffness!r} N m/rad '
                f'cannot carry mass {self.params.mass!r} kg')
        i = signs[0]
        low, high = float(grid[i]), float(grid[i + 1])
        low_value, high_value = values[i], values[i + 1]
        while low < (middle := 0.5 * (low + high)) < high:
            value = self._radial_balance(middle)
            if value == 0.0:
                return middle
            if (value < 0.0) == (low_value < 0.0):
                low, low_value = middle, value
            else:
                high, high_value = middle, value
        return low if abs(low_value) <= abs(high_value) else high

    def equilibrium(self) -> np.ndarray:
        """Equilibrium ``(theta* [rad], r* [m])``.

        Without link mass the upright root (``theta* = 0`` by the symmetry, ``r*`` by Brent);
        with link masses the root of ``q_ddot(q, 0) = 0`` from it
        (:meth:`MechanicalModel.equilibrium`): the leg leans, ``theta* != 0``.
        """
        if self._equilibrium is None and self.symmetry is not None:
            self._equilibrium = self.rest_guess()
        return super().equilibrium()

    def equilibrium_radius(self) -> float:
        """Leg length ``r*`` [m] of the equilibrium (cached)."""
        return float(self.equilibrium()[1])

    def linear_modes(self) -> LinearModes:
        """Linear modes at ``q*``: closed form for massless links (:meth:`linear_frequencies`).

        Massless links decouple the modes: ``M_q = m diag(r*^2, 1)``, M-orthonormal shapes
        ``(1 / (sqrt(m) r*), 0)`` (swing) and ``(0, 1 / sqrt(m))`` (radial). With link masses
        the generalized eigenproblem (:meth:`MechanicalModel.linear_modes`).
        """
        p = self.params
        if p.link_mass or p.link_inertia:
            return super().linear_modes()
        if self._linear_modes is None:
            root_m = math.sqrt(p.mass)
            r = self.equilibrium_radius()
            shapes = np.diag([1.0 / (root_m * r), 1.0 / root_m])
            self._linear_modes = LinearModes.of(
                self._closed_form_frequencies(), shapes,
                np.diag([p.mass * r * r, p.mass]), self.modes)
        return self._linear_modes

    def linear_frequencies(self) -> tuple[float, float]:
        """Angular frequencies ``(swing, radial)`` [rad/s] of the linearization at ``q*``.

        Massless links (no link mass or inertia), closed form: swing
        ``omega_theta^2 = 2 gamma / r*^2 - g / r*``, radial
        ``omega_r^2 = gamma (2 / s^2 + (Upsilon - Upsilon0) r / s^3)`` with
        ``s = sqrt(4 b^2 - r*^2)``; with link masses the generalized eigenproblem
        (:meth:`MechanicalModel.linear_modes`).

        Raises
        ------
        ParameterError
            If either squared frequency is not positive (the upright leg is unstable).
        """
        modes = self.linear_modes()
        return modes.frequency('swing'), modes.frequency('radial')

    def _closed_form_frequencies(self) -> tuple[float, float]:
        """``(swing, radial)`` [rad/s] of the massless-link leg (:meth:`linear_frequencies`)."""
        p = self.params
        r = self.equilibrium_radius()
        b = p.link_length
        s = math.sqrt(4.0 * b * b - r * r)
        knee_error = math.acos(1.0 - r * r / (2.0 * b * b)) - p.rest_knee_angle
        swing_sq = 2.0 * p.gamma / (r * r) - p.gravity / r
        radial_sq = p.gamma * (2.0 / (s * s) + knee_error * r / s ** 3)
        for name, value in (('swing', swing_sq), ('radial', radial_sq)):
            if value <= 0.0:
                raise ParameterError(
                    f'the upright equilibrium is unstable in {name}: '
                    f'omega^2 = {value!r} rad^2/s^2 '
                    f'(stiffness {p.stiffness!r} N m/rad too low for mass {p.mass!r} kg)')
        return math.sqrt(swing_sq), math.sqrt(radial_sq)


@functools.lru_cache(maxsize=256)
def _upright_radius(params: LegParameters) -> float:
    """:meth:`LegModel._search_upright_radius` of a leg [m], once per process.

    The grid search is the costly part of building a model, and every run builds several models
    of the same frozen leg. A leg that cannot stand raises each time (errors are not cached).
    """
    return LegModel(params)._search_upright_radius()
