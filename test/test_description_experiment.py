"""A robot given only as a description runs end to end: the simulator node and the experiment.

The robot is the planar 3-link chain of ``test_description_model`` (its URDF written there by
hand, not shipped), with its viscous joint damping and, so that the default controller
settings fit, efforts of 50 N m (the hand-written URDF's 2 to 6 N m bound ``alpha_max`` and
``k max_displacement`` below the defaults, which the controller refuses in one line).
"""

import json
import re

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import spin_until
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_description_model import three_link_urdf
from test_description_sim import ABSOLUTE_SPRINGS, viscous

from softleg_control.bags.codec import jazzy_typestore
from softleg_control.bags.reading import load_run
from softleg_control.control.controller import controller_from_parameters
from softleg_control.models.description import load_description
from softleg_control.ros.controller_node import ControllerNode
from softleg_control.tools.analyze_cli import main as analyze
from softleg_sim.loop import lockstep
from softleg_sim.ros.simulator_node import COMPLETE, SimulatorNode
from softleg_sim.simulation import settings_from_parameters
from softleg_sim.tools.experiment_cli import main

COMMANDS = '/motor_displacement_controller/commands'


@pytest.fixture(scope='module')
def urdf(tmp_path_factory):
    path = tmp_path_factory.mktemp('robot') / 'three_link.urdf'
    path.write_text(re.sub(r'effort="[^"]*"', 'effort="50"', viscous()))
    return path


class Listener(Node):
    """Keeps every joint state and command it hears."""

    def __init__(self, context):
        super().__init__('description_listener', context=context)
        self.states: list[JointState] = []
        self.commands: list[tuple[float, ...]] = []
        self.create_subscription(JointState, '/joint_states', self.states.append, 10)
        self.create_subscription(Float64MultiArray, COMMANDS,
                                 lambda m: self.commands.append(tuple(m.data)), 10)


@pytest.mark.ros
def test_the_simulator_node_runs_a_description_in_lockstep_with_the_controller(ros_context,
                                                                               urdf):
    # Simulator and controller nodes given only robot_description: /joint_states carries the
    # description's joints, the controller answers every state, and the joint states and
    # commands are the headless loop's to the bit (same cores, same order: 1e-12).
    controller = {'robot_description': str(urdf), 'mode': '1', 'regulator': 'adaptive',
                  'amplitude_target': 0.1, 'embedding_amplitude': 0.2}
    simulator = {'robot_description': str(urdf), 'duration': 0.2, 'wait_for_subscribers': 2,
                 'lockstep_timeout': 30.0}
    executor = SingleThreadedExecutor(context=ros_context)
    nodes = [Listener(ros_context),
             ControllerNode(context=ros_context, parameter_overrides=[
                 Parameter(k, value=v) for k, v in controller.items()]
                 + [Parameter('use_sim_time', value=True)])]   # its watchdog on /clock
    nodes.append(SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter(k, value=v) for k, v in simulator.items()]))
    listener, sim_node = nodes[0], nodes[2]
    for node in nodes:
        executor.add_node(node)
    try:
        assert sim_node.settings.profile == 'ideal'
        spin_until(executor, lambda: sim_node.finished.done(), timeout=60.0)
        assert sim_node.finished.result() == COMPLETE
        spin_until(executor, lambda: len(listener.commands) == 201, timeout=10.0)
    finally:
        for node in nodes:
            node.destroy_node()
        executor.shutdown()
    assert sim_node.timeouts == 0
    assert len(listener.states) == 201      # t_0 .. t_200 at 1 kHz
    assert all(list(s.name) == ['j1', 'j2', 'j3'] for s in listener.states)
    headless = list(lockstep(settings_from_parameters(simulator).simulation(),
                             controller_from_parameters(controller), ('j1', 'j2', 'j3'), 0.2))
    np.testing.assert_allclose([s.position for s in listener.states],
                               [s.measurement.position for s in headless], rtol=0, atol=1e-12)
    np.testing.assert_allclose(listener.commands, [s.output.command for s in headless],
                               rtol=0, atol=1e-12)
    assert np.abs(listener.commands).max() > 1e-3   # the controller acted


