"""Ctrl-C and SIGTERM end the node processes cleanly while they are busy (real DDS traffic).

The simulator and the controller run as console scripts in lockstep, exchanging about a
thousand messages per second; a signal then lands while callbacks are publishing. Each process
must exit with status 0 and print no traceback (a publish racing the signal's context shutdown
used to escape as ``RCLError``).
"""

import signal
import time

import pytest
from fault_tools import start_script, wait_started

pytestmark = pytest.mark.ros


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_busy_nodes_exit_cleanly_on_a_signal(sig):
    simulator = start_script('softleg-simulator')
    controller = start_script('softleg-controller')
    try:
        # Wait until the loop runs: the simulator logs once both ends are matched.
        assert wait_started(simulator, 30.0), 'the simulator never started stepping'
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
