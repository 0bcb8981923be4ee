"""Starvation: the loop's three processes without real-time priority, CPU hogs beside them.

The README's three console scripts in realtime at 1 kHz at normal priority (no ``SCHED_FIFO``),
then 3 busy loops per core (``python -c 'while True: pass'``, the loop's own priority) for
:data:`HOLD` s mid-run. A starved simulator steps the periods it reaches too late with the safe
command (``max_lag``), a starved controller answers too old states with it (``max_state_age``):
the leg is left passive, never driven on commands for states it has left. Checked from the bag:
the leg never reaches the singularity nor falls (the run completes), ``/diagnostics`` says ERROR
with the cause during the starvation, and control is back within :data:`RECOVERY` s of the
hogs' end. The swing runs on the ``ideal`` profile in the band (as ``test_faults.py``): the
passive leg keeps its energy there, so the band is held throughout and what recovery measures
is the controller's answers. ``make faults`` runs it with ``-s`` and prints the figures.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import fault_tools
import numpy as np
import pytest
from fault_tools import (
    BAND,
    LOOP,
    PLANT,
    RECORDER,
    STARTED,
    Processes,
    realtime_simulator,
    wait_for_line,
)

from softleg_control.bags.analysis import load_run

pytestmark = pytest.mark.realtime

IDEAL = ('-p', 'softleg_simulator:profile:=ideal')
IN_BAND = ('-p', 'softleg_simulator:initial.theta:=0.335')   # 21.5 J at rest: the band's centre
HOGS_PER_CORE = 3
BEFORE, HOLD, AFTER = 3.0, 5.0, 5.0
"""Wall time [s] from the first state to the hogs, the hogs' time, and the run after them."""
RECOVERY = 2.0
"""Longest time [s] from the hogs' end to control back (the brief's bound)."""
WINDOW = 0.25
"""Window [s, simulated time] of the controlled share that marks control back: half the share
before the hogs (the loop at normal priority on a busy machine is starved at times without
hogs too: the baseline is the machine's, not an ideal one)."""
ERROR = 2   # diagnostic_msgs/DiagnosticStatus.ERROR
LOG_STAMP = re.compile(r'\[(\d+\.\d+)\] \[softleg_simulator\]: [^\n]*' + re.escape(STARTED))
"""The simulator's log line of its first state: its stamp is the wall time [s, system clock]
simulated time counts from."""


def _diagnostics(bag) -> list[tuple[float, str, int, str]]:
    """``(t [s, simulated], name, level, message)`` of every status on the bag's /diagnostics."""
    from rosbags.highlevel import AnyReader

    from softleg_control.bags.recording import jazzy_typestore

    store = jazzy_typestore()
    out = []
    with AnyReader([bag], default_typestore=store) as reader:
        connections = [c for c in reader.connections if c.topic == '/diagnostics']
        for connection, timestamp, raw in reader.messages(connections=connections):
            for status in store.deserialize_cdr(raw, connection.msgtype).status:
                out.append((timestamp * 1e-9, status.name, int(status.level), status.message))
    return out


