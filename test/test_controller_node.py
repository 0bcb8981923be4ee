"""The real controller node spun with rclpy: commands equal the pure core's, bad input, watchdog.

Also live parameters, start-up checks, and the console script as a subprocess.
"""

import math
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest
from rcl_interfaces.msg import Log
from rcl_interfaces.srv import SetParameters
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import spin_until, wait_for_matching
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from softleg_control.config import config_file, load_parameters
from softleg_control.control.controller import (
    Controller,
    ControllerGains,
    Status,
    controller_from_parameters,
)
from softleg_control.control.kernels import LAW_PARAMS
from softleg_control.errors import ConfigError, ParameterError
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.models.quadruped import QuadrupedModel, QuadrupedParameters
from softleg_control.ros import controller_node
from softleg_control.ros.controller_node import NODE_NAME, ControllerNode

pytestmark = pytest.mark.ros

MS = 1_000_000                 # [ns]
COMMANDS = '/motor_displacement_controller/commands'
TIMEOUT = 60.0                 # [s] bound of each wait on a condition (over 20 s at load 30)
# Tests other than the watchdog's keep it out of the way: on a loaded machine a pause of 0.1 s
# between two test messages would otherwise slip a watchdog command in. The core replica gets
# the same value (it also sets the gap that restarts the velocity filter).
# The node fits its embedding over the task's domain (0.494 rad for the default band); these
# tests pin the `embedding` fixture's 0.5 rad so that the core replica shares its fit.
GAINS = ControllerGains(state_timeout=30.0)
OVERRIDES = [Parameter('state_timeout', value=GAINS.state_timeout),
             Parameter('embedding_amplitude', value=0.5)]


def swing(model, n, start_ns=0):
    """Joint angles and stamps of a small swing around the equilibrium, 1 ms apart."""
    r_star = model.equilibrium_radius()
    samples = []
    for i in range(n):
        t = i * 1e-3
        theta = 0.05 * math.sin(4.9 * t) + 0.01
        r = r_star - 0.002 * math.cos(9.8 * t)
        samples.append((model.polar_to_joint(theta, r), start_ns + i * MS))
    return samples


def joint_state(names, positions, t_ns):
    msg = JointState(name=list(names), position=[float(p) for p in positions])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


class Harness:
    """The controller node and a peer node (publisher + subscribers) in one executor."""

    def __init__(self, context, overrides=(), node=True):
        self.executor = SingleThreadedExecutor(context=context)
        self.node = None
        if node:
            self.node = ControllerNode(context=context, parameter_overrides=list(overrides))
            self.executor.add_node(self.node)
        import rclpy
        self.peer = rclpy.create_node('controller_test_peer', context=context)
        self.executor.add_node(self.peer)
        self.publisher = self.peer.create_publisher(JointState, '/joint_states', 10)
        self.commands = []
        self.command_times = []
        self.states = []
        self.logs = []
        self.command_sub = self.peer.create_subscription(
            Float64MultiArray, COMMANDS, self._on_command, 10)
        self.state_sub = self.peer.create_subscription(
            JointState, f'/{NODE_NAME}/state', self.states.append, 10)
        rosout_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.peer.create_subscription(
            Log, '/rosout', lambda m: self.logs.append(m) if m.name == NODE_NAME else None,
            rosout_qos)
        self.clock_pub = None
        wait_for_matching(self.executor, [self.publisher, self.command_sub, self.state_sub],
                          timeout=TIMEOUT)

    def _on_command(self, msg):
        self.commands.append(tuple(msg.data))
        self.command_times.append(time.monotonic())

    def send(self, names, positions, t_ns):
        """Publish one joint state and wait for its command (and state, if the node is here)."""
        count, states = len(self.commands), len(self.states)
        self.publisher.publish(joint_state(names, positions, t_ns))
        ok = spin_until(self.executor, lambda: len(self.commands) > count
                        and (self.node is None or len(self.states) > states), TIMEOUT)
        assert ok, f'no command for the joint state at {t_ns} ns'
        return self.commands[-1]

    def send_until_answered(self, names, positions, t_ns, period=0.5):
        """Publish the same joint state until a command comes back, then drain late replies.

        Across processes, discovery is asymmetric: our reader may match the node's command
        writer before that writer matches our reader, and a command sent in between is lost.
        A repeated stamp leaves the controller's state unchanged, so repeating is harmless.
        """
        deadline = time.monotonic() + TIMEOUT
        while not self.commands and time.monotonic() < deadline:
            self.publisher.publish(joint_state(names, positions, t_ns))
            spin_until(self.executor, lambda: bool(self.commands), period)
        assert self.commands, f'no command for the joint state at {t_ns} ns'
        self.spin(period)
        first = self.commands[0]
        self.commands.clear()
        return first

    def set_clock(self, t_ns):
        """Publish ``/clock`` at ``t_ns`` [ns]; wait until the node's clock reads it."""
        if self.clock_pub is None:
            self.clock_pub = self.peer.create_publisher(Clock, '/clock', 10)
            wait_for_matching(self.executor, [self.clock_pub], timeout=TIMEOUT)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self.clock_pub.publish(msg)
        assert spin_until(self.executor,
                          lambda: self.node.get_clock().now().nanoseconds == t_ns, TIMEOUT)

    def status(self):
        """The status of the node's last ``~/state``."""
        return Status(state_values(self.states[-1])['status'])

    def spin(self, seconds):
        spin_until(self.executor, lambda: False, seconds)

    def close(self):
        for node in (self.node, self.peer):
            if node is not None:
                self.executor.remove_node(node)
                node.destroy_node()
        self.executor.shutdown()


