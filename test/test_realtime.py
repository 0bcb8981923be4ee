"""The realtime simulator: deadline counters on /diagnostics, the command watchdog, the start.

Counters and behaviour only (no timed assertions): the windows are 100 ms wide, and each answer
is published microseconds after its state, so the fresh / missing split is exact (but for a
stall of the test process longer than a window).
"""

from __future__ import annotations

import itertools
import os
import signal
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from fault_tools import start_script
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import spin_until
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from softleg_control.bags.reading import load_diagnostics, load_run
from softleg_control.models.leg import LegModel
from softleg_control.topics import COMMANDS, DIAGNOSTICS, JOINT_STATES
from softleg_sim.ros.simulator_node import SimulatorNode

pytestmark = pytest.mark.realtime

MODEL = LegModel()
K = MODEL.params.stiffness
REST = (0.5 * MODEL.params.rest_knee_bend, -0.5 * MODEL.params.rest_knee_bend)


class Responder(Node):
    """Answers joint state k with ``policy(k)`` (None: silent); keeps states and diagnostics."""

    def __init__(self, context, policy):
        super().__init__('responder', context=context)
        self.policy = policy
        self.states: list[JointState] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.publisher = self.create_publisher(Float64MultiArray, COMMANDS, 10)
        self.create_subscription(JointState, JOINT_STATES, self._on_state, 10)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diagnostics.append, 10)

    def _on_state(self, msg: JointState) -> None:
        self.states.append(msg)
        data = self.policy(len(self.states) - 1)
        if data is not None:
            self.publisher.publish(Float64MultiArray(data=list(data)))


def motor_of(msg: JointState) -> tuple[float, ...]:
    """Motor displacements of an ideal-profile state: effort = k (d - (x - x_rest))."""
    return tuple(round(msg.effort[i] / K + msg.position[i] - REST[i], 9) for i in range(2))


def test_a_controller_skipping_every_tenth_state_gives_ten_percent_missing(ros_context):
    sim_node = SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter('mode', value='realtime'), Parameter('rate', value=10.0),
        Parameter('duration', value=4.0), Parameter('profile', value='ideal'),
        Parameter('command_timeout', value=1.0)])   # a skipped state is 200 ms without one
    responder = Responder(ros_context, lambda k: None if k % 10 == 9 else (0.0, 0.0))
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (sim_node, responder):
        executor.add_node(node)
    try:
        assert spin_until(executor, sim_node.finished.done, 30.0), 'run did not end'
        spin_until(executor, lambda: False, 0.3)   # the final /diagnostics
        report = sim_node.deadlines.report(time.monotonic_ns())
    finally:
        for node in (sim_node, responder):
            executor.remove_node(node)
            node.destroy_node()
    ticks = round(4.0 * 10) + 1
    closed = ticks - 1                          # the last state's window stays open
    skipped = sum(1 for k in range(closed) if k % 10 == 9)
    assert len(responder.states) == ticks       # nothing lost at the start either
    assert (report.ticks, report.missing_commands, report.fresh_commands,
            report.late_commands, report.command_timeouts) == (ticks, skipped,
                                                               closed - skipped, 0, 0)
    assert report.missing_commands / closed == 0.1
    # the last message on /diagnostics is the run's totals, named softleg_simulator
    last = responder.diagnostics[-1].status
    assert [s.name for s in last] == ['softleg_simulator']
    values = {kv.key: kv.value for kv in last[0].values}
    for key in ('ticks', 'fresh_commands', 'late_commands', 'missing_commands',
                'command_age_p50_ms', 'command_age_p99_ms', 'wall_lag_ms', 'command_timeouts'):
        assert key in values, key
    assert (values['ticks'], values['missing_commands'], values['fresh_commands']) == (
        str(ticks), str(skipped), str(closed - skipped))
    assert last[0].level == b'\x01'   # WARN: 10 % missing is above 1 %


