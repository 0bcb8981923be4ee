"""softleg-experiment: headless = ROS lockstep, end to end on short runs; the shared loop."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from softleg_control.bags.reading import CUSTOM_KEYS, load_run
from softleg_control.bags.replay import replay
from softleg_control.errors import FallError
from softleg_control.models.leg import LegModel, LegParameters
from softleg_sim.engines.native import PlantEffects
from softleg_sim.experiment.runs import build_specs
from softleg_sim.loop import lockstep, lockstep_blocks
from softleg_sim.simulation import Simulation, joint_state_from_polar
from softleg_sim.tools.experiment_cli import _parser, main


def bag_counts(path):
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {e['topic_metadata']['name']: e['message_count']
            for e in info['topics_with_message_count']}


@pytest.mark.ros
def test_headless_and_ros_lockstep_record_the_same_run(tmp_path):
    # 0.5 s at 1 kHz: states t_0 .. t_500, each answered by one command and one state
    common = ['--duration', '0.5', '--alpha', '0.7', '--seed', '7', '--no-figures']
    assert main(common + ['--backend', 'headless', '--out', str(tmp_path / 'headless')]) == 0
    assert main(common + ['--backend', 'ros', '--out', str(tmp_path / 'ros')]) == 0
    summary = json.loads((tmp_path / 'ros' / 'summary.json').read_text())
    assert summary['runs'][0]['lockstep_timeouts'] == 0  # every step waited for its command
    headless = load_run(tmp_path / 'headless' / 'alpha_0.7')
    ros = load_run(tmp_path / 'ros' / 'alpha_0.7')
    expected = {'/clock': 501, '/joint_states': 501,
                '/motor_displacement_controller/commands': 501,
                '/softleg_controller/state': 501,
                # the visuals: the description once, /tf and the energy every 10 ms from t_0
                '/robot_description': 1, '/tf': 51, '/softleg/energy': 51}
    assert bag_counts(tmp_path / 'headless' / 'alpha_0.7') == expected
    ros_counts = bag_counts(tmp_path / 'ros' / 'alpha_0.7')
    # the ROS run alone has the nodes' /diagnostics, wall-clock timed (3 or 4 seen in 0.5 s)
    assert ros_counts.pop('/diagnostics') >= 1
    # and the recorder's records of each topic's one publisher (test_input_sources.py)
    assert ros_counts.pop('/softleg/sources') >= 5
    assert ros_counts == expected
    # nothing dropped, duplicated or reordered by the ROS wiring: the same stamps and states
    np.testing.assert_array_equal(ros.t_ns, np.arange(501) * 1_000_000)
    np.testing.assert_array_equal(headless.t_ns, ros.t_ns)
    # the same plant and core on the same inputs: bit for bit, not to a tolerance
    np.testing.assert_array_equal(ros.position, headless.position)
    np.testing.assert_array_equal(ros.velocity, headless.velocity)
    np.testing.assert_array_equal(ros.command, headless.command)
    np.testing.assert_array_equal(ros.command_t_ns, headless.command_t_ns)
    assert np.abs(ros.command).max() > 0.0  # the controller acted
    # the bag replays: the controller core on the recorded states gives the recorded commands
    result = replay(ros)
    assert result.reproduced and result.compared == 501
    assert result.max_abs_difference == 0.0  # exactly, not within replay's 1e-12 rad


# REPORT.md, the paper's experiment: the hardware sweep at its five alphas, 15 s each (the
# table's runs were lockstep ROS, which headless equals bit for bit), steady state = the last
# third. Its amplitude [rad] (4 decimals), t90 [s] (2), r - X rms [mm] (2) and the steady
# energies E(X, Xdot) of finding (1) [J] (2), each asserted to half its last digit; finding (1)
# on the "E max" column is asserted below. (The fit domain from the task, 0.494 rad for 0.5:
# t90 6.40 -> 6.41 s at alpha 0.3 and 5.21 -> 5.22 s at 0.9, the rest equal at these digits.)
HARDWARE_SWEEP = {  # alpha: (amplitude, t90, steady E, rms)
    0.2: (0.1126, 7.75, 19.94, 0.93),
    0.3: (0.1415, 6.41, 20.04, 0.94),
    0.5: (0.1835, 5.25, 20.24, 0.95),
    0.7: (0.2174, 5.24, 20.44, 0.97),
    0.9: (0.2466, 5.22, 20.64, 0.98),
}


def check_hardware_sweep(runs):
    assert [r['alpha'] for r in runs] == list(HARDWARE_SWEEP)  # the default alphas
    for run, (amplitude, t90, energy, rms_mm) in zip(runs, HARDWARE_SWEEP.values(),
                                                     strict=True):
        assert run['status'] == 'complete' and run['steps'] == 15001
        assert run['amplitude'] == pytest.approx(amplitude, abs=5e-5)
        assert run['transient_time'] == pytest.approx(t90, abs=5e-3)
        assert run['model_energy_mean'] == pytest.approx(energy, abs=5e-3)
        assert run['tracking_rms'] * 1e3 == pytest.approx(rms_mm, abs=5e-3)
    # finding (1): no alpha reaches E- = 21 J; (2): larger alpha, larger swing, higher energy
    assert max(r['model_energy_max'] for r in runs) < 21.0
    for key in ('amplitude', 'model_energy_mean'):
        assert all(a[key] < b[key] for a, b in zip(runs[:-1], runs[1:], strict=True))


def test_hardware_sweep_at_its_five_alphas_is_the_reports(tmp_path):
    out = tmp_path / 'sweep'
    assert main(['--backend', 'headless', '--duration', '15', '--out', str(out),
                 '--no-figures']) == 0
    check_hardware_sweep(json.loads((out / 'summary.json').read_text())['runs'])


def test_cli_end_to_end_headless(tmp_path, capsys):
    out = tmp_path / 'sweep'
    assert main(['--backend', 'headless', '--duration', '3', '--alpha', '0.3', '0.9',
                 '--out', str(out), '--set', 'simulator.initial.theta=0.1']) == 0
    text = capsys.readouterr().out
    assert '[2/2] alpha_0.9: complete, 3001 steps' in text
    assert 'alpha = 0.3 N m' in text and 'alpha = 0.9 N m' in text
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['backend'] == 'headless' and summary['profile'] == 'hardware'
    assert [r['name'] for r in summary['runs']] == ['alpha_0.3', 'alpha_0.9']
    assert [r['alpha'] for r in summary['runs']] == [0.3, 0.9]
    amplitudes = []
    for run in summary['runs']:
        assert run['status'] == 'complete' and run['steps'] == 3001 and run['samples'] == 3001
        # started at theta = 0.1 rad (the --set): it swings, about the linear period 1.28 s.
        # Expected amplitude, derived here from the bag: the median of the half-cycle peaks
        # max |theta| (between sign changes of the recorded theta) that lie in the last third
        # (t >= 2 s); the same samples, so equal, not close
        bag = load_run(out / run['name'])
        theta = np.asarray(bag.state['theta'])
        t = (bag.state_t_ns - bag.state_t_ns[0]) * 1e-9
        cross = np.flatnonzero(np.signbit(theta[1:]) != np.signbit(theta[:-1])) + 1
        peaks = [(t[a + np.argmax(np.abs(theta[a:b]))], np.abs(theta[a:b]).max())
                 for a, b in zip(cross[:-1], cross[1:], strict=True)]
        steady = [peak for when, peak in peaks if when >= 2.0]
        assert len(steady) >= 1
        assert run['amplitude'] == float(np.median(steady))
        amplitudes.append(run['amplitude'])
    # the energy law pumps: each run swings above its start (0.1 rad), the larger alpha more
    # (measured: 0.127 rad at alpha 0.3, 0.198 rad at 0.9; the fit domain is 0.5 rad)
    assert 0.1 < amplitudes[0] < amplitudes[1] < 0.5
    assert sorted(p.name for p in (out / 'figures').iterdir()) == [
        'energy.png', 'fig4_alpha_0.3.png', 'fig4_alpha_0.9.png', 'fig5a_cartesian.png',
        'fig5b_manifold.png']
    # the run parameters travel in the bag
    run = load_run(out / 'alpha_0.9')
    assert run.parameters['run']['alpha'] == 0.9
    assert run.parameters['simulator']['initial.theta'] == 0.1
    assert run.parameters['controller']['alpha'] == 0.9


def test_cli_refuses_existing_bags_and_bad_settings(tmp_path, capsys):
    (tmp_path / 'alpha_0.5').mkdir()
    assert main(['--backend', 'headless', '--alpha', '0.5', '--out', str(tmp_path)]) == 2
    assert 'exist already' in capsys.readouterr().err
    assert main(['--backend', 'headless', '--alpha', '0.5', '--out', str(tmp_path),
                 '--overwrite']) == 2  # an empty directory is no bag: not removed
    assert 'not bags, left alone' in capsys.readouterr().err
    (tmp_path / 'alpha_0.5').rmdir()
    args = ['--backend', 'headless', '--alpha', '0.5', '--duration', '0.2', '--no-figures',
            '--out', str(tmp_path)]
    assert main(args) == 0
    assert main(args + ['--overwrite']) == 0  # the earlier sweep's bag is replaced
    assert load_run(tmp_path / 'alpha_0.5').t_ns.size == 201
    assert main(['--backend', 'headless', '--out', str(tmp_path / 'x'),
                 '--set', 'kp=3']) == 2
    assert 'controller.NAME=VALUE' in capsys.readouterr().err
    assert main(['--backend', 'headless', '--out', str(tmp_path / 'x'),
                 '--set', 'controller.energy_lower=30.0']) == 2  # above energy_upper
    assert 'energy' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['--profile', 'moon'])
    for amplitude in ('0', '-0.02'):   # a target must be a swing; 0 once ran pitch at sway's 0.05
        with pytest.raises(SystemExit) as exit_:
            main(['--robot', 'quadruped', '--mode', 'pitch', '--amplitude', amplitude,
                  '--out', str(tmp_path / 'q')])
        assert exit_.value.code == 2
        assert '--amplitude must be > 0' in capsys.readouterr().err
    assert not (tmp_path / 'q').exists()
    # by the robot's own run defaults (MechanicalModel.runs), not by its name
    with pytest.raises(SystemExit) as exit_:
        main(['--mode', 'sway', '--out', str(tmp_path / 'q')])   # the leg: the alpha sweep
    assert exit_.value.code == 2
    assert 'the leg runs the alpha sweep' in capsys.readouterr().err
    assert main(['--robot', 'quadruped', '--mode', 'nope', '--out', str(tmp_path / 'q')]) == 2
    assert "modes: 1 (sway), 2 (heave), 3 (pitch)" in capsys.readouterr().err.splitlines()[-1]
    assert not (tmp_path / 'q').exists()


def spec_of(*sets):
    """The one run of ``softleg-experiment --alpha 0.5 --set S ...`` (config/softleg.yaml)."""
    args = _parser().parse_args(['--alpha', '0.5'] + [a for s in sets for a in ('--set', s)])
    return build_specs(args)[0]


def test_set_leg_parameters_of_both_nodes_or_of_one(capsys):
    # leg.NAME sets both nodes (the /** section), GROUP.leg.NAME that node's only; in order,
    # so a later node-wise --set overrides the shared one. The file's links are 0.0 (massless).
    known = spec_of('leg.link_mass=0.15', 'leg.link_inertia=0.0015')
    for params in (known.simulator, known.controller):
        assert (params['leg.link_mass'], params['leg.link_inertia']) == (0.15, 0.0015)
    unknown = spec_of('simulator.leg.link_mass=0.15', 'simulator.leg.link_inertia=0.0015')
    assert (unknown.simulator['leg.link_mass'], unknown.simulator['leg.link_inertia']) == \
        (0.15, 0.0015)
    assert (unknown.controller['leg.link_mass'], unknown.controller['leg.link_inertia']) == \
        (0.0, 0.0)
    mixed = spec_of('leg.link_mass=0.15', 'controller.leg.link_mass=0.1')
    assert (mixed.simulator['leg.link_mass'], mixed.controller['leg.link_mass']) == (0.15, 0.1)
    # the simulated leg travels in the bag's metadata
    assert json.loads(unknown.custom_data()[CUSTOM_KEYS['leg']])['link_mass'] == 0.15
    for bad, message in (('leg.link_mas=0.1', 'leg.link_mas'), ('leg.link_mass=-0.1',
                                                                 'leg.link_mass'),
                         ('controller.leg.link_inertia=-1.0', 'leg.link_inertia')):
        assert main(['--backend', 'headless', '--set', bad]) == 2
        assert message in capsys.readouterr().err


class Scripted:
    """A controller stand-in: answers step k with ``commands[k]`` and records its inputs."""

    def __init__(self, commands):
        self.commands = commands
        self.inputs = []

    def step_joint_state(self, names, position, t_ns):
        self.inputs.append((tuple(names), position, t_ns))
        return SimpleNamespace(command=self.commands[len(self.inputs) - 1])


def test_lockstep_order_end_and_held_commands():
    # 10 ms at 1 kHz. answer_end: t_0 .. t_10 measured and answered, 10 plant steps (the nodes'
    # order); without it t_0 .. t_9 and the state at t_10 is left for the next run. The command
    # of step k acts over [t_k, t_k+1): the motor positions after step k are that command (ideal
    # motor); a rejected one (NaN) leaves the last good command in force.
    commands = [(0.001 * k, -0.001 * k) for k in range(11)]
    commands[4] = (math.nan, 0.0)
    sim = Simulation(LegParameters(), PlantEffects(), 1000.0)
    controller = Scripted(commands)
    steps = list(lockstep(sim, controller, ('joint1', 'joint2'), 0.01))
    assert [s.measurement.t_ns for s in steps] == [k * 1_000_000 for k in range(11)]
    assert sim.step_index == 10 and sim.termination is None
    assert [i[2] for i in controller.inputs] == [s.measurement.t_ns for s in steps]
    assert all(i[0] == ('joint1', 'joint2') for i in controller.inputs)
    reference = Simulation(LegParameters(), PlantEffects(), 1000.0)
    held = (0.0, 0.0)
    for k, step in enumerate(steps):
        assert step.state == reference.state and step.measurement == reference.measure()
        if k < 10:
            held = held if k == 4 else commands[k]
            reference.step(held)
    assert sim.state == reference.state and sim.motor == commands[9]
    part = Simulation(LegParameters(), PlantEffects(), 1000.0)
    first = list(lockstep(part, Scripted(commands), ('joint1', 'joint2'), 0.005,
                          answer_end=False))
    assert [s.measurement.t_ns for s in first] == [k * 1_000_000 for k in range(5)]
    assert part.step_index == 5


def test_lockstep_yields_the_last_step_before_a_fall():
    # Thrown at 5 rad/s from 1 rad the leg passes the fall angle 1.2 rad within 0.05 s: the step
    # whose plant step failed is yielded, then the loop ends with the simulation's termination.
    sim = Simulation(LegParameters(), PlantEffects(), 1000.0, 0,
                     joint_state_from_polar(LegModel(), 1.0, 0.6, 5.0))
    steps = list(lockstep(sim, Scripted([(0.0, 0.0)] * 1000), ('joint1', 'joint2'), 1.0))
    assert isinstance(sim.termination, FallError)
    assert 1 < len(steps) < 100 and steps[-1].measurement.t_ns == sim.t_ns


def per_message_bag(spec, path):
    """The headless run written one message at a time, as the lockstep nodes publish them.

    The reference of :func:`run_headless`'s block recording: ``/clock``, the quadruped's body
    topics, ``/joint_states``, the visual topics, the command and the controller state at each
    step, each message encoded on its own (``MessageEncoder``, ``BagVisuals.joint_state``).
    """
    from softleg_control.bags.codec import MessageEncoder
    from softleg_control.bags.recording import KNOWN_TOPICS, BagWriter
    from softleg_control.bags.visuals import run_visuals
    from softleg_control.control.controller import controller_from_parameters
    from softleg_sim.quadruped import FOOT_FIELDS, body_odometry, foot_values
    from softleg_sim.simulation import settings_from_parameters

    settings = settings_from_parameters(spec.simulator)
    sim = settings.simulation()
    controller = controller_from_parameters(spec.controller)
    encoder = MessageEncoder()
    names = list(settings.joint_names)
    with BagWriter(path, custom_data=spec.custom_data()) as bag:
        topic = {t: bag.add_topic(t, KNOWN_TOPICS[t]).write_at for t in
                 ('/clock', '/joint_states', '/motor_displacement_controller/commands',
                  '/softleg_controller/state')}
        visuals = run_visuals(bag, spec.simulator, spec.controller, with_body=True)
        quadruped = settings.robot != 'leg'
        if quadruped:
            topic.update({t: bag.add_topic(t, KNOWN_TOPICS[t]).write_at
                          for t in ('/body/odometry', '/feet/contacts')})
        for step in lockstep(sim, controller, names, settings.duration):
            m, out, t = step.measurement, step.output, step.measurement.t_ns
            topic['/clock'](encoder.clock(t), t)
            if quadruped:
                orientation, linear = body_odometry(m.body, m.body_rate)
                topic['/body/odometry'](encoder.odometry(
                    t, (m.body[0], 0.0, m.body[1]), orientation, linear,
                    (0.0, -m.body_rate[2], 0.0)), t)
                topic['/feet/contacts'](encoder.joint_state(t, FOOT_FIELDS, foot_values(m)), t)
            topic['/joint_states'](encoder.joint_state(t, names, m.position, m.velocity,
                                                       m.effort), t)
            visuals.joint_state(t, m.position, m.velocity, m.body if quadruped else None)
            topic['/motor_displacement_controller/commands'](
                encoder.float64_array(out.command), t)
            topic['/softleg_controller/state'](encoder.joint_state(
                t, controller.state_fields, controller.state_values(out)), t)


class Tap:
    """A live view's stand-in that keeps what the bag streams to it (test of the tap only)."""

    def __init__(self):
        self.topics, self.messages = [], []

    def add_topic(self, topic, msgtype, typestore):
        self.topics.append(topic)

    def write(self, topic, timestamp, data):
        self.messages.append((topic, timestamp, bytes(data)))

    def pace(self, t_ns):
        pass


