"""ROS 2 node ``softleg_controller``: joint states in, motor displacement commands out.

A thin shell around :class:`softleg_control.control.controller.Controller` for any model: one
of the registry (parameter ``robot``, default ``leg``: a built-in or a ``softleg.models``
plug-in, :func:`softleg_control.models.model_class`) or the robot of a description
(``robot_description``, a URDF/MJCF text or file as ros2_control's, with ``springs_file``), and
one of its modes (``mode``: the 1-based index in ascending linear frequency, an integer, or a
name the model declares; ``modal_coordinate`` chooses the coordinate its amplitude is measured
on). Every joint
state received is handed, with its header stamp in integer nanoseconds, to
:meth:`Controller.step_joint_state` in the subscription callback, which then publishes the
command and the controller state. All per-step logic (validation, ``dt``, estimation, laws,
safe command, saturation) is in the pure core, so the headless runner and the bag replay compute
the same commands.

Topics
------
``joint_state_topic`` (``/joint_states``), subscribed, ``sensor_msgs/msg/JointState``
    ``name``/``position`` of the joints ``joint_names`` [rad], any order, extra joints ignored;
    ``header.stamp`` is the time of the sample (sim time under ``use_sim_time``).
``command_topic`` (``/motor_displacement_controller/commands``), ``std_msgs/msg/Float64MultiArray``
    ``data = [d1, ..., dm]`` [rad] in ``joint_names`` order, one per joint state received; all
    zeros is the safe command.
``~/state`` (``/softleg_controller/state``), ``sensor_msgs/msg/JointState``
    One per joint state, after the command, stamped with the joint state's stamp: ``name`` lists
    the controller's :attr:`~Controller.state_fields` (named after the model's coordinates: for
    the leg ``theta, r, theta_dot, r_dot, X_r, X_dot_r, energy, tau_E, alpha, tau_theta, tau_r,
    d1, d2, status``), ``position`` their values (NaN where a safe command skipped them);
    ``velocity`` and ``effort`` are empty.

QoS: reliable, volatile; the joint state subscription keeps the last 1, so after a stall the
controller answers the newest state instead of a backlog of stale ones (lossless in lockstep,
where one state is in flight at a time); the publishers keep the last :data:`PUBLISHER_DEPTH`.
A joint state publisher that offers best effort only (a hardware driver's sensor-data QoS),
which a reliable subscription cannot match, is heard all the same: once the ROS graph shows
one (checked every :data:`~softleg_control.ros.input_sources.OFFER_CHECK`), the node
subscribes again best effort and warns, naming it.

Serialized messages: the joint states are taken as CDR bytes and decoded by
:class:`~softleg_control.bags.codec.JointStateDecoder`, the command and the state published
as the bytes of :class:`~softleg_control.bags.codec.MessageEncoder` (no rclpy message is
built per state; the state's names are encoded once). A joint state that does not decode (a
raw publisher's garbage) is answered with the safe command and an error log.

One source: the joint states of the first publisher to send are followed; those of a
second publisher on ``joint_state_topic`` (a second simulator on the domain) are ignored,
neither answered nor resetting the watchdog, unless ``allow_multiple_publishers``; either way
the node logs an error naming the topic's publishers and ``/diagnostics`` says ERROR while
they come (:class:`softleg_control.ros.input_sources.InputSource`; ``foreign_messages``
counts them). A publisher silent for
:data:`~softleg_control.ros.input_sources.SOURCE_TIMEOUT` is gone: a restarted simulator
is followed at once. ``/clock`` likewise under ``use_sim_time``: the node's time is set by
the first publisher's alone (:func:`~softleg_control.ros.input_sources.follow_one_clock`), a
second one's ignored unless ``allow_multiple_publishers``, reported the same way
(``foreign_clocks``).

Start-up: the node answers with the controller's Python step from its first joint state; where
numba is installed, a thread meanwhile imports it and loads the model's compiled step (from
numba's cache, else compiling it), and the node runs that from the next joint state on
(:meth:`Controller.use_kernel`: the velocity filter's and the law's memory carried over, and the
two steps equal bit for bit, so the commands are those of a compiled-only run). Until then the
Python step runs the compiled laws it calls as Python
(:class:`softleg_control.ros.compiled_start.CompiledStart`): the first answers wait neither for
numba's import nor for its cache.

Diagnostics: ``/diagnostics`` (1 Hz, wall clock, stamped with the node clock) holds one status
``softleg_controller`` with the totals so far (:class:`softleg_control.diagnostics.StateReport`:
``states``, ``dropped_states``, ``latency_p50_ms``, ``latency_p99_ms``, ``state_age_p99_ms``,
``safe_commands``, ``watchdog_timeouts``, ``stale_states``, ...) and ``step`` (which step
answers: ``compiled``, ``python``, or ``loading`` while the Python step answers and the compiled
one loads); level WARN once a state was
dropped or a safe command sent, ERROR while states come too late (below; and for
:data:`STALE_HOLD` after the last). The totals are logged when the node ends.

Late states: a joint state older than ``max_state_age`` [s] by the node clock (under
``use_sim_time`` the newest ``/clock``, straight from the simulator: its age is the time the
state spent on the way, a lossy, late network's delay included) is answered with the safe
command, status ``STALE`` (a command computed from it would act too late to control the leg:
with 10 ms each way the PD on ``r`` drove the leg singular), counted in ``stale_states``, and
not handed to the core (its next sample may then restart the velocity filter). A starved
controller (a computer too busy to run it) so leaves the leg passive until it keeps up again.
``0`` (the node's default; the config sets it) judges no age. A command carries no stamp, so
a delay on the command path alone is not seen here: the simulator's watchdog catches its
silence, not its lateness.

Watchdog: a timer of period ``state_timeout`` restarted by every joint state; when it expires
(no joint state for ``state_timeout``) the node publishes the safe command once and logs an
error; the next joint state re-arms it. It is not armed before the first joint state (nothing
has been commanded yet, and a lockstep simulator that has not started must not receive a
command it would take for its first step). The timer runs on the node's clock: wall time
normally, ``/clock`` under ``use_sim_time``. So a paused lockstep simulator pauses the watchdog
too — deliberately: the plant is paused with it, and a safe command sent into a paused lockstep
simulator would be taken as the command of its next step and break the lockstep. A simulator
that dies stops ``/clock`` as well; it is then no longer a plant to protect.
"""