@pytest.fixture
def harness_factory(ros_context):
    made = []

    def make(overrides=OVERRIDES, node=True):
        made.append(Harness(ros_context, overrides, node))
        return made[-1]

    yield make
    for harness in made:
        harness.close()


def state_values(msg):
    return dict(zip(msg.name, msg.position, strict=True))


def same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))


def test_commands_and_state_equal_the_pure_core(harness_factory, model, embedding):
    h = harness_factory()
    core = Controller(model, embedding, GAINS)
    for (x1, x2), t_ns in swing(model, 40, start_ns=5 * 10**9 + 7):
        # Joints in another order, plus one the controller must ignore.
        command = h.send(['wheel', 'joint2', 'joint1'], [3.0, x2, x1], t_ns)
        expected = core.step((x1, x2), t_ns)
        assert command == expected.command         # bit for bit: the node is a shell
        state = h.states[-1]
        assert state.header.stamp.sec * 10**9 + state.header.stamp.nanosec == t_ns
        # Named after the leg's coordinates (docs/MODEL.md section 5).
        assert tuple(state.name) == core.state_fields == (
            'theta', 'r', 'theta_dot', 'r_dot', 'X_r', 'X_dot_r', 'energy', 'tau_E', 'alpha',
            'tau_theta', 'tau_r', 'd1', 'd2', 'status')
        values = state_values(state)
        for name in core.state_fields[:-1]:
            assert same(values[name], expected.value(name)), name
        assert values['status'] == float(expected.status)
    assert expected.status is Status.OK and expected.command != (0.0, 0.0)


BAD_INPUTS = {
    'non-finite position': (['joint1', 'joint2'], [math.nan, -0.3], 'finite'),
    'infinite position': (['joint1', 'joint2'], [0.4, math.inf], 'finite'),
    'missing joint': (['joint1', 'wheel'], [0.4, -0.3], 'missing'),
    'duplicated joint': (['joint1', 'joint2', 'joint1'], [0.4, -0.3, 0.4], 'more than once'),
    'short positions': (['joint1', 'joint2'], [0.4], '2 joint names but 1 positions'),
    'long positions': (['joint1', 'joint2'], [0.4, -0.3, 0.1], '2 joint names but 3'),
    'straight leg': (['joint1', 'joint2'], [0.02, 0.02], 'knee bend'),
    'repeated stamp': (None, 2, 'not after the previous'),
    'earlier stamp': (None, 0, 'clock jumped back'),
}


