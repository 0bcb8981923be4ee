"""Every node ends on SIGINT or SIGTERM whatever it is doing (softleg_control.ros.node_main).

The three processes of a realtime run, busy at 1 kHz, get the signal together: each exits on
its own (status 0, no traceback, not the watcher's forced exit). A node stuck in a callback is
ended by the watcher after ``EXIT_GRACE``, with its threads' stacks on stderr (status 1).
"""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from fault_tools import start_script, wait_started

from softleg_control.ros.node_main import EXIT_GRACE, WATCH_MARGIN

pytestmark = pytest.mark.ros

COMMANDS = {
    'simulator': ('softleg-simulator', '-p', 'softleg_simulator:wait_for_subscribers:=2',
                  '-p', 'softleg_simulator:mode:=realtime'),
    'controller': ('softleg-controller',),
    'recorder': ('softleg-record',),
}


@pytest.mark.realtime
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_the_busy_realtime_processes_exit_on_their_own(sig, tmp_path):
    processes = {}
    try:
        for name, command in COMMANDS.items():
            extra = ('-p', f'softleg_recorder:output:={tmp_path / "bag"}') if (
                name == 'recorder') else ()
            processes[name] = start_script(*command, *extra)
        assert wait_started(processes['simulator'], 60.0), 'the simulator never started'
        time.sleep(1.5)   # the loop runs at 1 kHz, /diagnostics publishes, the bag flushes
        for process in processes.values():
            process.send_signal(sig)
        outputs = {name: p.communicate(timeout=30.0)[0] for name, p in processes.items()}
    finally:
        for process in processes.values():
            if process.poll() is None:
                process.kill()
                process.wait()
    for name, process in processes.items():
        output = outputs[name]
        assert process.returncode == 0, f'{name} exited with {process.returncode}:\n{output}'
        assert 'Traceback' not in output and 'still running' not in output, output
    assert 'deadlines:' in outputs['simulator'] and 'deadlines:' in outputs['controller']
    assert (tmp_path / 'bag' / 'metadata.yaml').is_file()   # the recorder closed its bag


STUCK = textwrap.dedent('''
    import sys, time
    from rclpy.node import Node
    from softleg_control.ros.node_main import run_node

    class Stuck(Node):
        def __init__(self):
            super().__init__('stuck')
            self.create_timer(0.05, self.hang)

        def hang(self):
            print('in the callback', flush=True)
            time.sleep(60.0)

    sys.exit(run_node('stuck', Stuck))
''')


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_node_stuck_in_a_callback_is_ended_after_the_grace(sig):
    process = subprocess.Popen([sys.executable, '-c', STUCK], env=os.environ.copy(),
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert process.stdout.readline().strip() == 'in the callback'
        process.send_signal(sig)
        output = process.communicate(timeout=30.0)[0]
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 1, output
    assert f'still running {EXIT_GRACE - WATCH_MARGIN:g} s after {signal.Signals(sig).name}' \
        in output, output
    assert 'in hang' in output   # the stack of the thread stuck in the callback
