"""ROS 2 node ``softleg_simulator``: the simulated soft leg in place of the hardware.

A thin shell around :class:`softleg_sim.simulation.Simulation`: it turns commands into
``Simulation.set_command`` calls and measurements into messages, and decides *when* to step.
All stepping logic (plant, motor, noise, push, command validation and holding, fall and
singularity) is in the pure core, so the headless experiment runner steps the very same code.

Topics
------
``command_topic`` (``/motor_displacement_controller/commands``), subscribed,
``std_msgs/msg/Float64MultiArray``
    ``data = [d1, d2]`` motor displacements [rad], taken as CDR bytes and decoded by
    :func:`~softleg_control.bags.codec.decode_float64_array` (no rclpy message per command). A
    bad command (undecodable, not two entries, non-finite, beyond ``displacement_limit``) is
    rejected with a throttled error; the last good one holds. Realtime, the commands are
    not waited on: each tick takes what the subscription's queue holds
    (:func:`~softleg_control.ros.input_sources.subscribe_polled`), each command at its arrival
    (the middleware's reception time), so the node wakes once per tick, not once more per
    command; the freshness rule (below) is what the take at the tick sees.
    One source: the commands of the first publisher to send are followed; those of a second
    publisher (a ``ros2 topic pub``, another run's controller) are ignored unless
    ``allow_multiple_publishers``, and either way logged as an error naming the topic's
    publishers and reported ERROR on ``/diagnostics`` while they come
    (:class:`softleg_control.ros.input_sources.InputSource`). A controller silent for
    :data:`~softleg_control.ros.input_sources.SOURCE_TIMEOUT` is gone: a restarted one is
    followed at once.
``joint_state_topic`` (``/joint_states``), ``sensor_msgs/msg/JointState``
    ``name = joint_names``; ``position`` the measured joint angles [rad] (sensor noise and
    quantization of the profile), ``velocity`` the true joint rates [rad/s], ``effort`` the
    spring torques ``k (delta - (x - x_rest))`` [N m]; ``header.stamp`` the simulated time
    ``k * round(1e9 / rate)`` ns.
``/clock``, ``rosgraph_msgs/msg/Clock``
    The simulated time, published just before each joint state (other nodes: ``use_sim_time``).

The quadruped (``robot: quadruped``, ``engine: mujoco``; ``docs/MODEL.md`` section 9): the
joint states carry the eight joints (positions the spring angles, true rates, spring efforts),
the commands eight displacements, and with every joint state the node publishes
``/body/odometry`` (``nav_msgs/msg/Odometry``, ``odom`` -> ``base_link``, the ground-truth body
pose, orientation a rotation about +y by ``-psi`` (REP 103), twist in ``base_link``) and
``/feet/contacts`` (``sensor_msgs/msg/JointState``: ``<leg>_force_x``, ``<leg>_force_z`` [N],
the floor's force on the foot, and ``<leg>_x``, ``<leg>_z`` [m], the foot centre, as values in
``position``; :data:`softleg_control.topics.FOOT_CONTACTS`). ``robot`` and ``engine`` (the leg
on ``native`` or ``mujoco``) are read-only.

Any robot given by its description (``robot_description``, a URDF/MJCF text or
file, with ``springs_file``; read-only; :class:`softleg_sim.description.DescriptionSimulation`
on MuJoCo, ``robot`` and ``engine`` not used): the joint states carry its springs (``name``
their names unless ``joint_names`` says otherwise, ``position`` the spring angles, ``velocity``
their true rates, ``effort`` the spring torques), the commands one displacement per spring.
The profile defaults to ``ideal`` (the description carries its damping and friction; of the
effects only ``damping``, on each spring angle, and the sensors' apply:
:data:`softleg_sim.description.EFFECTS`). A floating base (pinned feet in its description)
stands on a floor and publishes ``/body/odometry`` too, its base link's pose and twist, and
``/feet/contacts`` with ``<foot>_force_x``, ``_force_y``, ``_force_z`` [N] and ``<foot>_x``,
``_y``, ``_z`` [m] per foot link (:data:`softleg_sim.description.FOOT_VALUES`).

QoS: reliable, volatile, keep last 10 (a lockstep run must not lose a message; the
publishers' depth is :data:`PUBLISHER_DEPTH`). A command publisher that offers best effort only,
which a reliable subscription cannot match, is heard all the same: once the ROS graph shows one
(checked every :data:`~softleg_control.ros.input_sources.OFFER_CHECK`), the node subscribes
again best effort (the commands the old subscription held taken first) and warns, naming it.

Stepping (``mode``)
-------------------
``lockstep``
    Publish the state at ``t_k``, wait for the command computed from it, hold it over
    ``[t_k, t_k + dt)``, step, publish ``t_{k+1}``, and so on: deterministic (same ``seed``,
    same responder: bit-identical joint states) and as fast as the loop allows. The first state
    is published once ``/joint_states`` has ``wait_for_subscribers`` subscribers, the command
    topic a publisher and, besides this node, ``wait_for_subscribers - 1`` subscribers (the
    listeners other than the controller are recorders: they hear the commands too), all for
    :data:`START_SETTLE` (so the controller gets ``t_0``, its answer arrives and the recorder
    hears both: a recorder's subscription to the commands appears once it has discovered the
    controller's publisher; without this wait, 3 of about 12 bags of the start order simulator,
    recorder, controller held no command of a 0.5 s run). A command
    rejected as bad still answers the state (the last good command is held and the leg steps).
    If no command arrives within ``lockstep_timeout`` of wall time, the node warns (throttled),
    holds the last command and steps anyway; a command that arrives later is then taken for the
    next state (a timeout breaks determinism, hence the warning).
``realtime``
    A wall-clock tick at ``rate`` steps the leg with the latest command (zero-order hold),
    like the hardware (an rclpy timer; in ``softleg-simulator``'s process the spin itself
    ticks at each period's end, :meth:`SimulatorNode.drive_ticks`, at less than half the
    timer's CPU). The first state is published once the same subscribers and publisher
    as in lockstep are matched (``wait_for_subscribers``; 0 starts at once); from then on the
    simulated time follows the wall clock: the period ``[t_k, t_k+1)`` is the wall interval
    ``[w_k, w_k+1)``, ``w_k = w_0 + t_k``, and a tick that comes late steps as many periods as
    are due (at most :data:`MAX_CATCH_UP` per tick), publishing each state. The motors see
    the commands as the hardware's would, judged per stepped period: a period steps with the
    newest command received by its end ``w_k+1`` (a command acts from its arrival on, never
    on a period that ended before it came). Command watchdog, as a hardware interface has: a
    period that ends more than ``command_timeout`` after the newest command's arrival (the
    first state's, before any) steps with the safe command (zero displacements); an error is
    logged (throttled) and the next command resumes control.

    Starvation (the node itself stalled: SIGSTOP, a computer too busy to run it): a period
    stepped more than ``max_lag`` (and more than a period) after its end ``w_k+1`` steps with
    the safe command, whatever
    command is in force (it answers a state the leg has left; held over a backlog it drives
    the leg where no controller looked), and the commands that arrived for it are discarded.
    The leg lives those periods passive, springs at rest, as hardware whose driver cannot keep
    up is left by its motor firmware: the physics does not wait, so the clock is not
    re-anchored (simulated time keeps following the wall clock). A period stepped more than
    :data:`PUBLISH_BACKLOG` late does not publish its state, as a starved driver's sensors
    are not read in time: nobody could act on it, and publishing a long backlog takes the CPU
    that catching up needs (a step is far cheaper than a publication). The bag has a gap
    there; the state at ``duration`` is published still. Each
    such period counts in ``starved_periods``; ``/diagnostics`` says ERROR while they last (and
    :data:`STARVED_HOLD` after the last); the log says when starvation begins and when the
    node caught up (both throttled). After it the safe command holds until the next command,
    the watchdog's ``command_timeout`` counted from the first period in time. So a stall is
    stepped as the leg lived it: the last command for at most ``max_lag``, then the safe
    command. A command that arrives when the newest state out is already more than
    ``command_timeout`` overdue (``w_k`` of that state) answers a state the leg has long
    left: it is dropped with a warning (:attr:`SimulatorNode.stale_commands`). A command
    before the first state is held from it.

CPU wake-up latency: ``cpu_latency_us`` >= 0 holds Linux's PM QoS request
(:func:`softleg_control.ros.node_main.hold_cpu_latency`, ``/dev/cpu_dma_latency``) at that many
microseconds while the node runs, for the whole machine; 0 keeps idle CPUs from halting, so a
thread woken on one is not late for the loop (``BENCHMARKS.md``, realtime). Without write
access to the device the node warns and runs on. -1 (default) leaves it alone.

Diagnostics: ``/diagnostics`` (``diagnostic_msgs/msg/DiagnosticArray``, 1 Hz, wall clock,
stamped with the simulated time) holds one status ``softleg_simulator`` whose key-values are
the run's deadline totals so far (:class:`softleg_control.diagnostics.LoopReport`: ``ticks``,
``fresh_commands``, ``late_commands``, ``missing_commands``, ``command_age_p50_ms``,
``command_age_p99_ms``, ``wall_lag_ms``, ``command_timeouts``, ...); level WARN when more
than 1 % of the commands were late or missing, ERROR while the watchdog holds the safe command
or the node starves (``starved_periods``, above).
The totals are logged, and published once more, when the run ends. Its ``step`` says which
integrator steps: ``compiled``, ``python``, or ``loading`` while the Python one steps and the
compiled one loads.

Start-up: where numba is installed, a thread imports it and loads the engine's compiled code (a
copy of the simulation stepped once, :func:`_warm_up`) while the node already steps with the
Python those functions are written in, the same floats (``test/test_plant.py``;
:class:`softleg_control.ros.compiled_start.CompiledStart`); from the next period after the
load the compiled code steps.

End of a run: when the simulated time reaches ``duration`` (> 0) the node stops stepping and
logs that the run is complete; when the leg falls (``|theta| > fall_angle``) or reaches the
singularity it stops with an error naming the state. Nothing is published after that, so no
NaN ever reaches the topics. :attr:`SimulatorNode.finished` then holds the outcome and
``softleg-simulator`` exits (status 0 complete, 1 fall or singularity).

Every parameter is declared with a descriptor (unit, range, ``read_only`` where a change needs
a restart) and checked as a whole by :func:`settings_from_parameters` in an on-set callback.
The leg (``leg.*``, its link masses ``leg.link_mass`` [kg] and ``leg.link_inertia`` [kg m^2]
included) is the one every node reads; the profile's link masses are unmodelled extras on it.
"""