@pytest.mark.parametrize('case', list(BAD_INPUTS))
def test_bad_input_gives_the_safe_command_an_error_log_and_control_resumes(
        harness_factory, model, embedding, case):
    names, positions, reason = BAD_INPUTS[case]
    h = harness_factory()
    core = Controller(model, embedding, GAINS)
    samples = swing(model, 6)
    for (x1, x2), t_ns in samples[:3]:
        assert h.send(['joint1', 'joint2'], [x1, x2], t_ns) == core.step((x1, x2), t_ns).command
    bad_t = samples[2][1] + MS // 2
    if names is None:      # good positions, the stamp of sample `positions` (0 or 2, not after 2)
        names, positions, bad_t = ['joint1', 'joint2'], list(samples[3][0]), samples[positions][1]
    expected = core.step_joint_state(names, positions, bad_t)
    assert expected.status is not Status.OK
    assert h.send(names, positions, bad_t) == (0.0, 0.0)
    assert state_values(h.states[-1])['status'] == float(expected.status)
    assert spin_until(h.executor, lambda: any(reason in log.msg for log in h.logs), TIMEOUT), \
        [log.msg for log in h.logs]
    error = next(log for log in h.logs if reason in log.msg)
    assert error.level == Log.ERROR and 'safe command' in error.msg
    for (x1, x2), t_ns in samples[3:]:
        command = h.send(['joint1', 'joint2'], [x1, x2], t_ns)
        assert command == core.step((x1, x2), t_ns).command
    assert command != (0.0, 0.0)


def test_undecodable_joint_state_gets_the_safe_command_and_control_resumes(harness_factory,
                                                                           model):
    # A raw publisher can put any bytes on the topic: a CDR header, then a name count of 2^32-1
    # with nothing behind it (the decoder runs off the end), then a good state.
    h = harness_factory()
    samples = swing(model, 3)
    for (x1, x2), t_ns in samples[:2]:
        h.send(['joint1', 'joint2'], [x1, x2], t_ns)
    count = len(h.commands)
    h.publisher.publish(b'\x00\x01\x00\x00' + bytes(8) + b'\x01\x00\x00\x00\x00\x00\x00\x00'
                        + b'\xff\xff\xff\xff')
    assert spin_until(h.executor, lambda: len(h.commands) > count, TIMEOUT)
    assert h.commands[-1] == (0.0, 0.0)
    assert spin_until(h.executor, lambda: any(
        'undecodable joint state (24 bytes' in log.msg and log.level == Log.ERROR
        for log in h.logs), TIMEOUT)
    assert h.node.statistics.safe_commands == 1
    (x1, x2), t_ns = samples[2]
    assert h.send(['joint1', 'joint2'], [x1, x2], t_ns) != (0.0, 0.0)


def test_error_log_is_throttled(harness_factory, model, monkeypatch):
    # an hour's LOG_PERIOD: the 20 messages fall within it however slow a loaded machine is
    monkeypatch.setattr(controller_node, 'LOG_PERIOD', 3600.0)
    h = harness_factory()
    x = model.polar_to_joint(0.0, model.equilibrium_radius())
    h.send(['joint1', 'joint2'], x, 0)
    for i in range(20):                            # 20 bad messages well within LOG_PERIOD
        assert h.send(['joint1'], [x[0]], (i + 1) * MS) == (0.0, 0.0)
    h.spin(0.3)
    errors = [log for log in h.logs if 'missing' in log.msg]
    assert len(errors) == 1, [log.msg for log in errors]


def test_watchdog_publishes_the_safe_command_once_when_joint_states_stop(harness_factory,
                                                                         model):
    timeout = 1.0   # [s] of wall time: longer than a loaded machine stalls this process
    h = harness_factory([Parameter('state_timeout', value=timeout)])
    # No joint state yet: the watchdog is not armed.
    h.spin(2 * timeout)
    assert h.commands == []
    for (x1, x2), t_ns in swing(model, 3):
        h.send(['joint1', 'joint2'], [x1, x2], t_ns)
    last = h.command_times[-1]
    assert h.commands[-1] != (0.0, 0.0)
    assert spin_until(h.executor, lambda: len(h.commands) == 4, TIMEOUT)
    assert h.commands[-1] == (0.0, 0.0)
    assert h.command_times[-1] - last >= 0.9 * timeout    # not before state_timeout
    h.spin(3 * timeout)
    assert len(h.commands) == 4                            # once per outage
    assert any('no joint state' in log.msg and log.level == Log.ERROR for log in h.logs)
    # Joint states return: control resumes and the watchdog is armed again.
    (x1, x2), _ = swing(model, 1)[0]
    h.send(['joint1', 'joint2'], [x1, x2], 10 * MS)
    assert spin_until(h.executor, lambda: len(h.commands) == 6, TIMEOUT)
    assert h.commands[-1] == (0.0, 0.0)


