"""Joint-space plant of the soft leg and its fixed-step integrator (no ROS).

The plant is the leg's one rigid-body description, :class:`~softleg_control.models.leg.LegBody`
(``docs/MODEL.md`` sections 1, 2 and 8), in joint coordinates ``x = (x1, x2)`` [rad], the same
body the controller's :class:`~softleg_control.models.leg.LegModel` builds on. The leg's own
link masses ``leg.link_mass``, ``leg.link_inertia`` are what the controller knows; the link
masses and inertias of the :class:`PlantEffects` are unmodelled extras on top of them (the
``hardware`` profile's 0.15 kg links, unknown to a controller of the massless leg).

With ``M(x) = [[M11, h cos(phi)], [h cos(phi), M22]]``, ``phi = x1 - x2``, and the constants
``M11, M22, h, G1, G2`` of ``LegBody.of(leg, lower extras, upper extras)``, Lagrange's equations
are ``M(x) x_ddot = Q`` with::

    Q1 = G1 sin x1 - h sin(phi) x2_dot^2 + tau1
    Q2 = G2 sin x2 + h sin(phi) x1_dot^2 + tau2
    tau_i = k (d_i - (x_i - x_rest_i)) - c_v x_i_dot - F_c tanh(x_i_dot / v_s) + push_i

(the spring joint torque ``k (delta - (x - x_rest))`` at the motor positions ``delta = (d1,
d2)``, viscous damping ``c_v``, Coulomb friction ``F_c`` smoothed by ``tanh`` over the speed
``v_s``, and the generalized force of a push ``F = (Fx, Fy)`` on the body,
``push_i = b (Fx cos x_i - Fy sin x_i)``). With zero motor displacement and no effects this is
exactly :meth:`LegBody.joint_acceleration`; ``test/test_plant.py`` checks the two equal to
1e-12. For massless links ``det M = m^2 b^4 sin^2(phi)``: the straight leg is singular.

Motor. The motor position follows the commanded displacement through a first-order lag of time
constant ``tau_m`` whose speed is clipped to the rate limit:
``d_dot = clip((d_cmd - d) / tau_m, -rate_limit, rate_limit)``; with ``tau_m = 0`` the motor is
ideal (``d = d_cmd`` at once).

Integration. Classical fixed-step RK4 on ``(x1, x2, x1_dot, x2_dot, d1, d2, W)`` where ``W`` is
the work dissipated by damping and friction [J], with the command held over the step
(zero-order hold) and ``n`` equal substeps per control period, ``h = period / n <= max_substep``
and ``h <= tau_m`` (RK4 is stable for ``|lambda h| < 2.78``). The global error is ``O(h^4)``;
the fastest mode of the default leg, the radial one, has ``omega = 12.7`` rad/s, so
``omega h = 0.013`` at ``h = 1 ms`` (``test/test_plant.py`` checks the plant against DOP853 on
the paper's polar equations, and its energy conservation). The push acts on the whole
substeps whose midpoint lies in ``[push_time, push_time + push_duration)``: exact for times on
the substep grid, otherwise shifted by at most ``h / 2``.

The rates (:func:`rates`) and the RK4 substep (:func:`rk4_substep`) are written once and
compiled by numba (``@njit``, no ``fastmath``); ``JointPlant(..., jit=False)`` integrates with
their Python text instead (:func:`softleg_control.jit.python_calls`), the same IEEE operations
in the same order (``test/test_plant.py`` checks the two paths equal to the last bit): the
substep is the plant's inner loop, and numba takes the interpreter's overhead out of it.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, fields

import numpy as np

from softleg_control.errors import ParameterError
from softleg_control.jit import NUMBA, njit, python_calls
from softleg_control.models.leg import LegBody, LegParameters
from softleg_control.validation import finite_parameter

__all__ = ['PlantEffects', 'JointPlant', 'rates', 'rk4_substep', 'STIFFNESS', 'REST_1', 'REST_2',
           'MOTOR_TIME_CONSTANT']


@dataclass(frozen=True)
class PlantEffects:
    """Effects of the real hardware on top of the paper's model; all zero = the ``ideal`` plant.

    Attributes
    ----------
    damping : float
        Viscous damping ``c_v`` of each joint [N m s/rad], >= 0.
    coulomb_friction : float
        Coulomb friction torque ``F_c`` of each joint [N m], >= 0.
    coulomb_velocity : float
        Speed ``v_s`` [rad/s] over which the friction torque ``-F_c tanh(x_dot / v_s)`` is
        smoothed, > 0.
    lower_link_mass, upper_link_mass : float
        Extra link masses [kg] at the link midpoints, >= 0: unmodelled, on top of the leg's
        own ``leg.link_mass``.
    lower_link_inertia, upper_link_inertia : float
        Extra link inertias about their centre of mass [kg m^2], >= 0, on top of the leg's
        own ``leg.link_inertia``.
    motor_time_constant : float
        Time constant ``tau_m`` of the motor position lag [s], >= 0 (0 = ideal motor).
    motor_rate_limit : float
        Largest motor speed [rad/s], >= 0 (0 = unlimited); needs ``motor_time_constant > 0``.
    position_noise : float
        Standard deviation of the Gaussian noise on each measured joint angle [rad], >= 0.
    encoder_resolution : float
        Quantization step of the measured joint angles [rad], >= 0 (0 = none).
    push_force_x, push_force_y : float
        Force of the external push on the body [N], x forward (positive theta), y up.
    push_time : float
        Simulated time at which the push starts [s], >= 0.
    push_duration : float
        Duration of the push [s], >= 0 (0 = no push).
    """

    damping: float = 0.0
    coulomb_friction: float = 0.0
    coulomb_velocity: float = 0.05
    lower_link_mass: float = 0.0
    lower_link_inertia: float = 0.0
    upper_link_mass: float = 0.0
    upper_link_inertia: float = 0.0
    motor_time_constant: float = 0.0
    motor_rate_limit: float = 0.0
    position_noise: float = 0.0
    encoder_resolution: float = 0.0
    push_force_x: float = 0.0
    push_force_y: float = 0.0
    push_time: float = 0.0
    push_duration: float = 0.0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = finite_parameter(f'effect {field.name}', getattr(self, field.name))
            object.__setattr__(self, field.name, value)
            if field.name not in ('push_force_x', 'push_force_y') and value < 0.0:
                raise ParameterError(f'effect {field.name} must be >= 0, got {value!r}')
        if self.coulomb_velocity <= 0.0:
            raise ParameterError(
                f'effect coulomb_velocity must be > 0 rad/s, got {self.coulomb_velocity!r}')
        if self.motor_rate_limit > 0.0 and self.motor_time_constant == 0.0:
            raise ParameterError(
                f'effect motor_rate_limit = {self.motor_rate_limit!r} rad/s needs '
                f'motor_time_constant > 0 s')

    @property
    def push_end(self) -> float:
        """End time of the push [s]."""
        return self.push_time + self.push_duration


(STIFFNESS, REST_1, REST_2, H, M11, M22, GRAVITY_1, GRAVITY_2, DAMPING, FRICTION, FRICTION_SPEED,
 PUSH_X, PUSH_Y, MOTOR_TIME_CONSTANT, MOTOR_RATE_LIMIT) = range(15)
"""Places in :attr:`JointPlant.constants` (the rates and the block loop read them)."""


@njit(cache=True)
def rates(p, pushed, x1, x2, v1, v2, d1, d2, c1, c2):
    """Time derivatives of the plant state (the right-hand side RK4 integrates).

    The same sums as :meth:`LegBody.joint_acceleration`, the spring torque taken at the motor
    positions and the effects added to it.

    Parameters
    ----------
    p : ndarray or tuple of float
        The plant's constants, :attr:`JointPlant.constants`.
    pushed : bool
        Whether the push acts.
    x1, x2, v1, v2 : float
        Joint angles [rad] and rates [rad/s].
    d1, d2 : float
        Motor positions [rad].
    c1, c2 : float
        Commanded motor displacements [rad].

    Returns
    -------
    tuple of float
        ``(x1_ddot, x2_ddot)`` [rad/s^2], motor speeds ``(d1_dot, d2_dot)`` [rad/s] and the
        dissipated power [W].
    """
    k, rest1, rest2, h = p[STIFFNESS], p[REST_1], p[REST_2], p[H]
    m11, m22, gravity_1, gravity_2 = p[M11], p[M22], p[GRAVITY_1], p[GRAVITY_2]
    damping, friction, friction_speed = p[DAMPING], p[FRICTION], p[FRICTION_SPEED]
    push_x, push_y, lag, limit = p[PUSH_X], p[PUSH_Y], p[MOTOR_TIME_CONSTANT], p[MOTOR_RATE_LIMIT]
    s1 = math.sin(x1)
    s2 = math.sin(x2)
    phi = x1 - x2
    h_cos = h * math.cos(phi)
    h_sin = h * math.sin(phi)
    tau1 = k * (d1 - x1 + rest1) - damping * v1
    tau2 = k * (d2 - x2 + rest2) - damping * v2
    power = damping * (v1 * v1 + v2 * v2)
    if friction:
        f1 = friction * math.tanh(v1 / friction_speed)
        f2 = friction * math.tanh(v2 / friction_speed)
        tau1 -= f1
        tau2 -= f2
        power += f1 * v1 + f2 * v2
    if pushed:
        tau1 += push_x * math.cos(x1) - push_y * s1
        tau2 += push_x * math.cos(x2) - push_y * s2
    q1 = gravity_1 * s1 - h_sin * v2 * v2 + tau1
    q2 = gravity_2 * s2 + h_sin * v1 * v1 + tau2
    det = m11 * m22 - h_cos * h_cos
    a1 = (m22 * q1 - h_cos * q2) / det
    a2 = (m11 * q2 - h_cos * q1) / det
    w1 = 0.0
    w2 = 0.0
    if lag:
        w1 = (c1 - d1) / lag
        w2 = (c2 - d2) / lag
        if limit:
            w1 = -limit if w1 < -limit else limit if w1 > limit else w1
            w2 = -limit if w2 < -limit else limit if w2 > limit else w2
    return a1, a2, w1, w2, power


@njit(cache=True)
def rk4_substep(p, pushed, h, x1, x2, v1, v2, d1, d2, w, c1, c2):
    """One RK4 substep of length ``h`` [s] (the loop body of :meth:`JointPlant.advance`).

    Parameters
    ----------
    p : ndarray or tuple of float
        The plant's constants, :attr:`JointPlant.constants`.
    pushed : bool
        Whether the push acts over the substep.
    h : float
        Substep [s].
    x1, x2, v1, v2, d1, d2, w : float
        The state (layout of :meth:`JointPlant.advance`).
    c1, c2 : float
        Commanded motor displacements [rad].

    Returns
    -------
    tuple of float
        The state after the substep.
    """
    hh = 0.5 * h
    h6 = h / 6.0
    a1, a2, e1, e2, q0 = rates(p, pushed, x1, x2, v1, v2, d1, d2, c1, c2)
    u1 = v1 + hh * a1
    u2 = v2 + hh * a2
    b1, b2, f1, f2, q = rates(p, pushed, x1 + hh * v1, x2 + hh * v2, u1, u2,
                                   d1 + hh * e1, d2 + hh * e2, c1, c2)
    z1 = v1 + hh * b1
    z2 = v2 + hh * b2
    g1, g2, j1, j2, s = rates(p, pushed, x1 + hh * u1, x2 + hh * u2, z1, z2,
                                   d1 + hh * f1, d2 + hh * f2, c1, c2)
    y1 = v1 + h * g1
    y2 = v2 + h * g2
    k1, k2, l1, l2, o = rates(p, pushed, x1 + h * z1, x2 + h * z2, y1, y2,
                                   d1 + h * j1, d2 + h * j2, c1, c2)
    return (x1 + h6 * (v1 + 2.0 * (u1 + z1) + y1),
            x2 + h6 * (v2 + 2.0 * (u2 + z2) + y2),
            v1 + h6 * (a1 + 2.0 * (b1 + g1) + k1),
            v2 + h6 * (a2 + 2.0 * (b2 + g2) + k2),
            d1 + h6 * (e1 + 2.0 * (f1 + j1) + l1),
            d2 + h6 * (e2 + 2.0 * (f2 + j2) + l2),
            w + h6 * (q0 + 2.0 * (q + s) + o))


class JointPlant:
    """Continuous dynamics of the leg in joint coordinates and its RK4 integrator.

    Parameters
    ----------
    leg : LegParameters
        The leg, its own link masses included (what a controller of this leg knows).
    effects : PlantEffects
        Dissipation, extra (unmodelled) link masses, motor dynamics and push.
    jit : bool
        Whether :meth:`advance` takes the compiled substep :func:`rk4_substep` (default) or
        its Python text (the reference it is tested against).
    """

    def __init__(self, leg: LegParameters, effects: PlantEffects | None = None,
                 jit: bool = True) -> None:
        self.leg = leg
        self.jit = bool(jit)
        self.effects = effects if effects is not None else PlantEffects()
        e = self.effects
        self.body = LegBody.of(leg, e.lower_link_mass, e.lower_link_inertia, e.upper_link_mass,
                               e.upper_link_inertia)
        """The rigid body simulated: the leg with the extra link masses of the effects."""
        self.constants = self._constants()
        """The constants :func:`rk4_substep` takes, in a read-only float array (dispatched
        twice as fast as a tuple)."""
        self._python_constants = tuple(self.constants.tolist())
        """:attr:`constants` as Python floats, for the Python text (numpy scalars would turn
        a division by zero into a warning and slow every operation)."""

    def __repr__(self) -> str:
        return f'JointPlant({self.leg!r}, {self.effects!r})'

    @property
    def rest(self) -> tuple[float, float]:
        """Joint angles ``x_rest = (phi0/2, -phi0/2)`` [rad] at which the springs are at rest."""
        return self.body.rest

    # ----------------------------------------------------------------- energy

    def mass_matrix(self, x1: float, x2: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Joint-space mass matrix ``M(x)`` [kg m^2] at joint angles ``x1, x2`` [rad]."""
        body = self.body
        m12 = body.h * math.cos(x1 - x2)
        return (body.m11, m12), (m12, body.m22)

    def kinetic_energy(self, x1: float, x2: float, x1_dot: float, x2_dot: float) -> float:
        """Kinetic energy ``T = 1/2 x_dot^T M(x) x_dot`` [J] of the body and the links."""
        return self.body.kinetic_energy(x1, x2, x1_dot, x2_dot)

    def potential(self, x1: float, x2: float, d1: float = 0.0, d2: float = 0.0) -> float:
        """Gravity plus spring potential ``V(x, delta)`` [J] (zero gravity at foot height).

        Parameters
        ----------
        x1, x2 : float
            Joint angles [rad].
        d1, d2 : float
            Motor displacements [rad].
        """
        return self.body.potential(x1, x2, d1, d2)

    def energy(self, x1: float, x2: float, x1_dot: float, x2_dot: float,
               d1: float = 0.0, d2: float = 0.0) -> float:
        """Total mechanical energy ``T + V`` [J] at joint state and motor displacements."""
        body = self.body
        return body.kinetic_energy(x1, x2, x1_dot, x2_dot) + body.potential(x1, x2, d1, d2)

    def spring_torque(self, x1: float, x2: float, d1: float, d2: float) -> tuple[float, float]:
        """Joint torques of the springs ``k (delta - (x - x_rest))`` [N m]."""
        k = self.body.stiffness
        rest1, rest2 = self.body.rest
        return k * (d1 - (x1 - rest1)), k * (d2 - (x2 - rest2))

    # ----------------------------------------------------------------- dynamics

    def rates(self, pushed: bool, x1: float, x2: float, v1: float, v2: float,
              d1: float, d2: float, c1: float, c2: float):
        """:func:`rates` of this plant, in Python (arguments and result as there)."""
        with python_calls():
            return rates(self._python_constants, pushed, x1, x2, v1, v2, d1, d2, c1, c2)

    def _constants(self) -> np.ndarray:
        e = self.effects
        body = self.body
        b = self.leg.link_length
        constants = np.array([
            body.stiffness, *body.rest, body.h, body.m11, body.m22, body.gravity_1,
            body.gravity_2, e.damping, e.coulomb_friction, e.coulomb_velocity,
            b * e.push_force_x, b * e.push_force_y, e.motor_time_constant, e.motor_rate_limit],
            dtype=np.float64)
        constants.flags.writeable = False
        return constants

    def substeps(self, period: float, max_substep: float) -> int:
        """Number of equal RK4 substeps per control period [s] (see the module docstring)."""
        n = math.ceil(period / max_substep - 1e-9)
        if self.effects.motor_time_constant:
            n = max(n, math.ceil(period / self.effects.motor_time_constant - 1e-9))
        return max(n, 1)

    def advance(self, t: float, state: tuple, command: tuple[float, float], h: float, n: int,
                check=None) -> tuple:
        """Integrate ``n`` RK4 steps of length ``h`` [s] from time ``t`` [s], command held.

        Parameters
        ----------
        t : float
            Simulated time at the start [s].
        state : tuple of float
            ``(x1, x2, x1_dot, x2_dot, d1, d2, dissipated)``: joint angles [rad], rates
            [rad/s], motor positions [rad] and dissipated work [J]. With an ideal motor
            (``motor_time_constant = 0``) the motor positions are set to the command.
        command : tuple of float
            Commanded motor displacements ``(d1, d2)`` [rad], held over the whole interval.
        h : float
            Substep [s].
        n : int
            Number of substeps.
        check : callable, optional
            ``check(x1, x2)`` called after every substep, e.g. to stop at a fall or at the
            singularity by raising.

        Returns
        -------
        tuple of float
            The state at ``t + n h``, same layout.
        """
        c1, c2 = command
        x1, x2, v1, v2, d1, d2, w = state
        if not self.effects.motor_time_constant:
            d1, d2 = c1, c2
        push_time, push_end = self.effects.push_time, self.effects.push_end
        p = self.constants if self.jit and NUMBA else self._python_constants
        with contextlib.nullcontext() if self.jit else python_calls():
            for i in range(n):
                tm = t + (i + 0.5) * h
                x1, x2, v1, v2, d1, d2, w = rk4_substep(p, push_time <= tm < push_end, h, x1,
                                                        x2, v1, v2, d1, d2, w, c1, c2)
                if not math.isfinite(x1 + x2 + v1 + v2 + d1 + d2 + w):
                    # where the Python text raises (math domain error, division by zero)
                    raise ArithmeticError(f'non-finite state after the substep at t = {tm} s')
                if check is not None:
                    check(x1, x2)
        return x1, x2, v1, v2, d1, d2, w
