"""The floor of the realtime loop: a bare rclpy ping-pong across two processes, no softleg code.

``python bench/bench_pingpong.py [--count 10000] [--rate 1000] [--executor events|single]
[--raw] [--clock] [--fifo] [--cpus DRIVER,ECHO] [--env KEY=VALUE]``.

The driver (this process) does what the realtime simulator does at each tick, on a steady-clock
timer at ``--rate``: publishes a ``rosgraph_msgs/Clock`` (``/clock``) and then a two-joint
``sensor_msgs/JointState`` (``/joint_states``, reliable, keep last 10). The echo (a child
process) does what the controller node does: its subscription (keep last 1) answers each joint
state with a ``std_msgs/Float64MultiArray`` of two doubles (``/pingpong/commands``); with
``--clock`` it also subscribes ``/clock`` (what ``use_sim_time`` costs the controller), with
``--raw`` it takes the serialized CDR joint state and publishes serialized bytes (``struct``
only, the same bytes). The round trip (the simulator's *command age*: just before the joint
state's ``publish`` to the answer's callback in the driver, ``time.monotonic_ns``) is measured
for every ping after ``--warmup`` ones; *fresh* is the share answered before the next tick.

``--executor`` is the executor of both processes (``events``: ``rclpy.experimental.
EventsExecutor``, as the softleg nodes; ``single``: ``SingleThreadedExecutor``); ``--fifo``
runs both under ``SCHED_FIFO`` 10 (every thread); ``--cpus 0,1`` pins the driver to CPU 0 and
the echo to CPU 1 (``os.sched_setaffinity``, every thread); ``--env`` sets environment
variables of both (``FASTRTPS_DEFAULT_PROFILES_FILE=...``).
"""

from __future__ import annotations

import argparse
import os
import signal
import struct
import subprocess
import sys
import time

import numpy as np
import rclpy
import verdict
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

JOINTS = ['joint1', 'joint2']
STATES, COMMANDS, CLOCK = '/joint_states', '/pingpong/commands', '/clock'
_ARRAY = struct.Struct('<4sIII4x2d')   # CDR LE header, dim count, data_offset, count, 2 doubles
_CDR_LE = b'\x00\x01\x00\x00'


def _state() -> JointState:
    return JointState(name=JOINTS, position=[0.1, 0.2], velocity=[0.0, 0.0], effort=[0.0, 0.0])


def _executor(kind: str, context=None):
    return EventsExecutor(context=context) if kind == 'events' else SingleThreadedExecutor(
        context=context)


def echo(args) -> int:
    """The controller's part: one answer per joint state."""
    rclpy.init()
    node = rclpy.create_node('pingpong_echo')
    pub = node.create_publisher(Float64MultiArray, COMMANDS, 10)
    command = Float64MultiArray()
    if args.raw:
        # position, velocity, effort of two doubles each end the message: each a count, 4
        # pad bytes (8-byte alignment) and 16 bytes, so position starts 64 bytes from the end
        sample = serialize_message(_state())
        assert struct.unpack_from('<2d', sample, len(sample) - 64) == (0.1, 0.2)
        assert deserialize_message(_ARRAY.pack(_CDR_LE, 0, 0, 2, 1.0, 2.0),
                                   Float64MultiArray).data.tolist() == [1.0, 2.0]

        def on_state(raw: bytes) -> None:
            x1, x2 = struct.unpack_from('<2d', raw, len(raw) - 64)
            pub.publish(_ARRAY.pack(_CDR_LE, 0, 0, 2, 0.1 * x1, 0.1 * x2))
    else:
        def on_state(msg: JointState) -> None:
            command.data = [0.1 * msg.position[0], 0.1 * msg.position[1]]
            pub.publish(command)
    node.create_subscription(JointState, STATES, on_state, 1, raw=args.raw)
    if args.clock:
        node.create_subscription(ClockMsg, CLOCK, lambda msg: None, 10)
    executor = _executor(args.executor)
    executor.add_node(node)
    never = rclpy.task.Future()
    try:
        while rclpy.ok():   # the events executor's spin does not return at shutdown (7.1)
            executor.spin_until_future_complete(never, timeout_sec=1.0)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    return 0