def test_live_parameters_take_effect_at_the_next_step(harness_factory, model, embedding):
    h = harness_factory()
    core = Controller(model, embedding, GAINS)
    samples = swing(model, 6)
    for (x1, x2), t_ns in samples[:3]:
        h.send(['joint1', 'joint2'], [x1, x2], t_ns)
        core.step((x1, x2), t_ns)
    results = h.node.set_parameters([Parameter('kp', value=150.0), Parameter('alpha', value=0.9),
                                     Parameter('regulator', value='continuous')])
    assert all(result.successful for result in results)
    core.gains = replace(core.gains, kp=150.0, alpha=0.9, regulator='continuous')
    for (x1, x2), t_ns in samples[3:]:
        command = h.send(['joint1', 'joint2'], [x1, x2], t_ns)
        expected = core.step((x1, x2), t_ns)
        assert command == expected.command
        assert state_values(h.states[-1])['alpha'] == 0.9


REJECTED = [
    ('energy_lower', 22.5, 'energy_lower must be < energy_upper'),
    ('energy_upper', 20.0, 'energy_lower must be < energy_upper'),
    ('window_lower', 0.0, 'window_lower must be < 0'),
    ('window_lower', 0.05, 'out of range'),
    ('window_upper', 0.0, 'window_upper must be > 0'),
    ('kp', math.nan, 'out of range'),
    ('kd', math.inf, 'out of range'),
    ('alpha', -0.5, 'out of range'),
    ('velocity_cutoff_hz', 0.0, 'velocity_cutoff_hz must be > 0'),
    ('regulator', 'adaptive_typo', 'regulator must be one of'),
    ('kp', 'high', "parameter 'kp' of softleg_controller must be a double, got the string"),
    ('leg.mass', 4.0, 'read-only'),
    ('quadruped.body_mass', 10.0, "unknown parameter 'quadruped.body_mass'"),   # the leg's node
    ('embedding_order', 6, 'read-only'),
]


@pytest.mark.parametrize(('name', 'value', 'reason'), REJECTED)
def test_bad_parameter_is_rejected_with_a_reason(harness_factory, name, value, reason):
    h = harness_factory()
    before = h.node.controller.gains
    [result] = h.node.set_parameters([Parameter(name, value=value)])
    assert not result.successful
    assert reason in result.reason
    assert h.node.controller.gains == before


def test_set_parameters_service_accepts_and_rejects(harness_factory):
    h = harness_factory()
    client = h.peer.create_client(SetParameters, f'/{NODE_NAME}/set_parameters')
    assert spin_until(h.executor, lambda: client.service_is_ready(), TIMEOUT)

    def call(*parameters):
        future = client.call_async(SetParameters.Request(
            parameters=[p.to_parameter_msg() for p in parameters]))
        assert spin_until(h.executor, future.done, TIMEOUT)
        return future.result().results

    [accepted, rejected] = call(Parameter('window_upper', value=0.2),
                                Parameter('energy_lower', value=30.0))
    assert accepted.successful and h.node.controller.gains.window_upper == 0.2
    assert not rejected.successful and 'energy_lower must be < energy_upper' in rejected.reason
    assert h.node.controller.gains.energy_lower == 21.0


def test_band_moves_atomically(harness_factory):
    # Raising the whole band past the old E+ needs both ends at once.
    h = harness_factory()
    result = h.node.set_parameters_atomically([Parameter('energy_lower', value=25.0),
                                               Parameter('energy_upper', value=26.0)])
    assert result.successful
    assert (h.node.controller.gains.energy_lower, h.node.controller.gains.energy_upper) == (
        25.0, 26.0)