def test_softleg_experiment_holds_a_descriptions_first_mode_headless(tmp_path, urdf, capsys):
    # softleg-experiment --robot-description FILE --mode 1 --amplitude 0.1 from rest at the
    # equilibrium, 8 s. The adaptive law brings the energy to the exact normal mode's of
    # amplitude 0.1 rad on j1 (4.4515 J; its period 0.6757 s) within about 3 s, the PD keeps
    # j2, j3 on the embedding (fitted over 0.2 rad). Measured over the last third: amplitude
    # 0.09988 rad, period 0.6719 s (-0.56 %: mostly the 50 Hz velocity filter's lag in
    # X(q_m, q_m_dot), config/description.yaml), 0.73 mrad from the embedding, energy
    # 4.4523 J. Tolerances: amplitude 1 %, period 1 %, energy 0.1 %, distance 1.5 mrad.
    out = tmp_path / 'out'
    assert main(['--robot-description', str(urdf), '--mode', '1', '--amplitude', '0.1',
                 '--backend', 'headless', '--duration', '8', '--out', str(out)]) == 0
    summary = json.loads((out / 'summary.json').read_text())
    (run,) = summary['runs']
    assert run['robot'] == 'description' and run['status'] == 'complete'
    assert run['coordinate'] == 'j1' and run['unit'] == 'rad' and run['mode'] == 1
    assert run['period_exact'] == pytest.approx(0.6757, abs=1e-4)
    assert run['energy_exact'] == pytest.approx(4.4515, abs=1e-4)
    assert run['amplitude_reached'] == pytest.approx(0.1, rel=0.01)
    assert run['period'] == pytest.approx(run['period_exact'], rel=0.01)
    assert run['energy'] == pytest.approx(run['energy_exact'], rel=1e-3)
    assert 0.0 < run['manifold_distance'] < 1.5e-3
    bag = load_run(out / '1_0.1')
    assert bag.joint_names == ('j1', 'j2', 'j3') and bag.position.shape == (8001, 3)
    assert bag.command.shape == (8001, 3)
    model = load_description(str(urdf))
    # the bag's states are the description's: at rest at its equilibrium at t = 0
    np.testing.assert_allclose(bag.position[0], model.spring_matrix @ model.equilibrium(),
                               rtol=0, atol=1e-12)
    assert sorted(p.name for p in (out / 'figures').glob('*.png'))
    # the viewer's topics are the description's: its own text once, its links on /tf
    with AnyReader([out / '1_0.1'], default_typestore=jazzy_typestore()) as reader:
        texts = [reader.deserialize(raw, c.msgtype).data for c, _, raw
                 in reader.messages([c for c in reader.connections
                                     if c.topic == '/robot_description'])]
        tf = next(reader.deserialize(raw, c.msgtype) for c, _, raw
                  in reader.messages([c for c in reader.connections if c.topic == '/tf']))
    assert texts == [urdf.read_text()]
    assert [(t.header.frame_id, t.child_frame_id) for t in tf.transforms] == [
        ('ground', 'link1'), ('link1', 'link2'), ('link2', 'link3')]
    # softleg-analyze of the bag: the description's table, the other modes by 1-based index
    capsys.readouterr()
    assert analyze([str(out / '1_0.1')]) == 0
    table = capsys.readouterr().out
    assert 'mode 1 j1 0.1 rad' in table and 'j2 ' in table and 'j3 ' in table
    assert 'mode 2 ' in table and 'mode 3 ' in table


def test_the_experiment_takes_the_springs_from_a_yaml(tmp_path):
    # A spring-less URDF and its springs YAML (on the links' absolute angles): the run's
    # joint states are the springs' a1..a3, the spring angles y = C q of the equilibrium at t_0.
    urdf, springs = tmp_path / 'bare.urdf', tmp_path / 'springs.yaml'
    urdf.write_text(re.sub(r'effort="[^"]*"', 'effort="50"', three_link_urdf(springs=False)))
    springs.write_text(ABSOLUTE_SPRINGS)
    out = tmp_path / 'out'
    assert main(['--robot-description', str(urdf), '--springs', str(springs), '--mode', '1',
                 '--amplitude', '0.02', '--backend', 'headless', '--duration', '0.5',
                 '--no-figures', '--out', str(out)]) == 0
    (run,) = json.loads((out / 'summary.json').read_text())['runs']
    assert run['status'] == 'complete' and run['coordinate'] in ('j1', 'j2', 'j3')
    bag = load_run(out / '1_0.02')
    assert bag.joint_names == ('a1', 'a2', 'a3') and bag.position.shape == (501, 3)
    model = load_description(urdf, springs)
    np.testing.assert_allclose(bag.position[0], model.spring_matrix @ model.equilibrium(),
                               rtol=0, atol=1e-12)


