"""The simulated leg in discrete time: one control period per step (no ROS).

:class:`Simulation` holds everything that makes one run of the simulator: the plant and its RK4
integration, the motor command (validated, held between commands), the measurement (seeded
sensor noise and encoder quantization), the push, and the end of a run by a fall or the
singularity. The simulator node and the headless experiment runner both drive it, one
``measure()`` / ``step()`` pair per control period, so that they produce the same joint states
bit for bit::

    sim = settings_from_parameters(params).simulation()
    while not sim.reached(duration):
        measurement = sim.measure()              # state at t_k = k * period_ns
        sim.step(controller(measurement))        # command held over [t_k, t_k + dt)

Simulated time is kept as an integer number of nanoseconds, ``t_ns = k * period_ns`` with
``period_ns = round(1e9 / rate)``; the integration uses ``dt = period_ns * 1e-9`` s.

Engines (``engine``): ``native`` (:class:`~softleg_sim.engines.native.JointPlant`) or ``mujoco``
(:class:`~softleg_sim.engines.mujoco.MujocoLeg`, the same interface). Robots (``robot``): the
leg, or the quadruped on MuJoCo (:class:`softleg_sim.quadruped.QuadrupedSimulation`, the same
stepping protocol, :class:`softleg_sim.stepping.SteppingCore`), or any robot given by its
description (``robot_description``, a URDF/MJCF text or file, with ``springs_file``; a floating
base on a floor) on MuJoCo (:class:`softleg_sim.description.DescriptionSimulation`), which
:meth:`SimulatorSettings.simulation` builds from the same settings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from softleg_control.config import leg_parameters
from softleg_control.errors import (
    CommandError,
    FallError,
    ParameterError,
    SingularStateError,
    StateError,
)
from softleg_control.models import DEFAULT_ROBOT, MODELS, companion, model_class
from softleg_control.models.base import MechanicalModel
from softleg_control.models.description import DescriptionModel, load_description
from softleg_control.models.leg import LegModel, LegParameters
from softleg_sim.engines.native import JointPlant, PlantEffects
from softleg_sim.leg_checks import FALL, OK, measure, python, state_fault
from softleg_sim.profiles import load_profile, override_effects
from softleg_sim.stepping import KNEE_BEND_LIMIT, SteppingCore, checked_command

__all__ = ['MODES', 'ENGINES', 'simulated_robots', 'JointMeasurement', 'Simulation',
           'SimulatorSettings', 'settings_from_parameters', 'joint_state_from_polar']

NOISE_ROWS = 1000
"""Rows of sensor noise drawn at a time (:meth:`Simulation.noise_ahead`)."""

_state_fault, _measure = python(state_fault), python(measure)
"""The checks and the measurement the compiled block loop runs, as Python: a simulation built
to validate settings imports no numba (:mod:`softleg_sim.leg_checks`)."""

MODES = ('lockstep', 'realtime')
"""Stepping modes of the simulator node."""

ENGINES = ('native', 'mujoco')
"""Physics engines (``engine``); the quadruped runs on ``mujoco`` only."""


def simulated_robots() -> list[str]:
    """The built-in robots with a simulation (``robot``; a description: ``robot_description``).

    Plug-in models (``softleg.models``) with a ``simulation`` companion run too; their entry
    points are read only when one is named.
    """
    return [name for name, cls in MODELS.items()
            if cls is not DescriptionModel and 'simulation' in cls.companions]


@dataclass(frozen=True)
class JointMeasurement:
    """What the leg's sensors report at one instant, as on ``/joint_states``.

    Attributes
    ----------
    t_ns : int
        Simulated time [ns].
    position : tuple of float
        Measured joint angles ``(x1, x2)`` [rad] (with noise and quantization if enabled).
    velocity : tuple of float
        True joint rates [rad/s].
    effort : tuple of float
        Spring joint torques ``k (delta - (x - x_rest))`` [N m] at the motor positions.
    """

    t_ns: int
    position: tuple[float, float]
    velocity: tuple[float, float]
    effort: tuple[float, float]


def joint_state_from_polar(model: LegModel, theta: float, r: float, theta_dot: float = 0.0,
                           r_dot: float = 0.0) -> tuple[float, float, float, float]:
    """Joint state ``(x1, x2, x1_dot, x2_dot)`` [rad, rad/s] of a polar state.

    :meth:`LegModel.to_joints`, flat.

    Parameters
    ----------
    model : LegModel
        The leg.
    theta, r : float
        Swing angle [rad] and leg length [m].
    theta_dot, r_dot : float
        Their rates [rad/s], [m/s].

    Raises
    ------
    StateError
        If a value is not finite or ``r`` is outside (0, 2 b) (:class:`SingularStateError`).
    """
    (x1, x2), (x1_dot, x2_dot) = model.to_joints((float(theta), float(r)),
                                                 (float(theta_dot), float(r_dot)))
    return x1, x2, x1_dot, x2_dot


class Simulation(SteppingCore):
    """One run of the simulated leg, stepped one control period at a time.

    Parameters
    ----------
    leg : LegParameters
        The leg, its own link masses included.
    effects : PlantEffects
        Plant effects (a profile preset, :func:`softleg_sim.profiles.load_profile`); their link
        masses are extras on top of the leg's.
    rate : float
        Control rate [Hz]; the period is ``period_ns = round(1e9 / rate)`` ns.
    seed : int
        Seed of the sensor noise generator (``numpy.random.default_rng(seed)``).
    initial_state : tuple of float, optional
        Joint state ``(x1, x2, x1_dot, x2_dot)`` [rad, rad/s] at ``t = 0``; at rest at the
        leg's equilibrium ``(theta*, r*)`` when omitted (upright for massless links).
    initial_command : tuple of float
        Motor displacements ``(d1, d2)`` [rad] held until the first command (also the initial
        motor positions).
    displacement_limit : float
        Largest accepted ``|d_i|`` [rad], > 0.
    fall_angle : float
        The run ends when ``|theta|`` exceeds this [rad], in (0, pi/2].
    max_substep : float
        Longest RK4 substep [s], > 0 (see :mod:`softleg_sim.engines.native`).
    engine : str
        ``'native'`` or ``'mujoco'`` (module docstring).

    Raises
    ------
    ParameterError
        If a parameter is out of range.
    StateError
        If the initial state is non-finite, singular or beyond the fall angle.
    CommandError
        If the initial command is not acceptable.
    """

    engines = ENGINES
    """The engines it runs on (``engine``)."""

    @staticmethod
    def warm_up() -> None:
        """Load the compiled block loop now, not in a run's first block (:func:`.loop.warm_up`)."""
        from softleg_sim.loop import warm_up

        warm_up()

    @classmethod
    def from_settings(cls, settings: SimulatorSettings) -> Simulation:
        """The leg of ``settings`` (``leg``, ``initial``, ``engine``) at t = 0."""
        return cls(settings.leg, settings.effects, settings.rate, settings.seed,
                   settings.initial_state(), settings.initial_command,
                   displacement_limit=settings.displacement_limit,
                   fall_angle=settings.fall_angle, max_substep=settings.max_substep,
                   engine=settings.engine)

    def __init__(self, leg: LegParameters, effects: PlantEffects, rate: float, seed: int = 0,
                 initial_state: Sequence[float] | None = None,
                 initial_command: Sequence[float] = (0.0, 0.0), *,
                 displacement_limit: float = 1.0, fall_angle: float = 1.2,
                 max_substep: float = 1e-3, engine: str = 'native') -> None:
        if engine not in ENGINES:
            raise ParameterError(f'engine must be one of {ENGINES}, got {engine!r}')
        self.engine = engine
        self._start(rate, seed, max_substep, displacement_limit, fall_angle)
        self.model = LegModel(leg)
        self.set_effects(effects)
        self._command = (0.0, 0.0)
        self.set_command(initial_command)
        if initial_state is None:
            theta, r = self.model.equilibrium()
            initial_state = joint_state_from_polar(self.model, theta, r)
        x1, x2, x1_dot, x2_dot = (float(v) for v in initial_state)
        for name, value in (('x1', x1), ('x2', x2), ('x1_dot', x1_dot), ('x2_dot', x2_dot)):
            if not math.isfinite(value):
                raise StateError(f'initial {name} must be finite, got {value!r}')
        self._check(x1, x2)
        self.step_index = 0
        """Number of steps taken ``k``; the simulated time is ``k * period_ns``."""
        self.termination: StateError | None = None
        """The error that ended the run (fall or singularity), None while it runs."""
        self._state = (x1, x2, x1_dot, x2_dot) + self._command + (0.0,)
        self.noise = np.empty((0, 2))
        """Standard normals drawn ahead from the seeded generator, one row per noisy
        measurement, used from :attr:`noise_at` on (:meth:`noise_ahead`)."""
        self.noise_at = 0
        self._measurement = self._measure()

    # ----------------------------------------------------------------- settings

    @property
    def effects(self) -> PlantEffects:
        """The plant effects in force."""
        return self.plant.effects

    def set_effects(self, effects: PlantEffects) -> None:
        """Change the plant effects from the next step on (e.g. schedule a push)."""
        plant = JointPlant
        if self.engine == 'mujoco':
            from softleg_sim.engines.mujoco import MujocoLeg as plant
        self.plant = plant(self.model.params, effects)
        self._substeps = self.plant.substeps(self.dt, self.max_substep)
        self.springs = (self.model.params.stiffness, *self.plant.rest)
        """``(k [N m/rad], x_rest_1, x_rest_2 [rad])`` of the measured spring torques."""
        e = self.plant.effects
        self.sensors = (e.position_noise, e.encoder_resolution)
        """``(position noise, encoder resolution)`` [rad] of the measurement."""

    @property
    def substeps(self) -> int:
        """RK4 substeps per control period."""
        return self._substeps

    # ----------------------------------------------------------------- state

    @property
    def state(self) -> tuple[float, float, float, float]:
        """True joint state ``(x1, x2, x1_dot, x2_dot)`` [rad, rad/s]."""
        return self._state[:4]

    @property
    def motor(self) -> tuple[float, float]:
        """Motor positions ``(d1, d2)`` [rad]."""
        return self._state[4:6]

    @property
    def dissipated_energy(self) -> float:
        """Work dissipated by damping and friction since ``t = 0`` [J]."""
        return self._state[6]

    def energy(self) -> float:
        """Mechanical energy of the plant (body, links, springs at the motor positions) [J]."""
        return self.plant.energy(*self._state[:6])

    # ----------------------------------------------------------------- stepping

    def set_command(self, command: Sequence[float]) -> None:
        """Validate and hold the motor command ``(d1, d2)`` [rad] from the next step on.

        Raises
        ------
        CommandError
            If the command does not have two finite entries within the displacement limit;
            the last good command stays in force.
        """
        self._command = checked_command(command, 2, self._displacement_limit)

    def step(self, command: Sequence[float] | None = None) -> JointMeasurement:
        """Advance one control period with ``command`` (or the held one) and measure.

        Parameters
        ----------
        command : sequence of float, optional
            Motor displacements ``(d1, d2)`` [rad] to hold over ``[t_k, t_k + dt)``.

        Returns
        -------
        JointMeasurement
            The measurement at ``t_{k+1}``.

        Raises
        ------
        CommandError
            If ``command`` is rejected (nothing is stepped; the held command is kept).
        FallError, SingularStateError
            If the leg falls or reaches the singularity during the step: the run ends, the
            state stays the last good one, and every later ``step`` raises the same error.
        """
        if self.termination is not None:
            raise self.termination
        if command is not None:
            self.set_command(command)
        try:
            state = self.plant.advance(self.time, self._state, self._command,
                                       self.dt / self._substeps, self._substeps, self._check)
        except StateError as err:
            self.termination = type(err)(f'{self._ended_at()}: {err}')
            raise self.termination from err
        except (ArithmeticError, ValueError) as err:
            # The state blew up inside a substep (a step across the straight leg).
            self.termination = SingularStateError(
                f'{self._ended_at()}: the integration blew up ({err}) at the singularity')
            raise self.termination from err
        self._state = state
        self.step_index += 1
        self._measurement = self._measure()
        return self._measurement

    def stepped(self, steps: int, state: Sequence[float], command: Sequence[float],
                measured: Sequence[float], noise_at: int) -> None:
        """Take the result of ``steps`` periods integrated elsewhere (the compiled loop).

        ``state`` the plant state (``(x1, x2, x1_dot, x2_dot, d1, d2, dissipated)``, as
        :meth:`step` keeps it), ``command`` the held motor command [rad], ``measured`` the
        measurement at the new time ``[p1, p2, v1, v2, e1, e2]``, ``noise_at`` the next unused
        row of :attr:`noise`: what :meth:`step` would have left after those periods.
        """
        self.step_index += steps
        self.noise_at = noise_at
        self._state = tuple(state)
        self._command = tuple(command)
        p1, p2, v1, v2, e1, e2 = measured
        self._measurement = JointMeasurement(self.t_ns, (p1, p2), (v1, v2), (e1, e2))

    def _ended_at(self) -> str:
        x1, x2, x1_dot, x2_dot = self.state
        return (f'run ended in the step from t = {self.time:.6f} s (step {self.step_index}, '
                f'last good state x = ({x1:.6g}, {x2:.6g}) rad, x_dot = ({x1_dot:.6g}, '
                f'{x2_dot:.6g}) rad/s)')

    def _check(self, x1: float, x2: float) -> None:
        fault = _state_fault(self._fall_angle, x1, x2)
        if fault == OK:
            return
        theta, phi = 0.5 * (x1 + x2), x1 - x2
        if fault == FALL:
            raise FallError(f'the leg fell: theta = {theta!r} rad is beyond the fall angle '
                            f'{self._fall_angle!r} rad')
        raise SingularStateError(
            f'knee bend phi = x1 - x2 = {phi!r} rad reached the singularity (straight leg '
            f'below {KNEE_BEND_LIMIT} rad, or folded knee above pi - {KNEE_BEND_LIMIT} rad)')

    def noise_ahead(self, rows: int) -> None:
        """Draw so that at least ``rows`` rows of :attr:`noise` lie ahead of :attr:`noise_at`.

        The generator's stream is the same whether drawn a row or a block at a time, so the
        measurements do not depend on how far ahead it was drawn.
        """
        left = len(self.noise) - self.noise_at
        if left < rows:
            self.noise = np.concatenate([self.noise[self.noise_at:], self._rng.standard_normal(
                (max(rows - left, NOISE_ROWS), 2))])
            self.noise_at = 0

    def _measure(self) -> JointMeasurement:
        x1, x2, v1, v2, d1, d2, _ = self._state
        n1 = n2 = 0.0
        if self.sensors[0]:
            self.noise_ahead(1)
            n1, n2 = self.noise[self.noise_at].tolist()
            self.noise_at += 1
        p1, p2, e1, e2 = _measure(self.springs, self.sensors, n1, n2, x1, x2, d1, d2)
        return JointMeasurement(self.t_ns, (p1, p2), (v1, v2), (e1, e2))


