"""The recorder node on a full disk: ERROR on /diagnostics, exit status 1, the chunks kept.

The disk fills up by ``RLIMIT_FSIZE`` on the recorder's process (SIGXFSZ ignored: a write past
the limit fails with EFBIG, as one on a full disk fails with ENOSPC). Its DDS transport is UDP
alone, so the limit meets the bag only (Fast DDS's shared-memory segments are files too).
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from ros_helpers import spin_until, wait_for_matching

from softleg_control.bags.recording import recover

pytestmark = pytest.mark.ros

RECORDER = str(Path(sys.executable).parent / 'softleg-record')

LIMIT = 2_000_000
"""The recorder's largest file [bytes]: its bag cannot grow past it."""


def _limited() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (LIMIT, LIMIT))


def test_a_recorder_that_cannot_write_reports_error_and_exits_1(ros_context, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from softleg_control.bags.recording import COMMANDS

    path = tmp_path / 'run'
    env = dict(os.environ, FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    process = subprocess.Popen(
        [RECORDER, '--ros-args', '-p', f'output:={path}', '-p', 'visuals:=false',
         '-p', 'flush_period:=0.1'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, env=env, preexec_fn=_limited)
    node = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    errors = []
    try:
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        publisher = node.create_publisher(Float64MultiArray, COMMANDS, qos)
        node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda msg: errors.extend(s for s in msg.status if s.level == DiagnosticStatus.ERROR
                                      and s.name == 'softleg_recorder'), 10)
        wait_for_matching(executor, [publisher], timeout=60.0)
        # 80 kB a message: 25 fill the 2 MB the bag may hold; the 200 published are 16 MB
        message = Float64MultiArray(data=[0.5] * 10_000)
        for _ in range(200):
            if process.poll() is not None or errors:
                break
            publisher.publish(message)
            executor.spin_once(timeout_sec=0.02)
        assert spin_until(executor, lambda: bool(errors), timeout=60.0), process.poll()
        assert process.wait(timeout=60) == 1
        output = process.communicate(timeout=30)[0]
    finally:
        if process.poll() is None:
            process.kill()
        executor.remove_node(node)
        node.destroy_node()
    (status,) = {(s.message, s.hardware_id) for s in errors}
    text = status[0]
    assert text.startswith('recording stopped: cannot write') and str(path) in text
    assert 'File too large' in text and 'free' in text
    assert 'Traceback' not in output
    assert [line for line in output.splitlines() if '[ERROR]' in line] == [
        line for line in output.splitlines() if 'recording stopped' in line]
    assert not (path / 'metadata.yaml').exists()
    counts = recover(path, tmp_path / 'recovered')   # every chunk that reached the disk
    assert 5 <= counts[COMMANDS] <= LIMIT // 80_000
