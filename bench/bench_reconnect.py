"""Peer restarts: how often the loop reconnects after a SIGKILLed peer is started again.

``python bench/bench_reconnect.py [--peer controller|simulator] [--restarts 70] [--timeout 30]
[--env KEY=VALUE ...]``

A realtime simulator (1 kHz, ``config/softleg.yaml``, ``SCHED_FIFO`` where allowed) and a
controller; then ``--restarts`` times: SIGKILL the peer (``--peer``, default the controller),
start a new one, and wait up to ``--timeout`` s of wall time for the survivor to say the loop
is closed again, i.e. both directions reconnected:

- a new controller: the simulator's ``command received: control resumed`` (its watchdog applied
  the safe command at the kill; a command arrives only once the new controller got joint
  states, one command per state);
- a new simulator: the controller's ``good joint states again: control resumed`` (its first
  state after the kill is refused, the clock having jumped back; the next is controlled), and
  then the new simulator alive :data:`SETTLE` s later with the commands reaching it: its
  watchdog quiet (no ``no command for command_timeout``) or resumed (``command received``).

``--env`` sets variables of every process (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``,
``FASTRTPS_DEFAULT_PROFILES_FILE=...``). Prints each restart, the reconnected count out of
``--restarts``, the time to reconnect (p50, max) and the Fast DDS shared-memory segments the
processes map (``/dev/shm/fastrtps_*``), then the load (``os.getloadavg``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))

import verdict  # noqa: E402
from fault_tools import LOOP, PLANT, STARTED, Processes, realtime_simulator  # noqa: E402

RESUMED = {'controller': ('simulator', 'command received: control resumed'),
           'simulator': ('controller', 'good joint states again: control resumed')}
"""Per peer restarted: the survivor and the line it logs once the loop is closed again."""

SETTLE = 0.5
"""Wall time [s] a new simulator must run commanded after the controller's line."""


def shm_mapped(pids) -> int:
    """Fast DDS shared-memory files (``/dev/shm/fastrtps_*``) mapped by the processes ``pids``."""
    names = set()
    for pid in pids:
        try:
            maps = Path(f'/proc/{pid}/maps').read_text()
        except OSError:
            continue
        names.update(line.split()[-1] for line in maps.splitlines() if '/dev/shm/fastrtps' in line)
    return len(names)


def wait_count(processes: Processes, name: str, text: str, count: int, timeout: float) -> bool:
    """Poll the log of ``name`` every 20 ms until ``text`` occurs ``count`` times."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if processes.log(name).count(text) >= count:
            return True
        if processes[name].poll() is not None:
            return False
        time.sleep(0.02)
    return False


def commanded(processes: Processes, name: str, timeout: float) -> bool:
    """Whether the simulator ``name`` runs, its commands arriving, :data:`SETTLE` s from now."""
    time.sleep(SETTLE)
    deadline = time.monotonic() + timeout
    while processes[name].poll() is None:
        log = processes.log(name)
        if 'no command for command_timeout' not in log or 'command received' in log:
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return False


def start_peer(p: Processes, peer: str, k: int) -> None:
    """Start instance ``k`` of ``peer``, named ``<peer><k>``."""
    if peer == 'controller':
        p.start(f'controller{k}', 'softleg-controller', fifo=LOOP)
    else:
        p.start(f'simulator{k}', 'softleg-simulator', *realtime_simulator(0.0, wait=1),
                fifo=PLANT)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--peer', choices=sorted(RESUMED), default='controller')
    parser.add_argument('--restarts', type=int, default=70)
    parser.add_argument('--timeout', type=float, default=30.0)
    parser.add_argument('--env', action='append', default=[], metavar='KEY=VALUE')
    args = parser.parse_args()
    env = dict(os.environ)
    env.update(item.split('=', 1) for item in args.env)
    peer = args.peer
    survivor, resumed = RESUMED[peer]
    reconnected, times = 0, []
    with tempfile.TemporaryDirectory() as work, Processes(Path(work), env) as p:
        if peer == 'controller':
            start_peer(p, peer, 0)
            p.start('simulator', 'softleg-simulator', *realtime_simulator(0.0, wait=1),
                    fifo=PLANT)
            first_simulator = 'simulator'
        else:
            p.start('controller', 'softleg-controller', fifo=LOOP)
            start_peer(p, peer, 0)
            first_simulator = 'simulator0'
        deadline = time.monotonic() + 120
        while STARTED not in p.log(first_simulator) and time.monotonic() < deadline:
            time.sleep(0.05)
        if STARTED not in p.log(first_simulator):
            raise RuntimeError(f'the simulator did not start in 120 s\n{p.log(first_simulator)}')
        time.sleep(1.0)
        segments = shm_mapped(x.pid for x in p.processes.values())
        for k in range(1, args.restarts + 1):
            count = p.log(survivor).count(resumed)
            p.kill(f'{peer}{k - 1}')
            time.sleep(0.2)   # the survivor's watchdog applies the safe command
            start = time.monotonic()
            start_peer(p, peer, k)
            ok = wait_count(p, survivor, resumed, count + 1, args.timeout)
            if ok and peer == 'simulator':
                ok = commanded(p, f'simulator{k}', args.timeout)
            took = time.monotonic() - start
            reconnected += ok
            if ok:
                times.append(took)
            print(f'restart {k}: {"reconnected" if ok else "NOT reconnected"} after {took:.2f} s',
                  flush=True)
            if p[survivor].poll() is not None:
                print(p.log(survivor)[-2000:])
                break
    print(f'{peer} restarted: reconnected {reconnected} of {args.restarts}; time to reconnect '
          f'p50 {statistics.median(times) if times else float("nan"):.2f} s, max '
          f'{max(times) if times else float("nan"):.2f} s; shared-memory files mapped by the loop '
          f'{segments}; env {args.env or "-"}')
    passed = reconnected == args.restarts
    print(f'target: all {args.restarts} reconnected  {verdict.verdict(passed)}')
    return 0 if passed else verdict.MISSED


if __name__ == '__main__':
    sys.exit(verdict.run(main))
