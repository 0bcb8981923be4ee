"""A new user's first hour (issue 14).

Typos refused with the name meant, an integer taken for a double, one rule for output folders,
``--help`` of the nodes, the replay of a by-hand bag, Ctrl-C of the experiment.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from ros_helpers import domain_id

from softleg_control.bags.reading import load_run
from softleg_control.bags.replay import replay
from softleg_control.config import config_file, did_you_mean, load_parameters
from softleg_control.errors import ConfigError, OutputError, ParameterError
from softleg_control.tools.output import output_file, output_folder

CONFIG = config_file()


# ----------------------------------------------------------------- typos


def test_did_you_mean_names_the_closest_known_name_or_nothing():
    assert did_you_mean('kpp', ['kd', 'kp', 'alpha']) == " (did you mean 'kp'?)"
    assert did_you_mean('alpah', ['kd', 'kp', 'alpha']) == " (did you mean 'alpha'?)"
    assert did_you_mean('zzzzzz', ['kd', 'kp', 'alpha']) == ''


@pytest.mark.parametrize('text, message', [
    ('softleg_controler:\n  ros__parameters:\n    kp: 300.0\n',
     "unknown node section 'softleg_controler' (did you mean 'softleg_controller'?)"),
    ('leg:\n  mass: 3.0\n', "section 'leg' lacks \"ros__parameters\""),
    ('/**:\n  ros__parameters: [\n', 'could not read parameters from'),
])
def test_parameter_files_a_node_would_misread_are_refused_in_one_line(tmp_path, text, message):
    path = tmp_path / 'my_leg.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError) as error:
        load_parameters(path, 'softleg_controller')
    assert message in str(error.value) and str(path) in str(error.value)
    assert '\n' not in str(error.value)


def test_other_nodes_sections_are_left_to_them(tmp_path):
    path = tmp_path / 'system.yaml'
    path.write_text(CONFIG.read_text() + 'camera_driver:\n  ros__parameters:\n    fps: 30\n')
    assert load_parameters(path, 'softleg_controller') == load_parameters(CONFIG,
                                                                          'softleg_controller')


def _node(context, make_node, **overrides):
    from rclpy.parameter import Parameter

    return make_node(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in overrides.items()])


@pytest.mark.ros
def test_nodes_refuse_unknown_parameters_with_the_name_meant(ros_context):
    from softleg_control.ros.controller_node import ControllerNode
    from softleg_sim.ros.simulator_node import SimulatorNode

    with pytest.raises(ParameterError, match=r"unknown parameter 'alpah' of softleg_controller "
                                             r"\(did you mean 'alpha'\?\)"):
        _node(ros_context, ControllerNode, alpah=0.7)
    with pytest.raises(ParameterError, match=r"'effects.dampin' of softleg_simulator \(did you "
                                             r"mean 'effects.damping'\?\)"):
        _node(ros_context, SimulatorNode, **{'effects.dampin': 0.1})


@pytest.mark.ros
def test_a_live_change_of_an_undeclared_parameter_is_refused_naming_it(ros_context):
    from rclpy.parameter import Parameter

    from softleg_control.ros.controller_node import ControllerNode

    node = _node(ros_context, ControllerNode)
    try:
        result = node.set_parameters_atomically([Parameter('kpp', value=1.0)])
        assert not result.successful
        assert result.reason == "unknown parameter 'kpp' of softleg_controller (did you mean " \
                                "'kp'?)"
    finally:
        node.destroy_node()


@pytest.mark.ros
def test_the_recorder_takes_the_shared_section_but_not_a_typo(ros_context, tmp_path):
    from softleg_control.ros.recorder_node import Recorder

    node = _node(ros_context, Recorder, output=str(tmp_path / 'bag'), joint_names=['a', 'b'],
                 **{'leg.mass': 3.0})
    node.destroy_node()
    with pytest.raises(ParameterError, match=r"'qos_dept' of softleg_recorder \(did you mean "
                                             r"'qos_depth'\?\)"):
        _node(ros_context, Recorder, output=str(tmp_path / 'bag2'), qos_dept=10)


def _specs(*extra: str):
    from softleg_sim.experiment.runs import build_specs
    from softleg_sim.tools.experiment_cli import _parser

    return build_specs(_parser().parse_args(['--backend', 'headless', '--alpha', '0.5',
                                             *extra]))


def test_experiment_set_refuses_unknown_names_and_the_sweeps_alpha():
    with pytest.raises(ConfigError, match=r"softleg_controller has no parameter 'kpp' \(did "
                                          r"you mean 'kp'\?\)"):
        _specs('--set', 'controller.kpp=300.0')
    with pytest.raises(ConfigError, match='the sweep sets alpha; give it as --alpha'):
        _specs('--set', 'controller.alpha=0.7')


# ----------------------------------------------------------------- integer for double


@pytest.mark.ros
def test_an_integer_for_a_double_is_that_double(ros_context):
    from softleg_control.ros.controller_node import ControllerNode

    (spec,) = _specs('--set', 'controller.kp=300', '--set', 'simulator.effects.damping=1')
    assert type(spec.controller['kp']) is float and spec.controller['kp'] == 300.0
    assert type(spec.simulator['effects.damping']) is float
    assert json.loads(spec.custom_data()['softleg.controller'])['kp'] == 300.0
    node = _node(ros_context, ControllerNode, kp=300)
    try:
        assert node.get_parameter('kp').value == 300.0
        assert node.controller.gains.kp == 300.0
    finally:
        node.destroy_node()


def test_the_ros_sweep_stores_the_lockstep_timeout_it_runs_with():
    from softleg_sim.experiment.runs import LOCKSTEP_TIMEOUT, build_specs
    from softleg_sim.tools.experiment_cli import _parser

    (spec,) = build_specs(_parser().parse_args(['--alpha', '0.5', '--backend', 'ros']))
    stored = json.loads(spec.custom_data()['softleg.simulator'])
    configured = load_parameters(CONFIG, 'softleg_simulator')['lockstep_timeout']
    assert stored['lockstep_timeout'] == max(configured, LOCKSTEP_TIMEOUT)
    assert stored['wait_for_subscribers'] == 2


# ----------------------------------------------------------------- output folders


def test_one_rule_for_output_paths(tmp_path):
    file = output_file(tmp_path / 'a' / 'b' / 'm.json')
    assert file.parent.is_dir() and not file.exists()
    folder = output_folder(tmp_path / 'c' / 'figures')
    assert folder.is_dir()
    (tmp_path / 'README.md').write_text('x')
    with pytest.raises(OutputError, match='is a file, not a folder'):
        output_folder(tmp_path / 'README.md')
    with pytest.raises(OutputError, match='is a file, not a folder'):
        output_file(tmp_path / 'README.md' / 'm.json')
    with pytest.raises(OutputError, match='is a folder, not a file'):
        output_file(folder)


def test_rollout_writes_into_a_missing_folder_and_survives_a_closed_pipe(tmp_path):
    from softleg_sim.tools.rollout_cli import main

    out = tmp_path / 'new' / 'traj.csv'
    assert main(['--duration', '0.05', '--rate', '100', '--out', str(out)]) == 0
    assert len(out.read_text().splitlines()) == 1 + 6
    # `softleg-rollout --out - | head -1`: no BrokenPipeError traceback
    script = ('import sys; from softleg_sim.tools.rollout_cli import main; '
              "sys.exit(main(['--duration', '20', '--rate', '1000', '--out', '-']))")
    rollout = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE)
    rollout.stdout.readline()
    rollout.stdout.close()
    assert rollout.wait() == 1   # Python's status on EPIPE (softleg_control.tools.cli)
    assert rollout.stderr.read() == b''


# ----------------------------------------------------------------- --help


@pytest.mark.parametrize('module, node', [
    ('softleg_control.ros.controller_node', 'softleg_controller'),
    ('softleg_sim.ros.simulator_node', 'softleg_simulator'),
    ('softleg_control.ros.recorder_node', 'softleg_recorder'),
])
def test_help_of_a_node_prints_its_parameters_and_starts_nothing(tmp_path, capsys, monkeypatch,
                                                                 module, node):
    import importlib

    from softleg_control.ros.node_main import declared_parameters

    monkeypatch.chdir(tmp_path)
    main = importlib.import_module(module).main
    assert main(['--help']) == 0
    text = capsys.readouterr().out
    assert f'-p {node}:NAME:=VALUE' in text
    make_node = {'softleg_controller': 'ControllerNode', 'softleg_simulator': 'SimulatorNode',
                 'softleg_recorder': 'Recorder'}[node]
    _, declared = declared_parameters(getattr(importlib.import_module(module), make_node),
                                      'output' if node == 'softleg_recorder' else '')
    for name, (_, description) in declared.items():
        assert f'  {name}' in text and description in text
    assert list(tmp_path.iterdir()) == []   # the recorder made no bag


# ----------------------------------------------------------------- replay of a by-hand bag


def test_replay_of_a_bag_without_parameters_says_so_and_takes_a_params_file(tmp_path, capsys):
    from softleg_control.bags.recording import BagWriter
    from softleg_control.tools.analyze_cli import main
    from softleg_sim.experiment.headless import run_headless

    (spec,) = _specs('--duration', '0.1', '--set', 'controller.kp=300.0')
    run_headless(spec, tmp_path / 'bag')
    assert replay(load_run(tmp_path / 'bag')).reproduced
    # the same run as the recorder stores it by hand: no custom_data
    with BagWriter(tmp_path / 'by_hand') as bag:
        from rosbags.highlevel import AnyReader

        with AnyReader([tmp_path / 'bag']) as reader:
            topics = {c.topic: bag.add_topic(c.topic, c.msgtype) for c in reader.connections}
            for connection, stamp, raw in reader.messages():
                topics[connection.topic].write(raw, stamp)
    assert main([str(tmp_path / 'by_hand'), '--replay']) == 3   # config kp 400: not the run
    err = capsys.readouterr().err
    assert err.startswith('softleg-analyze: note: by_hand stores no controller parameters '
                          "(recorded by hand?): replayed with the config's") and \
        err.count('\n') == 1, err
    params = tmp_path / 'ran.yaml'
    params.write_text(CONFIG.read_text().replace('kp: 400.0', 'kp: 300.0'))
    assert main([str(tmp_path / 'by_hand'), '--replay', '--params-file', str(params)]) == 0
    assert 'stores no controller parameters' not in capsys.readouterr().err


# ----------------------------------------------------------------- Ctrl-C


@pytest.mark.parametrize('backend', ['headless', pytest.param('ros', marks=pytest.mark.ros)])
def test_ctrl_c_of_the_experiment_keeps_what_finished(tmp_path, backend):
    out = tmp_path / 'sweep'
    env = dict(os.environ, ROS_DOMAIN_ID=domain_id(7))
    command = [sys.executable, '-m', 'softleg_sim.tools.experiment_cli', '--backend', backend,
               '--alpha', '0.2', '0.5', '0.9', '--duration', '20' if backend == 'headless'
               else '4', '--out', str(out), '--no-figures']
    sweep = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                             text=True)
    for line in sweep.stdout:   # wait for the first run to end, then press Ctrl-C
        if line.startswith('[1/3] alpha_0.2: complete'):
            break
    sweep.send_signal(signal.SIGINT)
    stdout, stderr = sweep.communicate()
    assert sweep.returncode == 128 + signal.SIGINT, stderr
    assert 'Traceback' not in stderr and 'KeyboardInterrupt' not in stderr
    assert 'SIGINT: alpha_0.5 interrupted at t = ' in stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert [run['bag'] for run in summary['runs']] == [str(out / 'alpha_0.2')]
    assert [run['status'] for run in summary['runs']] == ['complete']
    interrupted = summary['interrupted']
    assert (interrupted['run'], interrupted['signal']) == ('alpha_0.5', 'SIGINT')
    assert summary['not_run'] == ['alpha_0.9']
    assert not (out / 'alpha_0.9').exists()
    if interrupted['bag'] is None:   # stopped before the first message: no empty bag left
        assert not (out / 'alpha_0.5').exists()
    else:
        partial = load_run(Path(interrupted['bag']))   # closed: metadata.yaml, readable
        assert 0 < partial.t[-1] < 20.0


# ----------------------------------------------------------------- stale output, options


def test_a_rerun_leaves_no_figure_of_an_earlier_sweep(tmp_path, capsys):
    from softleg_sim.tools.experiment_cli import main

    out = tmp_path / 'sweep'
    argv = ['--backend', 'headless', '--alpha', '0.5', '--duration', '0.2', '--out', str(out)]
    assert main(argv) == 0
    assert (out / 'figures' / 'fig4_alpha_0.5.png').is_file()
    assert main([*argv, '--overwrite', '--no-figures', '--profile', 'ideal']) == 0
    assert list((out / 'figures').glob('*.png')) == []
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['profile'] == 'ideal' and summary['interrupted'] is None
    assert main(['--backend', 'headless', '--alpha', '0.9', '--duration', '0.2', '--out',
                 str(out), '--no-figures']) == 0
    assert "also holds bags of earlier runs, not of this sweep: ['alpha_0.5']" in \
        capsys.readouterr().out


@pytest.mark.parametrize('argv, message', [
    (['--study', 'push', '--duration', '3'], '--duration: not an option of --study'),
    (['--study', 'push', '--no-figures'], '--no-figures: not an option of --study'),
    (['--report', 'R.md'], '--report: only with --study'),
])
def test_options_that_would_be_ignored_are_refused(capsys, argv, message):
    from softleg_sim.tools.experiment_cli import main

    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_the_line_under_the_table_compares_every_energy_with_the_band(tmp_path):
    from softleg_control.bags.leg_metrics import analyze
    from softleg_sim.experiment.headless import run_headless
    from softleg_sim.tools.experiment_cli import band_line

    (spec,) = _specs('--duration', '0.2')
    run_headless(spec, tmp_path / 'bag')
    metrics = [analyze(load_run(tmp_path / 'bag'))]
    highest = metrics[0].model_energy_max
    # 0.2 s hold no full swing period (1.3 s): too short for the paper's finding
    assert 'too short to settle' in band_line(metrics, highest + 1.0)
    settled = [replace(metrics[0], period=1.29)]
    assert "the paper's finding (1)" in band_line(settled, highest + 1.0)
    assert band_line(metrics, highest) == (f'E(X) reaches E- = {highest:g} J in 1 of 1 runs '
                                           f'({metrics[0].label})')