from __future__ import annotations

import math
import struct
import sys
import time
from dataclasses import fields, replace

from rcl_interfaces.msg import (
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from softleg_control.bags.codec import JointStateDecoder, MessageEncoder
from softleg_control.control.controller import (
    DEFAULT_EMBEDDING_AMPLITUDE,
    DEFAULT_EMBEDDING_ORDER,
    DOMAIN_MARGIN,
    Controller,
    ControllerGains,
    ControllerOutput,
    Status,
    controller_from_parameters,
)
from softleg_control.control.regulators import REGULATORS
from softleg_control.diagnostics import StateStatistics
from softleg_control.errors import ConfigError, EmbeddingError, ParameterError
from softleg_control.jit import NUMBA
from softleg_control.manifold.embedding_cache import cache_path, store
from softleg_control.models import (
    DEFAULT_ROBOT,
    ENTRY_POINT_GROUP,
    MODELS,
    model_from_parameters,
    robot_class,
)
from softleg_control.models.base import MechanicalModel
from softleg_control.ros.compiled_start import CompiledStart
from softleg_control.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from softleg_control.ros.input_sources import (
    OFFER_CHECK,
    InputSource,
    follow_best_effort,
    follow_one_clock,
    subscribe_with_info,
)
from softleg_control.ros.node_main import run_node
from softleg_control.ros.parameters import (
    CheckedParameters,
    declare_model_parameters,
    double_descriptor,
    text_descriptor,
)
from softleg_control.ros.typestore import RclpyTypestore
from softleg_control.topics import COMMANDS, JOINT_STATES

__all__ = ['NODE_NAME', 'ControllerNode', 'main']

NODE_NAME = 'softleg_controller'

LOG_PERIOD = 1.0
"""Shortest interval [s, wall clock] between two error logs of the same kind."""

PUBLISHER_DEPTH = 10
"""History [messages] of the command and state publishers: 10, as the simulator's (see
:data:`softleg_sim.ros.simulator_node.PUBLISHER_DEPTH`: a deeper one stalled the publisher ~2 s
after a reliable subscriber was SIGKILLed)."""

STALE_HOLD = 1.0
"""Time [s, wall clock] ``/diagnostics`` stays ERROR after the last late state: one publication
(1 Hz) at least reports each episode."""

_GAIN_NAMES = tuple(spec.name for spec in fields(ControllerGains))


class ControllerNode(CheckedParameters, Node):
    """The ``softleg_controller`` node (see the module docstring for topics and watchdog).

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Raises
    ------
    SoftlegError
        If a parameter is invalid or unknown, or the embedding cannot be loaded or does not fit
        the leg.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        model = self._declare_parameters()
        self.refuse_undeclared()
        values = {name: p.value for name, p in self.get_parameters_by_prefix('').items()}
        self.controller, source = self._build_controller(values, model)
        gains = self.controller.gains
        embedding = self.controller.embedding
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._safe = [0.0] * len(self.controller.joint_names)
        self._encode = MessageEncoder(RclpyTypestore())
        self._decode = JointStateDecoder(self._encode.typestore)
        # the encoder builds (and checks) a message shape's layout at its first use: 40 ms
        self._encode.float64_array(self._safe)
        self._encode.joint_state(0, self.controller.state_fields,
                                 [math.nan] * len(self.controller.state_fields))
        self._command_pub = self.create_publisher(Float64MultiArray, values['command_topic'],
                                                  PUBLISHER_DEPTH)
        self._state_pub = self.create_publisher(JointState, '~/state', PUBLISHER_DEPTH)
        self._subscription = subscribe_with_info(
            self, JointState, values['joint_state_topic'], self._on_joint_state,
            QoSProfile(depth=1), raw=True)
        self.input_source = InputSource(self, self._subscription.topic_name,
                                        values['allow_multiple_publishers'])
        self._offers = self.create_timer(OFFER_CHECK, self._check_offers,
                                         clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.clock_source = follow_one_clock(self, values['allow_multiple_publishers'])
        """The source followed on ``/clock`` (under ``use_sim_time``; module docstring)."""
        self.statistics = StateStatistics()
        """The per-state counters published on ``/diagnostics``."""
        self._diagnostics = DiagnosticsPublisher(self, self._diagnostic_status,
                                                 lambda: self.get_clock().now().to_msg())
        self._watchdog = self.create_timer(gains.state_timeout, self._on_timeout, autostart=False)
        self._max_age_ns = round(values['max_state_age'] * 1e9)
        self._last_log: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self._last_status = Status.OK
        self._stale_ns = -(1 << 62)   # wall time of the last late state [ns, monotonic]
        self._step_joint_state = self.controller.step_joint_state
        self._loading = False   # the compiled step is loading in a thread
        if NUMBA:
            self._step_joint_state = CompiledStart.python(self.controller.step_joint_state)
            self._loading = True
            self._compiled_start = CompiledStart(self, lambda: self.controller.load_kernel(),
                                                 self._use_kernel)
        self.get_logger().info(
            f'controlling mode {embedding.mode!r} (modal coordinate {embedding.coordinates[0]}) '
            f'of the {self.controller.model.name} '
            f'through {list(self.controller.joint_names)} with the {gains.regulator} regulator '
            f'(alpha {gains.alpha} N m, band [{gains.energy_lower}, {gains.energy_upper}] J, '
            f'window [{gains.window_lower}, {gains.window_upper}], kp {gains.kp} 1/s^2, kd '
            f'{gains.kd} 1/s); embedding order {embedding.order}, residual '
            f'{embedding.residual:.3g}, {source}')

    # ----------------------------------------------------------------- compiled step

    def _use_kernel(self, kernel, seconds: float) -> None:
        """Between two joint states: the loaded step answers from the next one."""
        if isinstance(kernel, Exception):
            self.get_logger().error(f'the compiled step failed to load ({kernel}); the Python '
                                    'step goes on')
        elif kernel is not None:
            self.controller.use_kernel(kernel)
            self.get_logger().info(f'compiled step loaded in {seconds:.2f} s: it answers from '
                                   'the next joint state')
        self._step_joint_state = self.controller.step_joint_state
        self._loading = False

    @property
    def step_path(self) -> str:
        """Which step answers: ``compiled``, ``python``, or ``loading`` (module docstring).

        ``python`` also where the compiled step is loaded but the gains project the PD term
        (:attr:`Controller.compiled <softleg_control.control.controller.Controller.compiled>`).
        """
        if self._loading:
            return 'loading'
        return 'compiled' if self.controller.compiled else 'python'

    # ----------------------------------------------------------------- parameters

    def _build_controller(self, values: dict, model: MechanicalModel) -> tuple[Controller, str]:
        """The controller of ``values`` (its Python step) and where its embedding came from.

        An embedding fitted at start-up is kept in the user cache and loaded from it at the next
        start with the same parameters (``embedding_cache``,
        :mod:`softleg_control.manifold.embedding_cache`); not a plug-in's, whose code the cache's
        key does not cover.
        """
        if values['embedding_file']:
            return (controller_from_parameters(values, compiled=False, model=model),
                    f'from {values["embedding_file"]!r}')
        if not (values['embedding_cache']
                and type(model).__module__.startswith('softleg_control.')):
            return controller_from_parameters(values, compiled=False, model=model), 'fitted'
        path = cache_path(values)
        if path.is_file():
            try:
                return (controller_from_parameters({**values, 'embedding_file': str(path)},
                                                   compiled=False, model=model),
                        f'from the cache {str(path)!r}')
            except (ConfigError, EmbeddingError) as err:
                self.get_logger().warning(f'cached embedding not used ({err}): fitting again')
        controller = controller_from_parameters(values, compiled=False, model=model)
        try:
            store(controller.embedding, path)
        except EmbeddingError as err:
            self.get_logger().warning(f'fitted embedding not cached: {err}')
            return controller, 'fitted'
        return controller, f'fitted, kept in the cache {str(path)!r}'

    def _declare_parameters(self) -> MechanicalModel:
        """Declare every parameter; returns the model they describe (built once, here).

        The model is built as soon as its parameters are declared, so that the joint names'
        and the gains' defaults are its own (:meth:`MechanicalModel.controller_defaults`).
        """
        self.declare_parameter('robot', DEFAULT_ROBOT, text_descriptor(
            'the model controlled (a built-in or a softleg.models plug-in)',
            constraints=f'one of {sorted(MODELS)} or an installed {ENTRY_POINT_GROUP} plug-in'))
        self.declare_parameter('robot_description', '', text_descriptor(
            'URDF or MJCF of the robot (text or file, as ros2_control\'s); not empty: the model '
            'is built from it and robot is not used'))
        self.declare_parameter('springs_file', '', text_descriptor(
            'springs YAML of robot_description (empty: the springs in the description)'))
        declare_model_parameters(self.declare_parameter, robot_class(
            {name: p.value for name, p in self.get_parameters_by_prefix('').items()}))
        model = model_from_parameters(
            {name: p.value for name, p in self.get_parameters_by_prefix('').items()})
        modes = model.linear_modes()
        choices = ', '.join(f'{j + 1}' + (f' ({name})' if name else '')
                            for j, name in enumerate(modes.names))
        self.declare_parameter('mode', '', ParameterDescriptor(
            description='the mode excited: its 1-based index in ascending linear frequency (an '
                        'integer) or a declared name; empty: the model\'s default',
            read_only=True, dynamic_typing=True, additional_constraints=f'one of {choices}'))
        self.declare_parameter('modal_coordinate', '', text_descriptor(
            'coordinate the mode\'s amplitude is measured on (empty: the mode\'s own)',
            constraints=f'one of {list(model.coordinates)}'))
        self.declare_parameter('joint_names', list(model.joints), text_descriptor(
            f'names of the model\'s joints in the joint states, in its order {model.joints}'))
        defaults = ControllerGains(**model.controller_defaults())
        for spec in fields(ControllerGains):
            meta = spec.metadata
            if spec.name == 'regulator':
                descriptor = text_descriptor(meta['description'], read_only=False,
                                             constraints=f'one of {sorted(REGULATORS)}')
            elif 'range' not in meta:
                descriptor = text_descriptor(meta['description'], read_only=False)
            else:
                descriptor = double_descriptor(meta['description'], meta['unit'], *meta['range'])
            self.declare_parameter(spec.name, getattr(defaults, spec.name), descriptor)
        self.declare_parameter('embedding_file', '', text_descriptor(
            'Eigenmanifold file (YAML/JSON from softleg-manifold); empty: fit at start-up'))
        self.declare_parameter('embedding_cache', True, ParameterDescriptor(
            description='keep the embedding fitted at start-up in the user cache '
                        '($XDG_CACHE_HOME/softleg/embeddings), keyed by every parameter and '
                        'softleg\'s sources, and load it at a start with the same ones (not a '
                        'plug-in model\'s); false: fit at every start', read_only=True))
        self.declare_parameter('embedding_order', DEFAULT_EMBEDDING_ORDER, ParameterDescriptor(
            description='polynomial order of the embedding fitted at start-up', read_only=True,
            integer_range=[IntegerRange(from_value=2, to_value=12, step=2)]))
        self.declare_parameter(
            'embedding_amplitude', DEFAULT_EMBEDDING_AMPLITUDE, double_descriptor(
                'amplitude of the fit domain of the embedding fitted at start-up (units of the '
                f'modal coordinate); 0: {DOMAIN_MARGIN:g} x the swing the energy band\'s upper '
                'end (or the amplitude target) asks for', '', 0.0, 1e6, read_only=True))
        self.declare_parameter('max_state_age', 0.0, double_descriptor(
            'a joint state older than this by the node clock gets the safe command (0: no check)',
            's', 0.0, 60.0))
        self.declare_parameter('allow_multiple_publishers', False, ParameterDescriptor(
            description='act on the joint states of every publisher of joint_state_topic '
                        'and take the time of every publisher of /clock (use_sim_time), not '
                        'only the first\'s (a second one is reported as ERROR either way)',
            read_only=True))
        self.declare_parameter(
            'joint_state_topic', JOINT_STATES,
            text_descriptor('joint states subscribed (sensor_msgs/JointState)'))
        self.declare_parameter(
            'command_topic', COMMANDS,
            text_descriptor('motor displacements published (Float64MultiArray) [rad]'))
        return model

    def _candidate_gains(self, parameters: list[Parameter]) -> ControllerGains:
        changes = {p.name: p.value for p in parameters if p.name in _GAIN_NAMES}
        return replace(self.controller.gains, **changes)

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """On-set callback: the new values must make valid :class:`ControllerGains` together.

        An ``amplitude_target`` must also be one the leg has a normal mode of.
        """
        try:
            self.controller.check_gains(self._candidate_gains(parameters))
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        """Post-set callback: the controller uses the new gains from its next step."""
        gains = self._candidate_gains(parameters)
        self.controller.gains = gains
        self._watchdog.timer_period_ns = int(gains.state_timeout * 1e9)
        self._max_age_ns = round(self.get_parameter('max_state_age').value * 1e9)
        self.get_logger().info(
            'parameters set: ' + ', '.join(f'{p.name}={p.value!r}' for p in parameters))

    # ----------------------------------------------------------------- callbacks

    def _on_joint_state(self, raw: bytes, info: dict) -> None:
        """One serialized joint state (CDR, decoded here: no rclpy message built)."""
        start = time.perf_counter_ns()
        if not self.input_source.accept(info):
            return
        self._watchdog.reset()
        try:
            stamp_ns, names, position, _, _ = self._decode(raw)
        except (struct.error, IndexError, UnicodeDecodeError, ValueError) as err:
            self._publish_command(self._safe)
            self.statistics.safe_commands += 1
            self._log_error('BAD_MESSAGE', f'undecodable joint state ({len(raw)} bytes: '
                                           f'{err}); publishing the safe command {self._safe}')
            return
        now_ns = self.get_clock().now().nanoseconds
        if self._max_age_ns and now_ns - stamp_ns > self._max_age_ns:
            self.statistics.stale_states += 1
            self._stale_ns = time.monotonic_ns()
            out = ControllerOutput(
                stamp_ns, Status.STALE, f'state {(now_ns - stamp_ns) * 1e-6:.3f} ms old by the '
                f'node clock, beyond max_state_age {self._max_age_ns * 1e-9:g} s: too late to '
                f'act on', tuple(self._safe), self.controller.model.coordinates)
        else:
            out = self._step_joint_state(names, position, stamp_ns)
        self._publish_command(out.command)
        self.statistics.handled(
            stamp_ns, now_ns, time.perf_counter_ns() - start,
            safe=out.status is not Status.OK and out.status is not Status.FIRST_SAMPLE)
        self._state_pub.publish(self._encode.joint_state(
            stamp_ns, self.controller.state_fields, self.controller.state_values(out)))
        if out.status is not Status.OK and out.status is not Status.FIRST_SAMPLE:
            self._log_error(out.status.name, f'{out.status.name}: {out.reason}; publishing the '
                                             f'safe command {self._safe}')
        elif self._last_status not in (Status.OK, Status.FIRST_SAMPLE):
            self.get_logger().info('good joint states again: control resumed')
        self._last_status = out.status

    def _check_offers(self) -> None:
        """Subscribe the joint states best effort once a publisher offers no more (QoS)."""
        def resubscribe(qos: QoSProfile) -> None:
            topic = self._subscription.topic_name
            self.destroy_subscription(self._subscription)
            self._subscription = subscribe_with_info(self, JointState, topic,
                                                     self._on_joint_state, qos, raw=True)
        if follow_best_effort(self, self._subscription, 'joint states', resubscribe):
            self._offers.cancel()

    def _on_timeout(self) -> None:
        self._watchdog.cancel()
        self.statistics.watchdog_timeouts += 1
        self._publish_command(self._safe)
        self._log_error('WATCHDOG', f'no joint state for state_timeout = '
                                    f'{self.controller.gains.state_timeout} s: published the safe '
                                    f'command {self._safe}')

    def _diagnostic_status(self):
        report = self.statistics.report()
        values = (report.key_values() + self.input_source.key_values()
                  + self.clock_source.key_values() + [('step', self.step_path)])
        troubled = report.dropped_states or report.safe_commands or report.watchdog_timeouts
        intruded = [text for text in (self.input_source.status(), self.clock_source.status())
                    if text is not None]
        if intruded:
            return ERROR, '; '.join(intruded), values
        if time.monotonic_ns() - self._stale_ns < STALE_HOLD * 1e9:
            return (ERROR, f'late states: {report.stale_states} older than max_state_age '
                           'answered with the safe command', values)
        return (WARN if troubled else OK,
                f'{report.states} states, latency p99 {report.latency_p99_ms:.3f} ms', values)

    def destroy_node(self) -> None:
        """Log the totals (:class:`~softleg_control.diagnostics.StateReport`), then destroy."""
        if getattr(self, 'statistics', None) is not None and self.statistics.states:
            self.get_logger().info(f'deadlines: {self.statistics.report().summary()}')
        if getattr(self, '_compiled_start', None) is not None:
            self._compiled_start.close()
        super().destroy_node()

    def _publish_command(self, command) -> None:
        self._command_pub.publish(self._encode.float64_array(command))

    def _log_error(self, kind: str, text: str) -> None:
        """Error log, at most one per ``kind`` each :data:`LOG_PERIOD` (count of the rest)."""
        now = time.monotonic()
        if now - self._last_log.get(kind, -math.inf) < LOG_PERIOD:
            self._suppressed[kind] = self._suppressed.get(kind, 0) + 1
            return
        suppressed = self._suppressed.pop(kind, 0)
        if suppressed:
            text += f' ({suppressed} more since the last report)'
        self._last_log[kind] = now
        self.get_logger().error(text)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``softleg-controller`` / ``ros2 run softleg controller``."""
    return run_node('softleg-controller', ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