def drive(args) -> int:
    """The simulator's part: the ticks, the round trips, the figures."""
    env = dict(os.environ, **dict(item.split('=', 1) for item in args.env))
    child = [sys.executable, __file__, '--echo', '--executor', args.executor]
    child += ['--raw'] * args.raw + ['--clock'] * args.clock
    cpus = [int(c) for c in args.cpus.split(',')] if args.cpus else None

    def prepare(cpu):
        def apply():
            if args.fifo:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
            if cpu is not None:
                os.sched_setaffinity(0, {cpu})
        return apply
    for key, value in env.items():
        os.environ[key] = value
    prepare(cpus[0] if cpus else None)()
    process = subprocess.Popen(child, env=env, preexec_fn=prepare(cpus[1] if cpus else None))
    rclpy.init()
    node = rclpy.create_node('pingpong_driver')
    clock_pub = node.create_publisher(ClockMsg, CLOCK, 10)
    state_pub = node.create_publisher(JointState, STATES, 10)
    state = _state()
    tick = ClockMsg()
    total = args.warmup + args.count
    sent = np.zeros(total, dtype=np.int64)
    answered = np.zeros(total, dtype=np.int64)
    index = [0]
    done = rclpy.task.Future()

    def on_command(msg) -> None:
        now = time.monotonic_ns()
        i = index[0] - 1
        if 0 <= i < total and not answered[i]:
            answered[i] = now

    def on_tick() -> None:
        i = index[0]
        if i >= total:
            done.set_result(True)
            timer.cancel()
            return
        t_ns = i * 1_000_000
        tick.clock.sec, tick.clock.nanosec = divmod(t_ns, 1_000_000_000)
        clock_pub.publish(tick)
        state.header.stamp = tick.clock
        sent[i] = time.monotonic_ns()
        index[0] = i + 1
        state_pub.publish(state)

    node.create_subscription(Float64MultiArray, COMMANDS, on_command, 10)
    executor = _executor(args.executor)
    executor.add_node(node)
    deadline = time.monotonic() + 20.0   # discovery runs in DDS's threads
    while (state_pub.get_subscription_count() == 0 or node.count_publishers(COMMANDS) == 0) \
            and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)   # the echo's own matching
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    timer = node.create_timer(1.0 / args.rate, on_tick, clock=steady)
    while not done.done():
        executor.spin_until_future_complete(done, timeout_sec=0.5)
    later = rclpy.task.Future()
    node.create_timer(0.2, lambda: later.set_result(True) if not later.done() else None,
                      clock=steady)
    executor.spin_until_future_complete(later, timeout_sec=0.5)
    process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=5)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    sent, answered = sent[args.warmup:], answered[args.warmup:]
    ok = answered > 0
    age = (answered[ok] - sent[ok]) * 1e-6
    period_ms = 1e3 / args.rate
    fresh = np.mean(ok & ((answered - sent) * 1e-6 < period_ms))
    p50, p99, pmax = np.percentile(age, [50, 99, 100])
    print(f'executor {args.executor}, raw {args.raw}, /clock {args.clock}, fifo {args.fifo}, '
          f'cpus {args.cpus or "-"}, env {args.env or "-"}; load average '
          f'{os.getloadavg()[0]:.2f}: {args.count} pings at {args.rate:g} Hz, answered '
          f'{ok.sum()}, fresh {100 * fresh:.2f} %, round trip p50 {1e3 * p50:.0f} us, p99 '
          f'{1e3 * p99:.0f} us, max {pmax:.2f} ms', flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--count', type=int, default=10000)
    parser.add_argument('--warmup', type=int, default=500)
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--executor', choices=('events', 'single'), default='events')
    parser.add_argument('--raw', action='store_true')
    parser.add_argument('--clock', action='store_true')
    parser.add_argument('--fifo', action='store_true')
    parser.add_argument('--cpus', default='')
    parser.add_argument('--env', action='append', default=[], metavar='KEY=VALUE')
    parser.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    return echo(args) if args.echo else drive(args)


if __name__ == '__main__':
    sys.exit(verdict.run(main))