def starvation(work, hogs_per_core: int = HOGS_PER_CORE, stop: bool = False) -> dict:
    """One run: the three processes, ``hogs_per_core`` busy loops per core for :data:`HOLD` s.

    ``stop``: instead of hogs, the three processes run under ``SCHED_FIFO`` (``fault_tools``'
    priorities, when granted: the machine's other work cannot starve them) and are stopped
    whole (SIGSTOP) for :data:`HOLD` s, then continued.

    Returns the bag's run, its diagnostics, the logs, the hogs' start and end [s, wall time
    from the first state, which simulated time follows: from the stamp of the simulator's log
    line, not from when this process read it, which a busy machine delays] and the simulator's
    exit status.
    """
    bag = work / 'bag'
    duration = BEFORE + HOLD + AFTER
    hogs: list[subprocess.Popen] = []
    fifo = dict.fromkeys(('recorder', 'controller', 'simulator')) if not stop else {
        'recorder': RECORDER, 'controller': LOOP, 'simulator': PLANT}
    with Processes(work) as p:
        p.start('recorder', 'softleg-record', '-p', f'softleg_recorder:output:={bag}',
                fifo=fifo['recorder'])
        p.start('controller', 'softleg-controller', fifo=fifo['controller'])
        p.start('simulator', 'softleg-simulator', *realtime_simulator(duration), *IDEAL,
                *IN_BAND, fifo=fifo['simulator'])
        assert wait_for_line(p, 'simulator', STARTED, 120), p.log('simulator')
        t0 = float(LOG_STAMP.search(p.log('simulator')).group(1))
        time.sleep(max(0.0, t0 + BEFORE - time.time()))
        start = time.time() - t0
        loop = [p[name].pid for name in fifo] if stop else []
        try:
            for pid in loop:
                os.kill(pid, signal.SIGSTOP)
            for _ in range(0 if stop else hogs_per_core * os.cpu_count()):
                hogs.append(subprocess.Popen([sys.executable, '-c', 'while True: pass']))
            time.sleep(HOLD)
        finally:
            for pid in loop:
                os.kill(pid, signal.SIGCONT)
            for hog in hogs:
                hog.kill()
                hog.wait()
        end = time.time() - t0
        code = p['simulator'].wait(timeout=10 * duration + 60)
        time.sleep(0.5)   # the last messages reach the recorder
        for name in ('controller', 'recorder'):
            assert p.interrupt(name) == 0, p.log(name)
        logs = {name: p.log(name) for name in ('simulator', 'controller')}
    return {'bag': bag, 'run': load_run(bag), 'diagnostics': _diagnostics(bag), 'logs': logs,
            'start': start, 'end': end, 'code': code, 'hogs': len(hogs)}


def _motors(bag) -> tuple[np.ndarray, np.ndarray]:
    """Stamps [s] and motor displacements [rad] of the bag's joint states (ideal profile)."""
    from test_faults import _motors as motors

    t_ns, displacements = motors(bag)
    return t_ns * 1e-9, displacements


def controlled_share(t: np.ndarray, motors: np.ndarray, low: float, high: float) -> float:
    """Share of the states stamped in ``[low, high)`` [s] stepped on a controller's command.

    On the ideal profile a state's motors are the command held over the period before it,
    from its spring torques (to 1e-16 rad): zero for the safe command (starved, watchdog,
    STALE answers), the controller's PD and bang-bang terms otherwise (beyond 1e-9 rad on a
    moving leg). NaN if none.
    """
    inside = (t >= low) & (t < high)
    controlled = np.abs(motors[inside]).max(axis=1) > 1e-9
    return float(np.mean(controlled)) if inside.any() else np.nan


def figures(r: dict) -> dict:
    """What the checks compare: controlled shares, recovery time [s], ERROR statuses."""
    t, motors = _motors(r['bag'])
    before = controlled_share(t, motors, 1.0, r['start'])   # past the start-up
    during = controlled_share(t, motors, r['start'], r['end'])
    recovery = np.nan
    for low in np.arange(r['end'], t[-1] - WINDOW, WINDOW / 5):
        if controlled_share(t, motors, low, low + WINDOW) >= 0.5 * before:
            recovery = low - r['end']
            break
    errors = {name: [(round(stamp, 3), message) for stamp, n, level, message
                     in r['diagnostics'] if n == name and level == ERROR]
              for name in ('softleg_simulator', 'softleg_controller')}
    states = ((t >= r['start']) & (t < r['end'])).sum()
    return {'before': before, 'during': during, 'recovery': recovery, 'errors': errors,
            'states_during': int(states), 'episodes': r['logs']['simulator'].count('starved at')}


