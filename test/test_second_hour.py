"""A new user's second hour (issue 24): ends that hold, refusals in one line.

The hard exit deadline inside the middleware (item 3), command-line parameters rcl ignores
(item 4), one line instead of a traceback (item 5), lockstep logs (item 11), the replay's
parameters (item 13). The quadruped's period (item 9) is in test_quadruped_manifold.py, beside
the normal modes it needs.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest
from ros_helpers import domain_id

from softleg_control.config import config_file
from softleg_control.ros.node_main import ABORT_MARGIN, EXIT_GRACE

CONFIG = config_file()
BIN = Path(sys.executable).parent
LONG = 120.0
"""Generous wall-time bound [s] of a process that must end (it hung for minutes before)."""


def _env() -> dict[str, str]:
    return dict(os.environ, ROS_DOMAIN_ID=domain_id(11),
                PYTHONUNBUFFERED='1')


def _one_line_error(result: subprocess.CompletedProcess, prog: str, *parts: str) -> str:
    """The one stderr line ``PROG: error: ...`` of ``result``, checked to hold ``parts``."""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in result.stderr, result.stderr
    line = lines[0]
    assert line.startswith(f'{prog}: error: '), line
    for part in parts:
        assert part in line, line
    return line


# ----------------------------------------------------------------- item 3: the hard deadline

# A node whose destruction hangs in a call that holds the GIL, as Fast DDS's participant
# destruction did inside rcl_node_fini (100 % CPU for over 10 minutes): `sum` over a range is
# one C call that never gives the GIL back, so no Python thread, timer or signal handler runs
# until it returns (about an hour). Without a signal (SPIN=done) the node's spin returns at
# once, as the simulator's does when its run is complete.
HANGING = textwrap.dedent('''
    import sys

    from rclpy.node import Node

    from softleg_control.ros.node_main import run_node

    class Hanging(Node):
        def __init__(self):
            super().__init__('hanging')
            self.create_timer(0.05, self.tick)
            self.ticked = False

        def tick(self):
            if not self.ticked:
                print('spinning', flush=True)
                self.ticked = True

        def destroy_node(self):
            print('destroying', flush=True)
            sum(range(10 ** 13))   # holds the GIL

    spin = (lambda node: 0) if sys.argv[1] == 'done' else None
    sys.exit(run_node('hanging', Hanging, args=[], spin=spin))
''')


def _hanging(mode: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-c', HANGING, mode], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _ended(process: subprocess.Popen) -> str:
    try:
        return process.communicate(timeout=LONG)[0]
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


@pytest.mark.ros
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_node_hung_in_its_destruction_holding_the_gil_ends_after_a_signal(sig):
    process = _hanging('signal')
    assert process.stdout.readline().strip() == 'spinning'
    process.send_signal(sig)
    output = _ended(process)
    # the watchdog process (no GIL needed): its line, then the stacks naming the call
    assert process.returncode == -signal.SIGABRT, output
    assert 'destroying' in output and (f'hanging: still running {EXIT_GRACE - ABORT_MARGIN:g} '
                                       f's after {signal.Signals(sig).name}') in output, output
    assert 'in destroy_node' in output, output


@pytest.mark.ros
def test_a_node_hung_in_its_destruction_after_its_run_ends_too():
    process = _hanging('done')
    output = _ended(process)
    assert process.returncode == 1, output
    assert 'Timeout (0:00:01.900000)!' in output and 'in destroy_node' in output, output


# ----------------------------------------------------------------- item 4: -p on the command line


def _node(script: str, *ros_args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / script), '--ros-args', *ros_args], env=_env(),
                          capture_output=True, text=True, timeout=LONG)


@pytest.mark.ros
@pytest.mark.parametrize('script, ros_args, parts', [
    ('softleg-controller', ['-p', 'softleg_controler:kp:=300'],
     ["unknown node 'softleg_controler'", "(did you mean 'softleg_controller'?)"]),
    ('softleg-simulator', ['-p', 'softleg_simulatr:duration:=3.0'],
     ["unknown node 'softleg_simulatr'", "(did you mean 'softleg_simulator'?)"]),
    # after the file's kp: 400.0, rcl keeps 400 and drops the string: refused all the same
    ('softleg-controller', ['--params-file', str(CONFIG), '-p', 'softleg_controller:kp:=high'],
     ["parameter 'kp' of softleg_controller must be a double, got the string 'high'"]),
    ('softleg-controller', ['-p', 'kp:=true'],
     ["parameter 'kp' of softleg_controller must be a double, got the bool True"]),
])
def test_command_line_parameters_rcl_would_ignore_are_refused_in_one_line(script, ros_args,
                                                                         parts):
    result = _node(script, *ros_args)
    assert result.returncode == 2, result.stderr
    _one_line_error(result, script, *parts)


@pytest.mark.unit
def test_the_command_line_parameters_are_read_as_rcl_reads_them():
    from softleg_control.ros.parameters import GivenParameter, command_line_parameters

    argv = ['--ros-args', '-p', 'softleg_controller:kp:=300', '--param', 'alpha:=high',
            '-r', 'a:=b', '--', '-p', 'not:=ours']
    assert command_line_parameters(argv) == [
        GivenParameter('softleg_controller', 'kp', 300, 'softleg_controller:kp:=300'),
        GivenParameter('', 'alpha', 'high', 'alpha:=high')]
    assert GivenParameter('/**', 'kp', 1, '').applies_to('softleg_controller')
    assert not GivenParameter('softleg_simulator', 'kp', 1, '').applies_to('softleg_controller')


@pytest.mark.unit
def test_wrong_type_names_the_expected_type_and_takes_an_integer_for_a_double():
    from rclpy.parameter import Parameter

    from softleg_control.ros.parameters import wrong_type

    double, integer = Parameter.Type.DOUBLE, Parameter.Type.INTEGER
    assert wrong_type('n', 'kp', double, 300) == ''
    assert wrong_type('n', 'kp', double, 300, integers=False) != ''
    assert wrong_type('n', 'seed', integer, 1.5) == \
        "parameter 'seed' of n must be an integer, got the double 1.5"
    assert wrong_type('n', 'names', Parameter.Type.STRING_ARRAY, []) == ''


# ----------------------------------------------------------------- item 5: one line, no traceback


def _tool(*argv: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / argv[0]), *argv[1:]], env=_env(), capture_output=True,
                          text=True, timeout=LONG, cwd=cwd)


@pytest.mark.unit
@pytest.mark.parametrize('grid, parts', [
    ('controller.alpha=abc',
     ["--grid controller.alpha=abc: parameter 'alpha' of softleg_controller must be a double, "
      "got the string 'abc'"]),
    ('controler.alpha=0.3', ["--grid 'controler.alpha=0.3'",
                             "(did you mean 'controller.alpha'?)"]),
])
def test_a_bad_grid_is_one_line_naming_the_grid(tmp_path, grid, parts):
    result = _tool('softleg-sweep', '--grid', grid, '--out', str(tmp_path / 'out'))
    assert result.returncode == 2
    _one_line_error(result, 'softleg-sweep', *parts)
    assert not (tmp_path / 'out').exists()


@pytest.mark.unit
def test_a_scheduler_address_without_a_dask_scheduler_is_one_line_and_leaves_no_output(tmp_path):
    # Whatever answers there is no Dask scheduler: a server that writes bytes and hangs up.
    server = socket.create_server(('127.0.0.1', 0))
    port = server.getsockname()[1]
    stop = threading.Event()

    def answer():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                connection, _ = server.accept()
            except TimeoutError:
                continue
            with connection:
                connection.sendall(b'HTTP/1.1 400 Bad Request\r\n\r\n' * 4 + b'\xff' * 64)

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    try:
        result = _tool('softleg-sweep', '--grid', 'controller.alpha=0.3', '--duration', '0.1',
                       '--out', str(tmp_path / 'out'), '--timeout', '5',
                       '--scheduler', f'tcp://127.0.0.1:{port}')
    finally:
        stop.set()
        thread.join()
        server.close()
    assert result.returncode == 1
    _one_line_error(result, 'softleg-sweep', f'--scheduler tcp://127.0.0.1:{port}: no Dask '
                    'scheduler there')
    assert not (tmp_path / 'out').exists()


@pytest.mark.unit
@pytest.mark.parametrize('argv', [['softleg-manifold'], ['softleg-urdf'],
                                  ['softleg-rollout', '--duration', '0.1']])
def test_a_closed_stdout_ends_a_tool_without_a_traceback(argv):
    # `softleg-manifold | head -2` once the reader is gone: a pipe without a reader from the
    # start, so that every write fails (EPIPE), however fast the tool is
    read, write = os.pipe()
    os.close(read)
    try:
        tool = subprocess.run([str(BIN / argv[0]), *argv[1:]], env=_env(), stdout=write,
                              stderr=subprocess.PIPE, timeout=LONG)
    finally:
        os.close(write)
    assert tool.returncode == 1, tool.stderr   # Python's status on EPIPE
    assert tool.stderr == b''


@pytest.mark.unit
def test_every_console_script_main_handles_a_closed_stdout():
    import importlib
    from importlib.metadata import entry_points

    scripts = [ep for ep in entry_points(group='console_scripts')
               if ep.value.startswith(('softleg_control.tools', 'softleg_sim.tools'))]
    assert len(scripts) >= 6
    for ep in scripts:
        module, _, name = ep.value.partition(':')
        main = getattr(importlib.import_module(module), name)
        assert main.__wrapped__ is not None, ep.name   # softleg_control.tools.cli.command


@pytest.mark.unit
@pytest.mark.parametrize('argv, parts', [
    (['--theta', '5'], ['the leg fell: theta = 5.0 rad']),
    (['--duration', 'nan'], ['--duration must be a finite number >= 0, got nan']),
    (['--x1', '0.1'], ['a joint initial state needs both --x1 and --x2']),
])
def test_rollout_refusals_are_one_line_without_the_usage(argv, parts):
    result = _tool('softleg-rollout', *argv)
    assert result.returncode == 2 and result.stdout == ''
    _one_line_error(result, 'softleg-rollout', *parts)


# ----------------------------------------------------------------- item 11: lockstep logs


@pytest.mark.unit
def test_the_lockstep_summary_leaves_out_wall_lateness():
    from softleg_control.diagnostics import LoopStatistics

    period = 1_000_000
    stats = LoopStatistics(period)
    # lockstep at half real time: 10 steps of 1 ms simulated, 2 ms of wall time each
    for k in range(10):
        stats.published(2 * k * period, k * period)
        stats.command_received(2 * k * period + 100_000)
    report = stats.report(18 * period)   # at the last state's publication
    realtime, lockstep = report.summary(), report.summary(realtime=False)
    assert 'overruns' in realtime and 'lateness' in realtime
    assert 'overruns' not in lockstep and 'lateness' not in lockstep and 'lag' not in lockstep
    # 9 closed windows, each answered; 9 ms simulated (first state to the last) in 18 ms wall
    assert lockstep.startswith('10 steps: 9 commands answered their state, 0 late, 0 missing')
    assert '(0.50x real time)' in lockstep, lockstep


@pytest.mark.unit
def test_no_log_line_starts_with_a_carriage_return_off_a_terminal(tmp_path):
    result = _tool('softleg-experiment', '--alpha', '0.5', '--duration', '0.2', '--out',
                   str(tmp_path / 'out'), '--no-figures', cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert '\r' not in result.stdout + result.stderr
    assert any(line.startswith('[1/1] alpha_0.5: complete') for line in
               result.stdout.splitlines()), result.stdout


# ----------------------------------------------------------------- item 12: figures, lines


@pytest.mark.unit
def test_labels_name_the_runs_law():
    from types import SimpleNamespace

    from softleg_control.bags.runs import run_label

    def run(**controller):
        return SimpleNamespace(name='bag', parameters={'controller': controller})

    assert run_label(run(regulator='bang_bang', alpha=0.5)) == 'alpha = 0.5 N m'
    assert run_label(run(regulator='adaptive', robot='quadruped', mode='sway', alpha=0.0,
                         amplitude_target=0.05)) == 'sway x 0.05 m (adaptive)'
    assert run_label(run(regulator='adaptive', alpha=0.0, energy_lower=21.0,
                         energy_upper=22.0)) == 'adaptive, band [21.0, 22.0] J'
    assert run_label(SimpleNamespace(name='bag', parameters={})) == 'bag'


@pytest.mark.unit
def test_heat_map_text_is_dark_on_light_cells_and_light_on_dark_ones():
    import matplotlib

    from softleg_sim.tools.sweep import key_label, text_colour

    viridis = matplotlib.colormaps['viridis']
    assert text_colour(viridis(1.0)) == 'k'   # yellow
    assert text_colour(viridis(0.0)) == 'w'   # dark purple
    assert key_label('controller.alpha') == 'controller.alpha [N m]'
    assert key_label('leg.stiffness') == 'leg.stiffness [N m/rad]'
    assert key_label('controller.regulator') == 'controller.regulator'   # no unit


@pytest.mark.unit
def test_the_energy_figure_says_what_it_draws(tmp_path):
    import matplotlib

    matplotlib.use('Agg')
    import argparse

    import matplotlib.pyplot as plt

    from softleg_control.bags.figures import write_figures
    from softleg_control.bags.reading import load_run
    from softleg_sim.experiment.headless import run_headless
    from softleg_sim.experiment.runs import build_specs

    args = argparse.Namespace(config='softleg.yaml', duration=0.3, realtime=False,
                              profile='ideal', seed=None, set=[], alpha=[0.5],
                              backend='headless')
    (spec,) = build_specs(args)
    run_headless(spec, tmp_path / 'bag')
    titles = []
    real_savefig = plt.Figure.savefig

    def savefig(fig, path, *a, **k):   # written as .NAME.PID.tmp.png, renamed to NAME.png
        stem = Path(path).name.split('.')[1]
        titles.append((f'{stem}{Path(path).suffix}', [ax.get_title() for ax in fig.axes]))
        return real_savefig(fig, path, *a, **k)

    plt.Figure.savefig = savefig
    try:
        write_figures([load_run(tmp_path / 'bag')], tmp_path / 'figures')
    finally:
        plt.Figure.savefig = real_savefig
    energy = dict(titles)['energy.png'][0]
    assert energy == ('model energy E(X, Xdot), true energy (dashed) and the band [E-, E+] '
                      '(dotted)'), energy
    assert dict(titles)['fig4_bag.png'][0].startswith('alpha = 0.5 N m')