from __future__ import annotations

import copy
import math
import os
import struct
import sys
import time
from collections import deque
from collections.abc import Callable

import numpy as np
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from softleg_control.bags.codec import MessageEncoder, decode_float64_array
from softleg_control.diagnostics import LoopStatistics
from softleg_control.errors import CommandError, SoftlegError, StateError
from softleg_control.jit import NUMBA
from softleg_control.models import model_class, robot_class
from softleg_control.models.description import DescriptionModel
from softleg_control.ros.compiled_start import CompiledStart
from softleg_control.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from softleg_control.ros.input_sources import (
    OFFER_CHECK,
    InputSource,
    destroy_polled,
    follow_best_effort,
    subscribe_polled,
    subscribe_with_info,
    take_all,
)
from softleg_control.ros.node_main import (
    CPU_LATENCY_DEVICE,
    hold_cpu_latency,
    run_node,
    spin_events,
)
from softleg_control.ros.parameters import (
    CheckedParameters,
    declare_model_parameters,
    double_descriptor,
    text_descriptor,
)
from softleg_control.ros.typestore import RclpyTypestore
from softleg_control.topics import BODY_ODOMETRY, CLOCK, COMMANDS, FOOT_CONTACTS, JOINT_STATES
from softleg_sim.profiles import EFFECT_NAMES, EFFECT_PREFIX, load_profile
from softleg_sim.simulation import (
    DEFAULTS,
    ENGINES,
    MODES,
    checked_command,
    settings_from_parameters,
    simulated_robots,
)