@dataclass(frozen=True)
class SimulatorSettings:
    """Every setting of a simulator run, validated (from the node's parameters or a YAML file).

    Attributes
    ----------
    leg : LegParameters
        The leg (``leg.*``, its link masses ``leg.link_mass`` [kg] and ``leg.link_inertia``
        [kg m^2] included).
    profile : str
        Name of the effects preset (``profile``).
    effects : PlantEffects
        The preset with the ``effects.*`` overrides applied.
    mode : str
        ``'lockstep'`` or ``'realtime'`` (used by the node only).
    rate : float
        Control rate [Hz].
    seed : int
        Seed of the sensor noise.
    initial : tuple of float
        Initial polar state ``(theta [rad], r [m], theta_dot [rad/s], r_dot [m/s])``;
        ``r = 0`` stands for the equilibrium leg length ``r*``.
    initial_command : tuple of float
        Motor displacements held until the first command [rad].
    duration : float
        Simulated time after which the run is complete [s] (0 = forever).
    lockstep_timeout : float
        Wall time the lockstep node waits for a command before it holds the last one [s].
    displacement_limit : float
        Largest accepted motor displacement [rad].
    fall_angle : float
        Swing angle beyond which the leg has fallen [rad].
    max_substep : float
        Longest RK4 substep [s].
    joint_names : tuple of str
        Joint names on ``/joint_states`` (the quadruped's eight of ``docs/MODEL.md`` section 9).
    robot : str
        ``'leg'``, ``'quadruped'``, or ``'description'`` (``robot_description`` given).
    engine : str
        ``'native'`` or ``'mujoco'`` (a description runs on ``mujoco``).
    command_timeout : float
        Wall time without a command after which the realtime node applies the safe command [s].
    max_lag : float
        Wall time past its end after which the realtime node steps a period with the safe
        command (the node starved: commands in force answer states the leg has left) [s].
    model : MechanicalModel or None
        The simulated robot's model when it is not the leg (whose are ``leg``, ``initial``):
        the quadruped of ``leg.*``, ``quadruped.*``, or the robot of ``robot_description``
        (and ``springs_file``).
    """

    leg: LegParameters
    profile: str
    effects: PlantEffects
    mode: str
    rate: float
    seed: int
    initial: tuple[float, float, float, float]
    initial_command: tuple[float, float]
    duration: float
    lockstep_timeout: float
    displacement_limit: float
    fall_angle: float
    max_substep: float
    joint_names: tuple[str, ...]
    robot: str = DEFAULT_ROBOT
    engine: str = 'native'
    command_timeout: float = 0.1
    max_lag: float = 0.02
    model: MechanicalModel | None = None

    def initial_state(self) -> tuple[float, float, float, float]:
        """Initial joint state ``(x1, x2, x1_dot, x2_dot)`` [rad, rad/s]."""
        model = LegModel(self.leg)
        theta, r, theta_dot, r_dot = self.initial
        if r == 0.0:
            r = model.equilibrium_radius()
        return joint_state_from_polar(model, theta, r, theta_dot, r_dot)

    def simulation(self) -> Simulation:
        """A fresh simulation of these settings at t = 0: the robot's ``simulation`` part.

        Its model's companion (:func:`softleg_control.models.companion`) built by
        ``from_settings(self)``: :class:`Simulation` for the leg, ``QuadrupedSimulation``,
        ``DescriptionSimulation``; the quadruped and a description start at rest at their
        equilibrium (``initial.*`` are the leg's).
        """
        return companion(model_class(self.robot), 'simulation').from_settings(self)

