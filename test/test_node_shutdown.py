"""Ctrl-C and SIGTERM end the node processes cleanly while they are busy (real DDS traffic).

The simulator and the controller run as console scripts in lockstep, exchanging messages as
fast as they can; a signal then lands while callbacks are publishing. Each process must exit on
its own with status 0 and print no traceback (a publish racing the signal's context shutdown
used to escape as ``RCLError``). The exit deadline (``EXIT_GRACE``) is lengthened to
:data:`GRACE`: a loaded machine slows a clean shutdown down; the deadline itself is
``test_clean_exit``'s, and the shutdown of a busy realtime loop in time ``make realtime``'s.
"""

import signal
import time

import pytest
from fault_tools import start_script, wait_started

pytestmark = pytest.mark.ros

GRACE = 120.0
"""[s] exit deadline of the nodes here, and the test's guard on every wait."""


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_busy_nodes_exit_cleanly_on_a_signal(sig):
    simulator = start_script('softleg-simulator', exit_grace=GRACE)
    controller = start_script('softleg-controller', exit_grace=GRACE)
    try:
        # Wait until the loop runs: the simulator logs once both ends are matched.
        assert wait_started(simulator, GRACE), 'the simulator never started stepping'
        time.sleep(1.0)  # lockstep steps in flight (how many does not matter)
        for process in (controller, simulator):
            process.send_signal(sig)
        outputs = [process.communicate(timeout=2 * GRACE)[0]
                   for process in (controller, simulator)]
    finally:
        for process in (controller, simulator):
            if process.poll() is None:
                process.kill()
                process.wait()
    for name, process, output in zip(('controller', 'simulator'), (controller, simulator),
                                     outputs, strict=True):
        assert process.returncode == 0, f'{name} exited with {process.returncode}:\n{output}'
        assert 'Traceback' not in output, f'{name} printed a traceback:\n{output}'
