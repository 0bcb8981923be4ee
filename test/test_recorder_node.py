"""The recorder node with real rclpy: no message lost, clean close on signals, kills.

The publishing tests run at two paces: ``blocks`` (``make test``) publishes :data:`BLOCK` samples
at once and waits until the recorder holds them before the next block, so a loaded machine makes
the run slower, never lossy; ``1khz`` (marker ``realtime``) publishes one sample per millisecond
of wall time, where the recorder must keep up.
"""

from __future__ import annotations

import io
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader
from ros_helpers import spin_until, wait_for_matching
from rosbags.highlevel import AnyReader

from softleg_control.bags.codec import jazzy_typestore
from softleg_control.bags.recording import DEFAULT_TOPICS, recover
from softleg_control.description.urdf import Transform
from softleg_control.errors import RecordingError
from softleg_control.topics import SOURCES

pytestmark = pytest.mark.ros

RECORDER = str(Path(sys.executable).parent / 'softleg-record')
STORE = jazzy_typestore()
BLOCK = 100
"""Samples published before the recorder must hold them (pace ``blocks``): far below the
publishers' and the recorder's history of 1000 messages, none can be overwritten unread."""
TIMEOUT = 120.0
"""[s] wall clock, a guard only: the longest wait for the recorder to catch up on a busy machine.
"""
PACES = ['blocks', pytest.param('1khz', marks=pytest.mark.realtime)]


# Sample i is stamped i ms + 123.457 us: neither whole milliseconds nor whole microseconds, so
# a recorder that rounded or truncated stamps to either fails the stamp checks below.
SUB_MS_NS = 123_457


def stamp_ns(i: int) -> int:
    return i * 1_000_000 + SUB_MS_NS


def joint_state(i: int):
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns(i), 1_000_000_000)
    msg.name = ['joint1', 'joint2']
    msg.position = [0.001 * i, -0.5]
    msg.velocity = [float(i), 0.0]
    msg.effort = [0.0, 0.0]
    return msg


def publish_paced(publisher, make, n: int, pace: str, held, executor=None) -> None:
    """Publish ``make(i)`` for i < n on ``publisher`` at ``pace`` (spinning ``executor``).

    ``1khz``: one sample per millisecond of wall time; with a recorder in this process, spinning
    between messages plays the recorder's own process: it must keep up, or its queue of
    ``qos_depth`` messages overflows. ``blocks``: :data:`BLOCK` samples at once, then wait until
    ``held()``, the samples the recorder holds, reaches them (no wall-clock demand).
    """
    start = time.monotonic()
    for i in range(n):
        publisher.publish(make(i))
        if pace == 'blocks':
            if (i + 1) % BLOCK == 0 or i + 1 == n:
                wait_until(lambda i=i: held() > i, executor)
            continue
        deadline = start + (i + 1) * 1e-3
        while (delay := deadline - time.monotonic()) > 0:
            if executor is None:
                time.sleep(delay)
            else:
                executor.spin_once(timeout_sec=delay)


def wait_until(condition, executor=None) -> None:
    """Spin ``executor`` (or sleep) until ``condition()``; fails after :data:`TIMEOUT`."""
    if executor is not None:
        assert spin_until(executor, condition, TIMEOUT), 'the recorder did not catch up'
        return
    deadline = time.monotonic() + TIMEOUT
    while not condition():
        assert time.monotonic() < deadline, 'the recorder did not catch up'
        time.sleep(0.05)


def bag_counts(path: Path) -> tuple[dict[str, int], dict[str, int]]:
    """(counts in metadata.yaml, counts read back with AnyReader) per topic with messages.

    The recorder's source records (``/softleg/sources``, one per publisher of each topic:
    ``test_input_sources.py``) are left out.
    """
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    meta = {e['topic_metadata']['name']: e['message_count']
            for e in info['topics_with_message_count']
            if e['message_count'] and e['topic_metadata']['name'] != SOURCES}
    read: dict[str, int] = {}
    with AnyReader([path], default_typestore=STORE) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            if connection.topic != SOURCES:
                read[connection.topic] = read.get(connection.topic, 0) + 1
    return meta, read


