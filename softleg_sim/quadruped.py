"""The simulated quadruped in discrete time on MuJoCo: one control period per step (no ROS).

The quadruped's counterpart of :class:`softleg_sim.simulation.Simulation`, with the same stepping
protocol (``measure()`` / ``set_command()`` / ``step()``, ``reached``, ``termination``), so the
simulator node and the headless loop (:func:`softleg_sim.loop.lockstep`) drive either robot::

    sim = QuadrupedSimulation(params, effects, rate=1000.0)
    while not sim.reached(duration):
        m = sim.measure()                  # eight spring angles, body pose, foot forces at t_k
        sim.step(controller(m))            # eight displacements held over [t_k, t_k + dt)

The plant is :class:`softleg_sim.engines.mujoco.MujocoQuadruped` (``docs/MODEL.md`` section 9:
the body on planar joints, point feet in frictional contact with the floor), started at rest at
the feet-pinned model's equilibrium ``q*`` with the feet where the model pins them. The
profile's effects act on every leg (damping, friction, motor lag and rate limit, sensor noise
and quantization of the eight joint angles, the push on the body).

Links need mass on MuJoCo: a massless knee makes the contact-held leg chain infinitely stiff
for RK4, so the plant's links carry at least :data:`MIN_LINK_MASS` and :data:`MIN_LINK_INERTIA`
(unmodelled extras when ``leg.link_mass`` is 0; they shift the sway frequency by -0.2 %). Link
masses the pinned-feet model cannot carry (no equilibrium: the hardware profile's 0.15 kg
links lean every leg forward until the soft sway gives way) are refused.

The run ends (:attr:`QuadrupedSimulation.termination`) when a leg's knee bend leaves
``[KNEE_BEND_LIMIT, pi - KNEE_BEND_LIMIT]`` (the singularity) or the body pitches beyond the
fall angle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from softleg_control.errors import (
    FallError,
    ParameterError,
    SingularStateError,
    StateError,
)
from softleg_control.models.quadruped import LEG_NAMES, QuadrupedModel, QuadrupedParameters
from softleg_sim.engines.native import PlantEffects
from softleg_sim.stepping import (
    CONTACT_LINK_INERTIA,
    CONTACT_LINK_MASS,
    KNEE_BEND_LIMIT,
    SteppingCore,
    checked_command,
)

__all__ = ['MIN_LINK_MASS', 'MIN_LINK_INERTIA', 'QuadrupedMeasurement', 'QuadrupedSimulation',
           'FOOT_FIELDS', 'body_odometry', 'foot_values', 'plant_effects']

MIN_LINK_MASS = CONTACT_LINK_MASS
"""Smallest mass [kg] of each plant link on MuJoCo (the model's plus the profile's)."""

MIN_LINK_INERTIA = CONTACT_LINK_INERTIA
"""Smallest inertia [kg m^2] of each plant link on MuJoCo."""


@dataclass(frozen=True)
class QuadrupedMeasurement:
    """What the quadruped's sensors (and the simulator's ground truth) report at one instant.

    Attributes
    ----------
    t_ns : int
        Simulated time [ns].
    position : tuple of float
        Measured spring angles ``y`` [rad] of the eight joints (noise and quantization of the
        profile), in ``QuadrupedModel.joints`` order.
    velocity : tuple of float
        True spring-angle rates [rad/s], (8,).
    effort : tuple of float
        Spring torques ``k (d - (y - y_rest))`` [N m], (8,).
    body : tuple of float
        True body pose ``(x [m], z [m], psi [rad])``.
    body_rate : tuple of float
        Its rates ``(x_dot [m/s], z_dot [m/s], psi_dot [rad/s])``.
    foot_force : tuple of float
        Floor force on each foot, ``(F_x, F_z)`` [N] per leg in ``LEG_NAMES`` order, flat (8,).
    foot_position : tuple of float
        Foot centres ``(x, z)`` [m] per leg, flat (8,).
    """

    t_ns: int
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]
    body: tuple[float, float, float]
    body_rate: tuple[float, float, float]
    foot_force: tuple[float, ...]
    foot_position: tuple[float, ...]

    @property
    def odometry(self) -> tuple[float, ...]:
        """The body's ``/body/odometry`` (13,) (:func:`body_odometry`).

        Position [m], quaternion ``(x, y, z, w)``, linear [m/s] and angular [rad/s] velocity
        in ``base_link``.
        """
        orientation, linear = body_odometry(self.body, self.body_rate)
        return (self.body[0], 0.0, self.body[1], *orientation, *linear, 0.0,
                -self.body_rate[2], 0.0)

    @property
    def feet(self) -> list[float]:
        """The ``/feet/contacts`` values, in :data:`FOOT_FIELDS` order (:func:`foot_values`)."""
        return foot_values(self)


FOOT_FIELDS = tuple(f'{leg}_{what}' for leg in LEG_NAMES for what in ('force_x', 'force_z', 'x',
                                                                      'z'))
"""Names of the ``/feet/contacts`` values: per leg the floor's force on the foot ``force_x``
(forward), ``force_z`` (up) [N] and the foot centre ``x``, ``z`` [m]."""


def foot_values(m: QuadrupedMeasurement) -> list[float]:
    """The ``/feet/contacts`` values of a measurement, in :data:`FOOT_FIELDS` order."""
    return [v for i in range(4) for v in (m.foot_force[2 * i], m.foot_force[2 * i + 1],
                                          m.foot_position[2 * i], m.foot_position[2 * i + 1])]


def body_odometry(body: Sequence[float], body_rate: Sequence[float]
                  ) -> tuple[tuple[float, float, float, float], tuple[float, float, float]]:
    """``nav_msgs/Odometry`` content of a body state (``/body/odometry``, REP 103).

    Frames ``odom`` -> ``base_link`` (x forward, y left, z up): the pose is the body's
    position ``(x, 0, z)`` and the rotation about +y by ``-psi`` (nose-up pitch turns +x
    towards +z), quaternion ``(x, y, z, w) = (0, -sin(psi/2), 0, cos(psi/2))``; the twist is in
    ``base_link`` (the message's convention): linear ``R^T (x_dot, 0, z_dot)``, angular
    ``(0, -psi_dot, 0)``.

    Parameters
    ----------
    body, body_rate : sequence of float
        ``(x [m], z [m], psi [rad])`` and ``(x_dot [m/s], z_dot [m/s], psi_dot [rad/s])``.

    Returns
    -------
    orientation, linear : tuple of float
        The quaternion ``(x, y, z, w)`` and the linear velocity in ``base_link`` [m/s]
        (the position is ``(x, 0, z)``, the angular velocity ``(0, -psi_dot, 0)``).
    """
    psi = body[2]
    x_dot, z_dot = body_rate[0], body_rate[1]
    cos, sin = math.cos(psi), math.sin(psi)
    return ((0.0, -math.sin(0.5 * psi), 0.0, math.cos(0.5 * psi)),
            (cos * x_dot + sin * z_dot, 0.0, cos * z_dot - sin * x_dot))


def plant_effects(effects: PlantEffects, params: QuadrupedParameters) -> PlantEffects:
    """``effects`` with link extras raised so each plant link has :data:`MIN_LINK_MASS`."""
    leg = params.leg
    values = {}
    for link in ('lower', 'upper'):
        mass, inertia = f'{link}_link_mass', f'{link}_link_inertia'
        values[mass] = max(getattr(effects, mass), MIN_LINK_MASS - leg.link_mass)
        values[inertia] = max(getattr(effects, inertia), MIN_LINK_INERTIA - leg.link_inertia)
    return replace(effects, **values)


class QuadrupedSimulation(SteppingCore):
    """One run of the simulated quadruped on MuJoCo, stepped one control period at a time.

    Parameters
    ----------
    params : QuadrupedParameters
        The quadruped (what the controller knows).
    effects : PlantEffects
        Plant effects of every leg; link masses are extras (module docstring).
    rate : float
        Control rate [Hz]; the period is ``period_ns = round(1e9 / rate)`` ns.
    seed : int
        Seed of the sensor noise generator.
    initial_command : sequence of float, optional
        Eight motor displacements [rad] held until the first command (zero when omitted).
    displacement_limit : float
        Largest accepted ``|d_i|`` [rad], > 0.
    fall_angle : float
        The run ends when ``|psi|`` exceeds this [rad], in (0, pi/2].
    max_substep : float
        Longest MuJoCo RK4 step [s], > 0.

    Raises
    ------
    ParameterError
        If a parameter is out of range, or the plant's links leave the pinned-feet quadruped
        without an equilibrium.
    CommandError
        If the initial command is not acceptable.
    """

    engines = ('mujoco',)
    """The engines it runs on (``engine``)."""

    foot_fields = FOOT_FIELDS
    """Names of the ``/feet/contacts`` values (:attr:`QuadrupedMeasurement.feet`)."""

    @classmethod
    def from_settings(cls, settings) -> QuadrupedSimulation:
        """The quadruped of ``settings``, at rest at its equilibrium at t = 0.

        ``settings`` a :class:`~softleg_sim.simulation.SimulatorSettings` with the quadruped's
        ``model``.
        """
        return cls(settings.model.params, settings.effects, settings.rate, settings.seed,
                   settings.initial_command, displacement_limit=settings.displacement_limit,
                   fall_angle=settings.fall_angle, max_substep=settings.max_substep)

    def __init__(self, params: QuadrupedParameters, effects: PlantEffects, rate: float,
                 seed: int = 0, initial_command: Sequence[float] | None = None, *,
                 displacement_limit: float = 1.0, fall_angle: float = 1.2,
                 max_substep: float = 1e-3) -> None:
        self._start(rate, seed, max_substep, displacement_limit, fall_angle)
        self.model = QuadrupedModel(params)
        self._command = (0.0,) * 8
        self.set_command((0.0,) * 8 if initial_command is None else initial_command)
        self.step_index = 0
        """Number of steps taken ``k``; the simulated time is ``k * period_ns``."""
        self.termination: StateError | None = None
        """The error that ended the run (fall or singularity), None while it runs."""
        self.set_effects(effects)
        self.q0 = self.model.equilibrium()
        """Where the run starts, at rest: the pinned model's equilibrium [m, m, rad]."""
        y, _ = self.model.to_joints(self.q0, np.zeros(3))
        self.plant.reset(y, self.q0, command=self._command)
        self._measurement = self._measure()

    # ----------------------------------------------------------------- settings

    @property
    def effects(self) -> PlantEffects:
        """The plant effects in force (the links raised to :data:`MIN_LINK_MASS`)."""
        return self.plant.effects

    def set_effects(self, effects: PlantEffects) -> None:
        """Change the plant effects from the next step on (the state carries over).

        Raises
        ------
        ParameterError
            If the plant's link masses leave the pinned-feet quadruped without an equilibrium.
        """
        effects = plant_effects(effects, self.model.params)
        leg = self.model.params.leg
        links = replace(leg, link_mass=leg.link_mass + 0.5 * (effects.lower_link_mass
                                                              + effects.upper_link_mass),
                        link_inertia=leg.link_inertia + 0.5 * (effects.lower_link_inertia
                                                               + effects.upper_link_inertia))
        try:
            QuadrupedModel(replace(self.model.params, leg=links)).linear_modes()
        except ParameterError as err:
            raise ParameterError(
                f'the quadruped cannot stand on links of {links.link_mass!r} kg: {err} (set '
                'effects.lower_link_mass / effects.upper_link_mass to 0.0 or use the ideal '
                'profile)') from None
        from softleg_sim.engines.mujoco import MujocoQuadruped

        previous = getattr(self, 'plant', None)
        self.plant = MujocoQuadruped(self.model.params, effects)
        self._substeps = max(1, math.ceil(self.dt / self.max_substep - 1e-9))
        if previous is not None:
            self.plant.take_state(previous)

    @property
    def substeps(self) -> int:
        """MuJoCo steps per control period."""
        return self._substeps

    # ----------------------------------------------------------------- state

    @property
    def state(self) -> tuple[float, ...]:
        """True body state ``(x, z, psi, x_dot, z_dot, psi_dot)`` [m, rad, m/s, rad/s]."""
        m = self._measurement
        return m.body + m.body_rate

    def energy(self) -> float:
        """Mechanical energy of the plant [J] (:meth:`MujocoQuadruped.energy`)."""
        return self.plant.energy()

    # ----------------------------------------------------------------- stepping

    def set_command(self, command: Sequence[float]) -> None:
        """Validate and hold the eight displacements [rad] from the next step on.

        Raises
        ------
        CommandError
            If the command does not have eight finite entries within the displacement limit;
            the last good command stays in force.
        """
        self._command = checked_command(command, 8, self._displacement_limit)

    def step(self, command: Sequence[float] | None = None) -> QuadrupedMeasurement:
        """Advance one control period with ``command`` (or the held one) and measure.

        Raises
        ------
        CommandError
            If ``command`` is rejected (nothing is stepped).
        FallError, SingularStateError
            If the body pitches beyond the fall angle or a knee reaches the singularity: the
            run ends and every later ``step`` raises the same error.
        """
        if self.termination is not None:
            raise self.termination
        if command is not None:
            self.set_command(command)
        self.plant.advance(self._command, self.dt / self._substeps, self._substeps)
        measurement = self._measure(self.t_ns + self.period_ns)
        try:
            self._check(measurement)
        except StateError as err:
            self.termination = type(err)(
                f'run ended in the step from t = {self.time:.6f} s (step {self.step_index}, '
                f'body {list(self._measurement.body)}): {err}')
            raise self.termination from err
        self.step_index += 1
        self._measurement = measurement
        return measurement

    def _check(self, m: QuadrupedMeasurement) -> None:
        # A non-finite entry makes the sum non-finite.
        if not math.isfinite(sum(m.body) + sum(m.body_rate) + sum(m.velocity)):
            raise SingularStateError('the integration blew up (non-finite state)')
        if not abs(m.body[2]) <= self._fall_angle:
            raise FallError(f'the quadruped fell: psi = {m.body[2]!r} rad is beyond the fall '
                            f'angle {self._fall_angle!r} rad')
        y = self._true_y
        bends = [y[0] - y[1], y[2] - y[3], y[4] - y[5], y[6] - y[7]]
        if not KNEE_BEND_LIMIT <= min(bends) <= max(bends) <= math.pi - KNEE_BEND_LIMIT:
            raise SingularStateError(f'knee bends {bends!r} rad reached the singularity')

    def _measure(self, t_ns: int | None = None) -> QuadrupedMeasurement:
        """The measurement of the plant's state, stamped ``t_ns`` [ns] (default the current)."""
        s = self.plant.state()
        self._true_y = position = s.y
        e = self.plant.effects
        if e.position_noise or e.encoder_resolution:
            y = np.array(position)
            if e.position_noise:
                y = y + e.position_noise * self._rng.standard_normal(8)
            if e.encoder_resolution:
                y = e.encoder_resolution * np.floor(y / e.encoder_resolution + 0.5)
            position = tuple(y.tolist())
        return QuadrupedMeasurement(self.t_ns if t_ns is None else t_ns, position, s.y_dot,
                                    s.effort, s.q, s.q_dot, s.foot_force, s.foot_position)
