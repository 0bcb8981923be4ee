"""One ``/clock`` source: a second simulator's clock is reported and, by default, ignored.

Issue 22 item 4 on ``/clock``: the controller under ``use_sim_time`` (its ROS time) and the
recorder (the bag time of the unstamped commands) follow the first publisher of ``/clock``; a
second one is reported ``ERROR`` on ``/diagnostics`` naming both publishers, its time not
taken unless ``allow_multiple_publishers``, and the report ends once it is gone.
"""

from __future__ import annotations

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import spin_until, wait_for_matching
from rosgraph_msgs.msg import Clock

from softleg_control.ros.controller_node import NODE_NAME, ControllerNode

S = 1_000_000_000   # [ns]
MS = 1_000_000   # [ns]
TIMEOUT = 20.0   # [s] generous: the machine is shared


class ClockPeer(Node):
    """A node publishing ``/clock``, recording the ``/diagnostics`` statuses named ``watched``."""

    def __init__(self, context, name: str, watched: str) -> None:
        super().__init__(name, context=context)
        self.publisher = self.create_publisher(Clock, '/clock', 10)
        self.diagnostics: list[DiagnosticStatus] = []
        self.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: self.diagnostics.extend(s for s in m.status if s.name == watched), 10)

    def publish(self, t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, S)
        self.publisher.publish(msg)


def deliver(executor, peer: ClockPeer, t_ns: int, arrived) -> None:
    """Publish ``t_ns`` from ``peer`` until ``arrived()`` (``/clock`` is best effort)."""
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline:
        peer.publish(t_ns)
        if spin_until(executor, arrived, 0.5):
            return
    raise AssertionError(f'{peer.get_name()}\'s /clock {t_ns} ns never arrived')


def node_ns(node: Node) -> int:
    return node.get_clock().now().nanoseconds


@pytest.mark.ros
@pytest.mark.parametrize(('allow', 'executor_class'), [
    (False, SingleThreadedExecutor), (True, SingleThreadedExecutor),
    (False, EventsExecutor)])   # the executor of softleg-controller (spin_events)
def test_the_controller_keeps_the_time_of_the_first_clock(ros_context, allow, executor_class):
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('state_timeout', value=30.0),
        Parameter('allow_multiple_publishers', value=allow)])
    simulator = ClockPeer(ros_context, 'fake_simulator', NODE_NAME)
    intruder = ClockPeer(ros_context, 'intruder', NODE_NAME)
    executor = executor_class(context=ros_context)
    nodes = [node, simulator, intruder]
    for n in nodes:
        executor.add_node(n)
    try:
        wait_for_matching(executor, [simulator.publisher, intruder.publisher], TIMEOUT)
        # the simulator has run 100 steps when the intruder starts: its messages' numbers
        # (the publisher's counter) stay above the intruder's, which tell the two apart
        first = 10 * S
        for k in range(99):
            simulator.publish(first - (99 - k) * MS)
        deliver(executor, simulator, first, lambda: node_ns(node) == first)
        # a second simulator's clock, 490 s ahead: counted foreign; ignored (the node's time
        # stays the first's 10 s) or, allowed, taken (500 s)
        for k in range(3):
            deliver(executor, intruder, 500 * S + k * MS,
                    lambda k=k: node.clock_source.tracker.foreign >= k + 1)
        assert node_ns(node) == (500 * S + 2 * MS if allow else first)
        # /diagnostics (1 Hz) says ERROR while foreign clocks come (and REPORT_HOLD after the
        # last), naming both publishers: the intruder repeats its last clock until a report
        # is out (a fixed wait let a loaded machine's late timer miss the 1 s hold)
        deliver(executor, intruder, 500 * S + 2 * MS, lambda: any(
            s.level == DiagnosticStatus.ERROR for s in simulator.diagnostics))
        status = next(s for s in simulator.diagnostics if s.level == DiagnosticStatus.ERROR)
        assert '2 sources on /clock' in status.message, status.message
        assert '/fake_simulator (gid ' in status.message and '/intruder (gid ' in status.message
        assert ('acting on all of them' if allow else 'ignoring all but the first') \
            in status.message
        values = dict((v.key, v.value) for v in status.values)
        assert int(values['foreign_clocks']) >= 3 and values['foreign_messages'] == '0'
        deliver(executor, simulator, first + MS, lambda: node_ns(node) == first + MS)
        # bytes that hold no time (a raw publisher's 4): ignored, one error logged
        source = node._time_source
        deadline = time.monotonic() + TIMEOUT
        while not source._undecoded and time.monotonic() < deadline:
            simulator.publisher.publish(b'\x00\x01\x00\x00')
            spin_until(executor, lambda: source._undecoded > 0, 0.5)
        assert source._undecoded and node_ns(node) == first + MS
        # the intruder gone: REPORT_HOLD (1 s) after its last clock the report ends
        executor.remove_node(intruder)
        intruder.destroy_node()
        nodes.remove(intruder)
        simulator.diagnostics.clear()
        assert spin_until(executor, lambda: any(
            s.level != DiagnosticStatus.ERROR for s in simulator.diagnostics), TIMEOUT)
        deliver(executor, simulator, first + 2 * MS, lambda: node_ns(node) == first + 2 * MS)
    finally:
        for n in nodes:
            executor.remove_node(n)
            n.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize('allow', [False, True])
