"""Controller benchmarks: the core step time and the node's joint-state -> command latency.

1. Core: ``Controller.step`` on a swing trajectory (floats, every branch of a normal step),
   timed call by call with ``perf_counter_ns``, for the massless leg and the link-mass leg
   (the general ``M(q)`` with its off-diagonal term); target <= 30 us.
2. Node latency, one process: the controller node and a peer node in one
   ``SingleThreadedExecutor``; the peer publishes a joint state and spins until the command
   arrives (ping-pong, one message in flight). Latency = command callback time - publish time.
3. Node latency, two processes: the same peer against ``softleg-controller`` started as a
   subprocess with ``config/softleg.yaml``.

Targets: p99 <= 1 ms over >= 10,000 messages. Usage: ``python bench/bench_controller.py [N]``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault('ROS_DOMAIN_ID', str(201 + os.getpid() % 30))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402
import verdict
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from timing import percentiles, step_times, swing_samples

from softleg_control.config import config_file  # noqa: E402
from softleg_control.control.controller import Controller  # noqa: E402
from softleg_control.manifold.embedding import fit_embedding  # noqa: E402
from softleg_control.models.leg import LegModel, LegParameters  # noqa: E402
from softleg_control.ros.controller_node import ControllerNode  # noqa: E402

COMMANDS = '/motor_displacement_controller/commands'


def bench_core(n: int) -> None:
    """The step on the massless leg and on the link-mass leg (full, non-diagonal M(q))."""
    for label, leg in (('massless', LegParameters()),
                       ('link masses', LegParameters(link_mass=0.15, link_inertia=0.0015))):
        model = LegModel(leg)
        times = step_times(Controller(model, fit_embedding(model, 4, 0.35)),
                           swing_samples(model, n + 1))
        print(f'core step, {label:11s}: {percentiles(times)}')


class Peer:
    """Publishes joint states and records when each command comes back."""

    def __init__(self, context):
        self.node = rclpy.create_node('controller_bench_peer', context=context)
        self.publisher = self.node.create_publisher(JointState, '/joint_states', 10)
        self.received = 0
        self.t_received = 0
        self.node.create_subscription(Float64MultiArray, COMMANDS, self._on_command, 10)
        self.msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0])

    def _on_command(self, msg):
        self.t_received = time.perf_counter_ns()
        self.received += 1

    def ping(self, executor, positions, t_ns, timeout=2.0) -> float | None:
        """Publish one joint state, spin until its command; latency [s] or None if lost."""
        msg = self.msg
        msg.position = list(positions)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        count = self.received
        start = time.perf_counter_ns()
        self.publisher.publish(msg)
        deadline = time.monotonic() + timeout
        while self.received == count and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=timeout)
        return (self.t_received - start) * 1e-9 if self.received > count else None


def run_pings(executor, peer, n: int, label: str) -> None:
    model = LegModel()
    samples = swing_samples(model, n + 200)
    # Discovery across processes is asymmetric: repeat the first (same stamp, harmless) until
    # the command path is up; the first 200 pings are a warm-up.
    deadline = time.monotonic() + 30.0
    while peer.ping(executor, samples[0], 10**9, timeout=0.5) is None:
        assert time.monotonic() < deadline, 'controller never answered'
    latencies = []
    lost = 0
    for i, positions in enumerate(samples[1:]):
        latency = peer.ping(executor, positions, 10**9 + (i + 1) * 1_000_000)
        if latency is None:
            lost += 1
        elif i >= 200:
            latencies.append(latency)
    print(f'{label}: {percentiles(np.array(latencies))}   lost {lost}')


def bench_one_process(n: int) -> None:
    context = rclpy.Context()
    rclpy.init(context=context)
    controller = ControllerNode(context=context)
    peer = Peer(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(controller)
    executor.add_node(peer.node)
    try:
        run_pings(executor, peer, n, 'node, 1 process ')
    finally:
        executor.shutdown()
        controller.destroy_node()
        peer.node.destroy_node()
        rclpy.try_shutdown(context=context)


def bench_two_processes(n: int) -> None:
    script = Path(sys.executable).with_name('softleg-controller')
    process = subprocess.Popen([str(script), '--ros-args', '--params-file', str(config_file())],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(context=context)
    peer = Peer(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(peer.node)
    try:
        run_pings(executor, peer, n, 'node, 2 processes')
    finally:
        executor.shutdown()
        peer.node.destroy_node()
        rclpy.try_shutdown(context=context)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=20)


def main(argv: list[str]) -> int:
    n = int(argv[0]) if argv else 10_000
    print(f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {os.cpu_count()} cores, '
          f'load {os.getloadavg()[0]:.2f}')
    bench_core(max(n, 20_000))
    bench_one_process(n)
    bench_two_processes(n)
    return 0


if __name__ == '__main__':
    sys.exit(verdict.run(lambda: main(sys.argv[1:])))