def test_start_up_refuses_inconsistent_parameters(ros_context):
    with pytest.raises(ParameterError, match='energy_lower must be < energy_upper'):
        ControllerNode(context=ros_context,
                       parameter_overrides=[Parameter('energy_lower', value=23.0)])


QUADRUPED = [Parameter('robot', value='quadruped'), Parameter('mode', value='heave'),
             Parameter('regulator', value='adaptive'), Parameter('amplitude_target', value=0.01),
             Parameter('embedding_amplitude', value=0.02)]


def test_quadruped_body_parameters_make_the_controllers_model(ros_context):
    # A lighter, shorter body than the default (12 kg, 0.4 kg m^2, 0.3 m): the node's model and
    # the embedding it fits at start-up are those of this body, and its heave is another one.
    body = QuadrupedParameters(body_mass=10.0, pitch_inertia=0.5, hip_offset=0.25)
    node = ControllerNode(context=ros_context, parameter_overrides=QUADRUPED + [
        Parameter('quadruped.body_mass', value=10.0),
        Parameter('quadruped.pitch_inertia', value=0.5),
        Parameter('quadruped.hip_offset', value=0.25)])
    try:
        model = node.controller.model
        assert isinstance(model, QuadrupedModel) and model.params == body
        assert node.controller.embedding.fitted_for(model)
        assert node.controller.joint_names == QuadrupedModel.joints
        assert model.linear_frequency('heave') != QuadrupedModel().linear_frequency('heave')
        [result] = node.set_parameters([Parameter('quadruped.hip_offset', value=0.3)])
        assert not result.successful and 'read-only' in result.reason
        assert node.get_parameter('quadruped.hip_offset').value == 0.25
    finally:
        node.destroy_node()


@pytest.mark.parametrize(('name', 'value', 'error', 'reason'), [
    ('quadruped.body_mass', 0.0, ParameterError, r'quadruped\.body_mass must be > 0, got 0\.0'),
    ('quadruped.hip_offset', -0.1, InvalidParameterValueException,
     r'quadruped\.hip_offset out of range Min: 0\.0, Max: 10\.0'),
    ('quadruped.body_mass', 15.0, ParameterError, 'quadruped: the equilibrium is unstable'),
])
def test_bad_quadruped_body_refused_at_start_up(ros_context, name, value, error, reason):
    with pytest.raises(error, match=reason):
        ControllerNode(context=ros_context,
                       parameter_overrides=QUADRUPED + [Parameter(name, value=value)])


def test_mode_is_an_index_or_a_name(ros_context):
    # ascending linear frequency: the leg's 2 is its radial mode (12.667 rad/s), named alias
    for value, key in ((2, 'radial'), ('radial', 'radial'), (1, 'swing')):
        node = ControllerNode(context=ros_context, parameter_overrides=[
            Parameter('mode', value=value), Parameter('embedding_amplitude', value=0.01)])
        try:
            assert node.controller.embedding.mode == key
            assert node.controller.embedding.coordinates[0] == ('r' if key == 'radial'
                                                                 else 'theta')
        finally:
            node.destroy_node()
    with pytest.raises(ParameterError, match=r"no mode 3: .*modes: 1 \(swing\), 2 \(radial\)"):
        ControllerNode(context=ros_context, parameter_overrides=[Parameter('mode', value=3)])


def test_energy_band_from_the_equilibrium_set_live(harness_factory, model):
    h = harness_factory()
    result = h.node.set_parameters_atomically([
        Parameter('energy_reference', value='equilibrium'),
        Parameter('energy_lower', value=1.0), Parameter('energy_upper', value=2.0)])
    assert result.successful
    rest = model.equilibrium_energy()          # 19.763 J
    # bang_bang's params, (E-, E+, window, alpha), follow the common gains in the kernel's array
    band = h.node.controller.gains_array[LAW_PARAMS:LAW_PARAMS + 2]
    assert band.tolist() == [rest + 1.0, rest + 2.0]
    [bad] = h.node.set_parameters([Parameter('energy_reference', value='zero')])
    assert not bad.successful and 'energy_reference must be one of' in bad.reason


