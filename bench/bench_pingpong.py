"""The floor of the realtime loop: a bare rclpy ping-pong across processes, no softleg code.

``python bench/bench_pingpong.py [--count 10000] [--rate 1000] [--executor events|single]
[--raw] [--clock] [--no-clock] [--state] [--listener] [--fifo] [--cpus DRIVER,ECHO]
[--env KEY=VALUE]``.

The driver (this process) does what the realtime simulator does at each tick, on a fixed
schedule at ``--rate`` (its spin waits for the next period's start, as the simulator's does; a
late tick publishes every period due): it publishes a ``rosgraph_msgs/Clock`` (``/clock``), then
a two-joint ``sensor_msgs/JointState`` (``/joint_states``, reliable, keep last 10). The echo (a
child process) does what the controller node does: its subscription (keep last 1) answers each
joint state with a ``std_msgs/Float64MultiArray`` of two doubles (``/pingpong/commands``); with
``--clock`` it also subscribes ``/clock`` (what ``use_sim_time`` costs the controller;
``--no-clock``: the driver publishes none); with ``--raw`` both take and publish serialized CDR
bytes (``struct`` only, the same bytes); with ``--state`` the echo publishes after each answer a
14-name ``JointState`` too (``/pingpong/state``, the controller's ``~/state``).
``--listener`` adds a third process that does what the recorder does: raw subscriptions
(reliable, keep last 1000) of every topic of the loop (``/clock``, ``/joint_states``, the
answers and the state), each message's bytes kept in a list.

Measured for every ping after ``--warmup`` ones: the round trip (the simulator's *command
age*: just before the joint state's ``publish`` to the answer's callback in the driver,
``time.monotonic_ns``); *fresh*, the share answered within a period of its state; *by the
schedule*, the share answered before its period's end on the fixed schedule (the simulator's
rule: a late tick leaves its answer less time); each process's CPU time per tick (every thread:
the driver's ``time.process_time``, the others' ``/proc/PID/stat``). With ``--raw --clock
--state --listener`` that is the loop's graph of messages, and its CPU the middleware's and
rclpy's share of the loop's.

``--executor`` is the executor of every process (``events``: ``rclpy.experimental.
EventsExecutor``, as the softleg nodes; ``single``: ``SingleThreadedExecutor``); ``--fifo``
runs the driver and the echo under ``SCHED_FIFO`` 10 (every thread); ``--cpus 0,1`` pins the
driver to CPU 0 and the echo to CPU 1 (``os.sched_setaffinity``, every thread); ``--env`` sets
environment variables of all (``FASTRTPS_DEFAULT_PROFILES_FILE=...``).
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
STATES, COMMANDS, CLOCK, STATE = '/joint_states', '/pingpong/commands', '/clock', '/pingpong/state'
_ARRAY = struct.Struct('<4sIII4x2d')   # CDR LE header, dim count, data_offset, count, 2 doubles
_CDR_LE = b'\x00\x01\x00\x00'


def _state() -> JointState:
    return JointState(name=JOINTS, position=[0.1, 0.2], velocity=[0.0, 0.0], effort=[0.0, 0.0])


def _executor(kind: str, context=None):
    return EventsExecutor(context=context) if kind == 'events' else SingleThreadedExecutor(
        context=context)


def _serve(node, executor_kind: str) -> int:
    """Spin ``node`` until SIGINT (a peer's process)."""
    executor = _executor(executor_kind)
    executor.add_node(node)
    never = rclpy.task.Future()
    try:
        while rclpy.ok():   # the events executor's spin does not return at shutdown (7.1)
            executor.spin_until_future_complete(never, timeout_sec=1.0)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    return 0


def echo(args) -> int:
    """The controller's part: one answer per joint state."""
    rclpy.init()
    node = rclpy.create_node('pingpong_echo')
    pub = node.create_publisher(Float64MultiArray, COMMANDS, 10)
    command = Float64MultiArray()
    state_pub = node.create_publisher(JointState, STATE, 10) if args.state else None
    state = serialize_message(JointState(name=[f'field{i}' for i in range(14)],
                                         position=[0.0] * 14))   # 14 fields, as the controller's

    def publish_state() -> None:
        if state_pub is not None:
            state_pub.publish(state)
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
            publish_state()
    else:
        def on_state(msg: JointState) -> None:
            command.data = [0.1 * msg.position[0], 0.1 * msg.position[1]]
            pub.publish(command)
            publish_state()
    node.create_subscription(JointState, STATES, on_state, 1, raw=args.raw)
    if args.clock:
        node.create_subscription(ClockMsg, CLOCK, lambda msg: None, 10)
    return _serve(node, args.executor)


def listen(args) -> int:
    """The recorder's part: every message of the loop kept as bytes."""
    rclpy.init()
    node = rclpy.create_node('pingpong_listener')
    kept: list[bytes] = []
    for topic, msgtype in ((CLOCK, ClockMsg), (STATES, JointState),
                           (COMMANDS, Float64MultiArray), (STATE, JointState)):
        node.create_subscription(msgtype, topic, kept.append, 1000, raw=True)
    return _serve(node, args.executor)


def _cpu_s(pid: int) -> float:
    """CPU time [s] of process ``pid``, every thread (``/proc/PID/stat``: utime + stime)."""
    with open(f'/proc/{pid}/stat') as stat:
        fields = stat.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def drive(args) -> int:
    """The simulator's part: the ticks, the round trips, the figures."""
    env = dict(os.environ, **dict(item.split('=', 1) for item in args.env))
    child = [sys.executable, __file__, '--echo', '--executor', args.executor]
    child += ['--raw'] * args.raw + ['--clock'] * args.clock + ['--state'] * args.state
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
    peers = [process]
    if args.listener:
        peers.append(subprocess.Popen(
            [sys.executable, __file__, '--listen', '--executor', args.executor], env=env,
            preexec_fn=prepare(None)))
    rclpy.init()
    node = rclpy.create_node('pingpong_driver')
    clock_pub = node.create_publisher(ClockMsg, CLOCK, 10)
    state_pub = node.create_publisher(JointState, STATES, 10)
    state = _state()
    raw_state = bytearray(serialize_message(state))
    tick = ClockMsg()
    total = args.warmup + args.count
    period_ns = round(1e9 / args.rate)
    sent = np.zeros(total, dtype=np.int64)
    answered = np.zeros(total, dtype=np.int64)
    index = [0]
    done = rclpy.task.Future()
    cpu = []   # (driver, peers...) CPU [s] at the first measured ping and after the last

    def on_command(msg) -> None:
        now = time.monotonic_ns()
        i = index[0] - 1
        if 0 <= i < total and not answered[i]:
            answered[i] = now

    def on_tick() -> None:
        i = index[0]
        if i in (args.warmup, total):
            cpu.append([time.process_time()] + [_cpu_s(peer.pid) for peer in peers])
        if i >= total:
            done.set_result(True)
            index[0] = total + 1
            return
        tick.clock.sec, tick.clock.nanosec = divmod(i * period_ns, 1_000_000_000)
        if args.raw:   # the stamp is the first field of both: 8 bytes after the CDR header
            stamp = struct.pack('<iI', tick.clock.sec, tick.clock.nanosec)
            clock, raw_state[4:12] = _CDR_LE + stamp, stamp
            joints = bytes(raw_state)
        else:
            clock, joints = tick, state
            state.header.stamp = tick.clock
        if not args.no_clock:
            clock_pub.publish(clock)
        sent[i] = time.monotonic_ns()
        index[0] = i + 1
        state_pub.publish(joints)

    node.create_subscription(Float64MultiArray, COMMANDS, on_command, 10)
    executor = _executor(args.executor)
    executor.add_node(node)
    deadline = time.monotonic() + 20.0   # discovery runs in DDS's threads
    listeners = 1 + args.listener
    while (state_pub.get_subscription_count() < listeners
           or node.count_publishers(COMMANDS) == 0) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)   # the echo's own matching
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    start = time.monotonic_ns() + period_ns
    while not done.done():
        now = time.monotonic_ns()
        while index[0] <= total and now >= start + index[0] * period_ns:
            on_tick()
        wait = start + index[0] * period_ns - now
        executor.spin_once(timeout_sec=max(wait, 0) * 1e-9)
    later = rclpy.task.Future()
    node.create_timer(0.2, lambda: later.set_result(True) if not later.done() else None,
                      clock=steady)
    executor.spin_until_future_complete(later, timeout_sec=0.5)
    for peer in peers:
        peer.send_signal(signal.SIGINT)
        try:
            peer.wait(timeout=5)
        except subprocess.TimeoutExpired:
            peer.kill()
            peer.wait()
    sent, answered = sent[args.warmup:], answered[args.warmup:]
    ok = answered > 0
    age = (answered[ok] - sent[ok]) * 1e-6
    period_ms = 1e3 / args.rate
    fresh = np.mean(ok & ((answered - sent) * 1e-6 < period_ms))
    # the period's end on the schedule, as the simulator judges (whenever its state went out)
    ends = start + (np.arange(args.warmup, total) + 1) * period_ns
    on_time = np.mean(ok & (answered < ends))
    p50, p99, pmax = np.percentile(age, [50, 99, 100])
    per_tick = [(end - start) / args.count * 1e6 for start, end in zip(*cpu, strict=True)]
    names = ['driver', 'echo', 'listener'][:len(per_tick)]
    print(f'executor {args.executor}, raw {args.raw}, /clock {args.clock}, no /clock '
          f'{args.no_clock}, state {args.state}, '
          f'listener {args.listener}, fifo {args.fifo}, '
          f'cpus {args.cpus or "-"}, env {args.env or "-"}; load average '
          f'{os.getloadavg()[0]:.2f}: {args.count} pings at {args.rate:g} Hz, answered '
          f'{ok.sum()}, fresh {100 * fresh:.2f} % (by the schedule {100 * on_time:.2f} %), '
          f'round trip p50 {1e3 * p50:.0f} us, p99 '
          f'{1e3 * p99:.0f} us, max {pmax:.2f} ms; CPU per tick '
          + ', '.join(f'{name} {us:.0f} us' for name, us in zip(names, per_tick, strict=True))
          + f' ({sum(per_tick):.0f} us together)', flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--count', type=int, default=10000)
    parser.add_argument('--warmup', type=int, default=500)
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--executor', choices=('events', 'single'), default='events')
    parser.add_argument('--raw', action='store_true')
    parser.add_argument('--clock', action='store_true')
    parser.add_argument('--no-clock', action='store_true')
    parser.add_argument('--state', action='store_true')
    parser.add_argument('--listener', action='store_true')
    parser.add_argument('--listen', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--fifo', action='store_true')
    parser.add_argument('--cpus', default='')
    parser.add_argument('--env', action='append', default=[], metavar='KEY=VALUE')
    parser.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.listen:
        return listen(args)
    return echo(args) if args.echo else drive(args)


if __name__ == '__main__':
    sys.exit(verdict.run(main))
