"""Ctrl-C and SIGTERM end the node processes cleanly while they are busy (real DDS traffic).

The simulator and the controller run as console scripts in lockstep, exchanging about a
thousand messages per second; a signal then lands while callbacks are publishing. Each process
must exit with status 0 and print no traceback (a publish racing the signal's context shutdown
used to escape as ``RCLError``).
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from softleg_control.config import config_file


def _start(executable, *ros_args):
    path = Path(sys.executable).with_name(executable)  # the console script of this environment
    assert path.is_file(), f'{executable} is not installed beside {sys.executable}'
    return subprocess.Popen(
        [str(path), '--ros-args', '--params-file', str(config_file()), *ros_args],
        env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_busy_nodes_exit_cleanly_on_a_signal(sig):
    simulator = _start('softleg-simulator')
    controller = _start('softleg-controller')
    try:
        # Wait until the loop runs: the simulator logs once both ends are matched.
        deadline = time.monotonic() + 30.0
        lines = []
        while time.monotonic() < deadline:
            line = simulator.stdout.readline()
            lines.append(line)
            if 'publishing the state at t = 0' in line:
                break
        else:
            pytest.fail(f'the simulator never started stepping: {lines}')
        time.sleep(1.0)  # about a thousand lockstep steps in flight
        for process in (controller, simulator):
            process.send_signal(sig)
        outputs = [process.communicate(timeout=20.0)[0] for process in (controller, simulator)]
    finally:
        for process in (controller, simulator):
            if process.poll() is None:
                process.kill()
                process.wait()
    for name, process, output in zip(('controller', 'simulator'), (controller, simulator),
                                     outputs, strict=True):
        assert process.returncode == 0, f'{name} exited with {process.returncode}:\n{output}'
        assert 'Traceback' not in output, f'{name} printed a traceback:\n{output}'