PENDULUM_URDF = """<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <link name="upper">
    <inertial><origin xyz="0 0 -0.5"/><mass value="1.0"/>
      <inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="lower">
    <inertial><origin xyz="0 0 -0.5"/><mass value="1.0"/>
      <inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="10"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    <origin xyz="0 0 -0.5"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="10"/></joint>
  <gazebo reference="shoulder"><springStiffness>15</springStiffness>
    <springReference>0</springReference></gazebo>
  <gazebo reference="elbow"><springStiffness>5</springStiffness>
    <springReference>0</springReference></gazebo>
</robot>
"""


def test_robot_description_builds_the_model(ros_context, tmp_path):
    description = pytest.importorskip('softleg_control.models.description')
    expected = description.load_description(PENDULUM_URDF)
    for source in (PENDULUM_URDF, str(tmp_path / 'pendulum.urdf')):
        (tmp_path / 'pendulum.urdf').write_text(PENDULUM_URDF)
        node = ControllerNode(context=ros_context, parameter_overrides=[
            Parameter('robot_description', value=source), Parameter('mode', value=2),
            Parameter('embedding_amplitude', value=0.05), Parameter('energy_lower', value=-1e3),
            Parameter('energy_upper', value=-1e2)])
        try:
            model = node.controller.model
            assert model.coordinates == expected.coordinates
            assert node.controller.joint_names == tuple(expected.joints)
            assert model.linear_frequency(2) == expected.linear_frequency(2)
            assert node.controller.embedding.mode == 2
        finally:
            node.destroy_node()


def test_embedding_from_file_must_fit_the_leg(ros_context, tmp_path, model, embedding):
    path = embedding.save(tmp_path / 'manifold.yaml')
    node = ControllerNode(context=ros_context,
                          parameter_overrides=[Parameter('embedding_file', value=str(path))])
    assert node.controller.embedding == embedding
    node.destroy_node()
    other = fit_embedding(LegModel(LegParameters(stiffness=27.0)), 4, 0.5)
    path = other.save(tmp_path / 'other.json')
    with pytest.raises(ConfigError, match='fitted for'):
        ControllerNode(context=ros_context,
                       parameter_overrides=[Parameter('embedding_file', value=str(path))])


