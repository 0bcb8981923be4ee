"""The simulator node, spun for real: stamps, clock, commands, lockstep, rejections, falls."""

from __future__ import annotations

import math
import os
import shutil
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import spin_until
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from softleg_control.bags.codec import decode_float64_array
from softleg_control.errors import SoftlegError
from softleg_control.models.leg import LegBody, LegModel, LegParameters
from softleg_control.ros.input_sources import destroy_polled, subscribe_polled, take_all
from softleg_control.ros.node_main import CPU_LATENCY_DEVICE, spin_events
from softleg_control.ros.typestore import RclpyTypestore
from softleg_sim.profiles import load_profile
from softleg_sim.ros.simulator_node import COMPLETE, SimulatorNode

pytestmark = pytest.mark.ros

COMMAND_TOPIC = '/motor_displacement_controller/commands'
MODEL = LegModel()
K = MODEL.params.stiffness
REST = (0.5 * MODEL.params.rest_knee_bend, -0.5 * MODEL.params.rest_knee_bend)


def simulator(context, **params) -> SimulatorNode:
    overrides = [Parameter(name, value=value) for name, value in params.items()]
    return SimulatorNode(context=context, parameter_overrides=overrides)


class Responder(Node):
    """Answers each joint state with ``policy(k, msg)`` (None: stays silent); records all."""

    def __init__(self, context, policy=lambda k, msg: (0.0, 0.0)):
        super().__init__('responder', context=context)
        self.policy = policy
        self.states: list[JointState] = []
        self.clocks: list[int] = []
        self.publisher = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, 10)
        self.create_subscription(JointState, '/joint_states', self._on_state, 10)
        self.create_subscription(Clock, '/clock', self._on_clock, 10)

    def _on_clock(self, msg: Clock) -> None:
        self.clocks.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)

    def _on_state(self, msg: JointState) -> None:
        self.states.append(msg)
        data = self.policy(len(self.states) - 1, msg)
        if isinstance(data, bytes):   # serialized as it is: any bytes a raw publisher may send
            self.publisher.publish(data)
        elif data is not None:
            self.publisher.publish(Float64MultiArray(data=list(data)))


def stamp(msg: JointState) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def run(context, nodes, sim_node, timeout=30.0) -> None:
    """Spin ``nodes`` until the simulator's run ends, then destroy them."""
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        assert spin_until(executor, sim_node.finished.done, timeout), 'run did not end'
        spin_until(executor, lambda: False, 0.2)  # deliver what is still in flight
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()


def motor_of(msg: JointState) -> tuple[float, float]:
    """Motor displacement from a noise-free joint state: effort = k (d - (x - x_rest))."""
    return tuple(msg.effort[i] / K + msg.position[i] - REST[i] for i in range(2))


def pd_policy(k, msg):
    # A deterministic responder: push the lower joint with the swing, a little.
    theta = 0.5 * (msg.position[0] + msg.position[1])
    return (0.02 * math.sin(20.0 * theta), -0.01 * theta)


def test_lockstep_stamps_clock_commands_and_headless_equivalence(ros_context):
    sim_node = simulator(ros_context, profile='ideal', rate=200.0, duration=0.1,
                         lockstep_timeout=5.0)
    headless = sim_node.settings.simulation()
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(sim_node)
    executor.spin_once(timeout_sec=0.2)  # nobody listens yet: nothing may be published
    executor.remove_node(sim_node)
    assert not sim_node.started
    responder = Responder(ros_context, lambda k, msg: (0.02, -0.01))
    run(ros_context, [sim_node, responder], sim_node)
    assert sim_node.finished.result() == COMPLETE
    states = responder.states
    # 0.1 s at 200 Hz: t_0 (the first state was not lost) .. t_20, exactly k * 5 ms.
    assert [stamp(m) for m in states] == [k * 5_000_000 for k in range(21)]
    assert responder.clocks == [stamp(m) for m in states]
    assert all(list(m.name) == ['joint1', 'joint2'] for m in states)
    # The command computed from state k acts from t_k: the motors hold it from state 1 on.
    assert motor_of(states[0]) == pytest.approx((0.0, 0.0), abs=1e-12)
    for msg in states[1:]:
        assert motor_of(msg) == pytest.approx((0.02, -0.01), abs=1e-12)
    # The same run without ROS, step for step, gives the very same numbers.
    for msg in states:
        measurement = headless.measure()
        assert measurement.t_ns == stamp(msg)
        assert (tuple(msg.position), tuple(msg.velocity), tuple(msg.effort)) == (
            measurement.position, measurement.velocity, measurement.effort)
        headless.step((0.02, -0.01))
    assert sim_node.timeouts == 0 and sim_node.rejected_commands == 0


