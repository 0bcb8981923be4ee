"""Any robot description simulated in discrete time on MuJoCo (no ROS, no code).

The description's counterpart of :class:`softleg_sim.simulation.Simulation`, with the same
stepping protocol (``measure()`` / ``set_command()`` / ``step()``, ``reached``,
``termination``), so the simulator node and the headless loop (:func:`softleg_sim.loop.lockstep`)
drive it as they drive the leg::

    sim = DescriptionSimulation(load_description('robot.urdf'), PlantEffects(), rate=1000.0)
    while not sim.reached(duration):
        m = sim.measure()                  # spring angles y at t_k, by the springs' names
        sim.step(controller(m))            # one displacement per spring, held over [t_k, t_k + dt)

The plant is :class:`softleg_sim.engines.description.MujocoDescription` (the description's
bodies, its springs with the motor displacement as their reference shift, its joints' damping
and friction, MuJoCo's RK4; semi-implicit Euler for a stiff fixed base, :data:`EULER_STEP`),
started at rest at the model's equilibrium unless an initial state is given. The measurement
is what ``/joint_states`` carries: the spring angles ``y = C q`` [rad] (with the profile's
sensor noise and quantization), their true rates [rad/s] and the spring torques ``k (q0 + d -
y)`` [N m].

Of the profile's effects the sensors' (``position_noise``, ``encoder_resolution``) apply, and
``damping`` as viscous damping on each spring angle (:data:`EFFECTS`; the leg's joints are its
springs), on top of the description's own joint damping and friction; a floating base takes
the push too, on its base link (:data:`PUSH`). A profile's link masses (and a fixed base's push)
name the leg's parts, its smoothed Coulomb friction and motor dynamics are not simulated on
MuJoCo: a profile that sets them is refused in one line.

A floating base (feet pinned in the model) stands on a floor in its plant, its legs free
(:class:`~softleg_sim.engines.description.MujocoDescription`): it starts at the model's
equilibrium with the feet where the model pins them, and measures, beside the spring angles,
the model's coordinates (the base pose) and the base link's odometry and each foot's floor
force and position (:class:`FloatingMeasurement`; ``/body/odometry`` and ``/feet/contacts``,
fields :attr:`DescriptionSimulation.foot_fields`). The controller sees what it sees of a fixed
base: the spring angles.

The run ends (:attr:`DescriptionSimulation.termination`) when a joint reaches one of its
position limits (:meth:`~softleg_control.models.description.DescriptionModel.check`; a floating
base's every plant joint) or the integration blows up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from softleg_control.errors import ParameterError, SingularStateError, StateError
from softleg_control.models.description import DescriptionModel
from softleg_sim.engines.native import PlantEffects
from softleg_sim.simulation import JointMeasurement
from softleg_sim.stepping import SteppingCore, checked_command

__all__ = ['EFFECTS', 'PUSH', 'FOOT_VALUES', 'RK4_STEP', 'EULER_STEP', 'FloatingMeasurement',
           'DescriptionSimulation']

RK4_STEP = 1.0
"""Largest ``h omega_max`` of a fixed base's RK4 step (dimensionless), ``omega_max`` [rad/s] the
fastest mode of its springs on its mass at the start (:func:`_fastest_spring_mode`), ``h`` the
``max_substep``: RK4 multiplies an undamped mode of frequency ``w`` by ``R(i y)``, ``y = h w``,
``|R|^2 = 1 - y^6/72 + y^8/576`` per step (stable up to ``2 sqrt 2``), and at ``y <= 1`` keeps
99.4 % of the fastest mode's amplitude per step. A stiffer fixed base (the n-link tentacle:
``y`` 3.6 at 20 links, 14.2 at 50) steps by :data:`EULER_STEP` instead."""

EULER_STEP = 1.8
"""Largest ``h omega_max`` of a stiff fixed base's step (dimensionless; one beyond
:data:`RK4_STEP` at ``max_substep``): MuJoCo's semi-implicit Euler (``mj_Euler``: ``v += h
a(q, v)``, then ``q += h v``), one force evaluation per step instead of RK4's four.

