"""One source per input: the tracker's attribution, and the nodes ignoring a second publisher.

Issue 22 item 4: a second publisher of joint states (controller) or of commands (simulator)
is reported ERROR on ``/diagnostics``, naming the publishers, and its messages ignored unless
``allow_multiple_publishers``.
"""

from __future__ import annotations

import json

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import spin_until, wait_for_matching
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from softleg_control.ros.controller_node import NODE_NAME, ControllerNode
from softleg_control.sources import SourceTracker
from softleg_sim.ros.simulator_node import COMPLETE, SimulatorNode

MS = 1_000_000   # [ns]
COMMANDS = '/motor_displacement_controller/commands'
TIMEOUT = 20.0   # [s] generous: the machine is shared


# ------------------------------------------------------------------ the pure tracker


@pytest.mark.unit
def test_two_interleaved_counters_are_two_sources_and_the_first_is_followed():
    tracker = SourceTracker(timeout_ns=100 * MS)
    # publisher A at 1 kHz from number 500 on; B starts (its counter at 1) at t = 5 ms, 2 kHz
    accepted = [tracker.accept(500 + k, k * MS) for k in range(5)]
    t = 5 * MS
    for k in range(10):
        accepted.append(tracker.accept(1 + k, t))             # B: below A's numbers
        if k % 2:
            accepted.append(tracker.accept(505 + k // 2, t))  # A goes on
        t += MS // 2
    assert tracker.count == tracker.concurrent == 2
    assert accepted.count(True) == 5 + 5 and tracker.foreign == 10
    assert tracker.followed.index == 1 and tracker.followed.messages == 10
    assert tracker.last_foreign_ns == 5 * MS + 9 * (MS // 2)


@pytest.mark.unit
def test_a_restarted_publisher_is_followed_once_the_old_one_is_silent_for_the_timeout():
    tracker = SourceTracker(timeout_ns=100 * MS)
    assert all(tracker.accept(1000 + k, k * MS) for k in range(3))   # last at 2 ms
    # the new process numbers from 1 again: foreign while the old one may still speak ...
    assert not tracker.accept(1, 50 * MS)
    # ... followed once the old one is silent for more than 100 ms (2 + 100 < 103)
    assert tracker.accept(2, 103 * MS)
    assert tracker.followed.index == 2 and tracker.foreign == 1
    # gaps in one publisher's numbers (a subscription keeping the last 1) stay one source
    assert tracker.accept(9, 104 * MS) and tracker.accept(30, 105 * MS)
    assert tracker.count == 2


@pytest.mark.unit
def test_a_paused_publisher_is_the_same_source_when_it_resumes():
    tracker = SourceTracker(timeout_ns=100 * MS)
    assert tracker.accept(40, 0) and tracker.accept(41, MS)
    # silent 1 s, then on with its counter: revived, still followed, no new source
    assert tracker.accept(42, 1001 * MS)
    assert tracker.count == 1 and tracker.followed.messages == 3 and not tracker.silent
    # a restarted one (from 1) after another silence is new; the old one stays silent
    assert tracker.accept(1, 2002 * MS)
    assert tracker.count == 2 and [s.index for s in tracker.silent] == [1]


@pytest.mark.unit
def test_the_timeout_must_be_positive():
    with pytest.raises(ValueError, match='timeout_ns must be > 0, got 0'):
        SourceTracker(0)


# ------------------------------------------------------------------ the nodes


class Peer(Node):
    """A node publishing ``msgtype`` on ``topic``, recording ``/diagnostics`` of ``watched``."""

    def __init__(self, context, name, topic, msgtype, watched):
        super().__init__(name, context=context)
        self.publisher = self.create_publisher(msgtype, topic, 10)
        self.diagnostics: list[DiagnosticStatus] = []
        self.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: self.diagnostics.extend(s for s in m.status if s.name == watched), 10)


def joint_state(t_ns: int, x1: float, x2: float) -> JointState:
    msg = JointState(name=['joint1', 'joint2'], position=[x1, x2])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


@pytest.mark.ros
@pytest.mark.parametrize(('allow', 'executor_class'), [
    (False, SingleThreadedExecutor), (True, SingleThreadedExecutor),
    (False, EventsExecutor)])   # the executor of softleg-controller (spin_events)
def test_the_controller_ignores_a_second_publisher_of_joint_states(ros_context, allow,
                                                                    executor_class):
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('state_timeout', value=30.0),
        Parameter('allow_multiple_publishers', value=allow)])
    simulator = Peer(ros_context, 'fake_simulator', '/joint_states', JointState, NODE_NAME)
    intruder = Peer(ros_context, 'intruder', '/joint_states', JointState, NODE_NAME)
    commands = []
    simulator.create_subscription(Float64MultiArray, COMMANDS,
                                  lambda m: commands.append(tuple(m.data)), 10)
    executor = executor_class(context=ros_context)
    for n in (node, simulator, intruder):
        executor.add_node(n)
    try:
        wait_for_matching(executor, [simulator.publisher, intruder.publisher], TIMEOUT)
        x1, x2 = node.controller.model.polar_to_joint(0.05, 0.65)
        for k in range(5):   # the simulator's states, each answered
            simulator.publisher.publish(joint_state(k * MS, x1, x2))
            assert spin_until(executor, lambda k=k: len(commands) == k + 1, TIMEOUT)
        # the intruder's 3 states, one at a time (the subscription keeps the last 1)
        for k in range(3):
            intruder.publisher.publish(joint_state((900 + k) * MS, x1, x2))
            assert spin_until(executor, lambda k=k: node.input_source.tracker.foreign == k + 1,
                              TIMEOUT)
        simulator.publisher.publish(joint_state(5 * MS, x1, x2))
        answered = 6 + 3 * allow   # ignored: 6 states of the simulator; allowed: all 9
        assert spin_until(executor, lambda: len(commands) == answered, TIMEOUT)
        spin_until(executor, lambda: False, 0.2)
        assert len(commands) == answered
        assert node.statistics.states == answered
        # /diagnostics (1 Hz) says ERROR, naming both publishers
        assert spin_until(executor, lambda: any(s.level == DiagnosticStatus.ERROR
                                                for s in simulator.diagnostics), TIMEOUT)
        status = next(s for s in simulator.diagnostics if s.level == DiagnosticStatus.ERROR)
        assert '2 sources on /joint_states' in status.message, status.message
        assert '/fake_simulator (gid ' in status.message and '/intruder (gid ' in status.message
        assert ('acting on all of them' if allow else 'ignoring all but the first') \
            in status.message
        assert dict((v.key, v.value) for v in status.values)['foreign_messages'] == '3'
    finally:
        for n in (node, simulator, intruder):
            executor.remove_node(n)
            n.destroy_node()