__all__ = ['NODE_NAME', 'COMPLETE', 'SimulatorNode', 'main']

NODE_NAME = 'softleg_simulator'

COMPLETE = 'complete'
"""Result of :attr:`SimulatorNode.finished` when the run reached ``duration``."""

LOG_PERIOD = 1.0
"""Shortest interval [s, wall clock] between two warnings or errors of the same kind."""

START_POLL = 0.01
"""Period [s, wall clock] of the check for subscribers before the first state."""

START_SETTLE = 0.5
"""Time [s, wall clock] the subscribers must stay matched before the first state: a writer
learns of a reader before the reader learns of the writer, and what is sent in between is lost
to a volatile reader; the other nodes' matching (recorder and controller) completes meanwhile."""

PUBLISHER_DEPTH = 10
"""History [messages] of the state publishers. A reliable subscriber starved of CPU for more
than 10 periods loses states (a recorder at normal priority on a loaded computer lost 732 ms
of them), yet a deeper history is worse: with 100 or 1000, a SIGKILLed reliable subscriber
(a recorder) stalled the publisher ~2 s (Fast DDS; test/test_faults.py), the plant with it."""

MAX_REASON = 300
"""Longest reason [characters] of a refused command in the log (the rest elided)."""

MAX_CATCH_UP = 100
"""Most periods one late realtime tick steps to catch up with the wall clock."""

WARN_SHARE = 0.01
"""Share of late or missing commands above which ``/diagnostics`` warns."""

PUBLISH_BACKLOG = 0.5
"""Lateness [s, wall clock] beyond which a stepped period publishes no state (starvation)."""

STARVED_HOLD = 1.0
"""Time [s, wall clock] ``/diagnostics`` stays ERROR after the last starved period: one
publication (1 Hz) at least reports each episode."""


_EFFECTS = {   # effects.<field>: (unit, low, high, description)
    'damping': ('N m s/rad', 0.0, 100.0, 'viscous damping of each joint'),
    'coulomb_friction': ('N m', 0.0, 100.0, 'Coulomb friction torque of each joint'),
    'coulomb_velocity': ('rad/s', 0.0, 100.0,
                         'smoothing speed v_s of the friction F_c tanh(x_dot / v_s) (> 0)'),
    'lower_link_mass': ('kg', 0.0, 1e3, 'mass of the lower link, at its midpoint'),
    'lower_link_inertia': ('kg m^2', 0.0, 1e3, 'inertia of the lower link about its centre'),
    'upper_link_mass': ('kg', 0.0, 1e3, 'mass of the upper link, at its midpoint'),
    'upper_link_inertia': ('kg m^2', 0.0, 1e3, 'inertia of the upper link about its centre'),
    'motor_time_constant': ('s', 0.0, 10.0, 'first-order motor lag (0 = ideal motor)'),
    'motor_rate_limit': ('rad/s', 0.0, 1e4,
                         'largest motor speed (0 = unlimited; needs motor_time_constant > 0)'),
    'position_noise': ('rad', 0.0, 1.0, 'standard deviation of the joint angle noise'),
    'encoder_resolution': ('rad', 0.0, 1.0, 'quantization step of the joint angles (0 = none)'),
    'push_force_x': ('N', -1e4, 1e4, 'push on the body, forward (positive theta)'),
    'push_force_y': ('N', -1e4, 1e4, 'push on the body, up'),
    'push_time': ('s', 0.0, 1e9, 'simulated time at which the push starts'),
    'push_duration': ('s', 0.0, 1e9, 'duration of the push (0 = no push)'),
}

_RUNTIME = ('duration', 'lockstep_timeout', 'command_timeout', 'max_lag',
            'displacement_limit', 'fall_angle')
"""Parameters besides ``effects.*`` that may change while the node runs."""