@pytest.mark.parametrize('robot, duration', [('leg', 2.2), ('quadruped', 0.02)])
def test_headless_blocks_write_the_bytes_of_one_message_at_a_time(tmp_path, robot, duration,
                                                                  monkeypatch):
    # The leg: 2201 steps, hardware profile (noise, NaN state values at the first sample), in
    # blocks of 1000 (and the 201 left) across the 1 MiB chunks (three of them); the quadruped
    # with its body topics (on the pitch mode, whose normal mode, solved at start, takes a
    # fraction of sway's CPU). The block path's MCAP file and metadata equal the per-message
    # ones.
    from softleg_sim.experiment import headless

    args = ['--duration', str(duration), '--backend', 'headless']
    args += ['--robot', 'quadruped', '--mode', 'pitch'] if robot == 'quadruped' else [
        '--alpha', '0.5']
    (spec,) = build_specs(_parser().parse_args(args))
    headless.run_headless(spec, tmp_path / 'blocks')
    per_message_bag(spec, tmp_path / 'single')
    for name in ('blocks.mcap', 'metadata.yaml'):
        reference = (tmp_path / 'single' / name.replace('blocks', 'single')).read_bytes()
        assert (tmp_path / 'blocks' / name).read_bytes() == reference.replace(
            b'single', b'blocks'), name
    if robot == 'leg':   # the live view's blocks, message by message to the tap: the same bag
        monkeypatch.setattr(headless, 'LIVE_BLOCK_STEPS', 7)
        tap = Tap()
        headless.run_headless(spec, tmp_path / 'stream', live=tap)
        assert (tmp_path / 'stream' / 'stream.mcap').read_bytes() == (
            tmp_path / 'blocks' / 'blocks.mcap').read_bytes().replace(b'blocks', b'stream')
        with open(tmp_path / 'stream' / 'stream.mcap', 'rb') as stream:
            assert tap.messages == [(channel.topic, message.log_time, message.data)
                                    for _, channel, message in make_reader(stream).iter_messages(
                                        log_time_order=False)]