def visual_counts(n: int) -> dict[str, int]:
    """What the recorder computes from n joint states stamped 1 ms apart.

    The description once, ``/tf`` at the first state and then every ``TF_PERIOD_NS``.
    """
    from softleg_control.bags.visuals import TF_PERIOD_NS

    return {'/robot_description': 1, '/tf': -(-n * 1_000_000 // TF_PERIOD_NS)}


@pytest.mark.parametrize('pace', PACES)
def test_records_every_message_of_a_1khz_run(ros_context, tmp_path, pace):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from softleg_control.ros.recorder_node import Recorder

    path = tmp_path / 'run'
    recorder = Recorder(context=ros_context, parameter_overrides=[
        Parameter('output', value=str(path))])
    source = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    executor.add_node(source)
    try:
        joints = source.create_publisher(JointState, '/joint_states', 1000)
        clock = source.create_publisher(Clock, '/clock', 1000)
        wait_for_matching(executor, [joints, clock], timeout=TIMEOUT)

        def both(i):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns(i), 1_000_000_000)
            clock.publish(msg)
            return joint_state(i)

        n = 2000  # 2 s at 1 kHz on each of two topics
        publish_paced(joints, both, n, pace, lambda: min(recorder.counts['/joint_states'],
                                                         recorder.counts['/clock']), executor)
        assert spin_until(executor, lambda: recorder.counts['/joint_states'] == n
                          and recorder.counts['/clock'] == n, timeout=TIMEOUT), recorder.counts
        executor.spin_once(timeout_sec=0.2)  # nothing beyond n may arrive
    finally:
        executor.remove_node(recorder)
        recorder.destroy_node()  # closes the bag
        source.destroy_node()
    meta, read = bag_counts(path)
    assert meta == read == {'/joint_states': n, '/clock': n} | visual_counts(n)
    with AnyReader([path], default_typestore=STORE) as reader:
        stamps = [t for c, t, _ in reader.messages() if c.topic == '/joint_states']
    # in order, none twice: bag time = stamp, to the nanosecond
    assert stamps == [stamp_ns(i) for i in range(n)]


def quadruped_pose(i: int) -> tuple[tuple[float, float, float], list[float]]:
    """Body pose ``(x, z, psi)`` [m, m, rad] and spring angles ``y`` [rad] of sample i.

    Each leg's links at absolute angles ``x1 = 0.4 + 0.02 k``, ``x2 = -0.4 - 0.01 k`` (leg
    ``k``, knee bent by ``x1 - x2 > 0``) swaying by 0.05 rad; ``y = x + psi``.
    """
    q = (0.002 * i, 0.55 + 0.01 * math.sin(0.07 * i), 0.05 * math.sin(2 * math.pi * i / 100))
    wobble = 0.05 * math.sin(0.03 * i)
    y = []
    for k in range(4):
        y += [0.4 + 0.02 * k + wobble + q[2], -0.4 - 0.01 * k + wobble + q[2]]
    return q, y


@pytest.mark.parametrize('pace', PACES)
def test_writes_the_quadruped_description_and_tf_from_odometry(ros_context, tmp_path, pace):
    # a quadruped run's recorder: /tf pairs each joint state with the /body/odometry of its
    # stamp, whichever arrives first; every frame is where the URDF's forward kinematics
    # (yourdfpy) and the model's geometry put it
    import yourdfpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from softleg_control.description.quadruped import (
        JOINT_NAMES,
        quadruped_joint_angles,
        quadruped_urdf,
    )
    from softleg_control.models.quadruped import LEG_NAMES, LEG_SIDES, QuadrupedParameters
    from softleg_control.ros.recorder_node import Recorder

    path = tmp_path / 'run'
    topics = ['/joint_states', '/body/odometry']
    recorder = Recorder(context=ros_context, parameter_overrides=[
        Parameter('output', value=str(path)), Parameter('robot', value='quadruped'),
        Parameter('topics', value=topics)])
    source = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    executor.add_node(source)
    n = 500
    try:
        joints = source.create_publisher(JointState, '/joint_states', 1000)
        odometry = source.create_publisher(Odometry, '/body/odometry', 1000)
        wait_for_matching(executor, [joints, odometry], timeout=TIMEOUT)

        def both(i):
            q, y = quadruped_pose(i)
            js = JointState(name=list(JOINT_NAMES), position=y)
            odo = Odometry()
            for msg in (js, odo):
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns(i),
                                                                        1_000_000_000)
            odo.header.frame_id, odo.child_frame_id = 'odom', 'base_link'
            odo.pose.pose.position.x, odo.pose.pose.position.z = q[0], q[1]
            odo.pose.pose.orientation.y = -math.sin(q[2] / 2)
            odo.pose.pose.orientation.w = math.cos(q[2] / 2)
            first, second = (odo, js) if i % 2 else (js, odo)
            (odometry if first is odo else joints).publish(first)
            return second

        class Either:   # publish_paced's publisher: the second message of sample i
            @staticmethod
            def publish(msg):
                (odometry if isinstance(msg, Odometry) else joints).publish(msg)

        publish_paced(Either, both, n, pace, lambda: min(recorder.counts['/joint_states'],
                                                         recorder.counts['/body/odometry']),
                      executor)
        assert spin_until(executor, lambda: recorder.counts['/joint_states'] == n
                          and recorder.counts['/body/odometry'] == n, timeout=TIMEOUT), \
            recorder.counts
    finally:
        executor.remove_node(recorder)
        recorder.destroy_node()
        source.destroy_node()
    meta, read = bag_counts(path)
    assert meta == read == {'/joint_states': n, '/body/odometry': n} | visual_counts(n)
    with AnyReader([path], default_typestore=STORE) as reader:
        messages = [(c.topic, t, reader.deserialize(raw, c.msgtype))
                    for c, t, raw in reader.messages()]
    body = QuadrupedParameters()
    (urdf,) = [m.data for topic, _, m in messages if topic == '/robot_description']
    assert urdf == quadruped_urdf(body)
    robot = yourdfpy.URDF.load(io.StringIO(urdf))
    tfs = [(t, m) for topic, t, m in messages if topic == '/tf']
    assert [t for t, _ in tfs] == [stamp_ns(i) for i in range(0, n, 10)]
    b, a = body.leg.link_length, body.hip_offset
    for t, msg in tfs:
        q, y = quadruped_pose((t - SUB_MS_NS) // 1_000_000)
        chain = {'odom': np.eye(4)}
        for stamped in msg.transforms:
            assert stamped.header.stamp.sec * 1_000_000_000 + stamped.header.stamp.nanosec == t
            tr, r = stamped.transform.translation, stamped.transform.rotation
            parent, child = stamped.header.frame_id, stamped.child_frame_id
            chain[child] = chain[parent] @ Transform(parent, child, (tr.x, tr.y, tr.z),
                                                     (r.x, r.y, r.z, r.w)).matrix()
        assert set(chain) == set(robot.link_map)   # every link moved by /tf
        robot.update_cfg(quadruped_joint_angles(q, y))
        for link, pose in chain.items():
            np.testing.assert_allclose(pose, robot.get_transform(link, 'odom'), rtol=0,
                                       atol=1e-9, err_msg=link)
        # the model's geometry (docs/MODEL.md sec. 9): base_link at (x, 0, z) pitched by psi
        # (R_y(-psi)); hip k at s_k a along the body axis; the foot b (sin x1 + sin x2, 0,
        # cos x1 + cos x2) below it, x = y - psi the links' absolute angles
        x, z, psi = q
        np.testing.assert_allclose(chain['base_link'][:3, 3], [x, 0.0, z], rtol=0, atol=1e-12)
        for k, leg in enumerate(LEG_NAMES):
            hip = np.array([x + LEG_SIDES[k] * a * math.cos(psi), 0.0,
                            z + LEG_SIDES[k] * a * math.sin(psi)])
            x1, x2 = y[2 * k] - psi, y[2 * k + 1] - psi
            foot = hip - b * np.array([math.sin(x1) + math.sin(x2), 0.0,
                                       math.cos(x1) + math.cos(x2)])
            got = chain[f'{leg}_foot'][:3, 3]
            np.testing.assert_allclose(got[[0, 2]], foot[[0, 2]], rtol=0, atol=1e-9,
                                       err_msg=leg)


def test_a_quadruped_recorder_without_odometry_is_refused(ros_context, tmp_path):
    from rclpy.parameter import Parameter

    from softleg_control.ros.recorder_node import Recorder

    with pytest.raises(RecordingError, match='needs its body pose: add /body/odometry to topics'):
        Recorder(context=ros_context, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'run')),
            Parameter('robot', value='quadruped')])
    assert not (tmp_path / 'run').exists()  # refused before the bag is created