Why, and the bound. Where ``omega_max`` sets the step, the step is far shorter than the slow
modes need, and what matters is how the scheme treats the fast ones. Semi-implicit Euler is
symplectic: on an undamped mode it rotates ``(q, v)`` with ``cos theta = 1 - y^2/2`` and keeps
the energy ``1/2 (v^2 + w^2 q^2 - h w^2 q v)`` exactly, stable up to ``y = 2`` (1.8: 10 % inside
it, for the fastest mode's rise off the start pose, largest on the straight tentacle, 0.4-0.7
% lower at random 0.05 rad bends). So no energy is lost to the scheme, where RK4 damps the fast
modes (``|R(i y)|`` 0.994 a step at ``y = 1``, 0.51 at 2.5): a free 20-link tentacle 3 mrad off
its rest in every mode lost 33 % of the energy off its first mode in 0.3 s to RK4 at ``y <=
1``, and keeps 98.3 % of it here (the rest exchanged with the first mode). The positions are
Stormer-Verlet's (second order; a mode's frequency is off by ``y^2/24``, 3e-9 for the first
mode at 50 links), the rates half a step behind them: the measured energy of a mode swings by
``+-y/2`` of itself about the kept one (1.4e-4 for the first mode at 50 links, ``h = 1/8`` ms)
and a start from rest lags by ``h/2``. Cost: ``ceil(dt omega_max / 1.8)`` evaluations per
period (8 at 50 links, against RK4's 60 at ``y <= 1``)."""


def _fastest_spring_mode(model: DescriptionModel, q: np.ndarray) -> float:
    """``omega_max`` [rad/s] of a fixed base: ``sqrt`` of the largest ``C^T K C v = w^2 M(q) v``.

    The springs alone (gravity's share is small beside the fastest modes'), so that it needs no
    equilibrium.
    """
    import scipy.linalg

    c = model.spring_matrix
    springs = c.T @ np.diag(model.joint_stiffness) @ c
    mass = np.asarray(model.mass_matrix(np.asarray(q, dtype=float)), dtype=float)
    return math.sqrt(max(float(scipy.linalg.eigh(springs, mass, eigvals_only=True)[-1]), 0.0))

EFFECTS = ('damping', 'position_noise', 'encoder_resolution')
"""The profile's effects a description simulation applies (module docstring)."""

PUSH = ('push_force_x', 'push_force_y', 'push_time', 'push_duration')
"""The push a floating base takes as the quadruped's body does: on its base link, ``x`` forward
and ``y`` up (world z) [N], over ``[push_time, push_time + push_duration)`` [s]."""

FOOT_VALUES = ('force_x', 'force_y', 'force_z', 'x', 'y', 'z')
"""Per foot link ``<foot>_<value>`` on ``/feet/contacts``: the floor's force on the foot [N]
and the foot's centre [m], in the world (``odom``: x forward, y left, z up)."""


@dataclass(frozen=True)
class FloatingMeasurement:
    """What a floating base's sensors (and the simulator's ground truth) report at one instant.

    Attributes
    ----------
    t_ns : int
        Simulated time [ns].
    position, velocity, effort : tuple of float
        As :class:`~softleg_sim.simulation.JointMeasurement`: measured spring angles [rad],
        their true rates [rad/s], spring torques [N m], shape (m,) each.
    body, body_rate : tuple of float
        The model's coordinates (the base pose) and rates (n,), their units.
    odometry : tuple of float
        The base link's ``/body/odometry`` (13,): position [m], quaternion ``(x, y, z, w)``,
        linear [m/s] and angular [rad/s] velocity in the base link's frame.
    feet : tuple of float
        Per foot :data:`FOOT_VALUES` [N, m], flat (6 feet,).
    """

    t_ns: int
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]
    body: tuple[float, ...]
    body_rate: tuple[float, ...]
    odometry: tuple[float, ...]
    feet: tuple[float, ...]


def _check_effects(effects: PlantEffects, floating: bool) -> None:
    default = PlantEffects()
    allowed = EFFECTS + (PUSH if floating else ())
    other = [f.name for f in fields(PlantEffects) if f.name not in allowed
             and getattr(effects, f.name) != getattr(default, f.name)]
    if other:
        raise ParameterError(f'effects {other} are not simulated for a robot description (its '
                             'friction comes from the description): use profile ideal, setting '
                             f'only {", ".join(f"effects.{name}" for name in allowed)}')


