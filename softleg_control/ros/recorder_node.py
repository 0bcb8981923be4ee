"""ROS 2 node ``softleg_recorder``: record topics as they arrive into a rosbag2 bag (MCAP).

Subscriptions are ``raw=True``: the serialized CDR bytes go to the bag untouched (see
:mod:`softleg_control.bags.recording` for the bag layout, time stamps and chunking). softleg's own
topics (:data:`~softleg_control.bags.recording.KNOWN_TOPICS`) are subscribed at start-up,
before any
publisher exists, so nothing published after the recorder is up is missed; any other topic is
subscribed as soon as the ROS graph shows its type (polled every ``discovery_period``).

Wake-ups: the subscriptions are polled, not waited on: every :data:`DRAIN_PERIOD` a timer takes
what each queue holds (``/clock`` last), so the recorder wakes 10 times a second whatever the
message rate, instead of once or more per message (at 1 kHz the executor's work per wake-up
was most of the recorder's CPU). Under an executor that dispatches every message itself
(rclpy's ``EventsExecutor``, the in-process runner's) each message is recorded as it comes.

Bag time of a message without a leading stamp (the commands): the simulated time of the
newest ``/clock`` published before it (by the source times the middleware gives: the
publishers' own clocks at ``publish``, so a sample the reliable writer had to resend, or one
delivered late by another reader's thread, keeps its place; one host's clock, or clocks kept
in step as ROS deployments across hosts keep them), when ``/clock`` is recorded and was heard
(the oldest ``/clock`` kept for a message older than all of them); else the node clock when
taken. So the
recorder needs no ``use_sim_time`` (rclpy's time source would take ``/clock`` a second time,
with a callback per message).

Sources: each message's publisher is told by its sequence number
(:class:`softleg_control.sources.SourceTracker`, per topic, :data:`SOURCE_TIMEOUT`); at the
first message of each new source of a topic the recorder writes into the bag, on
:data:`~softleg_control.topics.SOURCES` (``std_msgs/msg/String``), one JSON object: ``topic``,
``source`` (1, 2, ... in the order they appeared), ``number`` (the sequence number of its first
message), ``publisher`` (``/node (gid ...)``, from the ROS graph: the one publisher of the
topic not yet attributed to another source; ``null`` if the graph leaves several) and
``publishers`` (all the graph shows then). So a bag records which publisher sent its messages:
two simulators on one ``ROS_DOMAIN_ID``, or a restarted one, are two sources of
``/joint_states``, which :func:`softleg_control.bags.analysis.analyze_bag` refuses.
The unstamped messages are timed by the ``/clock`` of its first source alone
(:class:`~softleg_control.ros.input_sources.InputSource`): a second simulator's clock is
recorded but not taken (unless ``allow_multiple_publishers``), logged as an error naming the
publishers, and reported ``ERROR`` on ``/diagnostics`` (status ``softleg_recorder``, 1 Hz,
``foreign_clocks``) while it comes, then ``OK`` once.

QoS: volatile, keep last ``qos_depth`` (default 1000): 1000 queued messages (1 s at 1 kHz)
ride out the time a chunk takes to write. Reliable, so that a reliable publisher resends lost
samples, unless a publisher of the topic offers only best effort, which a reliable reader
cannot match (DDS's request-offer rule; a driver's sensor-data QoS): the recorder then takes
that topic best effort, as ``ros2 bag record`` adapts to the offers, and says so in the log
(lost samples are not resent). A topic subscribed before its publishers appeared (softleg's
own) is subscribed again, best effort, once the graph shows such a publisher (searched every
``discovery_period``); what the reliable subscription held is recorded first.

Stops cleanly on SIGINT and SIGTERM: the bag is closed, its summary and ``metadata.yaml`` are
written. A run killed harder (SIGKILL) keeps every message up to the last chunk flush
(``flush_period``); ``softleg-record --recover BAG OUT`` makes a complete bag of it. The
file's header, the run's parameters (``custom_data``) and the topics subscribed at start-up
are on disk before the node logs ``recording N topics``: a kill at any instant after leaves a
file ``--recover`` makes a whole bag of, with its parameters and topics, if no message yet.

A bag that cannot be written (full disk, vanished folder) stops the recording: the error, one
line naming the path and the free space, goes to the log and as ``ERROR`` on ``/diagnostics``
(status ``softleg_recorder``, repeated for :data:`FAILURE_GRACE` seconds so that late
subscribers see it), the storage file is closed with every chunk that reached the disk (for
``--recover``) and the process exits with status 1.

Parameters
----------
output : str
    Bag directory to create (refused if it exists). Empty: ``softleg_<UTC date-time>``.
topics : list of str
    Topics to record; every softleg topic by default.
storage : str
    ``mcap`` (default) or ``sqlite3``.
qos_depth : int
    Subscription history depth [messages].
flush_period : float
    Wall-clock period [s] at which the pending chunk is written out.
discovery_period : float
    Wall-clock period [s] at which the graph is searched for topics not yet subscribed, and for
    best-effort publishers of the reliable ones (QoS, above).
custom_data : list of str
    ``key=value`` pairs stored in ``metadata.yaml`` (run parameters, read by the analysis).
allow_multiple_publishers : bool
    Time the unstamped messages by every publisher's ``/clock``, not only the first's (a
    second one is reported ``ERROR`` either way).
visuals : bool
    Write what a viewer needs into the bag, computed from ``/joint_states``
    (:mod:`softleg_control.bags.visuals`): ``/robot_description`` once, ``/tf`` at 100 Hz, and
    ``/softleg/energy`` when ``custom_data`` holds the run's simulator and controller parameters
    (``softleg-experiment`` passes them). The robot is the run's simulated one, else ``robot``
    with ``leg.*`` (and ``quadruped.*``). The quadruped's ``/tf`` (``odom -> base_link`` and
    the legs) pairs each joint state with the ``/body/odometry`` of its stamp, which must then
    be among ``topics``. ``/tf`` cannot be subscribed without ``tf2_msgs`` installed, so it is
    computed, not recorded.
robot : str
    ``leg`` (default) or ``quadruped``: the robot of the visuals when ``custom_data`` has no run
    parameters (``config/quadruped.yaml`` sets it).
leg.*, quadruped.* : float
    The robot of the description when ``custom_data`` has no run parameters (the ``/**``
    section).
"""