def lockstep_run(context, seed):
    sim_node = simulator(context, profile='hardware', seed=seed, rate=500.0, duration=0.1,
                         lockstep_timeout=5.0, **{'initial.theta': 0.1})
    responder = Responder(context, pd_policy)
    run(context, [sim_node, responder], sim_node)
    assert sim_node.timeouts == 0
    return [(stamp(m), tuple(m.position), tuple(m.velocity), tuple(m.effort))
            for m in responder.states]


def test_lockstep_runs_with_the_same_seed_are_bit_identical(ros_context):
    first = lockstep_run(ros_context, 5)
    second = lockstep_run(ros_context, 5)
    other = lockstep_run(ros_context, 6)
    assert len(first) == 51
    assert first == second  # exact equality of every float
    assert [s[1] for s in first] != [s[1] for s in other]  # the noise depends on the seed
    assert [s[2] for s in first] != [s[2] for s in first[:1] * 51]  # and the leg moves


@pytest.mark.realtime
def test_realtime_steps_on_the_wall_clock(ros_context):
    sim_node = simulator(ros_context, mode='realtime', profile='ideal', rate=50.0,
                         duration=0.4, **{'initial.theta': 0.1})
    responder = Responder(ros_context, lambda k, msg: None)
    start = time.monotonic()
    run(ros_context, [sim_node, responder], sim_node)
    wall = time.monotonic() - start
    stamps = [stamp(m) for m in responder.states]
    # Nothing is missed at the start (the realtime simulator waits for its subscriber too):
    # the stamps are the consecutive multiples of 20 ms from 0 to 0.4 s, and the clock says
    # the same.
    assert stamps == list(range(0, 400_000_001, 20_000_000))
    assert set(stamps) <= set(responder.clocks)
    # A wall timer never runs ahead of real time: 20 periods take at least ~0.4 s.
    assert wall >= 0.35
    # The finished run's totals keep the wall time it ended at (its /diagnostics go on).
    ended = sim_node.loop_report()
    time.sleep(0.05)
    assert sim_node.loop_report().key_values() == ended.key_values()   # (NaN ages: no commands)
    assert ended.sim_time_s == pytest.approx(0.4)


def test_a_polled_subscription_is_never_dispatched_and_gives_its_queue_in_order(ros_context):
    # rclpy's EventsExecutor ignores callback groups: a polled subscription is kept out of the
    # node's list instead; its callback raises if ever called, which the spin would propagate.
    node = Node('polled', context=ros_context)
    subscription = subscribe_polled(node, Float64MultiArray, '/polled', 10)
    publisher = node.create_publisher(Float64MultiArray, '/polled', 10)
    executor = EventsExecutor(context=ros_context)
    executor.add_node(node)
    try:
        assert spin_until(executor, lambda: publisher.get_subscription_count() == 1)
        for i in range(3):
            publisher.publish(Float64MultiArray(data=[float(i), 0.5]))
        spin_until(executor, lambda: False, 0.3)   # a dispatch would raise here
        taken = take_all(subscription)
        assert take_all(subscription) == []        # taken once
    finally:
        executor.remove_node(node)
        destroy_polled(node, subscription)
        node.destroy_node()
    typestore = RclpyTypestore()
    assert [tuple(decode_float64_array(raw, typestore)) for raw, _ in taken] == [
        (0.0, 0.5), (1.0, 0.5), (2.0, 0.5)]
    assert [info['publication_sequence_number'] for _, info in taken] == [1, 2, 3]
    assert all(info['received_timestamp'] > 0 for _, info in taken)   # arrival times given


