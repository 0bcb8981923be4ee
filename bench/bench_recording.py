"""Time the recorder: JointState messages per second written to an MCAP bag (target >= 20 000).

1. ``BagWriter`` alone: ``TopicWriter.write`` of pre-serialized 1 kHz joint states (header
   stamp read from the CDR bytes, MCAP chunking), 200 000 messages, median of 3 runs, including
   the close (summary, ``metadata.yaml``).
2. The ``softleg_recorder`` node in this process: a publisher and the recorder in one
   ``SingleThreadedExecutor``, 20 000 joint states published in bursts of 500 with the executor
   drained in between; messages recorded per second of wall time (rclpy delivery + write).
3. ``softleg-experiment``: the headless real-time factor of one 15 s run (alpha 0.5, hardware
   profile; simulated time / wall time of the loop with its bag, median of 3; target >= 50),
   and the wall time of the full five-alpha sweep (15 s each, analysis and figures included)
   with each backend (``--skip-sweep`` leaves the ROS sweep out: it takes minutes).
4. A headless bag's fixed cost, after a first bag in the process (medians of 15): the four
   topics' ``add_topic``, the visual topics (``run_visuals``), ``close`` (summary and
   ``metadata.yaml``), and the wall time of a whole 2-step run (``--duration 0.001``; target
   <= 0.03 s).

Exit status 1 when the writer misses the target.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import verdict

from softleg_control.bags.codec import MessageEncoder
from softleg_control.bags.recording import KNOWN_TOPICS, BagWriter

TARGET = 20_000  # [messages/s]
NAMES = ('joint1', 'joint2')


def writer_rate(directory: Path, n: int = 200_000, repeats: int = 3) -> float:
    encoder = MessageEncoder()
    messages = [encoder.joint_state(k * 1_000_000, NAMES, (0.3 + 1e-6 * k, -0.9),
                                    (0.1, 0.2), (1.0, -1.0)) for k in range(1000)]
    rates = []
    for repeat in range(repeats):
        start = time.perf_counter()
        with BagWriter(directory / f'writer_{repeat}') as bag:
            write = bag.add_topic('/joint_states', KNOWN_TOPICS['/joint_states']).write
            for k in range(n):
                write(messages[k % 1000], k)
        rates.append(n / (time.perf_counter() - start))
    return statistics.median(rates)


def node_rate(directory: Path, n: int = 20_000, burst: int = 500) -> float:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from softleg_control.ros.recorder_node import Recorder

    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 200))
    context = rclpy.Context()
    rclpy.init(context=context)
    recorder = Recorder(context=context, parameter_overrides=[
        Parameter('output', value=str(directory / 'node'))])
    source = rclpy.create_node('bench_source', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    executor.add_node(source)
    try:
        publisher = source.create_publisher(JointState, '/joint_states', 1000)
        deadline = time.monotonic() + 20.0
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        msg = JointState(name=list(NAMES), position=[0.3, -0.9], velocity=[0.1, 0.2],
                         effort=[1.0, -1.0])
        start = time.perf_counter()
        for k in range(n):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
            publisher.publish(msg)
            if (k + 1) % burst == 0:
                while (recorder.counts['/joint_states'] < k + 1
                       and time.monotonic() < deadline + 60):
                    executor.spin_once(timeout_sec=0.1)
        elapsed = time.perf_counter() - start
        recorded = recorder.counts['/joint_states']
    finally:
        recorder.destroy_node()
        source.destroy_node()
        rclpy.try_shutdown(context=context)
    if recorded != n:
        print(f'  node: recorded {recorded} of {n} messages')
    return recorded / elapsed


def headless_rtf(directory: Path, repeats: int = 3) -> float:
    import argparse

    from softleg_sim.experiment.headless import run_headless
    from softleg_sim.experiment.runs import build_specs

    args = argparse.Namespace(config='softleg.yaml', duration=15.0, realtime=False,
                              profile='hardware', seed=None, set=[], alpha=[0.5],
                              backend='headless')
    (spec,) = build_specs(args)
    factors = []
    for repeat in range(repeats):
        outcome = run_headless(spec, directory / f'headless_{repeat}')
        factors.append(spec.duration / outcome.wall_time)
    return statistics.median(factors)


def sweep_wall_time(directory: Path, backend: str) -> float:
    import contextlib
    import io

    from softleg_sim.tools.experiment_cli import main as experiment

    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        status = experiment(['--backend', backend, '--out', str(directory / f'sweep_{backend}')])
    elapsed = time.perf_counter() - start
    if status != 0:
        print(f'  {backend} sweep: exit status {status}')
    return elapsed


def fixed_costs(directory: Path, repeats: int = 15) -> dict[str, float]:
    """Medians [ms] of a headless bag's fixed parts and of a 2-step run, after a first one."""
    import argparse

    from softleg_control.bags.visuals import run_visuals
    from softleg_sim.experiment.headless import run_headless
    from softleg_sim.experiment.runs import build_specs

    args = argparse.Namespace(config='softleg.yaml', duration=0.001, realtime=False,
                              profile='hardware', seed=None, set=[], alpha=[0.5],
                              backend='headless')
    (spec,) = build_specs(args)
    times: dict[str, list[float]] = {'add_topic, 4 topics': [], 'run_visuals': [], 'close': [],
                                     'a 2-step headless run': []}
    for k in range(repeats + 1):
        with BagWriter(directory / f'fixed_{k}', custom_data=spec.custom_data()) as bag:
            start = time.perf_counter()
            for topic in ('/clock', '/joint_states', '/motor_displacement_controller/commands',
                          '/softleg_controller/state'):
                bag.add_topic(topic, KNOWN_TOPICS[topic])
            added = time.perf_counter()
            run_visuals(bag, spec.simulator, spec.controller, with_body=True)
            visuals = time.perf_counter()
        closed = time.perf_counter()
        start_run = time.perf_counter()
        run_headless(spec, directory / f'two_steps_{k}')
        ran = time.perf_counter()
        if k:   # the first: the typestore's serializers, caches
            for name, seconds in zip(times, (added - start, visuals - added, closed - visuals,
                                             ran - start_run), strict=True):
                times[name].append(seconds)
    return {name: 1e3 * statistics.median(values) for name, values in times.items()}


def main(argv: list[str]) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        writer = writer_rate(Path(tmp))
        print(f'BagWriter, JointState to MCAP: {writer:,.0f} messages/s (target >= {TARGET:,}) '
              f'{verdict.verdict(writer >= TARGET)}')
        node = node_rate(Path(tmp))
        print(f'recorder node, in-process publisher: {node:,.0f} messages/s')
        rtf = headless_rtf(Path(tmp))
        print(f'headless experiment, one 15 s run: {rtf:.1f}x real time (target >= 50)')
        print(f'headless bag, fixed cost after the first (load {os.getloadavg()[0]:.1f}):')
        for name, ms in fixed_costs(Path(tmp)).items():
            print(f'  {name}: {ms:.2f} ms')
        for backend in ('headless', 'ros'):
            if backend == 'ros' and '--skip-sweep' in argv:
                continue
            wall = sweep_wall_time(Path(tmp), backend)
            print(f'five-alpha sweep, 5 x 15 s, {backend}: {wall:.1f} s wall')
    return 0 if writer >= TARGET else 1


if __name__ == '__main__':
    sys.exit(verdict.run(lambda: main(sys.argv[1:])))