from __future__ import annotations

import importlib
import json
import sys
import time
from collections import deque
from datetime import datetime, timezone

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
)
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.task import Future
from std_msgs.msg import Header, String

from softleg_control.bags.reading import run_parameters
from softleg_control.bags.recording import (
    DEFAULT_TOPICS,
    KNOWN_TOPICS,
    STORAGES,
    BagWriter,
    leading_stamp,
    recording_qos,
)
from softleg_control.bags.visuals import run_visuals
from softleg_control.errors import RecordingError
from softleg_control.models import DEFAULT_ROBOT, MODELS, free_body, robot_class
from softleg_control.ros.diagnostics import PERIOD
from softleg_control.ros.input_sources import (
    InputSource,
    follow_best_effort,
    graph_publishers,
    subscribe_with_info,
)
from softleg_control.ros.node_main import run_node, spin_single
from softleg_control.ros.parameters import (
    CheckedParameters,
    declare_model_parameters,
    text_descriptor,
)
from softleg_control.sources import SourceTracker
from softleg_control.topics import BODY_ODOMETRY, CLOCK, DIAGNOSTICS, JOINT_STATES, SOURCES

__all__ = ['NODE_NAME', 'Recorder', 'message_class', 'main']

NODE_NAME = 'softleg_recorder'

DRAIN_PERIOD = 0.1
"""Wall period [s] of the take of every subscription's queue (module docstring): 100 of the
1000 messages (``qos_depth``) a 1 kHz topic's queue holds. Each wake-up of the
``SingleThreadedExecutor`` rebuilds its wait set in Python: a shorter period costs CPU in
proportion (BENCHMARKS.md)."""

DRAIN_LIMIT = 1000
"""Most queued messages one drain takes from a subscription."""

CLOCK_HISTORY = 4 * DRAIN_LIMIT
"""``/clock`` receptions kept to time the unstamped messages by (module docstring)."""

FAILURE_GRACE = 2.0
"""Wall time [s] a recorder whose bag failed keeps publishing its ``ERROR`` before it exits."""

SOURCE_TIMEOUT = 2.0
"""Silence [s, wall clock] after which a topic's source is set aside (it revives if its
numbers go on): longer than the period of the slowest softleg topic (``/diagnostics``, 1 Hz)."""