def test_a_stopped_headless_run_writes_the_steps_of_its_last_block(tmp_path, monkeypatch):
    # STOP during the block that holds t = 1.5 s (steps 1000..1999 of the leg's blocks of
    # BLOCK_STEPS = 1000): the run ends after that block, both blocks are in the closed bag,
    # every topic up to t = 1.999 s, and Interrupted says where it stopped (t = 2.0 s).
    import signal

    from softleg_sim.experiment import headless

    def stopping(*args, **kwargs):
        for rows in lockstep_blocks(*args, **kwargs):
            if 1_500_000_000 in rows.t_ns:
                headless.STOP.signal = signal.SIGINT
            yield rows

    monkeypatch.setattr(headless, 'lockstep_blocks', stopping)
    monkeypatch.setattr(headless.STOP, 'signal', 0)
    (spec,) = build_specs(_parser().parse_args(['--duration', '3', '--backend', 'headless',
                                                '--alpha', '0.5']))
    with pytest.raises(headless.Interrupted, match='interrupted at t = 2.0 s'):
        headless.run_headless(spec, tmp_path / 'stopped')
    counts = bag_counts(tmp_path / 'stopped')
    assert {counts[t] for t in ('/clock', '/joint_states', '/softleg_controller/state',
                                '/motor_displacement_controller/commands')} == {2000}
    assert counts['/tf'] == 200 and counts['/robot_description'] == 1
    assert load_run(tmp_path / 'stopped').t_ns[-1] == 1_999_000_000