def test_the_recorder_spin_keeps_nothing_per_callback(ros_context):
    # The recorder's spin (node_main.spin_single) once called rclpy's
    # spin_until_future_complete, which adds a done callback to the run-long future at every
    # callback it runs: 250 B per callback here, +222 MB in a 10-minute soak at 1 kHz. Python
    # memory over 1000 callbacks of a fast timer: 64 B measured (the old spin: 250 000 B).
    import tracemalloc

    from rclpy.node import Node
    from rclpy.task import Future

    from softleg_control.ros.node_main import spin_single

    node = Node('ticker', context=ros_context)
    until = Future()
    traced = []

    def tick():
        traced.append(tracemalloc.get_traced_memory()[0] if len(traced) in (200, 1200) else 0)
        if len(traced) > 1200:
            until.set_result(None)

    node.create_timer(0.0001, tick)
    tracemalloc.start()
    try:
        spin_single(node, until)
    finally:
        tracemalloc.stop()
        node.destroy_node()
    assert traced[1200] - traced[200] < 10_000, traced[1200] - traced[200]


def test_refuses_an_existing_output(ros_context, tmp_path):
    from rclpy.parameter import Parameter

    from softleg_control.ros.recorder_node import Recorder

    with pytest.raises(RecordingError, match='exists already'):
        Recorder(context=ros_context, parameter_overrides=[
            Parameter('output', value=str(tmp_path))])
    out = subprocess.run([RECORDER, '--ros-args', '-p', f'output:={tmp_path}'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1
    assert 'exists already' in out.stderr


def test_unstamped_messages_without_clock_get_the_node_clock_when_taken(ros_context, tmp_path):
    # Without /clock among the topics an unstamped message (a command) is logged at the node
    # clock (wall time here, no use_sim_time) when the recorder takes it: after its publication,
    # before the recorder's count shows it (the drain records then counts), in order.
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64MultiArray

    from softleg_control.bags.recording import COMMANDS
    from softleg_control.ros.recorder_node import Recorder

    path = tmp_path / 'run'
    recorder = Recorder(context=ros_context, parameter_overrides=[
        Parameter('output', value=str(path)), Parameter('topics', value=[COMMANDS])])
    source = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    executor.add_node(source)
    try:
        commands = source.create_publisher(Float64MultiArray, COMMANDS, 10)
        wait_for_matching(executor, [commands], timeout=TIMEOUT)
        published = time.time_ns()
        for i in range(3):
            commands.publish(Float64MultiArray(data=[0.01 * i]))
        assert spin_until(executor, lambda: recorder.counts[COMMANDS] == 3, timeout=TIMEOUT)
        counted = time.time_ns()
    finally:
        recorder.destroy_node()
        source.destroy_node()
    with AnyReader([path], default_typestore=STORE) as reader:
        times = [t for c, t, _ in reader.messages() if c.topic == COMMANDS]
    assert len(times) == 3 and times == sorted(times)
    assert published <= times[0] and times[-1] <= counted


def test_subscribes_to_other_topics_once_they_appear(ros_context, tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_msgs.msg import String

    from softleg_control.ros.recorder_node import Recorder

    path = tmp_path / 'run'
    recorder = Recorder(context=ros_context, parameter_overrides=[
        Parameter('output', value=str(path)), Parameter('topics', value=['/notes']),
        Parameter('discovery_period', value=0.05)])
    source = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    executor.add_node(source)
    try:
        assert recorder.pending_topics == ['/notes']  # unknown type: not subscribed yet
        notes = source.create_publisher(String, '/notes', 10)
        assert spin_until(executor, lambda: not recorder.pending_topics, timeout=TIMEOUT)
        wait_for_matching(executor, [notes], timeout=TIMEOUT)
        for text in ('one', 'two', 'three'):
            notes.publish(String(data=text))
        assert spin_until(executor, lambda: recorder.counts['/notes'] == 3, timeout=TIMEOUT)
    finally:
        recorder.destroy_node()
        source.destroy_node()
    with AnyReader([path], default_typestore=STORE) as reader:
        texts = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()
                 if c.topic == '/notes']
        assert reader.topics['/notes'].msgtype == 'std_msgs/msg/String'
    assert texts == ['one', 'two', 'three']


def test_records_best_effort_publishers_of_known_and_discovered_topics(ros_context, tmp_path):
    """A best-effort publisher (a driver's sensor-data QoS) is recorded, not silently missed.

    A reliable subscription cannot match a best-effort publisher (DDS's request-offer rule):
    before, the bag held none of its messages. ``/joint_states`` is subscribed reliable at
    start-up and a reliable publisher's samples come first; then a best-effort publisher
    appears: the recorder subscribes it again best effort, keeping the first samples.
    ``/notes`` is discovered with a best-effort publisher only: subscribed best effort at once.
    """
    from rcl_interfaces.msg import Log
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from softleg_control.ros.recorder_node import Recorder

    path = tmp_path / 'run'
    recorder = Recorder(context=ros_context, parameter_overrides=[
        Parameter('output', value=str(path)),
        Parameter('topics', value=['/joint_states', '/notes']),
        Parameter('discovery_period', value=0.05)])
    source = Node('driver', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    executor.add_node(source)
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    logs = []
    source.create_subscription(
        Log, '/rosout', lambda m: logs.append(m.msg) if m.name == 'softleg_recorder' else None,
        QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    try:
        reliable = source.create_publisher(JointState, '/joint_states', 10)
        wait_for_matching(executor, [reliable], timeout=TIMEOUT)
        for i in range(3):
            reliable.publish(joint_state(i))
        assert spin_until(executor, lambda: recorder.counts['/joint_states'] == 3,
                          timeout=TIMEOUT)
        joints = source.create_publisher(JointState, '/joint_states', best_effort)
        notes = source.create_publisher(String, '/notes', best_effort)
        assert spin_until(executor, lambda: not recorder.pending_topics, timeout=TIMEOUT)
        wait_for_matching(executor, [joints, notes], timeout=TIMEOUT)
        for i in range(3, 6):
            joints.publish(joint_state(i))
        for text in ('one', 'two'):
            notes.publish(String(data=text))
        assert spin_until(executor, lambda: recorder.counts['/joint_states'] == 6
                          and recorder.counts['/notes'] == 2, timeout=TIMEOUT)
        for topic in ('/joint_states', '/notes'):   # said once each, naming the publisher
            assert spin_until(executor, lambda topic=topic: sum(
                f"'{topic}' taken best effort: their publisher /driver " in text
                for text in logs) == 1, timeout=TIMEOUT), logs
    finally:
        recorder.destroy_node()
        source.destroy_node()
    with AnyReader([path], default_typestore=STORE) as reader:
        messages = [(c.topic, reader.deserialize(raw, c.msgtype)) for c, _, raw in
                    reader.messages() if c.topic in ('/joint_states', '/notes')]
    stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
              for topic, m in messages if topic == '/joint_states']
    assert stamps == [stamp_ns(i) for i in range(6)]
    assert [m.data for topic, m in messages if topic == '/notes'] == ['one', 'two']


def start_recorder(path: Path, *params: str) -> subprocess.Popen:
    args = [RECORDER, '--ros-args', '-p', f'output:={path}']
    for param in params:
        args += ['-p', param]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def flushed(mcap: Path) -> dict[str, list[int]]:
    """Log times per topic of the messages on disk in a recorder's .mcap (open or killed)."""
    stamps: dict[str, list[int]] = {}
    if not mcap.exists():
        return stamps
    with mcap.open('rb') as stream:
        try:
            for _, channel, message in NonSeekingReader(stream).iter_messages(
                    log_time_order=False):
                stamps.setdefault(channel.topic, []).append(message.log_time)
        except McapError:
            pass  # no summary yet: the file ends after the last flushed chunk (or inside one)
    return stamps


def flushed_stamps(mcap: Path) -> list[int]:
    """Log times of the joint states on disk in a recorder's .mcap (open or killed)."""
    return flushed(mcap).get('/joint_states', [])


def flushed_samples(mcap: Path, topics=('/joint_states',)) -> int:
    """Samples on disk: the fewest messages of any of ``topics`` in the recorder's .mcap."""
    stamps = flushed(mcap)
    return min(len(stamps.get(topic, ())) for topic in topics)


def wait_until_flushed(mcap: Path, n: int) -> None:
    """Wait until the subprocess has written n joint states to disk (a loaded machine lags)."""
    wait_until(lambda: len(flushed_stamps(mcap)) >= n)


def publish_to_subprocess(ros_context, n: int, pace: str, mcap: Path) -> None:
    """Wait for the recorder subprocess to match, publish n joint states at ``pace``.

    The recorder writes them to ``mcap``, which the pace ``blocks`` reads back.
    """
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    source = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(source)
    try:
        joints = source.create_publisher(JointState, '/joint_states', 1000)
        wait_for_matching(executor, [joints], timeout=TIMEOUT)
        publish_paced(joints, joint_state, n, pace, lambda: flushed_samples(mcap))
        spin_until(executor, lambda: False, timeout=0.2)  # the reliable writer resends if need be
    finally:
        source.destroy_node()


@pytest.mark.parametrize('pace', PACES)
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_console_script_closes_the_bag_on_a_signal(ros_context, tmp_path, signum, pace):
    path = tmp_path / 'run'
    process = start_recorder(path, 'flush_period:=0.1')
    try:
        n = 1000
        publish_to_subprocess(ros_context, n, pace, path / 'run.mcap')
        wait_until_flushed(path / 'run.mcap', n)  # all received: what the signal must keep
        process.send_signal(signum)
        output, _ = process.communicate(timeout=TIMEOUT)
    finally:
        process.kill()
    assert process.returncode == 0, output
    meta, read = bag_counts(path)
    # published = recorded = in metadata
    assert meta == read == {'/joint_states': n} | visual_counts(n)


@pytest.mark.parametrize('pace', PACES)
def test_a_killed_recording_leaves_a_readable_mcap(ros_context, tmp_path, pace):
    path = tmp_path / 'run'
    process = start_recorder(path, 'flush_period:=0.1')
    try:
        n = 500
        publish_to_subprocess(ros_context, n, pace, path / 'run.mcap')
        wait_until_flushed(path / 'run.mcap', n)  # a flush after the last message
        process.send_signal(signal.SIGKILL)
        process.communicate(timeout=TIMEOUT)
    finally:
        process.kill()
    assert not (path / 'metadata.yaml').exists()  # no clean close
    with (path / 'run.mcap').open('rb') as stream, pytest.raises(EndOfFile):
        for _ in NonSeekingReader(stream).iter_messages(log_time_order=False):
            pass  # the killed file has no summary and no footer
    assert flushed_stamps(path / 'run.mcap') == [stamp_ns(i) for i in range(n)]
    # with the record of the one publisher (test_input_sources.py), and the topics subscribed
    # at start-up that got no message
    assert recover(path, tmp_path / 'recovered') == dict.fromkeys(DEFAULT_TOPICS, 0) | {
        '/joint_states': n, SOURCES: 1} | visual_counts(n)
    out = subprocess.run([RECORDER, '--recover', str(path), str(tmp_path / 'again')],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    meta, read = bag_counts(tmp_path / 'again')
    assert meta == read == {'/joint_states': n} | visual_counts(n)


@pytest.mark.parametrize('pace', PACES)
def test_records_every_message_of_three_1khz_topics_across_processes(ros_context, tmp_path,
                                                                     pace):
    # "1 kHz, no loss" across processes on several topics: the recorder subprocess (its own
    # executor, its own DDS participant) takes the joint states, the clock and the commands,
    # 2000 of each at 1 kHz (6000 messages in 2 s); a SIGINT then closes the bag
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from softleg_control.bags.recording import COMMANDS

    path = tmp_path / 'run'
    process = start_recorder(path, 'flush_period:=0.1')
    source = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(source)
    n = 2000
    try:
        joints = source.create_publisher(JointState, '/joint_states', 1000)
        clock = source.create_publisher(Clock, '/clock', 1000)
        commands = source.create_publisher(Float64MultiArray, COMMANDS, 1000)
        wait_for_matching(executor, [joints, clock, commands], timeout=TIMEOUT)

        def three(i):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns(i), 1_000_000_000)
            clock.publish(msg)
            commands.publish(Float64MultiArray(data=[0.01 * i, -0.01 * i]))
            return joint_state(i)

        publish_paced(joints, three, n, pace,
                      lambda: flushed_samples(path / 'run.mcap', ('/joint_states', '/clock',
                                                                  COMMANDS)))
        spin_until(executor, lambda: False, timeout=0.2)  # the reliable writers resend if need be
        wait_until_flushed(path / 'run.mcap', n)
        process.send_signal(signal.SIGINT)
        output, _ = process.communicate(timeout=TIMEOUT)
    finally:
        process.kill()
        source.destroy_node()
    assert process.returncode == 0, output
    meta, read = bag_counts(path)
    assert meta == read == {'/joint_states': n, '/clock': n, COMMANDS: n} | visual_counts(n)
    with AnyReader([path], default_typestore=STORE) as reader:
        stamps: dict[str, list[int]] = {}
        data = []
        for connection, t_ns, raw in reader.messages():
            stamps.setdefault(connection.topic, []).append(t_ns)
            if connection.topic == COMMANDS:
                data.append(list(reader.deserialize(raw, connection.msgtype).data))
    # stamped topics: bag time = header stamp to the nanosecond, in order, none twice
    assert stamps['/joint_states'] == stamps['/clock'] == [stamp_ns(i) for i in range(n)]
    # the commands (no stamp) all there, in publication order; bag time = the simulated time of
    # the newest /clock published before: command i is published right after clock i, before
    # clock i + 1 (by the publisher's clock), so it is stamp i, to the nanosecond, whatever the
    # order or delay in which DDS delivers the two topics (a resent sample included)
    assert data == [[0.01 * i, -0.01 * i] for i in range(n)]
    assert stamps[COMMANDS] == [stamp_ns(i) for i in range(n)]
