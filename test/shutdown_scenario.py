"""Issue 24's shutdown scenario, repeated: every node must be gone within its exit deadline.

Not a pytest module (a tool, like ``soak.py``): ``python test/shutdown_scenario.py [TRIALS]``.
Each trial starts the simulator (lockstep, the config's endless run), the controller and the
recorder as console scripts on an isolated DDS domain, waits for the loop to run and ``HOLD``
seconds more, SIGKILLs the recorder, then sends SIGINT to the simulator and the controller at
once and measures [s, wall clock] until each process has ended. One line per trial, then the
count of trials in which both ended within ``EXIT_GRACE`` (the README's promise); the logs
of a trial that did not. Exit status 0 when every trial held.
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fault_tools import Processes, wait_for_line  # noqa: E402

from softleg_control.ros.node_main import EXIT_GRACE  # noqa: E402

HOLD = 1.0
"""Wall time [s] the loop runs after its first state before the recorder is killed."""
STARTED = 'publishing the state at t = 0'


def trial(work: Path, index: int) -> tuple[float, float, int | None, int | None, str]:
    """One trial: the nodes' end times [s] after SIGINT, their statuses, their logs since.

    Returns ``(simulator end, controller end, simulator status, controller status, logs)``.
    """
    env = dict(os.environ, ROS_DOMAIN_ID=str(100 + (os.getpid() + index) % 90))
    with Processes(work, env) as p:
        p.start('simulator', 'softleg-simulator')
        p.start('controller', 'softleg-controller')
        p.start('recorder', 'softleg-record', '-p',
                f'softleg_recorder:output:={work / "bag"}')
        if not wait_for_line(p, 'simulator', STARTED, 120.0):
            raise RuntimeError(f'trial {index}: the loop never started:\n{p.log("simulator")}')
        time.sleep(HOLD)
        p.kill('recorder')
        before = {name: len(p.log(name)) for name in ('simulator', 'controller')}
        start = time.monotonic()
        for name in ('simulator', 'controller'):
            p[name].send_signal(signal.SIGINT)
        ends = {}
        while len(ends) < 2 and time.monotonic() - start < 60.0:
            for name in ('simulator', 'controller'):
                if name not in ends and p[name].poll() is not None:
                    ends[name] = time.monotonic() - start
            time.sleep(0.005)
        logs = ''.join(f'--- {name} after SIGINT:\n{p.log(name)[before[name]:]}'
                       for name in ('simulator', 'controller'))
        return (ends.get('simulator', float('inf')), ends.get('controller', float('inf')),
                p['simulator'].poll(), p['controller'].poll(), logs)


def main() -> int:
    trials = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    held = 0
    worst = 0.0
    for index in range(trials):
        with tempfile.TemporaryDirectory() as tmp:
            simulator, controller, sim_status, ctl_status, logs = trial(Path(tmp), index)
        ok = max(simulator, controller) <= EXIT_GRACE
        held += ok
        worst = max(worst, simulator, controller)
        print(f'trial {index + 1}: simulator ended {simulator:.3f} s after SIGINT (status '
              f'{sim_status}), controller {controller:.3f} s (status {ctl_status})'
              f'{"" if ok else f"  OVER {EXIT_GRACE} s"}', flush=True)
        if not ok:
            print(logs, flush=True)
    print(f'{held} of {trials} trials: both nodes ended within {EXIT_GRACE} s of SIGINT '
          f'(slowest {worst:.3f} s)')
    return 0 if held == trials else 1


if __name__ == '__main__':
    sys.exit(main())