def test_console_script_with_the_params_file(harness_factory, tmp_path):
    # The project's file, then one that only lengthens the watchdog (later files override).
    params_path = config_file()
    slow_watchdog = tmp_path / 'watchdog.yaml'
    slow_watchdog.write_text(f'{NODE_NAME}:\n  ros__parameters:\n'
                             f'    state_timeout: {GAINS.state_timeout}\n')
    script = Path(sys.executable).with_name('softleg-controller')
    process = subprocess.Popen(
        [str(script), '--ros-args', '--params-file', str(params_path),
         '--params-file', str(slow_watchdog)],
        env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        h = harness_factory(node=False)
        params = load_parameters(params_path, NODE_NAME)
        params.update(load_parameters(slow_watchdog, NODE_NAME))
        core = controller_from_parameters(params)    # the fit over the task's domain
        model = core.model
        samples = swing(model, 20)
        (x1, x2), t_ns = samples[0]
        assert h.send_until_answered(['joint1', 'joint2'], [x1, x2], t_ns) == core.step(
            (x1, x2), t_ns).command
        for (x1, x2), t_ns in samples[1:]:
            assert h.send(['joint1', 'joint2'], [x1, x2], t_ns) == core.step((x1, x2),
                                                                               t_ns).command
    finally:
        process.send_signal(signal.SIGINT)
        try:
            output, _ = process.communicate(timeout=TIMEOUT)
        finally:
            process.kill()   # no-op once it exited; else it would answer the next tests' states
    assert process.returncode == 0, output
    assert 'bang_bang regulator' in output
    assert 'ERROR' not in output


@pytest.mark.parametrize('events', [False, True], ids=['SingleThreadedExecutor', 'EventsExecutor'])
def test_a_best_effort_joint_state_publisher_is_answered(harness_factory, model, events):
    """A driver publishing its joint states best effort (sensor-data QoS) is controlled.

    A reliable subscription cannot match it (before: no command, only rclpy's warning); the node
    subscribes again best effort, says so naming the publisher, and answers; under both
    executors (the node's own process spins the events one).
    """
    from rclpy.experimental import EventsExecutor

    h = harness_factory()
    if events:   # the controller alone on the events executor, the peer on the harness's
        h.executor.remove_node(h.node)
        executor = EventsExecutor(context=h.node.context)
        executor.add_node(h.node)
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)
        thread = threading.Thread(target=spin, daemon=True)
        thread.start()
    try:
        driver = h.peer.create_publisher(
            JointState, '/joint_states',
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        wait_for_matching(h.executor, [driver], timeout=TIMEOUT)
        assert spin_until(h.executor, lambda: any(
            'joint states taken best effort: their publisher /controller_test_peer' in log.msg
            and log.level == Log.WARN for log in h.logs), TIMEOUT)
        answered = 0
        for (x1, x2), t_ns in swing(model, 3):
            count = len(h.commands)
            deadline = time.monotonic() + TIMEOUT   # best effort: a sample may be repeated
            while len(h.commands) == count and time.monotonic() < deadline:
                driver.publish(joint_state(['joint1', 'joint2'], [x1, x2], t_ns))
                spin_until(h.executor, lambda count=count: len(h.commands) > count, 0.5)
            answered += len(h.commands) > count
        assert answered == 3
        assert h.commands[-1] != (0.0, 0.0)
    finally:
        if events:
            stop.set()
            thread.join()
            executor.remove_node(h.node)
            h.executor.add_node(h.node)


def test_watchdog_follows_the_sim_clock(harness_factory, model):
    # Under use_sim_time the watchdog runs on /clock: a paused simulator (clock stopped) gets no
    # safe command however long the wall-clock pause; when /clock moves past state_timeout
    # without a joint state, the safe command comes.
    timeout = 0.5   # [s] of sim time
    h = harness_factory([Parameter('state_timeout', value=timeout),
                         Parameter('use_sim_time', value=True)])
    h.set_clock(10**9)
    for (x1, x2), t_ns in swing(model, 3, start_ns=10**9):
        h.send(['joint1', 'joint2'], [x1, x2], t_ns)
    h.spin(3 * timeout)                       # wall time passes, sim time does not
    assert len(h.commands) == 3
    h.set_clock(10**9 + 2 * int(timeout * 1e9))
    assert spin_until(h.executor, lambda: len(h.commands) == 4, TIMEOUT)
    assert h.commands[-1] == (0.0, 0.0)


def test_max_state_age_is_judged_by_the_newest_clock(harness_factory, model):
    # Under use_sim_time a state's age is the node clock, the newest /clock, minus its stamp.
    # With /clock at 1.010 s a state stamped 1.002 s is 8 ms old, beyond max_state_age = 7 ms:
    # the safe command, status STALE; the next, stamped 1.004 s, is 6 ms old: a real command.
    # state_timeout 1 s of sim time: the watchdog stays out of the way (/clock moves 10 ms),
    # so does the core's gap check (the stamps are 1 to 4 ms apart).
    h = harness_factory([Parameter('state_timeout', value=1.0),
                         Parameter('use_sim_time', value=True),
                         Parameter('max_state_age', value=0.007)])
    names = ['joint1', 'joint2']
    (a, b, c, d) = [x for x, _ in swing(model, 4)]
    h.set_clock(10**9)
    h.send(names, a, 10**9 - MS)
    assert h.status() is Status.FIRST_SAMPLE
    assert h.send(names, b, 10**9) != (0.0, 0.0) and h.status() is Status.OK
    h.set_clock(10**9 + 10 * MS)
    assert h.send(names, c, 10**9 + 2 * MS) == (0.0, 0.0)
    assert h.status() is Status.STALE
    assert spin_until(h.executor, lambda: any(
        '8.000 ms old by the node clock, beyond max_state_age 0.007 s' in log.msg
        for log in h.logs), TIMEOUT)
    assert h.send(names, d, 10**9 + 4 * MS) != (0.0, 0.0) and h.status() is Status.OK