@pytest.mark.ros
def test_the_lockstep_simulator_ignores_a_second_publisher_of_commands(ros_context):
    sim = SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter('profile', value='ideal'), Parameter('rate', value=200.0),
        Parameter('duration', value=0.05), Parameter('lockstep_timeout', value=5.0)])
    controller = Peer(ros_context, 'fake_controller', COMMANDS, Float64MultiArray,
                      'softleg_simulator')
    intruder = Peer(ros_context, 'intruder', COMMANDS, Float64MultiArray, 'softleg_simulator')
    states: list[JointState] = []

    def on_state(msg: JointState) -> None:
        states.append(msg)
        controller.publisher.publish(Float64MultiArray(data=[0.02, -0.01]))
        if len(states) > 3:   # once the controller is followed: a second answer to each state
            intruder.publisher.publish(Float64MultiArray(data=[0.5, 0.5]))

    controller.create_subscription(JointState, '/joint_states', on_state, 10)
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (sim, controller, intruder):
        executor.add_node(n)
    try:
        assert spin_until(executor, sim.finished.done, 60.0), 'run did not end'
        assert sim.finished.result() == COMPLETE
        spin_until(executor, lambda: False, 0.2)   # deliver what is still in flight
        spin_until(executor, lambda: any(s.level == DiagnosticStatus.ERROR
                                         for s in controller.diagnostics), TIMEOUT)
    finally:
        for n in (sim, controller, intruder):
            executor.remove_node(n)
            n.destroy_node()
    # 0.05 s at 200 Hz: t_0 .. t_10, one step per state: an intruder's command taken for the
    # next state would have stepped twice on one state (a stamp skipped) or moved the motors
    assert [m.header.stamp.nanosec for m in states] == [k * 5 * MS for k in range(11)]
    k_stiff = sim.settings.leg.stiffness
    rest = (0.5 * sim.settings.leg.rest_knee_bend, -0.5 * sim.settings.leg.rest_knee_bend)
    for msg in states[1:]:   # effort = k (d - (x - x_rest)): the motors hold (0.02, -0.01)
        motor = [msg.effort[i] / k_stiff + msg.position[i] - rest[i] for i in range(2)]
        assert motor == pytest.approx([0.02, -0.01], abs=1e-12)
    # answers to the states 4 .. 9; the one to t_10 comes after the run ended (not counted)
    assert sim.input_source.tracker.foreign == 6
    status = next(s for s in controller.diagnostics if s.level == DiagnosticStatus.ERROR)
    assert f'2 sources on {COMMANDS}' in status.message, status.message
    assert '/fake_controller (gid ' in status.message and '/intruder (gid ' in status.message
    assert int(dict((v.key, v.value) for v in status.values)['foreign_messages']) >= 1