def test_the_command_watchdog_applies_the_safe_command_once_and_control_resumes(ros_context):
    # 50 Hz: states 0..9 answered with 0.05 rad, 10..29 (400 ms) unanswered, then 0.02 rad
    def policy(k):
        return (0.05, 0.0) if k < 10 else None if k < 30 else (0.02, 0.0)

    responder = Responder(ros_context, policy)
    simulator = start_script('softleg-simulator', '-p', 'softleg_simulator:mode:=realtime',
                       '-p', 'softleg_simulator:rate:=50.0',
                       '-p', 'softleg_simulator:duration:=1.0',
                       '-p', 'softleg_simulator:profile:=ideal',
                       '-p', 'softleg_simulator:command_timeout:=0.1')
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(responder)
    try:
        assert spin_until(executor, lambda: simulator.poll() is not None, 60.0)
        spin_until(executor, lambda: False, 0.3)
    finally:
        if simulator.poll() is None:
            simulator.kill()
        output = simulator.communicate()[0]
        executor.remove_node(responder)
        responder.destroy_node()
    assert simulator.returncode == 0, output
    motors = [motor_of(msg)[0] for msg in responder.states]
    assert len(motors) == 51
    # state k reflects the commands up to state k - 1; the silence begins after state 9's answer
    assert set(motors[1:11]) == {0.05}
    silent = motors[11:31]
    assert silent[0] == 0.05 and silent[-1] == 0.0      # held, then the safe command
    first_safe = silent.index(0.0)
    assert set(silent[first_safe:]) == {0.0}            # from the timeout until the next command
    # state 11 + i is published (11 + i - 9) ticks of 20 ms after the last answer: the first
    # tick past command_timeout = 0.1 s steps with the safe command (ticks 14 or 15)
    assert first_safe + 2 in (5, 6)
    assert set(motors[31:]) == {0.02}                   # the next command resumed control
    assert output.count('no command for command_timeout = 0.1 s') == 1, output
    assert output.count('command received: control resumed') == 1, output
    last = {kv.key: kv.value for kv in responder.diagnostics[-1].status[0].values}
    assert last['command_timeouts'] == '1'


ORDERS = list(itertools.permutations(('simulator', 'controller', 'recorder')))


@pytest.mark.parametrize('order', ORDERS, ids=['-'.join(o) for o in ORDERS])
def test_the_readme_commands_lose_nothing_in_any_start_order(order, tmp_path):
    duration, rate = 0.5, 1000.0
    bag = tmp_path / 'by_hand'
    env = os.environ.copy()   # the test process's own domain (conftest)
    commands = {   # README's three, the simulator in realtime and stopping after `duration`
        'simulator': ('softleg-simulator', '-p', 'softleg_simulator:wait_for_subscribers:=2',
                      '-p', 'softleg_simulator:mode:=realtime',
                      '-p', f'softleg_simulator:duration:={duration}'),
        'controller': ('softleg-controller',),
        'recorder': ('softleg-record', '-p', f'softleg_recorder:output:={bag}'),
    }
    processes = {}
    try:
        for name in order:
            processes[name] = start_script(*commands[name], env=env)
            time.sleep(0.6)   # the earlier ones are up before the next one starts
        processes['simulator'].wait(timeout=60)
        time.sleep(0.5)
        for name in ('controller', 'recorder'):
            processes[name].send_signal(signal.SIGINT)
        outputs = {name: p.communicate(timeout=30)[0] for name, p in processes.items()}
    finally:
        for process in processes.values():
            if process.poll() is None:
                process.kill()
                process.wait()
    for name, process in processes.items():   # SIGINT after the run: exited on their own
        assert process.returncode == 0, f'{name}:\n{outputs[name]}'
        assert 'still running' not in outputs[name], outputs[name]
    run = load_run(bag)
    steps = round(duration * rate)
    # every state the simulator published is in the bag, from t = 0 without a gap
    assert list(run.t_ns) == [k * 1_000_000 for k in range(steps + 1)]
    # and the controller's side from its first answer on (the simulator waited for the
    # recorder's subscription to the commands): one ~/state and one command for every state it
    # handled, as its closing line counts them (it may skip states under load: keep last 1),
    # plus one safe command per watchdog timeout (a controller starved for 0.1 s under load)
    line = next(x for x in outputs['controller'].splitlines() if 'deadlines: ' in x)
    handled = int(line.split('deadlines: ')[1].split(' states')[0])
    watchdog = int(line.split(' watchdog timeouts')[0].split(', ')[-1])
    assert len(run.state_t_ns) == handled > 0 and len(run.command) == handled + watchdog, line
    simulator = load_diagnostics(bag)['softleg_simulator'][-1][1]
    assert int(simulator['ticks']) == steps + 1
