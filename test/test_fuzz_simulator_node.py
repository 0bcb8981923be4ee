"""Property-based tests (hypothesis) of the live simulator node over DDS: random commands.

The real :class:`SimulatorNode` spun in this process in ``lockstep`` on the ``ideal`` profile
(an ideal motor: the spring effort of each joint state gives back the displacement held over the
step, ``d = effort / k + x - x_rest``), fed streams of random commands on its command topic by a
peer node: wrong lengths (empty, 1, 3 .. 8 entries, huge arrays of 10^4 .. 10^5), NaN, +-inf,
+-1e308 and values beyond ``displacement_limit``, between good ones. In lockstep every command
answers the state in flight, bad or good, so each one yields exactly one new state, in which:

- a bad command was refused (the node's ``rejected_commands`` counts it; the core's
  ``Simulation.set_command`` gives the reason, checked on a copy) and the last good one held;
- a good command is applied;
- the node never dies and nothing non-finite is ever published.

Good commands are small (|d| <= 0.03 rad) so that the random walk cannot make the leg fall.
One node per test, examples share it. Derandomized, database-less; cases printed at the end.
"""

from __future__ import annotations

import copy
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import spin_until, wait_for_matching
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from softleg_control.errors import CommandError
from softleg_control.models.leg import LegModel
from softleg_control.topics import COMMANDS, JOINT_STATES
from softleg_sim.ros.simulator_node import SimulatorNode

pytestmark = pytest.mark.ros

LIVE = settings(derandomize=True, database=None, deadline=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])
MODEL = LegModel()
K = MODEL.params.stiffness
REST = (0.5 * MODEL.params.rest_knee_bend, -0.5 * MODEL.params.rest_knee_bend)
LIMIT = 1.0                 # displacement_limit [rad]
TIMEOUT = 20.0              # [s] per state, generous: the machine is shared
CASES = {'streams': 0, 'commands': 0, 'bad': 0, 'good': 0}

good_value = st.floats(-0.03, 0.03, allow_nan=False)
good = st.tuples(good_value, good_value).map(list)
special = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, LIMIT * 1.0001,
                           -LIMIT * 1.0001, 1e3, 0.0])
value = st.one_of(special, st.floats(allow_nan=True, allow_infinity=True))
wrong_length = st.one_of(
    st.just([]),
    st.lists(value, min_size=1, max_size=1),
    st.lists(value, min_size=3, max_size=8),
    st.integers(10_000, 100_000).map(lambda n: [0.0] * n))
wrong_value = st.one_of(
    st.tuples(special.filter(lambda v: not (math.isfinite(v) and abs(v) <= LIMIT)), good_value),
    st.tuples(good_value, value.filter(lambda v: not (math.isfinite(v) and abs(v) <= LIMIT)))
).map(list)
command = st.one_of(good, wrong_length, wrong_value)
stream = st.lists(command, min_size=1, max_size=6)


def is_good(data) -> bool:
    """The node's rule: two finite entries within the displacement limit."""
    return len(data) == 2 and all(math.isfinite(v) and abs(v) <= LIMIT for v in data)


def motor_of(msg: JointState) -> tuple[float, float]:
    """Displacements held over the last step [rad] (ideal profile: effort = k (d - (x - rest)))."""
    return tuple(msg.effort[i] / K + msg.position[i] - REST[i] for i in range(2))


class Commander(Node):
    """Sends commands, keeps every joint state."""

    def __init__(self, context) -> None:
        super().__init__('commander', context=context)
        self.states: list[JointState] = []
        self.publisher = self.create_publisher(Float64MultiArray, COMMANDS, 10)
        self.subscription = self.create_subscription(JointState, JOINT_STATES,
                                                     self.states.append, 10)


@pytest.fixture
def live(ros_context):
    sim = SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter('mode', value='lockstep'), Parameter('profile', value='ideal'),
        Parameter('displacement_limit', value=LIMIT), Parameter('lockstep_timeout', value=600.0),
        Parameter('initial.theta', value=0.0)])
    commander = Commander(ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (sim, commander):
        executor.add_node(node)
    try:
        wait_for_matching(executor, [commander.publisher, commander.subscription])
        assert spin_until(executor, lambda: len(commander.states) == 1, TIMEOUT)
        yield sim, commander, executor
    finally:
        for node in (sim, commander):
            executor.remove_node(node)
            node.destroy_node()


def test_random_commands_are_refused_or_applied_and_the_node_lives_on(live):
    sim, commander, executor = live
    held = [0.0, 0.0]   # initial_command

    @settings(LIVE, max_examples=150)
    @given(stream)
    def check(commands):
        nonlocal held
        CASES['streams'] += 1
        for data in commands:
            before, rejected = len(commander.states), sim.rejected_commands
            probe = copy.deepcopy(sim.sim)
            commander.publisher.publish(Float64MultiArray(data=data))
            assert spin_until(executor, lambda n=before + 1: len(commander.states) == n,
                              TIMEOUT)
            assert not sim.finished.done(), sim.finished.result()
            msg = commander.states[-1]
            CASES['commands'] += 1
            assert all(math.isfinite(v) for v in (*msg.position, *msg.velocity, *msg.effort))
            if is_good(data):
                CASES['good'] += 1
                held = list(data)
                assert sim.rejected_commands == rejected
            else:
                CASES['bad'] += 1
                assert sim.rejected_commands == rejected + 1
                with pytest.raises(CommandError, match='motor command'):
                    probe.set_command(data)   # the reason the node logs
            assert motor_of(msg) == pytest.approx(held, abs=1e-9)
            assert list(sim.sim.command) == held

    check()
    # the next good command after all that is applied
    before = len(commander.states)
    commander.publisher.publish(Float64MultiArray(data=[0.01, -0.01]))
    assert spin_until(executor, lambda: len(commander.states) == before + 1, TIMEOUT)
    assert motor_of(commander.states[-1]) == pytest.approx([0.01, -0.01], abs=1e-9)
    print(f'\nsimulator fuzz: {CASES["streams"]} streams, {CASES["commands"]} commands '
          f'({CASES["bad"]} bad refused, {CASES["good"]} good applied), 0 failures')
    # the strategies did reach both; the streams drawn depend on the constants hypothesis takes
    # from the modules imported (this module alone drew 55 good commands of 479, the whole suite
    # 48 of 505): bounds with room
    assert CASES['bad'] >= 100 and CASES['good'] >= 25