class SimulatorNode(CheckedParameters, Node):
    """The ``softleg_simulator`` node (see the module docstring for topics and stepping).

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Raises
    ------
    SoftlegError
        If a parameter is invalid (including the initial state) or the profile cannot be read.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._declared: list[str] = []
        self._declare_parameters()
        self.refuse_undeclared()
        self.settings = settings_from_parameters(self._collect())
        self.sim = self.settings.simulation()
        self._free_body = (self.settings.model or model_class(self.settings.robot)).free_body
        """The :class:`Simulation` the node steps."""
        self.finished = Future()
        """Done when the run ends: :data:`COMPLETE`, or the message of the fall/singularity."""
        self.rejected_commands = 0
        """Number of commands rejected as bad."""
        self.timeouts = 0
        """Number of lockstep steps taken without a command (``lockstep_timeout``)."""
        self.stale_commands = 0
        """Number of realtime commands dropped as stale (module docstring)."""
        self.deadlines = LoopStatistics(self.sim.period_ns)
        """The deadline counters published on ``/diagnostics``."""
        self._step_sim = self.sim.step
        self.step_path = 'python'
        """Which integrator steps: ``compiled``, ``python``, or ``loading`` (module docstring)."""
        if NUMBA:
            self._step_sim = CompiledStart.python(self.sim.step)
            self.step_path = 'loading'
            self._compiled_start = CompiledStart(self, _warm_up(self.sim), self._use_compiled)
        self.cpu_latency_fd = self._hold_cpu_latency(self._value('cpu_latency_us'))
        """The open PM QoS request of ``cpu_latency_us`` (None: none held)."""
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        settings = self.settings
        self._joint_names = tuple(settings.joint_names)
        # CDR bytes published: no rclpy message per state
        self._encode = MessageEncoder(RclpyTypestore())
        zeros = [0.0] * len(self._joint_names)   # position, velocity, effort per joint
        self._encode.joint_state(0, self._joint_names, zeros, zeros, zeros)   # layout built now
        self._clock_msg = ClockMessage()
        self._joint_pub = self.create_publisher(JointState, self._value('joint_state_topic'),
                                                PUBLISHER_DEPTH)
        self._clock_pub = self.create_publisher(ClockMessage, CLOCK, PUBLISHER_DEPTH)
        self._polled = settings.mode == 'realtime'   # commands taken at the tick (docstring)
        self._command_sub = self._subscribe_commands(self._value('command_topic'),
                                                     QoSProfile(depth=10))
        self.input_source = InputSource(self, self._command_sub.topic_name,
                                   self.get_parameter('allow_multiple_publishers').value)
        if self._free_body:
            self._odometry = Odometry()
            self._odometry.header.frame_id, self._odometry.child_frame_id = 'odom', 'base_link'
            self._odometry_pub = self.create_publisher(Odometry, BODY_ODOMETRY,
                                                       PUBLISHER_DEPTH)
            self._feet = JointState(name=list(self.sim.foot_fields))
            self._feet_pub = self.create_publisher(JointState, FOOT_CONTACTS,
                                                   PUBLISHER_DEPTH)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._started = False   # the state at t = 0 is out
        self._waiting = False   # lockstep: a state is out, its command not yet in
        self._start_ns = 0      # wall time of the state at t = 0 [ns, monotonic]
        self._matched_ns: int | None = None   # since when the subscribers are matched
        self._command_ns = 0    # realtime: arrival of the command in force [ns, monotonic]
        self._pending: deque[tuple[int, tuple[float, ...]]] = deque()   # (arrival, command)
        self._commandless = False   # realtime: the watchdog holds the safe command
        self._starved = False       # realtime: the last period stepped was starved
        self._starved_ns = -(1 << 62)   # wall time of the last starved period [ns, monotonic]
        self._stopped_ns: int | None = None   # wall time the run ended [ns, monotonic]
        self._driven = False        # realtime: the spin ticks, not the timer (drive_ticks)
        if settings.mode == 'lockstep':
            self._timeout = self.create_timer(settings.lockstep_timeout, self._on_timeout,
                                              clock=steady, autostart=False)
        else:
            self._tick_timer = self.create_timer(self.sim.dt, self._on_tick, clock=steady,
                                                 autostart=False)
        self._start_timer = self.create_timer(START_POLL, self._try_start, clock=steady)
        self._offers = self.create_timer(OFFER_CHECK, self._check_offers, clock=steady)
        self._diagnostics = DiagnosticsPublisher(self, self._diagnostic_status,
                                                 lambda: self._clock_msg.clock)
        leg, effects = settings.leg, settings.effects
        robot = (f'robot {settings.model!r}, joints {list(self._joint_names)}'
                 if isinstance(settings.model, DescriptionModel) else
                 f'links {leg.link_mass:g} kg, {leg.link_inertia:g} kg m^2 each (leg.link_*), '
                 f'plus unmodelled {effects.lower_link_mass:g} / {effects.upper_link_mass:g} '
                 'kg (profile)')
        self.get_logger().info(
            f'{settings.mode} at {settings.rate:g} Hz, profile {settings.profile!r}, seed '
            f'{settings.seed}, {self.sim.substeps} {self.sim.integrator} substep(s) per period, '
            f'duration {settings.duration:g} s (0 = forever); {robot}')

    # ----------------------------------------------------------------- parameters

    def _declare_parameters(self) -> None:
        self._declare('robot', DEFAULTS['robot'], text_descriptor(
            'the simulated robot (quadruped: on engine mujoco)',
            constraints=f'one of {simulated_robots()} or a softleg.models plug-in with a '
                        'simulation',
            read_only=True))
        self._declare('engine', DEFAULTS['engine'], text_descriptor(
            'physics engine', constraints=f'one of {ENGINES}', read_only=True))
        described = self._declare('robot_description', DEFAULTS['robot_description'],
                                  text_descriptor(
            'URDF or MJCF of the robot (text or file, as ros2_control\'s); not empty: that '
            'robot on MuJoCo, robot and engine not used')).value
        declare_model_parameters(self._declare, robot_class(
            {'robot': self.get_parameter('robot').value, 'robot_description': described}))
        self._declare('springs_file', DEFAULTS['springs_file'], text_descriptor(
            'springs YAML of robot_description (empty: the springs in the description)'))
        self._declare('joint_names', DEFAULTS['joint_names'], text_descriptor(
            'names of the joints on the joint states (the leg: x1 lower link, x2 upper link; '
            'a description: its springs\' names by default)'))
        self._declare('joint_state_topic', JOINT_STATES,
                      text_descriptor('joint states published (sensor_msgs/JointState)'))
        self._declare('command_topic', COMMANDS,
                      text_descriptor('motor displacements subscribed (Float64MultiArray) [rad]'))
        # not a setting of the simulation: declared apart from _declare
        self.declare_parameter('allow_multiple_publishers', False, ParameterDescriptor(
            description='act on the commands of every publisher of command_topic, not only '
                        'the first (a second one is reported as ERROR either way)',
            read_only=True))
        self._declare('mode', DEFAULTS['mode'], text_descriptor(
            'lockstep: step when the command for the last state arrives; realtime: wall timer',
            constraints=f'one of {list(MODES)}'))
        self._declare('rate', DEFAULTS['rate'], double_descriptor(
            'control and simulation rate', 'Hz', 1.0, 1e5, read_only=True))
        self._declare('seed', DEFAULTS['seed'], ParameterDescriptor(
            description='seed of the position sensor noise', read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=2 ** 31 - 1, step=1)]))
        profile = self._declare('profile', 'ideal' if described else DEFAULTS['profile'],
                                text_descriptor('effects preset, config/profile_<name>.yaml',
                                                constraints='ideal | hardware')).value
        preset = load_profile(profile)
        for name in EFFECT_NAMES:
            unit, low, high, description = _EFFECTS[name]
            self._declare(
                EFFECT_PREFIX + name, getattr(preset, name),
                double_descriptor(f'{description}; default from the profile', unit, low, high))
        for name, unit, low, high in (('theta', 'rad', -1.5, 1.5), ('r', 'm', 0.0, 10.0),
                                      ('theta_dot', 'rad/s', -100.0, 100.0),
                                      ('r_dot', 'm/s', -100.0, 100.0)):
            self._declare(f'initial.{name}', DEFAULTS[f'initial.{name}'], double_descriptor(
                f'initial {name}' + (' (0 = the equilibrium r*)' if name == 'r' else ''), unit,
                low, high, read_only=True))
        self._declare('initial_command', DEFAULTS['initial_command'], text_descriptor(
            'motor displacements [d1, d2] held until the first command [rad]'))
        self._declare('duration', DEFAULTS['duration'], double_descriptor(
            'simulated time after which the run is complete (0 = forever)', 's', 0.0, 1e9))
        self._declare('lockstep_timeout', DEFAULTS['lockstep_timeout'], double_descriptor(
            'wall time to wait for a command before holding the last one (> 0)', 's', 0.0,
            3600.0))
        self._declare('displacement_limit', DEFAULTS['displacement_limit'], double_descriptor(
            'commands with |d_i| beyond this are rejected (> 0)', 'rad', 0.0, math.pi))
        self._declare('fall_angle', DEFAULTS['fall_angle'], double_descriptor(
            '|theta| beyond this ends the run: the leg fell (> 0)', 'rad', 0.0, 0.5 * math.pi))
        self._declare('max_substep', DEFAULTS['max_substep'], double_descriptor(
            'longest RK4 substep (> 0)', 's', 0.0, 1.0, read_only=True))
        self._declare('wait_for_subscribers', 1, ParameterDescriptor(
            description='/joint_states subscribers (and a command publisher, and that many less '
                        'one other subscribers of the commands) to wait for before the first '
                        'state; 0: start at once',
            read_only=True, integer_range=[IntegerRange(from_value=0, to_value=100, step=1)]))
        self._declare('command_timeout', DEFAULTS['command_timeout'], double_descriptor(
            'realtime: wall time without a command after which the safe command (zero '
            'displacements) is applied (> 0)', 's', 0.0, 3600.0))
        self._declare('max_lag', DEFAULTS['max_lag'], double_descriptor(
            'realtime: a period stepped more than this after its end (the node starved) steps '
            'with the safe command (> 0)', 's', 0.0, 3600.0))
        self._declare('cpu_latency_us', -1, ParameterDescriptor(
            description='hold the machine\'s CPU wake-up latency within this [us] while the node '
                        'runs (/dev/cpu_dma_latency; 0: idle CPUs do not halt; needs write '
                        'access); -1: leave it alone',
            read_only=True,
            integer_range=[IntegerRange(from_value=-1, to_value=10**6, step=1)]))

    def _declare(self, name: str, value, descriptor: ParameterDescriptor):
        self._declared.append(name)
        return self.declare_parameter(name, value, descriptor)

    def _value(self, name: str):
        return self.get_parameter(name).value

    def _collect(self, changes: list[Parameter] = ()) -> dict:
        """Flat ``{name: value}`` of the declared parameters, with ``changes`` applied."""
        params = {name: self._value(name) for name in self._declared}
        params.update({p.name: p.value for p in changes})
        for name in ('joint_names', 'initial_command'):
            params[name] = list(params[name])
        return params

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """On-set callback: the new values must make valid settings together."""
        try:
            settings_from_parameters(self._collect(parameters))
        except SoftlegError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        """Post-set callback: effects and limits take effect from the next step."""
        self.settings = settings = settings_from_parameters(self._collect())
        names = {p.name for p in parameters}
        if any(name.startswith(EFFECT_PREFIX) for name in names):
            self.sim.set_effects(settings.effects)
        self.sim.displacement_limit = settings.displacement_limit
        self.sim.fall_angle = settings.fall_angle
        if 'lockstep_timeout' in names and settings.mode == 'lockstep':
            self._timeout.timer_period_ns = round(settings.lockstep_timeout * 1e9)
        if 'duration' in names and self.sim.reached(settings.duration):
            self._complete()
        self.get_logger().info(
            'parameters set: ' + ', '.join(f'{p.name}={p.value!r}' for p in parameters))

    # ----------------------------------------------------------------- stepping

    @property
    def started(self) -> bool:
        """Whether the state at ``t = 0`` has been published."""
        return self._started

    def _try_start(self) -> None:
        """Publish ``t_0`` once the controller (and the recorder) can hear it."""
        listeners = self._joint_pub.get_subscription_count()
        commanders = self._command_sub.get_publisher_count()
        wanted = self._value('wait_for_subscribers')
        hearers = self.count_subscribers(self._command_sub.topic_name) - 1   # but this node
        if listeners < wanted or commanders < min(wanted, 1) or hearers < wanted - 1:
            self.get_logger().info(
                f'waiting for {wanted} subscriber(s) on {self._joint_pub.topic_name} '
                f'({listeners} now), a publisher on {self._command_sub.topic_name} ({commanders} '
                f'now) and {max(wanted - 1, 0)} other subscriber(s) of it ({hearers} now)',
                throttle_duration_sec=5.0)
            self._matched_ns = None
            return
        now = time.monotonic_ns()
        if self._matched_ns is None:
            self._matched_ns = now
        if wanted and now - self._matched_ns < START_SETTLE * 1e9:
            return
        self._start_timer.cancel()
        self.get_logger().info('subscribers matched: publishing the state at t = 0')
        self._start_ns = self._command_ns = time.monotonic_ns()
        self._publish()
        if self.settings.mode == 'realtime' and not self._driven:
            self._tick_timer.reset()

    def drive_ticks(self) -> Callable[[], float | None]:
        """Realtime: the tick for a spin that calls it (``spin_events(tick=...)``), not a timer.

        From now on the tick timer never starts; the returned function steps what is due
        (:meth:`_on_tick`, at each period's end ``w_k+1``) and returns the time [s] until the
        next period ends, None before the first state and after the run.
        """
        self._driven = True
        self._tick_timer.cancel()
        return self._tick_when_due

    def _tick_when_due(self) -> float | None:
        if not self._started or self.finished.done():
            return None
        due_ns = self._wall_ns(self.sim.step_index + 1)
        if time.monotonic_ns() >= due_ns:
            self._on_tick()
            if self.finished.done():
                return None
            due_ns = self._wall_ns(self.sim.step_index + 1)
        return max(due_ns - time.monotonic_ns(), 0) * 1e-9

    def _on_command(self, raw: bytes, info: dict, now: int | None = None) -> None:
        """One serialized command (CDR, decoded here: no rclpy message built).

        ``now``: its arrival [ns, monotonic]; None: the call's time.
        """
        if self.finished.done() or not self.input_source.accept(info):
            return
        if now is None:
            now = time.monotonic_ns()
        self.deadlines.command_received(now)
        try:
            try:
                data = decode_float64_array(raw, self._encode.typestore)
            except (struct.error, IndexError, ValueError) as err:
                raise CommandError(f'undecodable command ({len(raw)} bytes: {err})') from None
            if self.settings.mode == 'realtime' and self._started:
                self._receive(data, now)
            else:
                self.sim.set_command(data)
        except CommandError as err:
            self._reject(err)
        if self._waiting:
            self._advance()

    def _reject(self, err: CommandError) -> None:
        self.rejected_commands += 1
        reason = str(err)   # a 10^5-entry command made a 500 kB line
        reason = reason if len(reason) <= MAX_REASON else reason[:MAX_REASON] + ' ...'
        self.get_logger().error(f'{reason}: holding the last good command '
                                f'{list(self.sim.command)}', throttle_duration_sec=LOG_PERIOD)

    def _wall_ns(self, step_index: int) -> int:
        """Realtime: the wall time [ns, monotonic] the state ``step_index`` is due at."""
        return self._start_ns + step_index * self.sim.period_ns

    def _receive(self, data, now: int) -> None:
        """Realtime: queue a good command, arrived at ``now`` [ns], for the periods it acts on.

        Raises
        ------
        CommandError
            If the command is bad (not queued).
        """
        command = checked_command(data, len(self.sim.command), self.sim.displacement_limit)
        overdue = now - self._wall_ns(self.sim.step_index)
        if overdue > round(self.settings.command_timeout * 1e9):
            self.stale_commands += 1
            self.get_logger().warning(
                f'command dropped: it arrived {overdue * 1e-6:.1f} ms after the newest state '
                f'(t = {self.sim.time:.6f} s) was due, more than command_timeout = '
                f'{self.settings.command_timeout} s: it answers a state the leg has left (the '
                f'simulator is catching up; {self.stale_commands} dropped so far)',
                throttle_duration_sec=LOG_PERIOD)
            return
        self._pending.append((now, command))

    def _hold_command(self) -> None:
        """Realtime: the command the motors hold over the next period, as at its end."""
        end_ns = self._wall_ns(self.sim.step_index + 1)
        pending = self._pending
        arrived = False
        while pending and pending[0][0] <= end_ns:
            self._command_ns, command = pending.popleft()
            try:
                self.sim.set_command(command)   # checked again: the limit may have changed
                arrived = True
            except CommandError as err:
                self._reject(err)
        if arrived and self._commandless:
            self._commandless = False
            self.get_logger().info(f'command received: control resumed at t = '
                                   f'{self.sim.time:.6f} s', throttle_duration_sec=LOG_PERIOD)
        timeout_ns = round(self.settings.command_timeout * 1e9)
        if not self._commandless and end_ns - self._command_ns > timeout_ns:
            self._commandless = True
            self.deadlines.command_timeout()
            safe = [0.0] * len(self.sim.command)
            self.sim.set_command(safe)
            self.get_logger().error(
                f'no command for command_timeout = {self.settings.command_timeout} s at t = '
                f'{self.sim.time:.6f} s: applying the safe command {safe} until the next one '
                f'({self.deadlines.command_timeouts} timeouts so far)',
                throttle_duration_sec=LOG_PERIOD)

    def _on_timeout(self) -> None:
        if not self._waiting:
            return
        self.timeouts += 1
        self.get_logger().warning(
            f'no command within lockstep_timeout = {self.settings.lockstep_timeout} s for the '
            f'state at t = {self.sim.time:.6f} s: holding {list(self.sim.command)} and stepping '
            f'({self.timeouts} timeouts so far; the run is no longer deterministic)',
            throttle_duration_sec=LOG_PERIOD)
        self._advance()

    def _subscribe_commands(self, topic: str, qos: QoSProfile):
        """The command subscription: taken at the tick (realtime) or a callback (lockstep)."""
        if self._polled:
            return subscribe_polled(self, Float64MultiArray, topic, qos)
        return subscribe_with_info(self, Float64MultiArray, topic, self._on_command, qos,
                                   raw=True)

    def _check_offers(self) -> None:
        """Subscribe the commands best effort once a publisher offers no more (docstring)."""
        def resubscribe(qos: QoSProfile) -> None:
            old, topic = self._command_sub, self._command_sub.topic_name
            if self._polled:
                self._take_commands(time.monotonic_ns())   # what the old one holds, first
                destroy_polled(self, old)
            else:
                self.destroy_subscription(old)
            self._command_sub = self._subscribe_commands(topic, qos)
        if follow_best_effort(self, self._command_sub, 'commands', resubscribe):
            self._offers.cancel()

    def _take_commands(self, now: int) -> None:
        """Realtime: the commands queued since the last tick, each at its arrival time.

        The arrival is the middleware's reception time (``received_timestamp``, the system
        clock) on the monotonic clock, at most ``now`` [ns, monotonic] (the take's time where
        the middleware gives none or the system clock stepped).
        """
        offset = time.time_ns() - now
        for raw, info in take_all(self._command_sub):
            received = info.get('received_timestamp') or 0
            self._on_command(raw, info, min(received - offset, now) if received > 0 else now)

    def _on_tick(self) -> None:
        """Realtime: step up to the wall clock, publishing each state (module docstring)."""
        now = time.monotonic_ns()
        self._take_commands(now)
        period = self.sim.period_ns
        due = (now - self._start_ns + period // 4) // period - self.sim.step_index
        max_lag = round(self.settings.max_lag * 1e9)
        if due * period > max_lag:
            self.get_logger().warning(
                f'{due} periods behind the wall clock at t = {self.sim.time:.6f} s: catching up '
                f'(at most {MAX_CATCH_UP} per tick), the periods more than max_lag = '
                f'{self.settings.max_lag} s late with the safe command',
                throttle_duration_sec=LOG_PERIOD)
        for _ in range(min(due, MAX_CATCH_UP)):
            if self.finished.done():
                return
            late = now - self._wall_ns(self.sim.step_index + 1)
            if late > max(max_lag, period):
                self._starve(now)
            else:
                if self._starved:
                    self._fed()
                self._hold_command()
            self._advance(publish=late <= PUBLISH_BACKLOG * 1e9)

    def _starve(self, now: int) -> None:
        """Realtime: the next period is stepped late (module docstring): the safe command."""
        end_ns = self._wall_ns(self.sim.step_index + 1)
        while self._pending and self._pending[0][0] <= end_ns:
            self._pending.popleft()   # answers to states the leg has left
        safe = [0.0] * len(self.sim.command)
        self.sim.set_command(safe)
        self.deadlines.starved_periods += 1
        self._starved_ns = now
        if not self._starved:
            self._starved = True
            self.get_logger().error(
                f'starved at t = {self.sim.time:.6f} s: stepping the periods more than max_lag '
                f'= {self.settings.max_lag} s late with the safe command {safe} (the commands in '
                f'force answer states the leg has left; {self.deadlines.starved_periods} '
                f'starved periods so far)', throttle_duration_sec=LOG_PERIOD)

    def _fed(self) -> None:
        """Realtime: the first period in time after starvation; the controller may answer."""
        self._starved = False
        self._command_ns = max(self._command_ns, self._wall_ns(self.sim.step_index))
        self.get_logger().warning(
            f'caught up at t = {self.sim.time:.6f} s ({self.deadlines.starved_periods} starved '
            'periods so far): the safe command holds until the next command',
            throttle_duration_sec=LOG_PERIOD)

    def _advance(self, publish: bool = True) -> None:
        """Step one period; publish its state if ``publish`` or the run ends with it."""
        try:
            self._step_sim()
        except StateError as err:
            self._end(str(err))
            return
        if publish or self.sim.reached(self.settings.duration):
            self._publish()

    def _publish(self) -> None:
        measurement = self.sim.measure()
        self.deadlines.published(time.monotonic_ns(), measurement.t_ns)
        sec, nanosec = divmod(measurement.t_ns, 1_000_000_000)
        self._clock_msg.clock.sec = sec
        self._clock_msg.clock.nanosec = nanosec
        self._clock_pub.publish(self._encode.clock(measurement.t_ns))
        if self._free_body:
            self._publish_body(measurement)
        self._started = True
        if self.settings.mode == 'lockstep':
            self._waiting = True
            self._timeout.reset()
        self._joint_pub.publish(self._encode.joint_state(
            measurement.t_ns, self._joint_names, measurement.position, measurement.velocity,
            measurement.effort))
        if self.sim.reached(self.settings.duration):
            self._complete()

    def _publish_body(self, m) -> None:
        """A free body's ``/body/odometry`` and ``/feet/contacts`` (module docstring)."""
        odometry = self._odometry
        odometry.header.stamp = self._clock_msg.clock
        x, y, z, qx, qy, qz, qw, vx, vy, vz, wx, wy, wz = m.odometry
        pose = odometry.pose.pose
        pose.position.x, pose.position.y, pose.position.z = x, y, z
        orientation = pose.orientation
        orientation.x, orientation.y, orientation.z, orientation.w = qx, qy, qz, qw
        twist = odometry.twist.twist
        twist.linear.x, twist.linear.y, twist.linear.z = vx, vy, vz
        twist.angular.x, twist.angular.y, twist.angular.z = wx, wy, wz
        self._odometry_pub.publish(odometry)
        feet = self._feet
        feet.header.stamp = self._clock_msg.clock
        feet.position = list(m.feet)
        self._feet_pub.publish(feet)

    def _complete(self) -> None:
        self._stop()
        self.get_logger().info(
            f'run complete: simulated time {self.sim.time:.6f} s reached duration '
            f'{self.settings.duration} s after {self.sim.step_index} steps')
        if not self.finished.done():
            self.finished.set_result(COMPLETE)

    def _end(self, reason: str) -> None:
        self._stop()
        self.get_logger().error(f'simulation stopped: {reason}')
        if not self.finished.done():
            self.finished.set_result(reason)

    def _stop(self) -> None:
        self._waiting = False
        self._stopped_ns = time.monotonic_ns()   # a finished run's report keeps its wall time
        for name in ('_timeout', '_start_timer', '_tick_timer'):
            timer = getattr(self, name, None)
            if timer is not None:
                timer.cancel()
        self._diagnostics.publish()
        self._log_deadlines()

    def loop_report(self):
        """The loop's totals (:class:`~softleg_control.diagnostics.LoopReport`).

        A finished run's wall time is taken when it ended, not now: its ``/diagnostics``, still
        published until the node stops, keep saying how long the run took.
        """
        return self.deadlines.report(self._stopped_ns or time.monotonic_ns())

    def _log_deadlines(self) -> None:
        report = self.loop_report()
        self.get_logger().info(
            f'deadlines: {report.summary(realtime=self.settings.mode == "realtime")}')

    def _diagnostic_status(self):
        report = self.loop_report()
        closed = max(report.ticks - 1, 1)
        share = (report.late_commands + report.missing_commands) / closed
        starved = time.monotonic_ns() - self._starved_ns < STARVED_HOLD * 1e9
        intruded = self.input_source.status()
        values = (report.key_values() + self.input_source.key_values()
                  + [('step', self.step_path)])
        if intruded is not None:
            return ERROR, intruded, values
        level = (ERROR if self._commandless or starved else WARN if share > WARN_SHARE
                 else OK)
        message = (f'starved: {report.starved_periods} periods stepped more than max_lag late '
                   'with the safe command' if starved else
                   'safe command: no command for command_timeout' if self._commandless else
                   f'{100 * report.fresh_share:.2f} % fresh commands' if report.ticks > 1
                   else 'waiting for the first state' if not self._started else 'running')
        return level, message, values

    def _hold_cpu_latency(self, microseconds: int) -> int | None:
        """The PM QoS request of ``cpu_latency_us`` (module docstring), or None."""
        if microseconds < 0:
            return None
        try:
            fd = hold_cpu_latency(microseconds)
        except OSError as err:
            self.get_logger().warning(
                f'cpu_latency_us = {microseconds}: cannot hold {CPU_LATENCY_DEVICE} ({err}); '
                'idle CPUs may halt and wake the loop late (BENCHMARKS.md, realtime)')
            return None
        self.get_logger().info(f'holding {CPU_LATENCY_DEVICE} at {microseconds} us while the '
                               'node runs')
        return fd

    def _use_compiled(self, result, seconds: float) -> None:
        """Between two periods: the compiled code steps from the next one (if it loaded)."""
        if isinstance(result, Exception):
            self.step_path = 'python'
            self.get_logger().error(f'the compiled integrator failed to load ({result}); the '
                                    'Python one goes on')
            return
        self._step_sim = self.sim.step
        self.step_path = 'compiled'

    def destroy_node(self) -> None:
        """Log the deadline totals of an interrupted run, end the PM QoS request, destroy."""
        if getattr(self, '_started', False) and not self.finished.done():
            self._log_deadlines()
        if getattr(self, 'cpu_latency_fd', None) is not None:
            os.close(self.cpu_latency_fd)
            self.cpu_latency_fd = None
        if getattr(self, '_compiled_start', None) is not None:
            self._compiled_start.close()
        if getattr(self, '_polled', False):
            destroy_polled(self, self._command_sub)   # not the node's: subscribe_polled
        super().destroy_node()