def test_the_recorder_times_the_commands_by_the_first_clock(ros_context, tmp_path, allow):
    from rosbags.highlevel import AnyReader
    from std_msgs.msg import Float64MultiArray

    from softleg_control.bags.analysis import check_sources
    from softleg_control.errors import RecordingError
    from softleg_control.ros.recorder_node import NODE_NAME as RECORDER
    from softleg_control.ros.recorder_node import Recorder
    from softleg_control.topics import COMMANDS

    path = tmp_path / 'bag'
    recorder = Recorder(context=ros_context, parameter_overrides=[
        Parameter('output', value=str(path)), Parameter('visuals', value=False),
        Parameter('allow_multiple_publishers', value=allow)])
    simulator = ClockPeer(ros_context, 'fake_simulator', RECORDER)
    intruder = ClockPeer(ros_context, 'intruder', RECORDER)
    commands = simulator.create_publisher(Float64MultiArray, COMMANDS, 10)
    executor = SingleThreadedExecutor(context=ros_context)
    nodes = [recorder, simulator, intruder]
    for n in nodes:
        executor.add_node(n)
    try:
        wait_for_matching(executor, [simulator.publisher, intruder.publisher, commands],
                          TIMEOUT)
        for k in range(100):   # the simulator's 100 steps: its counter ahead of the intruder's
            simulator.publish(10 * S + k * MS)
        assert spin_until(executor, lambda: recorder.counts['/clock'] == 100, TIMEOUT)
        for k in range(3):
            intruder.publish(500 * S + k * MS)
        assert spin_until(executor, lambda: recorder.counts['/clock'] == 103, TIMEOUT)
        # published after every clock: timed by the newest one followed (10.099 s), or,
        # allowed, by the intruder's (500.002 s)
        commands.publish(Float64MultiArray(data=[0.01, -0.01]))
        assert spin_until(executor, lambda: recorder.counts[COMMANDS] == 1, TIMEOUT)
        # ERROR while foreign clocks come (and 1 s after the last): the intruder repeats its
        # last clock until the 1 Hz report is out (a loaded machine's late timer missed the hold)
        deliver(executor, intruder, 500 * S + 2 * MS, lambda: any(
            s.level == DiagnosticStatus.ERROR for s in simulator.diagnostics))
        status = next(s for s in simulator.diagnostics if s.level == DiagnosticStatus.ERROR)
        assert '2 sources on /clock' in status.message, status.message
        assert '/fake_simulator (gid ' in status.message and '/intruder (gid ' in status.message
        assert int(dict((v.key, v.value) for v in status.values)['foreign_clocks']) >= 3
        # the intruder gone: OK once its report's hold (1 s) is over
        executor.remove_node(intruder)
        intruder.destroy_node()
        nodes.remove(intruder)
        assert spin_until(executor, lambda: any(s.level == DiagnosticStatus.OK
                                                for s in simulator.diagnostics), TIMEOUT)
        assert simulator.diagnostics[-1].message == 'one source on /clock again'
    finally:
        for n in nodes:
            executor.remove_node(n)
            n.destroy_node()   # the recorder's closes the bag
    with AnyReader([path]) as reader:
        (command,) = [t for c, t, _ in reader.messages() if c.topic == COMMANDS]
        clocks = sorted(t for c, t, _ in reader.messages() if c.topic == '/clock')
    assert command == (500 * S + 2 * MS if allow else 10 * S + 99 * MS)
    assert sorted(set(clocks))[-3:] == [500 * S + k * MS for k in range(3)]   # recorded either way
    with pytest.raises(RecordingError, match='/clock came from 2 sources'):
        check_sources(path)
