"""A controller-only install runs the controller node: none of the extras' libraries is imported.

The controller node runs in a subprocess whose imports of numba, llvmlite, rosbags, mcap,
matplotlib, mujoco, dask, distributed, foxglove and PIL fail (a ``sys.meta_path`` finder put
first by a ``-c`` bootstrap, which also prints every import it refused), against the full
simulator in lockstep: every joint state of a 1 s run must be answered by a command, and the
only import tried may be numba's (``softleg_control.jit`` probes it, then runs the Python
step). Under ``make controller-venv`` (``SOFTLEG_CONTROLLER_VENV`` set) the controller is the
one installed in that venv by ``pip install .`` alone, with the venv's own rclpy.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from ros_helpers import spin_until

BLOCKED = ('numba', 'llvmlite', 'rosbags', 'mcap', 'matplotlib', 'mujoco', 'dask',
           'distributed', 'foxglove', 'PIL')

BOOTSTRAP = textwrap.dedent(f'''
    import sys

    class Blocker:
        """Refuse the extras' libraries, as an install without them would."""

        def find_spec(self, name, path=None, target=None):
            if name.partition('.')[0] in {BLOCKED!r}:
                print(f'blocked import: {{name}}', file=sys.stderr, flush=True)
                raise ImportError(f'{{name}} is not installed', name=name)
            return None

    sys.meta_path.insert(0, Blocker())
    import softleg_control
    print(f'softleg_control from {{softleg_control.__file__}}', file=sys.stderr, flush=True)
    from softleg_control.ros.controller_node import main
    sys.exit(main())
''')

SIMULATOR = 'import sys; from softleg_sim.ros.simulator_node import main; sys.exit(main())'

DURATION = 1.0
"""Simulated seconds of the run [s]: 1000 joint states at the default 1 kHz."""

# Lockstep with no wall-clock limit: the simulator waits for every answer however loaded the
# machine (no lockstep timeout), and the controller's watchdog runs on /clock, so that it sends
# no safe command into the paused lockstep (config/softleg.yaml's use_sim_time).
SIMULATOR_ARGS = ('--ros-args', '-p', f'duration:={DURATION}', '-p', 'lockstep_timeout:=600.0')
CONTROLLER_ARGS = ('--ros-args', '-p', 'use_sim_time:=true')


def _controller_command() -> tuple[list[str], dict[str, str]]:
    """The controller's argv and environment: this venv's, or the controller-only venv's."""
    venv = os.environ.get('SOFTLEG_CONTROLLER_VENV')
    env = dict(os.environ)
    if not venv:
        return [sys.executable, '-c', BOOTSTRAP, *CONTROLLER_ARGS], env
    env.pop('PYTHONPATH', None)   # the venv's installed copy, not this tree
    env['AMENT_PREFIX_PATH'] = venv
    env['PATH'] = f'{venv}/bin{os.pathsep}{env["PATH"]}'
    return [f'{venv}/bin/python', '-c', BOOTSTRAP, *CONTROLLER_ARGS], env


@pytest.mark.ros
def test_the_controller_answers_the_simulator_without_the_extras(ros_context, tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray

    from softleg_control.topics import COMMANDS

    node = rclpy.create_node('controller_only_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    # A listener of the commands, to see what they are (on a loaded machine it may miss some:
    # the simulator's own count says whether each state was answered).
    commands = []
    node.create_subscription(Float64MultiArray, COMMANDS,
                             lambda msg: commands.append(tuple(msg.data)), 10)
    argv, env = _controller_command()
    controller_log = tmp_path / 'controller.log'
    with controller_log.open('w') as log:
        # cwd: not the source tree, which ``-c`` would put first on sys.path
        controller = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                                      text=True, cwd=tmp_path)
    simulator = subprocess.Popen(
        [sys.executable, '-c', SIMULATOR, *SIMULATOR_ARGS],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        spin_until(executor, lambda: simulator.poll() is not None or controller.poll()
                   is not None, timeout=600.0)
    finally:
        for process in (simulator, controller):
            if process.poll() is None:
                process.send_signal(signal.SIGINT)   # the nodes' clean end
        sim_output = simulator.communicate(timeout=60.0)[0]
        controller.wait(timeout=60.0)
        node.destroy_node()
    output = controller_log.read_text()
    assert controller.returncode == 0, output
    assert simulator.returncode == 0, sim_output   # the run completed, the leg did not fall
    refused = {line.split(': ', 1)[1].partition('.')[0] for line in output.splitlines()
               if line.startswith('blocked import: ')}
    assert refused <= {'numba'}, output
    venv = os.environ.get('SOFTLEG_CONTROLLER_VENV')
    origin = next(line for line in output.splitlines() if 'softleg_control from ' in line)
    if venv:
        assert Path(origin.split(' from ', 1)[1]).resolve().is_relative_to(Path(venv).resolve())
    # Lockstep at 1 kHz for DURATION: 1000 steps, each taken on a command that answered its
    # state (no lockstep timeout can have passed), counted by the simulator as fresh.
    assert f'after {round(1000 * DURATION)} steps' in sim_output, sim_output
    fresh = re.search(r'(\d+) (?:ticks|steps): (\d+) (?:fresh|commands answered)', sim_output)
    assert fresh is not None and int(fresh[2]) == round(1000 * DURATION), sim_output
    assert commands and max(abs(d) for command in commands for d in command) > 0.0, commands


@pytest.mark.unit
def test_a_missing_extra_is_one_error_naming_it(monkeypatch):
    from softleg_control.errors import MissingExtraError
    from softleg_control.extras import require

    monkeypatch.setitem(sys.modules, 'mujoco', None)   # import mujoco now fails
    with pytest.raises(MissingExtraError) as err:
        require('mujoco', 'the MuJoCo engine')
    assert str(err.value) == 'the MuJoCo engine needs mujoco: pip install softleg[sim]'
    assert isinstance(err.value, ImportError)
    monkeypatch.setitem(sys.modules, 'rosbags.typesys', None)
    with pytest.raises(MissingExtraError, match=r'needs rosbags: pip install softleg\[analysis\]'):
        require('rosbags.typesys', 'a rosbags typestore (bags)')