def _warm_up(sim) -> Callable[[], None]:
    """What steps a copy of ``sim`` once (the copy taken now), loading the compiled code.

    The engine's first step compiles or loads its compiled code (numba), in the loading thread
    (:class:`~softleg_control.ros.compiled_start.CompiledStart`) rather than at a tick. The
    copy shares the plant's read-only arrays (immutable): a copied array is writable, another
    type to numba, whose first call in the run would compile again.
    """
    plant = getattr(sim, 'plant', None)
    shared = {id(value): value for value in (vars(plant).values() if plant is not None else ())
              if isinstance(value, np.ndarray) and not value.flags.writeable}
    twin = copy.deepcopy(sim, shared)

    def step() -> None:
        try:
            twin.step()
        except StateError:
            pass   # the run itself will end with it
    return step


def main(args: list[str] | None = None) -> int:
    """Entry point of ``softleg-simulator`` / ``ros2 run softleg simulator``.

    Returns 0 when the run completes (or is interrupted), 1 when the leg fell or reached the
    singularity, or a parameter is bad.
    """
    return run_node('softleg-simulator', SimulatorNode, args, spin=_spin_until_finished)


def _spin_until_finished(node: SimulatorNode) -> int:
    """Spin until the run ends: 0 when complete, 1 when the leg fell or went singular.

    Realtime, the spin itself ticks (:meth:`SimulatorNode.drive_ticks`).
    """
    spin_events(node, until=node.finished,
                tick=node.drive_ticks() if node.settings.mode == 'realtime' else None)
    return 1 if node.finished.done() and node.finished.result() != COMPLETE else 0


if __name__ == '__main__':
    sys.exit(main())