def message_class(msgtype: str):
    """The rclpy message class of a type name such as ``'sensor_msgs/msg/JointState'``.

    Raises
    ------
    RecordingError
        If the name is malformed or its package is not installed.
    """
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg':
        raise RecordingError(f'not a ROS 2 message type name: {msgtype!r}')
    package, _, name = parts
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError) as err:
        raise RecordingError(f'message type {msgtype!r} is not available: {err}') from err


class _Polled(CallbackGroup):
    """The recorder's subscriptions: never in a wait set, taken by the drain timer instead."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def _parse_custom_data(items: list[str]) -> dict[str, str]:
    pairs = {}
    for item in items:
        key, sep, value = item.partition('=')
        if not sep or not key:
            raise RecordingError(f'custom_data item {item!r} is not "key=value"')
        pairs[key] = value
    return pairs


class Recorder(CheckedParameters, Node):
    """The recorder node: one raw subscription per topic, one bag (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Raises
    ------
    RecordingError
        If the output exists or a parameter is invalid (the node is destroyed first).
    ParameterError
        If a parameter given is not one of the recorder's (nor the ``/**`` model's).
    """

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        read_only = {'read_only': True}
        output = self.declare_parameter('output', '', ParameterDescriptor(
            description='bag directory to create; empty: softleg_<UTC date-time>',
            **read_only)).value
        topics = self.declare_parameter('topics', list(DEFAULT_TOPICS), ParameterDescriptor(
            description='topics to record', **read_only)).value
        storage = self.declare_parameter('storage', 'mcap', ParameterDescriptor(
            description=f'storage plugin: {" | ".join(STORAGES)}', **read_only)).value
        depth = self.declare_parameter('qos_depth', 1000, ParameterDescriptor(
            description='subscription history depth [messages]',
            integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)],
            **read_only)).value
        flush_period = self.declare_parameter('flush_period', 1.0, ParameterDescriptor(
            description='wall-clock period at which the pending chunk is written out [s]',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)],
            **read_only)).value
        discovery_period = self.declare_parameter('discovery_period', 0.2, ParameterDescriptor(
            description='wall-clock period of the search for unknown topic types [s]',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)],
            **read_only)).value
        custom = self.declare_parameter('custom_data', [''], ParameterDescriptor(
            description='key=value pairs stored in metadata.yaml', **read_only)).value
        self._allow = self.declare_parameter('allow_multiple_publishers', False,
                                             ParameterDescriptor(
            description='time the unstamped messages by every publisher\'s /clock, not only '
                        'the first\'s (a second one is reported as ERROR either way)',
            **read_only)).value
        visuals = self.declare_parameter('visuals', True, ParameterDescriptor(
            description='write /robot_description, /tf (and /softleg/energy) computed from '
                        '/joint_states', **read_only)).value
        robot = self.declare_parameter('robot', DEFAULT_ROBOT, text_descriptor(
            'the robot of the visuals without run parameters in custom_data',
            constraints=f'one of {sorted(MODELS)}')).value
        declare_model_parameters(self.declare_parameter, robot_class({'robot': robot}))
        # the /** section's model parameters and joint names are the other nodes'
        groups = {group.prefix for cls in MODELS.values() for group in cls.parameter_groups}
        self.refuse_undeclared(lambda name: name == 'joint_names'
                               or name.partition('.')[0] in groups)
        self._raw_subscriptions: dict[str, object] = {}
        self._record: dict[str, object] = {}   # topic -> record(data, info) of one message
        self._best_effort: set[str] = set()    # topics subscribed best effort (QoS)
        self._polled = _Polled()
        self._clocks: deque[tuple[int, int]] = deque(maxlen=CLOCK_HISTORY)
        """``(source time [ns, the publisher's], simulated time [ns])`` of the newest
        ``/clock`` messages of the source followed, in the order taken (one writer's samples
        are delivered in publication order)."""
        self.clock_source: InputSource | None = None
        """The source followed on ``/clock`` (None: not recorded)."""
        self._clock_reported = False   # ERROR published for a second /clock since the last OK
        self.failed = Future()
        """Done, with the error line, once the bag could not be written (module docstring)."""
        try:
            if not topics or any(not t.startswith('/') for t in topics):
                raise RecordingError(f'topics must be absolute topic names, got {topics!r}')
            if not output:
                output = datetime.now(timezone.utc).strftime('softleg_%Y_%m_%d-%H_%M_%S')
            custom_data = _parse_custom_data([item for item in custom if item])
            run = self._run(custom_data, topics) if visuals else None
            self.bag = BagWriter(output, storage=storage, custom_data=custom_data).open()
            self._drain_timer = self.create_timer(
                DRAIN_PERIOD, self._guarded(self._drain),
                clock=Clock(clock_type=ClockType.STEADY_TIME))
            self._follow = self._visuals(*run) if run else {}
            self._sources_writer = self.bag.add_topic(SOURCES, 'std_msgs/msg/String',
                                                      [recording_qos(10)])
        except RecordingError:
            self.destroy_node()
            raise
        self._qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
        self._offered = [recording_qos(depth)]
        self._diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self._pending = list(dict.fromkeys(topics))
        for topic in list(self._pending):
            if topic in KNOWN_TOPICS:
                self._subscribe(topic, KNOWN_TOPICS[topic])
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery_timer = self.create_timer(discovery_period, self._discover, clock=wall)
        self._flush_timer = self.create_timer(flush_period, self._guarded(self._flush),
                                              clock=wall)
        self._sources_timer = self.create_timer(PERIOD, self._report_clock_sources, clock=wall)
        try:   # the header, the parameters and the topics on disk before the first message
            self.bag.flush()
        except RecordingError:
            self.destroy_node()
            raise
        self.get_logger().info(f'recording {len(topics)} topics to {str(self.bag.path)!r}')

    def _guarded(self, callback):
        """``callback`` that turns a failed bag write into :meth:`_fail`."""
        def guarded(*args) -> None:
            if self.failed.done():
                return
            try:
                callback(*args)
            except RecordingError as err:
                self._fail(str(err))
        return guarded

    def _fail(self, text: str) -> None:
        """Stop recording after a failed write: log, ``ERROR`` on ``/diagnostics``, then exit."""
        self.get_logger().error(f'recording stopped: {text}')
        for subscription in self._raw_subscriptions.values():
            self.destroy_subscription(subscription)
        self._raw_subscriptions.clear()
        self._flush_timer.cancel()
        self._drain_timer.cancel()
        self._sources_timer.cancel()

        def publish() -> None:
            self._publish_status(DiagnosticStatus.ERROR, f'recording stopped: {text}')

        publish()
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        ticks = [0]

        def repeat() -> None:
            publish()
            ticks[0] += 1
            if ticks[0] * 0.25 >= FAILURE_GRACE and not self.failed.done():
                self.failed.set_result(text)

        self._failure_timer = self.create_timer(0.25, repeat, clock=wall)

    def _publish_status(self, level: bytes, text: str,
                        values: list[tuple[str, str]] | None = None) -> None:
        """One status ``softleg_recorder`` on ``/diagnostics``."""
        status = DiagnosticStatus(level=level, name=self.get_name(), message=text,
                                  hardware_id='softleg',
                                  values=[KeyValue(key=k, value=v) for k, v in values or ()])
        self._diagnostics.publish(DiagnosticArray(
            header=Header(stamp=self.get_clock().now().to_msg()), status=[status]))

    def _report_clock_sources(self) -> None:
        """``ERROR`` while a second ``/clock`` comes, ``OK`` once after (module docstring)."""
        source = self.clock_source
        text = source.status() if source is not None else None
        if text is not None:
            self._publish_status(DiagnosticStatus.ERROR, text, source.key_values())
            self._clock_reported = True
        elif self._clock_reported:
            self._publish_status(DiagnosticStatus.OK, 'one source on /clock again',
                                 source.key_values())
            self._clock_reported = False

    @property
    def counts(self) -> dict[str, int]:
        """Messages recorded so far per subscribed topic."""
        return self.bag.counts

    @property
    def pending_topics(self) -> list[str]:
        """Requested topics whose type is not known yet (not subscribed)."""
        return list(self._pending)

    def publisher_count(self, topic: str) -> int:
        """Publishers matched with the recorder's subscription to ``topic`` (0 if none yet)."""
        subscription = self._raw_subscriptions.get(topic)
        return subscription.get_publisher_count() if subscription is not None else 0

    def _run(self, custom_data: dict[str, str], topics: list[str]) -> tuple[dict, dict | None]:
        """The simulator and controller parameters of the visuals, checked before the bag opens.

        The run's (``custom_data``), else ``robot`` and the ``/**`` section's robot.
        """
        robot = self.get_parameter('robot').value
        if robot not in MODELS:
            raise RecordingError(f'robot must be one of {sorted(MODELS)}, got {robot!r}')
        groups = run_parameters(custom_data)
        simulator = groups.get('simulator') or {
            f'{group.prefix}.{name}': parameter.value
            for group in robot_class({'robot': robot}).parameter_groups
            for name, parameter in self.get_parameters_by_prefix(group.prefix).items()} | {
            'robot': robot}
        if free_body(simulator) and BODY_ODOMETRY not in topics:
            raise RecordingError(f'the {robot_class(simulator).name}\'s /tf needs its body pose: '
                                 f'add {BODY_ODOMETRY} to topics (or set visuals false)')
        return simulator, groups.get('controller')

    def _visuals(self, simulator: dict, controller: dict | None) -> dict:
        """``{topic: callback of its raw messages}`` writing the visual topics (``visuals``)."""
        visuals = run_visuals(self.bag, simulator, controller, with_body=True)
        if visuals is None:
            return {}
        follow = {JOINT_STATES: visuals.joint_state_cdr}
        if visuals.body:
            follow[BODY_ODOMETRY] = visuals.odometry_cdr
        return follow

    def _subscribe(self, topic: str, msgtype: str) -> None:
        writer = self.bag.add_topic(topic, msgtype, self._offered)
        follow = self._follow.get(topic)
        clock_source = None
        if topic == CLOCK:   # the clocks of the source followed time the unstamped messages
            clock_source = self.clock_source = InputSource(
                self, topic, self._allow, key='foreign_clocks', timeout=SOURCE_TIMEOUT)
        tracker = (clock_source.tracker if clock_source is not None
                   else SourceTracker(round(SOURCE_TIMEOUT * 1e9)))
        attributed: dict[int, str | None] = {}   # source index -> its publisher (None: unknown)

        def attribute(number: int, stamp: int) -> None:
            """Record the new source (the newest) of message ``number`` (module docstring)."""
            graph = graph_publishers(self, topic)
            free = [gid for gid in graph if gid not in attributed.values()]
            gid = free[0] if len(free) == 1 else None
            attributed[tracker.count] = gid
            record = {'topic': topic, 'source': tracker.count, 'number': number,
                      'publisher': graph[gid] if gid is not None else None,
                      'publishers': sorted(graph.values())}
            self._sources_writer.write(serialize_message(String(data=json.dumps(record))),
                                       stamp)

        def record(data: bytes, info: dict) -> None:
            """Write one message, its source and its visuals."""
            if self.failed.done() or not self.bag.is_open:
                return
            count = tracker.count
            number = info['publication_sequence_number']
            if clock_source is None:
                tracker.source(number, time.monotonic_ns())
            followed = clock_source is not None and clock_source.accept(info)
            stamp = leading_stamp(data) if writer.stamped else None
            if stamp is None:
                stamp = self._clock_time(info['source_timestamp'])
            elif followed:
                self._clocks.append((info['source_timestamp'], stamp))
            writer.write_at(data, stamp)
            if tracker.count != count:
                attribute(number, stamp)
            if follow is not None:
                follow(data)

        self._record[topic] = record
        self._listen(topic, message_class(msgtype), self._qos)
        self._follow_offers(topic)
        self._pending.remove(topic)

    def _listen(self, topic: str, msgclass, qos: QoSProfile) -> None:
        """Subscribe ``topic`` with ``qos`` (module docstring)."""
        self._raw_subscriptions[topic] = subscribe_with_info(
            self, msgclass, topic, self._guarded(self._record[topic]), qos, raw=True,
            callback_group=self._polled)

    def _follow_offers(self, topic: str) -> None:
        """Take ``topic`` best effort once a publisher of it offers no more (docstring)."""
        old = self._raw_subscriptions[topic]

        def resubscribe(qos: QoSProfile) -> None:
            self._drain()   # what the reliable subscription holds comes first
            self.destroy_subscription(self._raw_subscriptions.pop(topic))
            self._listen(topic, old.msg_type, qos)
        if follow_best_effort(self, old, f'{topic!r}', resubscribe):
            self._best_effort.add(topic)

    def _clock_time(self, published_ns: int) -> int:
        """Bag time [ns] of an unstamped message published at ``published_ns`` [ns].

        See the module docstring.
        """
        for clock_published, stamp in reversed(self._clocks):
            if clock_published <= published_ns:
                return stamp
        if self._clocks:   # older than every /clock kept (a backlog): the oldest, same timeline
            return self._clocks[0][1]
        return self.get_clock().now().nanoseconds

    def _drain(self) -> None:
        """Take and record what every subscription holds, ``/clock`` last (module docstring).

        ``/clock`` last: every ``/clock`` published before a message taken, and received by now,
        is then known when the message is timed.
        """
        taken = []
        for topic in sorted(self._raw_subscriptions, key=lambda t: t == CLOCK):
            subscription = self._raw_subscriptions[topic]
            record = self._record[topic]
            with subscription.handle:
                for _ in range(DRAIN_LIMIT):
                    message = subscription.handle.take_message(subscription.msg_type, True)
                    if message is None:
                        break
                    taken.append((record, message))
        clock = self._record.get(CLOCK)
        for record, (data, info) in sorted(taken, key=lambda item: item[0] is not clock):
            record(data, info)

    def _flush(self) -> None:
        """Drain, then write the pending chunk out: a flush holds all that was received."""
        self._drain()
        self.bag.flush()

    def _discover(self) -> None:
        for topic in [t for t in self._raw_subscriptions if t not in self._best_effort]:
            self._follow_offers(topic)
        if not self._pending:
            return
        types = dict(self.get_topic_names_and_types())
        for topic in list(self._pending):
            if topic not in types:
                continue
            if len(types[topic]) != 1:
                self.get_logger().error(f'topic {topic!r} has several types {types[topic]}; '
                                        'not recording it')
                self._pending.remove(topic)
                continue
            self._subscribe(topic, types[topic][0])
            self.get_logger().info(f'recording {topic!r} ({types[topic][0]})')

    def close(self) -> None:
        """Close the bag (summary, ``metadata.yaml``); further messages are not recorded."""
        if self.bag.is_open:
            self._drain_timer.cancel()
            if self.context.ok():   # what arrived since the last drain
                self._guarded(self._drain)()
            for subscription in self._raw_subscriptions.values():
                self.destroy_subscription(subscription)
            self._raw_subscriptions.clear()
            try:
                self.bag.close()
            except RecordingError as err:   # the summary did not fit: the chunks are kept
                print(f'[{NODE_NAME}] {err}', file=sys.stderr)
                return
            text = f'closed {str(self.bag.path)!r}: {self.bag.counts}'
            if self.context.ok():
                self.get_logger().info(text)
            else:   # after Ctrl-C or SIGTERM: /rosout is gone with the context, stderr is not
                print(f'[{NODE_NAME}] {text}', file=sys.stderr)

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        if hasattr(self, 'bag'):
            self.close()
        super().destroy_node()


def _recover(argv: list[str]) -> int:
    from softleg_control.bags.recording import recover

    if len(argv) != 2:
        print('usage: softleg-record --recover BAG_OR_MCAP OUTPUT_BAG', file=sys.stderr)
        return 2
    try:
        counts = recover(argv[0], argv[1])
    except RecordingError as err:
        print(f'softleg-record: {err}', file=sys.stderr)
        return 1
    print(f'recovered {sum(counts.values())} messages into {argv[1]!r}: {counts}')
    return 0


def main(args: list[str] | None = None) -> int:
    """Console script ``softleg-record`` / ROS executable ``recorder``.

    ``softleg-record --ros-args -p output:=run1 [-p topics:=[...]]`` records until SIGINT or
    SIGTERM; ``softleg-record --recover BAG OUTPUT`` rebuilds a killed run's bag.
    """
    argv = sys.argv[1:] if args is None else args
    if argv and argv[0] == '--recover':
        return _recover(argv[1:])
    return run_node('softleg-record', Recorder, args, spin=_spin, creates='output')


def _spin(node: Recorder) -> int:
    """Spin until shutdown or a failed bag (:attr:`Recorder.failed`: status 1)."""
    spin_single(node, until=node.failed)
    return 1 if node.failed.done() else 0


if __name__ == '__main__':
    sys.exit(main())
