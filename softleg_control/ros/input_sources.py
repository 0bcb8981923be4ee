"""One source per input topic: a node acts on one publisher's messages and reports any other.

:class:`InputSource` wraps :class:`softleg_control.sources.SourceTracker` for a subscription
whose callback takes the message info too (rclpy's two-argument callback): the messages of
the source followed are accepted; those of a second publisher on the topic (a second
simulator on the domain, a ``ros2 topic pub`` of commands, another run's controller) are
*foreign*: counted, ignored unless ``allow`` (the node's ``allow_multiple_publishers``),
logged as an error once per episode naming the topic's publishers (node and GID, from the ROS
graph), and reported ``ERROR`` on ``/diagnostics`` while they come and for
:data:`REPORT_HOLD` after the last.

A source silent for :data:`SOURCE_TIMEOUT` is dead: a restarted peer (its new publisher
numbers its messages from 1 again, a second or more after the old one fell silent) is then
followed at once.

``/clock`` too: under ``use_sim_time`` rclpy's :class:`~rclpy.time_source.TimeSource`
subscribes it and sets the node's ROS time from every message, a second simulator's
included (its time jumping between the two). :func:`follow_one_clock` gives a node the
:class:`OneClockTimeSource` instead: rclpy's, its subscription's callback taking the message
info, the ROS time set from the source followed alone.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.time import Time
from rclpy.time_source import TimeSource
from rosgraph_msgs.msg import Clock

from softleg_control.bags.codec import leading_stamp
from softleg_control.sources import SourceTracker
from softleg_control.topics import CLOCK

__all__ = ['OFFER_CHECK', 'REPORT_HOLD', 'SOURCE_TIMEOUT', 'InputSource', 'OneClockTimeSource',
           'best_effort_publishers', 'best_effort_qos', 'destroy_polled', 'follow_best_effort',
           'follow_one_clock', 'graph_publishers', 'publishers_text', 'subscribe_polled',
           'subscribe_with_info', 'take_all']

SOURCE_TIMEOUT = 0.5
"""Silence [s, wall clock] after which a source is dead. A peer restarts in more than a second
(process start and discovery), and any input silent this long has fired its node's watchdog
(``state_timeout``, ``command_timeout``) already."""

REPORT_HOLD = 1.0
"""Time [s, wall clock] ``/diagnostics`` stays ``ERROR`` after the last foreign message: one
publication (1 Hz) at least reports each episode."""

OFFER_CHECK = 0.5
"""Period [s, wall clock] of a node's search for a best-effort publisher of its input
(:func:`best_effort_publishers`): a peer that appears is heard within it."""

UNSUPPORTED = 2**64 - 1
"""``RMW_MESSAGE_INFO_SEQUENCE_NUMBER_UNSUPPORTED``: the RMW does not number the messages."""


def subscribe_with_info(node: Node, msgtype, topic: str, callback: Callable[[object, dict], None],
                        qos, **kwargs) -> Subscription:
    """``node.create_subscription`` whose ``callback(message, info)`` gets rclpy's message info.

    Under every executor: the Python ones call a message-info callback with two arguments,
    rclpy 7.1's ``EventsExecutor`` (:func:`softleg_control.ros.node_main.spin_events`) with the
    ``(message, info)`` pair as one (its ``events_executor.cpp`` calls ``callback(msg_info)``;
    a two-argument callback fails there with ``SystemError``). ``kwargs`` as
    ``create_subscription``'s (``raw``, ...).
    """
    def deliver(message, info=None) -> None:
        if info is None:   # the EventsExecutor's pair
            message, info = message
        callback(message, info)

    subscription = node.create_subscription(msgtype, topic, deliver, qos, **kwargs)
    # deliver takes one argument or two: rclpy would take it for a message-only callback
    subscription._callback_type = Subscription.CallbackType.WithMessageInfo
    return subscription


def subscribe_polled(node: Node, msgtype, topic: str, qos) -> Subscription:
    """A raw subscription of ``node`` that no executor dispatches: :func:`take_all` reads it.

    A node that acts on an input only at its own tick (the realtime simulator's commands)
    takes the queue there instead of waking once per message (a wake-up of the executor and a
    Python callback each). The subscription is left out of the node's list, which every
    executor reads (rclpy's ``EventsExecutor`` ignores callback groups, so a group that never
    runs would not keep it out); the node destroys it no more, its owner must
    (:func:`destroy_polled`, before ``Node.destroy_node``).
    """
    subscription = node.create_subscription(msgtype, topic, _never_called, qos, raw=True)
    node._subscriptions.remove(subscription)   # rclpy has no public way to keep it out
    return subscription


def destroy_polled(node: Node, subscription: Subscription) -> None:
    """Destroy a :func:`subscribe_polled` subscription of ``node``, and its event handlers.

    The handlers (rclpy's incompatible-QoS warnings, ...) are the node's waitables: left there,
    an executor would wait on a destroyed handle.
    """
    for handler in subscription.event_handlers:
        node.remove_waitable(handler)
    subscription.destroy()


def _never_called(message) -> None:
    raise AssertionError('a polled subscription was dispatched')


def take_all(subscription: Subscription) -> list[tuple[bytes, dict]]:
    """Every ``(CDR bytes, message info)`` queued in the raw ``subscription``, oldest first."""
    taken = []
    with subscription.handle:
        while (message := subscription.handle.take_message(subscription.msg_type, True)):
            taken.append(message)
    return taken


def graph_publishers(node: Node, topic: str) -> dict[str, str]:
    """``{gid: '/node (gid 01.0f....)'}`` of the publishers of ``topic`` in the ROS graph."""
    publishers = {}
    for info in node.get_publishers_info_by_topic(topic):
        gid = '.'.join(f'{b:02x}' for b in info.endpoint_gid)
        publishers[gid] = f'{info.node_namespace.rstrip("/")}/{info.node_name} (gid {gid})'
    return publishers


def best_effort_publishers(node: Node, topic: str) -> list[str]:
    """The nodes publishing ``topic`` best effort only, in the ROS graph now (sorted names).

    A reliable subscription does not match such a publisher (DDS's request-offer rule: a
    driver's sensor-data QoS): it receives nothing from it, rclpy only warns.
    """
    return sorted(f'{info.node_namespace.rstrip("/")}/{info.node_name}'
                  for info in node.get_publishers_info_by_topic(topic)
                  if info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT)


def best_effort_qos(qos: QoSProfile) -> QoSProfile:
    """``qos`` with best-effort reliability: it matches every publisher, reliable or not."""
    return QoSProfile(history=qos.history, depth=qos.depth, durability=qos.durability,
                      reliability=ReliabilityPolicy.BEST_EFFORT)


def follow_best_effort(node: Node, subscription: Subscription, what: str,
                       resubscribe: Callable[[QoSProfile], None]) -> bool:
    """Subscribe again best effort if a publisher of the topic offers no more; whether it did.

    ``resubscribe(qos)`` replaces ``subscription`` by one of ``qos`` (its own, best effort);
    the node warns, naming the publishers and ``what`` it takes.
    """
    names = best_effort_publishers(node, subscription.topic_name)
    if not names:
        return False
    resubscribe(best_effort_qos(subscription.qos_profile))
    node.get_logger().warning(
        f'{what} taken best effort: their publisher {", ".join(names)} offers no reliability '
        '(a reliable subscription would receive nothing from it); lost samples are not resent')
    return True


def publishers_text(node: Node, topic: str) -> str:
    """The publishers of ``topic`` in the ROS graph, one line: ``/node (gid ...), ...``."""
    return ', '.join(graph_publishers(node, topic).values()) or 'none now'


class InputSource:
    """The source followed on one input topic of ``node`` (see the module docstring).

    Parameters
    ----------
    node : Node
        The subscribing node (its logger and graph).
    topic : str
        The topic's resolved name.
    allow : bool
        Accept foreign messages too (still reported).
    key : str
        Key of the foreign messages' count in :meth:`key_values`.
    timeout : float
        Silence [s, wall clock] after which a source is dead.
    """

    def __init__(self, node: Node, topic: str, allow: bool, key: str = 'foreign_messages',
                 timeout: float = SOURCE_TIMEOUT) -> None:
        self._node = node
        self.topic = topic
        self.allow = allow
        self.key = key
        self.tracker = SourceTracker(round(timeout * 1e9))
        self._text = ''
        self._numbered = True

    def accept(self, info: dict) -> bool:
        """Whether to act on the message of message info ``info`` (rclpy's dict)."""
        number = info['publication_sequence_number']
        if number == UNSUPPORTED:
            if self._numbered:
                self._numbered = False
                self._node.get_logger().warning(
                    f'the RMW does not number the messages of {self.topic}: a second publisher '
                    'on it cannot be told apart')
            return True
        now = time.monotonic_ns()
        previous = self.tracker.last_foreign_ns
        if self.tracker.accept(number, now):
            return True
        if previous is None or now - previous > REPORT_HOLD * 1e9:
            self._text = (f'{self.tracker.concurrent} sources on {self.topic}, publishers '
                          f'{publishers_text(self._node, self.topic)}: '
                          + ('acting on all of them' if self.allow else
                             'ignoring all but the first'))
            self._node.get_logger().error(self._text + ' (allow_multiple_publishers: '
                                          f'{str(self.allow).lower()})')
        return self.allow

    def status(self) -> str | None:
        """The ``/diagnostics`` message while foreign messages come (``ERROR``), else None."""
        last = self.tracker.last_foreign_ns
        if last is None or time.monotonic_ns() - last > REPORT_HOLD * 1e9:
            return None
        return f'{self._text}; {self.tracker.foreign} foreign messages'

    def key_values(self) -> list[tuple[str, str]]:
        """``(key, value)`` pairs for ``/diagnostics``: the foreign messages so far."""
        return [(self.key, str(self.tracker.foreign))]


class OneClockTimeSource(TimeSource):
    """rclpy's time source of ``node``, its ROS time set by one ``/clock`` source alone.

    The subscription rclpy's makes (``/clock``, best effort, keep last 1) with the message
    info, each message handed to :attr:`source` (:class:`InputSource`, its count keyed
    ``foreign_clocks``): those of a second publisher are ignored unless ``allow``. The
    messages are taken as CDR bytes, their time read from them
    (:func:`~softleg_control.bags.codec.leading_stamp`: no rclpy message built per tick);
    one that does not hold a time is ignored, with an error log once.
    """

    def __init__(self, node: Node, allow: bool) -> None:
        self.source = InputSource(node, CLOCK, allow, key='foreign_clocks')
        """The source followed on ``/clock``."""
        self._undecoded = 0
        super().__init__(node=node)

    def _subscribe_to_clock_topic(self) -> None:   # rclpy's, with the message info
        node = self._get_node()
        if self._clock_sub is None and node is not None:
            self._clock_sub = subscribe_with_info(
                node, Clock, CLOCK, self._on_clock,
                QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)

    def _on_clock(self, raw: bytes, info: dict) -> None:
        """The source followed's time, set as rclpy's ``clock_callback`` sets it (CDR bytes)."""
        if not self.source.accept(info):
            return
        stamp = leading_stamp(raw)
        if stamp is None:
            self._undecoded += 1
            if self._undecoded == 1:
                self.source._node.get_logger().error(
                    f'a /clock message of {len(raw)} bytes holds no time: ignored (and any '
                    'such after it)')
            return
        self._last_time_set = now = Time(nanoseconds=stamp, clock_type=ClockType.ROS_TIME)
        for clock in self._associated_clocks:
            clock.set_ros_time_override(now)


def follow_one_clock(node: Node, allow: bool) -> InputSource:
    """Give ``node`` a :class:`OneClockTimeSource` for rclpy's; returns its ``/clock`` source.

    Call right after ``Node.__init__``: rclpy's time source is detached (its ``/clock``
    subscription destroyed, its ``use_sim_time`` callback removed) and the new one attached
    to the node and its clock (rclpy has no public way to choose a node's time source).
    """
    rclpy_source = node._time_source
    node.remove_on_set_parameters_callback(rclpy_source._on_parameter_event)
    rclpy_source.detach_node()
    one = OneClockTimeSource(node, allow)
    one.attach_clock(node.get_clock())
    node._time_source = one
    return one.source