def test_a_starved_loop_leaves_the_leg_passive_says_so_and_recovers(tmp_path):
    r = starvation(tmp_path)
    f = figures(r)
    run = r['run']
    print(f'\n{r["hogs"]} hogs ({HOGS_PER_CORE} per core) from {r["start"]:.3f} s to '
          f'{r["end"]:.3f} s (wall, from the first state); states stepped on a controller '
          f'command: {100 * f["before"]:.1f} % before, {100 * f["during"]:.1f} % during '
          f'({f["states_during"]} states published of {1000 * (r["end"] - r["start"]):.0f}); '
          f'control back {f["recovery"]:.3f} s after the hogs; simulator exit {r["code"]}, '
          f'{f["episodes"]} starvation log lines; ERROR statuses: simulator '
          f'{len(f["errors"]["softleg_simulator"])}, controller '
          f'{len(f["errors"]["softleg_controller"])}; load {os.getloadavg()}')
    for name, statuses in f['errors'].items():
        print(f'  {name}: ' + '; '.join(f'{t} s {m}' for t, m in statuses[:3]))
    # the run completed: the leg never fell nor reached the singularity
    assert r['code'] == 0, r['logs']['simulator'][-3000:]
    # /diagnostics said what happened while it lasted: an ERROR naming the starvation (the
    # simulator stepping periods late, the controller answering late states) or, where the
    # loop kept up but for a gap, the held safe command the gap brought, stamped within the
    # hogs' time (simulated time follows the wall clock; 1 Hz statuses), wherever the hogs
    # disturbed the loop: a period stepped late, or the controlled share 5 points below its
    # share before (a loop the hogs leave be, as CFS may on a quiet machine, has nothing to say).
    starved = [t for ms in f['errors'].values() for t, m in ms
               if m.startswith(('starved', 'late states', 'safe command'))]
    if f['episodes'] or f['during'] < f['before'] - 0.05:
        assert any(r['start'] <= t <= r['end'] + 1.0 for t in starved), f['errors']
    # the band held after the hogs (ideal profile: the passive leg keeps its energy; E from
    # the controller's states, NaN where it answered with the safe command)
    after = run.state_t_ns * 1e-9 > r['end']
    energy = run.state['energy'][after]
    energy = energy[np.isfinite(energy)]
    assert energy.size and BAND[0] - 0.1 <= energy.min() and energy.max() <= BAND[1] + 0.1
    # control back within RECOVERY s of the hogs' end, judged against the control the loop
    # had before them: a machine that starves the loop without hogs leaves nothing to judge
    if not f['before'] >= 0.5:
        pytest.skip(f'the loop at normal priority was starved before the hogs already '
                    f'({100 * f["before"]:.1f} % of the states controlled, load '
                    f'{os.getloadavg()[0]:.1f}): recovery not judged')
    assert f['recovery'] <= RECOVERY, f


def test_a_loop_stopped_whole_with_the_cpu_back_recovers_at_once(tmp_path):
    # The recovery's own mechanics, apart from what the machine leaves to the loop: the three
    # processes under SCHED_FIFO (no other session's work starves them), stopped whole for
    # HOLD s. On SIGCONT the simulator steps the stopped periods with the safe command (more
    # than max_lag late; the last PUBLISH_BACKLOG of them published), the controller answers
    # the newest state (its subscription keeps the last 1), the recorder drains its queues:
    # control is back in the first window judged (0.00-0.05 s in 4 runs at load 26-35; with
    # hogs at normal priority, 0.20 and 3.40 s: the CPU the machine left to the loop).
    r = starvation(tmp_path, stop=True)
    if not fault_tools.FIFO:
        pytest.skip('SCHED_FIFO not granted: the machine\'s load would judge, not the loop')
    f = figures(r)
    print(f'\nstopped {r["start"]:.3f} - {r["end"]:.3f} s; controlled '
          f'{100 * f["before"]:.1f} % before, {100 * f["during"]:.1f} % during '
          f'({f["states_during"]} states); control back {f["recovery"]:.3f} s after; load '
          f'{os.getloadavg()}')
    assert r['code'] == 0, r['logs']['simulator'][-3000:]
    assert f['before'] >= 0.9, f   # under SCHED_FIFO the loop controls the leg
    # nothing stepped during the stop was stepped on a controller's command
    assert f['states_during'] > 0 and f['during'] == 0.0, f
    starved = [t for t, m in f['errors']['softleg_simulator'] if m.startswith('starved')]
    assert any(r['start'] <= t <= r['end'] + 1.0 for t in starved), f['errors']
    assert f['recovery'] <= 0.25, f   # the first 0.25 s window judged after the stop