# ------------------------------------------------------------------ the recorder, the analysis


@pytest.mark.ros
def test_the_recorder_names_each_source_and_the_analysis_refuses_two(ros_context, tmp_path):
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader
    from std_msgs.msg import String

    from softleg_control.bags.analysis import analyze_bag, check_sources
    from softleg_control.bags.codec import jazzy_typestore
    from softleg_control.errors import RecordingError
    from softleg_control.ros.recorder_node import Recorder
    from softleg_control.topics import SOURCES

    path = tmp_path / 'mixed'
    recorder = Recorder(context=ros_context, parameter_overrides=[
        Parameter('output', value=str(path)), Parameter('visuals', value=False)])
    first = Peer(ros_context, 'first_simulator', '/joint_states', JointState, 'none')
    executor = SingleThreadedExecutor(context=ros_context)
    nodes = [recorder, first]
    for n in nodes:
        executor.add_node(n)
    try:
        wait_for_matching(executor, [first.publisher], TIMEOUT)
        for k in range(5):
            first.publisher.publish(joint_state(k * MS, 0.4, -0.3))
        assert spin_until(executor, lambda: recorder.counts['/joint_states'] == 5, TIMEOUT)
        # a second run's simulator on the same domain: the states of both interleaved
        second = Peer(ros_context, 'second_simulator', '/joint_states', JointState, 'none')
        nodes.append(second)
        executor.add_node(second)
        wait_for_matching(executor, [second.publisher], TIMEOUT)
        for k in range(5, 20):
            first.publisher.publish(joint_state(k * MS, 0.4, -0.3))
            second.publisher.publish(joint_state((k - 5) * MS, 0.4, -0.3))
        assert spin_until(executor, lambda: recorder.counts['/joint_states'] == 35, TIMEOUT)
    finally:
        for n in nodes:
            executor.remove_node(n)
            n.destroy_node()   # the recorder's closes the bag
    with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
        records = [json.loads(deserialize_message(raw, String).data)
                   for c, _, raw in reader.messages() if c.topic == SOURCES]
    # one record per publisher that sent, in order, each naming its node and GID (each was
    # the one publisher of the topic not yet attributed when its first message came)
    assert [(r['topic'], r['source'], r['number']) for r in records] == [
        ('/joint_states', 1, 1), ('/joint_states', 2, 1)]
    assert records[0]['publisher'].startswith('/first_simulator (gid ')
    assert records[1]['publisher'].startswith('/second_simulator (gid ')
    assert records[1]['publishers'] == sorted([records[0]['publisher'], records[1]['publisher']])
    with pytest.raises(RecordingError) as refused:
        analyze_bag(path)
    line = str(refused.value)
    assert '\n' not in line
    assert line.startswith(f"bag '{path}': /joint_states came from 2 sources, not one "
                           f"(publishers {records[0]['publisher']}, "
                           f"{records[1]['publisher']}): "), line
    assert line.endswith('two runs on one ROS_DOMAIN_ID; not analyzed')
    # a bag of one publisher per topic passes (and one without records: a headless run's)
    check_sources(_one_source_bag(ros_context, tmp_path / 'single'))


def _one_source_bag(context, path):
    from softleg_control.ros.recorder_node import Recorder

    recorder = Recorder(context=context, parameter_overrides=[
        Parameter('output', value=str(path)), Parameter('visuals', value=False)])
    peer = Peer(context, 'only_simulator', '/joint_states', JointState, 'none')
    executor = SingleThreadedExecutor(context=context)
    for n in (recorder, peer):
        executor.add_node(n)
    try:
        wait_for_matching(executor, [peer.publisher], TIMEOUT)
        for k in range(10):
            peer.publisher.publish(joint_state(k * MS, 0.4, -0.3))
        assert spin_until(executor, lambda: recorder.counts['/joint_states'] == 10, TIMEOUT)
    finally:
        for n in (recorder, peer):
            executor.remove_node(n)
            n.destroy_node()
    return path