class DescriptionSimulation(SteppingCore):
    """One run of a description on MuJoCo, stepped one control period at a time.

    Parameters
    ----------
    model : DescriptionModel
        The robot (a fixed or a floating base).
    effects : PlantEffects
        The sensors' effects and the springs' damping (module docstring).
    rate : float
        Control rate [Hz]; the period is ``period_ns = round(1e9 / rate)`` ns.
    seed : int
        Seed of the sensor noise generator.
    initial_command : sequence of float, optional
        One displacement per spring [rad] held until the first command (zero when omitted).
    initial_state : pair of sequences, optional
        ``(q, q_dot)`` at ``t = 0`` [rad or m, rad/s or m/s], shape (n,) each; at rest at the
        equilibrium when omitted.
    displacement_limit : float
        Largest accepted ``|d_i|`` [rad], > 0.
    fall_angle : float
        Kept for the stepping protocol [rad] (a fixed base does not fall: the joint limits end
        a run).
    max_substep : float
        Longest MuJoCo step [s], > 0 (a floating base's at most
        :data:`~softleg_sim.engines.mujoco.MAX_TIMESTEP`); a fixed base whose fastest spring
        mode is beyond :data:`RK4_STEP` there steps by semi-implicit Euler, shorter still
        (:data:`EULER_STEP`).
    friction : float
        A floating base's friction coefficient of the feet on the floor, > 0.

    Raises
    ------
    ParameterError
        If a parameter is out of range, a floating base's feet do not rest level, or the
        profile sets effects other than :data:`EFFECTS`.
    StateError
        If the initial state is malformed or at a joint limit.
    CommandError
        If the initial command is not acceptable.
    """

    engines = ('mujoco',)
    """The engines it runs on (``engine``)."""

    @classmethod
    def from_settings(cls, settings) -> DescriptionSimulation:
        """The description of ``settings``, at rest at its equilibrium at t = 0.

        ``settings`` a :class:`~softleg_sim.simulation.SimulatorSettings` with the description's
        ``model``.
        """
        return cls(settings.model, settings.effects, settings.rate, settings.seed,
                   settings.initial_command, displacement_limit=settings.displacement_limit,
                   fall_angle=settings.fall_angle, max_substep=settings.max_substep)

    def __init__(self, model: DescriptionModel, effects: PlantEffects, rate: float,
                 seed: int = 0, initial_command: Sequence[float] | None = None,
                 initial_state: tuple[Sequence[float], Sequence[float]] | None = None, *,
                 displacement_limit: float = 1.0, fall_angle: float = 1.2,
                 max_substep: float = 1e-3, friction: float | None = None) -> None:
        from softleg_sim.engines.description import FOOT_FRICTION, MujocoDescription
        from softleg_sim.engines.mujoco import MAX_TIMESTEP

        self._start(rate, seed, max_substep, displacement_limit, fall_angle)
        self.model = model
        self.plant = MujocoDescription(
            model, friction=FOOT_FRICTION if friction is None else friction)
        _check_effects(effects, self.plant.floating)
        self.effects = effects
        self._push(effects)
        if self.plant.floating and self.max_substep > MAX_TIMESTEP:
            raise ParameterError(f'max_substep must be at most {MAX_TIMESTEP!r} s for a '
                                 f'floating base (the contacts\' friction damping), got '
                                 f'{self.max_substep!r}')
        self.foot_fields = tuple(f'{foot}_{value}' for foot in self.plant.feet
                                 for value in FOOT_VALUES)
        """Names of the ``/feet/contacts`` values (:data:`FOOT_VALUES` per foot; none for a
        fixed base)."""
        self.plant.set_spring_damping(effects.damping)
        self._count = len(model.joints)
        self._command = (0.0,) * self._count
        self.set_command(self._command if initial_command is None else initial_command)
        self.step_index = 0
        """Number of steps taken ``k``; the simulated time is ``k * period_ns``."""
        self.termination: StateError | None = None
        """The error that ended the run (a joint limit, a blow-up), None while it runs."""
        if initial_state is None:
            q, q_dot = model.equilibrium(), np.zeros(len(model.coordinates))
        else:
            q, q_dot = (np.array(v, dtype=float) for v in initial_state)
            model.check(q)
            if q_dot.shape != q.shape or not np.all(np.isfinite(q_dot)):
                raise StateError(f'initial rates must be {q.size} finite numbers, got '
                                 f'{q_dot.tolist()!r}')
        substep = self.max_substep
        if not self.plant.floating:
            fastest = _fastest_spring_mode(model, q)
            if substep * fastest > RK4_STEP:
                self.plant.use_euler()
                substep = min(substep, EULER_STEP / fastest)
        self._substeps = self.plant.substeps(self.dt, substep)
        self.plant.set_motor(self._command)
        self.plant.reset(q, q_dot)
        self._measurement = self._measure()

    @property
    def substeps(self) -> int:
        """MuJoCo steps per control period (RK4, or semi-implicit Euler: :attr:`integrator`)."""
        return self._substeps

    @property
    def integrator(self) -> str:
        """``'rk4'``, or ``'euler'`` for a stiff fixed base (:data:`EULER_STEP`)."""
        return self.plant.integrator

    @property
    def state(self) -> tuple[float, ...]:
        """True state ``(q, q_dot)`` flat [rad or m, rad/s or m/s], shape (2 n,)."""
        return tuple(self.plant.q.tolist() + self.plant.q_dot.tolist())

    @property
    def motor(self) -> tuple[float, ...]:
        """Motor positions [rad], one per spring (the held command: ideal motors)."""
        return tuple(self.plant.motor.tolist())

    def energy(self) -> float:
        """Mechanical energy of the plant (springs at the motor positions) [J]."""
        return self.plant.energy()

    def set_effects(self, effects: PlantEffects) -> None:
        """Change the effects from the next step on (module docstring; the state carries over).

        Raises
        ------
        ParameterError
            If ``effects`` sets others than :data:`EFFECTS` (and a floating base's
            :data:`PUSH`).
        """
        _check_effects(effects, self.plant.floating)
        self.effects = effects
        self.plant.set_spring_damping(effects.damping)
        self._push(effects)

    def _push(self, effects: PlantEffects) -> None:
        self.plant.set_push(effects.push_time, effects.push_end, effects.push_force_x,
                            effects.push_force_y)

    def set_command(self, command: Sequence[float]) -> None:
        """Validate and hold one displacement per spring [rad] from the next step on.

        Raises
        ------
        CommandError
            If the command does not have one finite entry per spring within the displacement
            limit; the last good command stays in force.
        """
        self._command = checked_command(command, self._count, self._displacement_limit)

    def step(self, command: Sequence[float] | None = None
             ) -> JointMeasurement | FloatingMeasurement:
        """Advance one control period with ``command`` (or the held one) and measure.

        Raises
        ------
        CommandError
            If ``command`` is rejected (nothing is stepped).
        SingularStateError
            If a joint reaches a position limit or the state blows up: the run ends (the
            state stays where the step left it) and every later ``step`` raises the same error.
        """
        if self.termination is not None:
            raise self.termination
        if command is not None:
            self.set_command(command)
        self.plant.set_motor(self._command)
        self.plant.advance(self.dt / self._substeps, self._substeps)
        try:
            self._check()
        except StateError as err:
            self.termination = SingularStateError(
                f'run ended in the step from t = {self.time:.6f} s (step {self.step_index}): '
                f'{err}')
            raise self.termination from err
        self.step_index += 1
        self._measurement = self._measure()
        return self._measurement

    def _check(self) -> None:
        q, q_dot = self.plant.q, self.plant.q_dot
        if not math.isfinite(float(q.sum() + q_dot.sum())):
            raise StateError('the integration blew up (non-finite state)')
        beyond = self.plant.joint_limits()   # a fixed base's are its coordinates'
        if beyond:
            raise SingularStateError(f'joints at or beyond a position limit: {beyond}')

    def _measure(self) -> JointMeasurement | FloatingMeasurement:
        y, y_dot = self.plant.spring_angles()
        effort = self.plant.spring_torque(y)
        e = self.effects
        position = y
        if e.position_noise:
            position = position + e.position_noise * self._rng.standard_normal(y.size)
        if e.encoder_resolution:
            position = e.encoder_resolution * np.floor(position / e.encoder_resolution + 0.5)
        joint = (self.t_ns, tuple(position.tolist()), tuple(y_dot.tolist()),
                 tuple(effort.tolist()))
        if not self.plant.floating:
            return JointMeasurement(*joint)
        plant = self.plant
        return FloatingMeasurement(*joint, tuple(plant.q.tolist()), tuple(plant.q_dot.tolist()),
                                   plant.odometry(), tuple(plant.foot_values()))