DEFAULTS: dict[str, Any] = {
    'robot': DEFAULT_ROBOT,
    'engine': 'native',
    'profile': 'hardware',
    'mode': 'lockstep',
    'rate': 1000.0,
    'seed': 0,
    'initial.theta': 0.05,
    'initial.r': 0.0,
    'initial.theta_dot': 0.0,
    'initial.r_dot': 0.0,
    'initial_command': [0.0, 0.0],
    'duration': 0.0,
    'lockstep_timeout': 0.5,
    'command_timeout': 0.1,
    'max_lag': 0.02,
    'displacement_limit': 1.0,
    'fall_angle': 1.2,
    'max_substep': 1e-3,
    'joint_names': ['joint1', 'joint2'],
    'robot_description': '',
    'springs_file': '',
}
"""Defaults of the simulator settings (the node's parameter defaults; ``config/softleg.yaml``
repeats them)."""


def settings_from_parameters(params: Mapping[str, Any]) -> SimulatorSettings:
    """Validated :class:`SimulatorSettings` from flat parameters (missing ones take defaults).

    ``params`` is what :func:`softleg_control.config.load_parameters` returns for the node
    ``softleg_simulator``, or the node's own parameters: ``leg.*``, ``profile``, ``effects.*``
    (overriding the profile's preset), and the keys of :data:`DEFAULTS`. Other keys (the
    ``/**`` ones of other nodes, ``use_sim_time``, ...) are ignored. For ``robot:
    quadruped`` also ``quadruped.*``; ``engine`` must be ``mujoco``, and the defaults
    ``joint_names`` and ``initial_command`` (the leg's two) stand for the model's eight joints
    and eight zero displacements. A non-empty ``robot_description`` (URDF/MJCF text or path,
    with ``springs_file``: :func:`~softleg_control.models.description.load_description`)
    simulates that robot on MuJoCo instead (``robot`` and ``engine`` aside); the default
    ``joint_names`` and ``initial_command`` stand for its springs' names and zeros, and
    ``profile`` not given is ``ideal`` (the description carries its damping and friction).

    Raises
    ------
    ParameterError
        If a value is out of range or of the wrong type.
    ConfigError
        If the profile cannot be loaded.
    """
    p = {**DEFAULTS, **params}
    robot, engine = p['robot'], p['engine']
    description = None
    if p['robot_description']:
        description = load_description(p['robot_description'], p['springs_file'] or None)
        robot, engine = DescriptionModel.name, 'mujoco'
        if 'profile' not in params:
            p['profile'] = 'ideal'
        for name, value in (('joint_names', list(description.joints)),
                            ('initial_command', [0.0] * len(description.joints))):
            if list(p[name]) == DEFAULTS[name]:
                p[name] = value
    elif robot == DescriptionModel.name:
        raise ParameterError(f'robot {robot!r} needs robot_description (a URDF/MJCF text or '
                             'file)')
    elif 'simulation' not in model_class(robot).companions:
        raise ParameterError(f'the {robot} has no simulation: robot must be one of '
                             f'{simulated_robots()} or a plug-in with one, got {robot!r}')
    if engine not in ENGINES:
        raise ParameterError(f'engine must be one of {ENGINES}, got {engine!r}')
    cls = model_class(robot)
    engines = companion(cls, 'simulation').engines
    if engine not in engines:
        raise ParameterError(f'the {robot} runs on engine {" or ".join(engines)}, got '
                             f'{engine!r}')
    model = description
    if model is None and cls is not LegModel:
        model = cls.from_parameters(p)
        for name, value in (('joint_names', list(cls.joints)),
                            ('initial_command', [0.0] * len(cls.joints))):
            if list(p[name]) == DEFAULTS[name]:
                p[name] = value
    leg = leg_parameters(p)
    effects = override_effects(load_profile(p['profile']), p)
    mode = p['mode']
    if mode not in MODES:
        raise ParameterError(f'mode must be one of {MODES}, got {mode!r}')
    for name in ('duration', 'lockstep_timeout', 'command_timeout', 'max_lag'):
        value = p[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value < 0.0:
            raise ParameterError(f'{name} must be a finite number >= 0 s, got {value!r}')
    for name in ('lockstep_timeout', 'command_timeout', 'max_lag'):
        if p[name] == 0.0:
            raise ParameterError(f'{name} must be > 0 s, got 0.0')
    names = tuple(p['joint_names'])
    count = len((description or model_class(robot)).joints)
    if len(names) != count or not all(isinstance(n, str) and n for n in names) \
            or len(set(names)) != count:
        raise ParameterError(f'joint_names must be {count} distinct names, got {list(names)!r}')
    initial = tuple(p[f'initial.{n}'] for n in ('theta', 'r', 'theta_dot', 'r_dot'))
    for name, value in zip(('theta', 'r', 'theta_dot', 'r_dot'), initial, strict=True):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'initial.{name} must be a number, got {value!r}')
    if initial[1] < 0.0:
        raise ParameterError(f'initial.r must be > 0 m (or 0 for r*), got {initial[1]!r}')
    settings = SimulatorSettings(
        leg=leg, profile=p['profile'], effects=effects, mode=mode, rate=p['rate'],
        seed=p['seed'], initial=tuple(float(v) for v in initial),
        initial_command=tuple(p['initial_command']), duration=float(p['duration']),
        lockstep_timeout=float(p['lockstep_timeout']),
        displacement_limit=p['displacement_limit'], fall_angle=p['fall_angle'],
        max_substep=p['max_substep'], joint_names=names, robot=robot, engine=engine,
        command_timeout=float(p['command_timeout']),
        max_lag=float(p['max_lag']), model=model)
    try:
        settings.simulation()
    except (StateError, CommandError) as err:
        raise ParameterError(f'bad initial state or command: {err}') from err
    return settings