def test_the_runs_parameters_name_the_description_and_the_models_default_mode(urdf):
    # No --mode: the model's default (mode 1, no names declared) is named in the run and in
    # the controller's parameters; both nodes get the description, the profile is ideal.
    from softleg_sim.experiment.runs import build_specs
    from softleg_sim.tools.experiment_cli import _parser

    (spec,) = build_specs(_parser().parse_args(['--robot-description', str(urdf),
                                                '--amplitude', '0.1']))
    assert spec.name == '1_0.1' and spec.duration == 15.0
    assert spec.controller['mode'] == '1' and spec.controller['amplitude_target'] == 0.1
    assert spec.controller['embedding_amplitude'] == 0.2
    for params in (spec.simulator, spec.controller):
        assert params['robot_description'] == str(urdf) and params['springs_file'] == ''
    assert spec.simulator['profile'] == 'ideal'


@pytest.mark.parametrize('argv, message', [
    (['--amplitude', '0.1', '--robot', 'quadruped'], "the robot is the description's"),
    ([], 'has no default amplitude: give --amplitude'),
    (['--amplitude', '0.1', '--mode', '7'], 'mode'),
    (['--amplitude', '0.1', '--profile', 'hardware'],
     'are not simulated for a robot description'),
])
def test_what_the_experiment_refuses_of_a_description_is_one_line(tmp_path, urdf, capsys,
                                                                   argv, message):
    # Refused before any run (status 2, as argparse's errors): nothing written.
    out = tmp_path / 'out'
    try:
        code = main(['--robot-description', str(urdf), '--backend', 'headless',
                     '--duration', '1', '--out', str(out), *argv])
    except SystemExit as exit_:
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1]
    assert not (out / 'summary.json').exists()


@pytest.mark.ros
def test_the_ros_experiment_of_a_description_records_the_headless_runs_states(tmp_path, urdf):
    # The three nodes in lockstep for 0.3 s: t_0 .. t_300 recorded on every topic, the joint
    # states and commands the headless backend's to 1e-12 (the same cores in the same order).
    common = ['--robot-description', str(urdf), '--mode', '1', '--amplitude', '0.1',
              '--duration', '0.3', '--no-figures']
    assert main(common + ['--backend', 'headless', '--out', str(tmp_path / 'headless')]) == 0
    assert main(common + ['--backend', 'ros', '--out', str(tmp_path / 'ros')]) == 0
    summary = json.loads((tmp_path / 'ros' / 'summary.json').read_text())
    assert summary['runs'][0]['lockstep_timeouts'] == 0
    ros, headless = (load_run(tmp_path / b / '1_0.1') for b in ('ros', 'headless'))
    assert ros.joint_names == ('j1', 'j2', 'j3') and ros.command.shape == (301, 3)
    np.testing.assert_allclose(ros.position, headless.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ros.command, headless.command, rtol=0, atol=1e-12)


@pytest.mark.ros
def test_the_simulator_node_changes_a_descriptions_effects_live_and_refuses_the_rest(
        ros_context, urdf):
    # effects.encoder_resolution is taken from the next step on; effects.coulomb_friction
    # (the leg's smoothed friction: a description's is its <dynamics>) is refused with the
    # reason, nothing changed.
    node = SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter('robot_description', value=str(urdf))])
    try:
        assert node.settings.joint_names == ('j1', 'j2', 'j3')
        (ok,) = node.set_parameters([Parameter('effects.encoder_resolution', value=1e-3)])
        assert ok.successful and node.sim.effects.encoder_resolution == 1e-3
        (refused,) = node.set_parameters([Parameter('effects.coulomb_friction', value=0.1)])
        assert not refused.successful
        assert ("effects ['coulomb_friction'] are not simulated for a robot description"
                in refused.reason)
        assert node.sim.effects.coulomb_friction == 0.0
    finally:
        node.destroy_node()