@pytest.mark.realtime
def test_a_realtime_run_ticked_by_the_spin_takes_its_commands_at_the_tick(ros_context):
    # softleg-simulator's own loop: spin_events(tick=drive_ticks()), no rclpy timer. 50 Hz,
    # 0.4 s: states 0..20. The responder answers state k with (0.001 k, 0); each answer arrives
    # within its period, is taken at the next tick and held over that period, so state k + 1
    # shows the answer to state k (ideal profile: motors from the spring torques).
    sim_node = simulator(ros_context, mode='realtime', profile='ideal', rate=50.0,
                         duration=0.4, command_timeout=1.0)
    responder = Responder(ros_context, lambda k, msg: (0.001 * k, 0.0))
    tick = sim_node.drive_ticks()
    executor = SingleThreadedExecutor(context=ros_context)   # the responder's, spun between
    executor.add_node(responder)

    deadline = time.monotonic() + 30.0

    def both() -> float:   # the responder served every 2 ms at least
        if time.monotonic() > deadline and not sim_node.finished.done():
            sim_node.finished.set_result('no end within 30 s')   # ends the spin: fails below
        for _ in range(4):   # its /clock and its state
            executor.spin_once(timeout_sec=0)
        delay = tick()
        return 0.002 if delay is None else min(delay, 0.002)
    try:
        spin_events(sim_node, until=sim_node.finished, tick=both)
        spin_until(executor, lambda: len(responder.states) == 21, 5.0)
        assert sim_node._tick_timer.is_canceled()   # the spin ticked, not the timer
    finally:
        executor.remove_node(responder)
        responder.destroy_node()
        sim_node.destroy_node()
    assert sim_node.finished.result() == COMPLETE
    assert [stamp(m) for m in responder.states] == list(range(0, 400_000_001, 20_000_000))
    motors = [round(motor_of(m)[0], 9) for m in responder.states]   # to 1e-15 rad
    # fresh answers unless this machine stalled a period (then the last good one holds, or
    # after max_lag the safe command): each state shows an earlier answer or 0, never a later
    assert all(m in (0.0,) + tuple(round(0.001 * j, 9) for j in range(k))
               for k, m in enumerate(motors)), motors
    fresh = sum(m == round(0.001 * (k - 1), 9) for k, m in enumerate(motors) if k)
    assert fresh >= 10, motors   # 20 on a quiet machine; 13-20 at load 6: taken at all


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_best_effort_command_publisher_is_heard(ros_context, mode):
    """A controller publishing its commands best effort drives the simulated leg.

    A reliable subscription cannot match it: before, a lockstep simulator never started (no
    command publisher matched) and a realtime one ran on the safe command. The node subscribes
    again best effort, says so naming the publisher, and steps with the commands: in lockstep
    every state after the first shows its answer; in realtime, at 20 Hz over 1 s, most do
    (a busy machine may leave a period on the last command or, after ``max_lag``, the safe one).
    """
    from rcl_interfaces.msg import Log
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    sim_node = simulator(ros_context, mode=mode, profile='ideal', rate=20.0, duration=1.0,
                         lockstep_timeout=5.0, command_timeout=1.0)
    responder = Responder(ros_context, lambda k, msg: (0.02, -0.01))
    responder.destroy_publisher(responder.publisher)
    responder.publisher = responder.create_publisher(
        Float64MultiArray, COMMAND_TOPIC,
        QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    logs = []
    responder.create_subscription(
        Log, '/rosout', lambda m: logs.append(m.msg) if m.name == 'softleg_simulator' else None,
        QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    run(ros_context, [sim_node, responder], sim_node)
    assert sim_node.finished.result() == COMPLETE
    assert any('commands taken best effort: their publisher /responder' in text
               for text in logs), logs
    motors = [motor_of(m) for m in responder.states[1:]]
    held = sum(m == pytest.approx((0.02, -0.01), abs=1e-12) for m in motors)
    assert held == len(motors) == 20 if mode == 'lockstep' else held >= 10, motors


def test_bad_commands_are_rejected_and_the_last_good_one_held(ros_context):
    # 7: CDR bytes that do not decode (an empty layout, then a data count of 2^32 - 1 with
    # nothing behind it)
    garbage = b'\x00\x01\x00\x00' + bytes(8) + b'\xff\xff\xff\xff'
    commands = {0: [0.01, 0.0], 1: [math.nan, 0.0], 2: [0.1, 0.2, 0.3], 3: [2.0, 0.0],
                4: [], 5: [0.0, math.inf], 6: [0.03, 0.0], 7: garbage}
    sim_node = simulator(ros_context, profile='ideal', rate=100.0, duration=0.1,
                         lockstep_timeout=5.0, displacement_limit=1.0)
    responder = Responder(ros_context, lambda k, msg: commands.get(k, [0.05, 0.0]))
    run(ros_context, [sim_node, responder], sim_node)
    motors = [motor_of(m) for m in responder.states]
    # States 2..6 come after the bad commands 1..5: the good command of state 0 holds.
    for k in range(1, 7):
        assert motors[k] == pytest.approx((0.01, 0.0), abs=1e-12), k
    # state 7 steps on state 6's command, state 8 too (7's did not decode), 9 on 8's
    assert motors[7] == pytest.approx((0.03, 0.0), abs=1e-12)
    assert motors[8] == pytest.approx((0.03, 0.0), abs=1e-12)
    assert motors[9] == pytest.approx((0.05, 0.0), abs=1e-12)
    assert sim_node.rejected_commands == 6
    assert sim_node.timeouts == 0  # a rejected command still answers its state


def test_lockstep_timeout_holds_the_command_and_steps(ros_context):
    sim_node = simulator(ros_context, profile='ideal', rate=100.0, duration=0.05,
                         lockstep_timeout=0.02, initial_command=[0.01, -0.01])
    silent = Responder(ros_context, lambda k, msg: None)
    run(ros_context, [sim_node, silent], sim_node)
    assert sim_node.finished.result() == COMPLETE
    assert [stamp(m) for m in silent.states] == [k * 10_000_000 for k in range(6)]
    assert sim_node.timeouts == 5
    for msg in silent.states:
        assert motor_of(msg) == pytest.approx((0.01, -0.01), abs=1e-12)


def test_a_fall_ends_the_run_without_nan(ros_context):
    # Thrown at 5 rad/s from 1 rad, the leg passes the fall angle 1.2 rad within 0.05 s.
    sim_node = simulator(ros_context, profile='ideal', rate=1000.0, lockstep_timeout=5.0,
                         **{'initial.theta': 1.0, 'initial.theta_dot': 5.0})
    responder = Responder(ros_context)
    run(ros_context, [sim_node, responder], sim_node)
    assert 'fell' in sim_node.finished.result()
    assert 1 < len(responder.states) < 100
    for msg in responder.states:
        values = [*msg.position, *msg.velocity, *msg.effort]
        assert all(math.isfinite(v) for v in values)
        assert abs(0.5 * (msg.position[0] + msg.position[1])) <= 1.2
    assert stamp(responder.states[-1]) == sim_node.sim.t_ns  # nothing after the last good state


def test_parameters_descriptors_presets_and_on_set_validation(ros_context):
    sim_node = simulator(ros_context, profile='hardware', **{'effects.damping': 0.1})
    try:
        hardware = load_profile('hardware')
        # Presets are the defaults of effects.*; an override wins.
        assert sim_node.get_parameter('effects.damping').value == 0.1
        assert sim_node.sim.effects.damping == 0.1
        assert sim_node.get_parameter('effects.coulomb_friction').value == \
            hardware.coulomb_friction
        assert sim_node.sim.effects.motor_time_constant == hardware.motor_time_constant
        for name in ('rate', 'mode', 'seed', 'profile', 'leg.mass', 'initial.theta'):
            assert sim_node.describe_parameter(name).read_only, name
        rate = sim_node.describe_parameter('rate')
        assert '[Hz]' in rate.description and rate.floating_point_range
        assert sim_node.describe_parameter('seed').integer_range
        for name in sim_node._declared:
            descriptor = sim_node.describe_parameter(name)
            assert descriptor.description, name
            if isinstance(sim_node.get_parameter(name).value, float):
                assert descriptor.floating_point_range, name

        def set_one(name, value):
            return sim_node.set_parameters([Parameter(name, value=value)])[0]

        assert set_one('effects.damping', 0.3).successful
        assert sim_node.sim.effects.damping == 0.3
        assert set_one('fall_angle', 0.5).successful and sim_node.sim.fall_angle == 0.5
        assert not set_one('effects.damping', -1.0).successful  # range
        assert not set_one('mode', 'realtime').successful  # read-only
        assert not set_one('rate', 10.0).successful
        refused = set_one('effects.motor_time_constant', 0.0)  # rate limit needs a lag
        assert not refused.successful and 'motor_time_constant' in refused.reason
        assert sim_node.sim.effects.motor_time_constant == hardware.motor_time_constant
        refused = set_one('lockstep_timeout', 0.0)
        assert not refused.successful and 'lockstep_timeout' in refused.reason
    finally:
        sim_node.destroy_node()


def test_leg_link_masses_are_read_only_parameters_under_the_profiles_extras(ros_context):
    default = simulator(ros_context, profile='ideal')
    linked = simulator(ros_context, profile='hardware',
                       **{'leg.link_mass': 0.15, 'leg.link_inertia': 0.0015})
    try:
        assert default.get_parameter('leg.link_mass').value == 0.0  # the paper's massless links
        assert default.get_parameter('leg.link_inertia').value == 0.0
        assert default.sim.plant.body == LegBody.of(LegParameters())
        for name, unit in (('leg.link_mass', '[kg]'), ('leg.link_inertia', '[kg m^2]')):
            descriptor = linked.describe_parameter(name)
            assert descriptor.read_only and unit in descriptor.description, name
        assert linked.get_parameter('leg.link_mass').value == 0.15
        assert linked.settings.leg == LegParameters(link_mass=0.15, link_inertia=0.0015)
        # The hardware profile's 0.15 kg, 0.0015 kg m^2 per link sit on top of the leg's own.
        assert linked.sim.plant.body == LegBody.of(linked.settings.leg, 0.15, 0.0015, 0.15,
                                                   0.0015)
        assert not linked.set_parameters([Parameter('leg.link_mass', value=0.3)])[0].successful
    finally:
        default.destroy_node()
        linked.destroy_node()


def _cpu_latency_bound() -> int:
    """The machine's CPU wake-up latency bound now [us] (what the PM QoS device reads)."""
    with open(CPU_LATENCY_DEVICE, 'rb') as device:
        return struct.unpack('i', device.read(4))[0]


def test_cpu_latency_us_holds_the_pm_qos_request_while_the_node_runs(ros_context):
    # -1 (default) leaves the device alone; 0 holds the machine's bound at 0 us while the node
    # runs (reading the device gives the bound in force) and ends the request with the node.
    # Without write access the node warns and runs on, holding nothing.
    default = simulator(ros_context)
    assert default.cpu_latency_fd is None
    default.destroy_node()
    if not os.access(CPU_LATENCY_DEVICE, os.W_OK):
        node = simulator(ros_context, cpu_latency_us=0)
        assert node.cpu_latency_fd is None
        node.destroy_node()
        return
    before = _cpu_latency_bound()
    node = simulator(ros_context, cpu_latency_us=0)
    try:
        assert node.cpu_latency_fd is not None and _cpu_latency_bound() == 0
    finally:
        node.destroy_node()
    assert node.cpu_latency_fd is None and _cpu_latency_bound() == before


@pytest.mark.parametrize('params', [{'mode': 'fast'}, {'initial.r': 0.7},
                                    {'profile': 'nosuch'}, {'joint_names': ['a']}])
def test_bad_parameters_stop_the_node_at_start(ros_context, params):
    with pytest.raises(SoftlegError):
        simulator(ros_context, **params).destroy_node()


def test_console_script_exits_when_the_run_is_complete_or_parameters_are_bad():
    script = shutil.which('softleg-simulator', path=str(Path(sys.executable).parent))
    assert script is not None
    done = subprocess.run([script, '--ros-args', '-p', 'mode:=realtime', '-p', 'rate:=100.0',
                           '-p', 'duration:=0.05', '-p', 'profile:=ideal',
                           '-p', 'wait_for_subscribers:=0'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert 'run complete' in done.stderr + done.stdout
    bad = subprocess.run([script, '--ros-args', '-p', 'mode:=fast'], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and 'mode' in bad.stderr   # a refused parameter: usage