@pytest.mark.ros
def test_a_realtime_run_completes_and_counts_what_the_loop_lost(tmp_path, capfd):
    # --realtime on whatever machine runs the suite: the three nodes in one process, paced by
    # the wall clock, may miss deadlines (a busy machine, no real-time priority); the run
    # still completes, with the analysis, and summary.json counts what was lost: the
    # recorder's joint states and the lost ones are every published one (t_0 .. t_300), each
    # recorded state answered or counted unanswered, and a warning line says so when any was.
    assert main(['--realtime', '--alpha', '0.5', '--duration', '0.3', '--no-figures',
                 '--out', str(tmp_path)]) == 0
    (run,) = json.loads((tmp_path / 'summary.json').read_text())['runs']
    assert run['status'] == 'complete'
    assert run['steps'] + run['lost_states'] == 301
    recorded = load_run(tmp_path / 'alpha_0.5')
    assert len(recorded.t_ns) == run['steps']
    assert len(recorded.command) == run['steps'] - run['unanswered'] > 0
    warned = 'the realtime loop lost' in capfd.readouterr().err
    assert warned == bool(run['lost_states'] or run['unanswered'])


@pytest.mark.ros
def test_a_second_publisher_stops_the_ros_run_in_one_line(tmp_path, capfd):
    # Another publisher of /joint_states on the run's domain (another run's simulator, a
    # `ros2 topic pub`): the controller follows one source and counts the other's messages
    # as foreign; the runner then stops the run with one line naming the node, the topic and
    # the domain, exit 1, instead of a stalled lockstep loop or two runs mixed in one bag.
    import threading
    import time

    import rclpy
    from sensor_msgs.msg import JointState

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('intruder', context=context)
    publisher = node.create_publisher(JointState, '/joint_states', 10)
    stop = threading.Event()

    def intrude():
        while not stop.is_set():
            publisher.publish(JointState(name=['joint1', 'joint2'], position=[0.1, 0.2]))
            time.sleep(0.01)

    thread = threading.Thread(target=intrude)
    thread.start()
    try:
        assert main(['--alpha', '0.5', '--duration', '5.0', '--no-figures',
                     '--out', str(tmp_path)]) == 1
    finally:
        stop.set()
        thread.join()
        node.destroy_node()
        rclpy.shutdown(context=context)
    err = capfd.readouterr().err
    (line,) = [x for x in err.splitlines() if 'hears a second publisher' in x]
    assert 'softleg_controller hears a second publisher on /joint_states' in line
    assert 'another run on ROS_DOMAIN_ID' in line
