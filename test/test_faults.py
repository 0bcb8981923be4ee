"""Faults across processes: the README's three console scripts in realtime at 1 kHz, hurt.

- the controller SIGKILLed mid-run and a new one started;
- the simulator ended and a new one started (the clock jumps back);
- the recorder SIGKILLed at random instants, every bag recovered (``softleg-record --recover``);
- a lossy, late network between simulator and controller (``test/relay.py``, a test tool).

The swing runs on the ``ideal`` profile (no dissipation), where the bang-bang law reaches the
band [21, 22] J and holds it (REPORT.md, finding 4); on ``hardware`` no alpha reaches the band
by design. The three processes run under ``SCHED_FIFO`` where allowed, as a deployed realtime
loop does (``fault_tools.PLANT``, ``LOOP``): on two shared cores at a load of 10, a controller
at normal priority took 22 s to start, and a starved simulator steps up to 100 periods at once
on a stale command, which the PD on r does not survive. Each scenario has a short version here
and a long one (the issue's instants, 20 kills, the loss / delay grid) run by ``make faults``
(``SOFTLEG_FAULTS=1``), which prints the measured figures (``-s``). Bounds are physical or
stated as generous.
"""

from __future__ import annotations

import os
import random
import time

import numpy as np
import pytest
from fault_tools import (
    BAND,
    LOOP,
    PLANT,
    RECORDER,
    STARTED,
    Processes,
    band_entry,
    realtime_simulator,
    stamps_contiguous,
    wait_for_line,
)

from softleg_control.bags.reading import load_diagnostics, load_run
from softleg_control.bags.recording import recover

pytestmark = pytest.mark.realtime

LONG = pytest.mark.skipif(os.environ.get('SOFTLEG_FAULTS') != '1',
                          reason='long fault scenario: make faults (SOFTLEG_FAULTS=1)')
IDEAL = ('-p', 'softleg_simulator:profile:=ideal')
IN_BAND = ('-p', 'softleg_simulator:initial.theta:=0.335')   # 21.5 J at rest: the band's centre
CONTROLLING = 'controlling mode'   # the controller's first line
RESUMED = 'command received: control resumed'
FIRST_SAMPLE, OK, STALE = 1.0, 0.0, 2.0
MAX_DISPLACEMENT = 0.5   # [rad], config/softleg.yaml


def _logged_states(log: str) -> int:
    """States handled, from the controller's closing ``deadlines:`` line."""
    line = next(x for x in log.splitlines() if 'deadlines:' in x)
    return int(line.split('deadlines: ')[1].split(' states')[0])


def _sleep_until(t0: float, at: float) -> None:
    time.sleep(max(0.0, at - (time.monotonic() - t0)))


# ------------------------------------------------------------------ controller killed


def controller_restart(work, kill_at: float, restart_at: float, hold: float) -> dict:
    """SIGKILL the controller ``kill_at`` s after the first state, a new one at ``restart_at``.

    The simulator runs until the new controller has controlled for ``hold`` s of wall time
    (event-driven: a loaded computer may take seconds to start a controller), then is
    interrupted. Returns the bag's figures: the kill and the new controller's first state [s,
    simulated time], band entry after it, and the counts compared by the checks.
    """
    bag = work / 'bag'
    with Processes(work) as p:
        p.start('recorder', 'softleg-record', '-p', f'softleg_recorder:output:={bag}',
                fifo=RECORDER)
        p.start('controller', 'softleg-controller', fifo=LOOP)
        p.start('simulator', 'softleg-simulator', *realtime_simulator(0.0), *IDEAL, *IN_BAND,
                fifo=PLANT)
        assert wait_for_line(p, 'simulator', STARTED, 60), p.log('simulator')
        t0 = time.monotonic()
        _sleep_until(t0, kill_at)
        p.kill('controller')
        killed = time.monotonic() - t0
        _sleep_until(t0, restart_at)
        started = time.monotonic() - t0
        p.start('controller2', 'softleg-controller', fifo=LOOP)
        assert wait_for_line(p, 'simulator', RESUMED, 60), p.log('simulator')
        time.sleep(hold)
        assert p.interrupt('simulator') == 0, p.log('simulator')
        time.sleep(0.5)   # the last messages reach the recorder
        assert p.interrupt('controller2') == 0, p.log('controller2')
        assert p.interrupt('recorder') == 0, p.log('recorder')
        logs = {name: p.log(name) for name in ('simulator', 'controller2')}
    run = load_run(bag)
    t = run.state_t_ns * 1e-9
    status, energy = run.state['status'], run.state['energy']
    first = int(np.flatnonzero(np.diff(t) > 0.5)[0]) + 1   # the outage: no state for > 0.5 s
    band = band_entry(t[first:], energy[first:])
    return {'run': run, 'logs': logs, 't': t, 'status': status, 'first': first,
            't_kill': t[first - 1], 't_first': t[first], 't_band': band, 'started': started,
            'killed': killed,
            'new_states_in_bag': len(t) - first,
            'new_states_logged': _logged_states(logs['controller2']),
            'simulator': load_diagnostics(bag)['softleg_simulator'][-1][1]}


def _check_controller_restart(r: dict, kill_at: float, whole_bag: bool) -> None:
    run = r['run']
    # the plant ran on (the leg never fell: exit 0 above); ``whole_bag``: the bag holds every
    # joint state from 0 to the end. Not asserted in the short version: a recorder stalled for
    # more than 10 periods on a loaded computer loses states (README, known limits)
    print(f'joint states missing in the bag: {run.t_ns[-1] // 1_000_000 + 1 - len(run.t_ns)} '
          f'({stamps_contiguous(run.t_ns)} gaps)')
    assert run.t_ns[0] == 0
    if whole_bag:
        assert stamps_contiguous(run.t_ns) == 0
    # the old controller answered until the kill; the simulator's watchdog took over once
    # (the harness itself may be late under load: its kill instant, not the planned one;
    # simulated time follows the wall clock, the log polling adds up to a few 10 ms: generous)
    assert r['killed'] >= kill_at and r['killed'] - 0.1 <= r['t_kill'] <= r['killed'] + 0.5
    # (logs throttled: one line per second at most)
    assert int(r['simulator']['command_timeouts']) >= 1 and RESUMED in r['logs']['simulator']
    # the new controller: its first state is a first sample, then it controls (a stall of more
    # than state_timeout on these cores restarts its filter: STALE), never a bad status
    assert r['status'][r['first']] == FIRST_SAMPLE
    assert set(r['status'][r['first'] + 1:]) <= {OK, STALE}
    assert (r['status'][r['first'] + 1:] == OK).mean() > 0.99
    # back in the band and held to the end; the filter settles in a few 8 ms time constants:
    # 1 s is generous
    assert r['t_band'] - r['t_first'] <= 1.0, r['t_band']
    command = run.command
    assert np.isfinite(command).all() and np.abs(command).max() <= MAX_DISPLACEMENT
    print(f'new controller states in the bag {r["new_states_in_bag"]}, handled '
          f'{r["new_states_logged"]}')
    if whole_bag:
        # the bag holds every state the new controller handled, and one command per state,
        # plus at most one watchdog safe command per controller, less the last one in flight
        # when the old controller was killed
        assert r['new_states_in_bag'] == r['new_states_logged']
        assert -1 <= len(run.command) - len(r['t']) <= 2


def _print_controller_restart(r: dict) -> None:
    sim = r['simulator']
    print(f'\ncontroller SIGKILL at t = {r["t_kill"]:.3f} s, new controller started at '
          f'{r["started"]:.3f} s (wall, from the first state); its first state t = '
          f'{r["t_first"]:.3f} s ({r["t_first"] - r["started"]:.2f} s: start-up, discovery); '
          f'band entry {r["t_band"]:.3f} s = {r["t_band"] - r["t_first"]:.3f} s after its first '
          f'state, {r["t_band"] - r["t_kill"]:.3f} s after the kill; simulator: '
          f'{sim["command_timeouts"]} command timeout, {sim["fresh_commands"]} fresh / '
          f'{sim["missing_commands"]} missing commands, tick lateness p99 '
          f'{sim["tick_lateness_p99_ms"]} ms')


# `make faults` only: the watchdog's instant follows the harness's kill late under load, and a
# new controller sometimes never gets a joint state (5 of 70 runs, load 9-16): the simulator
# matches its subscription and its command publisher within 1 s (count and graph), and delivers
# nothing. Fast DDS 2.14's shared-memory transport (which rmw_fastrtps adds under
# ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, whatever the XML profile or FASTDDS_BUILTIN_TRANSPORTS
# say): the new process takes the dead one's participant id, so its SHM port; it clears the
# dead port's segment as a zombie and opens a new one, while the simulator keeps writing into
# the old (eProsima/Fast-DDS#5053, #5469; the fix proposed in #4728). Recovery when it works:
# the first state 1.6 to 3.9 s after the new controller's start (its start-up and discovery),
# the band 0.012 to 0.175 s after that (6 runs, load 11).
@LONG
def test_a_killed_controller_is_replaced_and_the_swing_is_back_in_its_band(tmp_path):
    r = controller_restart(tmp_path, kill_at=1.5, restart_at=2.5, hold=2.0)
    _print_controller_restart(r)
    _check_controller_restart(r, 1.5, whole_bag=False)


@LONG
def test_controller_sigkilled_at_3_s_and_a_new_one_at_5_s(tmp_path):
    r = controller_restart(tmp_path, kill_at=3.0, restart_at=5.0, hold=10.0)
    _print_controller_restart(r)
    _check_controller_restart(r, 3.0, whole_bag=True)


# ------------------------------------------------------------------ simulator restarted


def simulator_restart(work, first: float, second: float) -> dict:
    """A simulator runs ``first`` s, a new one ``second`` s, one controller throughout."""
    with Processes(work) as p:
        p.start('controller', 'softleg-controller', fifo=LOOP)
        assert wait_for_line(p, 'controller', CONTROLLING, 120), p.log('controller')
        for name, duration in (('simulator', first), ('simulator2', second)):
            p.start(name, 'softleg-simulator', *realtime_simulator(duration, wait=1), *IDEAL,
                    *IN_BAND, fifo=PLANT)
            assert p[name].wait(timeout=10 * duration + 60) == 0, p.log(name)
        time.sleep(0.3)
        alive = p['controller'].poll() is None
        code = p.interrupt('controller')
        return {'alive': alive, 'code': code, 'controller': p.log('controller'),
                'simulator2': p.log('simulator2')}


def _check_simulator_restart(r: dict, first: float, second: float) -> None:
    log = r['controller']
    print(f'\nsimulator restarted after {first:g} s, the new one ran {second:g} s: controller '
          f'alive {r["alive"]}, exit {r["code"]}; '
          + next(x for x in log.splitlines() if 'deadlines:' in x).split('] ')[-1])
    assert r['alive'] and r['code'] == 0, log
    # the clock jumped back once: the filter restarted on it, then control resumed
    assert log.count('clock jumped back, velocity filter restarted') == 1, log
    assert log.index('clock jumped back') < log.rindex('good joint states again')
    # the new simulator was answered throughout: its watchdog never fired
    assert 'no command for command_timeout' not in r['simulator2'], r['simulator2']
    assert '; 0 command timeouts' in r['simulator2']


def test_a_restarted_simulator_is_controlled_again(tmp_path):
    r = simulator_restart(tmp_path, 1.0, 2.0)
    _check_simulator_restart(r, 1.0, 2.0)


@LONG
def test_simulator_restarted_mid_run(tmp_path):
    r = simulator_restart(tmp_path, 10.0, 10.0)
    _check_simulator_restart(r, 10.0, 10.0)


# ------------------------------------------------------------------ simulator stalled


def _logged_time(log: str, text: str, after: float = -1.0) -> float:
    """Simulated time [s] of the first log line holding ``text`` (``at t = ... s``), >= after."""
    times = (float(x.split(' at t = ')[1].split(' s')[0]) for x in log.splitlines()
             if text in x)
    return next(t for t in times if t >= after)


def _stall_time(log: str) -> float:
    """Simulated time [s] of the stall: the longest ``periods behind`` line of the log.

    A loaded computer may delay a tick or two elsewhere too.
    """
    lines = [x for x in log.splitlines() if 'periods behind the wall clock' in x]
    line = max(lines, key=lambda x: int(x.split(']: ')[1].split(' periods')[0]))
    return float(line.split(' at t = ')[1].split(' s')[0])


def _motors(bag) -> tuple[np.ndarray, np.ndarray]:
    """Stamps [ns] and motor displacements [rad] of the bag's joint states (ideal profile).

    The effort is the spring torque ``k (d - (x - x_rest))`` of the command ``d`` held over
    the period before the state (no noise on the ideal profile): ``d = effort / k + x - x_rest``.
    """
    from rosbags.highlevel import AnyReader

    from softleg_control.bags.codec import jazzy_typestore
    from softleg_control.models.leg import LegModel

    leg = LegModel().params
    rest = np.array([0.5 * leg.rest_knee_bend, -0.5 * leg.rest_knee_bend])
    store = jazzy_typestore()
    stamps, motors = [], []
    with AnyReader([bag], default_typestore=store) as reader:
        connections = [c for c in reader.connections if c.topic == '/joint_states']
        for connection, _, raw in reader.messages(connections=connections):
            msg = store.deserialize_cdr(raw, connection.msgtype)
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            motors.append(np.asarray(msg.effort) / leg.stiffness + msg.position - rest)
    return np.array(stamps), np.array(motors)


def simulator_stall(work, stop_at: float, stall: float, after: float) -> dict:
    """SIGSTOP the simulator ``stop_at`` s after its first state, SIGCONT ``stall`` s later.

    The loop's three processes; the run lasts ``stop_at + stall + after`` s of simulated time
    (the simulator catches up with the wall clock after the stall). Returns the logs' instants
    [s, simulated time] (behind: the first tick after the stall; safe: the first starved
    period), the bag's motors and controller states.
    """
    import signal

    bag = work / 'bag'
    with Processes(work) as p:
        p.start('recorder', 'softleg-record', '-p', f'softleg_recorder:output:={bag}',
                fifo=RECORDER)
        p.start('controller', 'softleg-controller', fifo=LOOP)
        p.start('simulator', 'softleg-simulator',
                *realtime_simulator(stop_at + stall + after), *IDEAL, *IN_BAND, fifo=PLANT)
        assert wait_for_line(p, 'simulator', STARTED, 60), p.log('simulator')
        t0 = time.monotonic()
        _sleep_until(t0, stop_at)
        p['simulator'].send_signal(signal.SIGSTOP)
        time.sleep(stall)
        p['simulator'].send_signal(signal.SIGCONT)
        code = p['simulator'].wait(timeout=10 * (stop_at + stall + after) + 60)
        time.sleep(0.5)   # the last messages reach the recorder
        for name in ('controller', 'recorder'):
            assert p.interrupt(name) == 0, p.log(name)
        simulator, controller = p.log('simulator'), p.log('controller')
    assert code == 0, simulator   # complete: the leg never fell nor went singular
    run = load_run(bag)
    t_ns, motors = _motors(bag)
    return {'run': run, 'simulator': simulator, 'controller': controller,
            't_ns': t_ns, 'motors': motors,
            't_behind': _stall_time(simulator),
            't_safe': _logged_time(simulator, 'starved at', after=_stall_time(simulator)),
            'command_timeouts': int(simulator.split(' command timeouts')[0].split('; ')[-1])}


def _check_simulator_stall(r: dict, stall: float) -> None:
    sim, run = r['simulator'], r['run']
    t_behind, t_safe = r['t_behind'], r['t_safe']
    t = run.state_t_ns * 1e-9
    status, energy = run.state['status'], run.state['energy']
    stamps, motors = r['t_ns'] * 1e-9, r['motors']
    gap = int(np.argmax(np.diff(stamps)))   # the periods stepped starved: not published
    resumed = gap + 1 + int(np.flatnonzero(np.abs(motors[gap + 1:]).max(axis=1) > 1e-9)[0])
    t_resumed = stamps[resumed]
    after = np.flatnonzero(t > t_behind)[0]   # the controller's first state after the stall
    band = band_entry(t[after:], energy[after:])
    print(f'\nsimulator SIGSTOPped at t = {t_behind:.3f} s for {stall:g} s: the motors held '
          f'the last command {t_safe - t_behind:.3f} s, then the safe command to t = '
          f'{t_resumed:.3f} s; states from {stamps[gap]:.3f} to {stamps[gap + 1]:.3f} s not '
          f'published (starved); the controller\'s first state after it t = {t[after]:.3f} s, '
          f'{int((status[after:] == STALE).sum())} STALE, energy '
          f'{np.nanmin(energy[after:]):.3f} .. {np.nanmax(energy[after:]):.3f} J after it, in the '
          f'band from t = {band:.3f} s to the end; '
          f'{sim.count("command dropped")} stale-command warning(s), simulator '
          f'{r["command_timeouts"]} command timeout(s)')
    # the starvation logged at its first period: the motors held the last command for at
    # most max_lag = 0.02 s (config) past the period the stall began in (the SIGSTOP may come
    # up to a period, + a tick's lateness, after the next state was due), then the safe command
    assert 0.0 <= round(t_safe - t_behind, 6) <= 0.02 + 0.002, (t_behind, t_safe)
    # the periods stepped more than PUBLISH_BACKLOG = 0.5 s late publish no state: a gap of
    # the stall less 0.5 s; the states after it were stepped with the safe command
    assert stamps[gap] <= t_safe + 0.0005 and stamps[gap + 1] - stamps[gap] >= stall - 0.501
    assert np.abs(motors[gap + 1:gap + 50]).max() < 1e-9
    # what the bag holds before the gap: the held command (the period after the last state
    # out may still step with the command before the newest)
    held = (stamps > t_behind + 0.0015) & (stamps <= stamps[gap])
    if held.any():
        assert np.abs(motors[held] - motors[held][-1]).max() < 1e-9
    # control resumed: the controller saw the states after the gap (the gap, more than
    # state_timeout, restarts its filter: STALE; its watchdog may fire on the jump of /clock),
    # then controlled
    assert t_resumed >= t_behind + stall - 0.021   # the last max_lag in time, safe
    assert set(status[after:]) <= {OK, STALE} and (status[after:] == OK).mean() > 0.99
    # no fall, the band held to the end (the ideal profile: the passive leg keeps its energy)
    assert band - t_resumed <= 1.0 and BAND[0] <= np.nanmin(energy[after:]), band
    assert np.nanmax(energy[after:]) <= BAND[1]
    assert np.isfinite(run.command).all() and np.abs(run.command).max() <= MAX_DISPLACEMENT


def test_a_stalled_simulator_steps_the_late_periods_passive(tmp_path):
    r = simulator_stall(tmp_path, stop_at=1.5, stall=1.0, after=2.5)
    _check_simulator_stall(r, 1.0)


@LONG
def test_simulator_stalled_3_s(tmp_path):
    r = simulator_stall(tmp_path, stop_at=3.0, stall=3.0, after=5.0)
    _check_simulator_stall(r, 3.0)


# ------------------------------------------------------------------ recorder killed


class ClockWatcher:
    """The newest ``/clock`` [ns] seen by this test process (a node spun in a thread)."""

    def __init__(self, context) -> None:
        import threading

        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        self.latest_ns = -1
        self.node = rclpy_node = __import__('rclpy').create_node('clock_watcher',
                                                                 context=context)
        rclpy_node.create_subscription(Clock, '/clock', self._on_clock, 10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(rclpy_node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_clock(self, msg) -> None:
        self.latest_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def _spin(self) -> None:
        while self._running:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=2.0)
        self.executor.remove_node(self.node)
        self.node.destroy_node()


def _all_messages(bag) -> dict[str, int]:
    """Every message of ``bag`` deserialized (raises on a corrupt one); counts per topic."""
    from rosbags.highlevel import AnyReader

    from softleg_control.bags.codec import jazzy_typestore

    store = jazzy_typestore()
    counts: dict[str, int] = {}
    with AnyReader([bag], default_typestore=store) as reader:
        for connection, _, raw in reader.messages():
            store.deserialize_cdr(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    return counts


def recorder_kills(work, context, kills: int, seed: int, flush_period: float = 1.0,
                   cli: bool = True) -> list:
    """SIGKILL ``kills`` recorders in turn, each at a random instant of a 1 kHz run.

    The run is the simulator alone (the passive leg at ``initial_command``, no watchdog): the
    recorder's claims do not need the loop, and a SIGKILLed recorder sometimes stalls the
    simulator ~2 s (Fast DDS, see :data:`softleg_sim.ros.simulator_node.PUBLISHER_DEPTH`),
    after which the controlled leg can go singular on the catch-up steps.

    Each recorder lives a uniform random 0.2 .. 3 s after its subscription is in the graph (its
    ``recording`` line comes before discovery, which took seconds on a loaded computer); its bag is
    recovered with ``softleg-record --recover`` (``cli``; else by its function,
    :func:`~softleg_control.bags.recording.recover`, without a new interpreter). Returns one
    dict per kill: the newest ``/clock`` at the kill [ns] (as this process saw it) and the
    recovered bag's figures.
    """
    import subprocess
    import sys
    from pathlib import Path

    rng = random.Random(seed)
    record = str(Path(sys.executable).with_name('softleg-record'))
    results = []
    watcher = ClockWatcher(context)
    try:
        with Processes(work) as p:
            # the passive leg (zero displacements, the hardware profile's friction)
            p.start('simulator', 'softleg-simulator', *realtime_simulator(0.0, wait=0),
                    '-p', 'softleg_simulator:command_timeout:=3600.0', fifo=PLANT)
            assert wait_for_line(p, 'simulator', STARTED, 60), p.log('simulator')
            for i in range(kills):
                name, bag = f'recorder{i}', work / f'bag{i}'
                p.start(name, 'softleg-record', '-p', f'softleg_recorder:output:={bag}', '-p',
                        f'softleg_recorder:flush_period:={flush_period}', fifo=RECORDER)
                assert wait_for_line(p, name, 'recording 5 topics', 60), p.log(name)
                # its subscriptions discovered (as this process sees the graph): it records
                deadline = time.monotonic() + 60
                while watcher.node.count_subscribers('/joint_states') < 1:
                    assert time.monotonic() < deadline, p.log(name)
                    time.sleep(0.01)
                life = rng.uniform(0.2, 3.0)
                time.sleep(life)
                at_kill = watcher.latest_ns
                p.kill(name)
                results.append({'life': life, 'at_kill_ns': at_kill, 'bag': work / f'recovered{i}',
                                'killed': bag})
            assert p['simulator'].poll() is None, p.log('simulator')
    finally:
        watcher.close()
    for batch in range(0, len(results), 4):   # after the run: four interpreters at a time
        if cli:
            runs = [subprocess.Popen([record, '--recover', str(r['killed']), str(r['bag'])],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
                    for r in results[batch:batch + 4]]
            for run in runs:
                output = run.communicate(timeout=300)[0]
                assert run.returncode == 0, output
        else:
            for r in results[batch:batch + 4]:
                recover(r['killed'], r['bag'])
    for result in results:
        counts = _all_messages(result['bag'])   # no corrupt message
        result['counts'] = counts
        if counts.get('/joint_states'):
            run = load_run(result['bag'])
            result['gaps'] = stamps_contiguous(run.t_ns)
            result['loss_s'] = (result['at_kill_ns'] - run.t_ns[-1]) * 1e-9
        else:
            result['gaps'], result['loss_s'] = 0, result['life']
    return results


def _check_recorder_kills(results: list, flush_period: float = 1.0) -> None:
    losses = [r['loss_s'] for r in results]
    print(f'\nrecorder SIGKILLed {len(results)} times after {min(r["life"] for r in results):.2f}'
          f' .. {max(r["life"] for r in results):.2f} s: every bag recovered, loss '
          f'{min(losses):.3f} .. {max(losses):.3f} s (flush_period {flush_period:g} s), '
          f'{sum(sum(r["counts"].values()) for r in results)} messages, all deserialized')
    for r in results:
        assert r['gaps'] == 0, r
        # what was received up to the last flush is kept; 50 ms for the delivery and the
        # flush timer on a loaded machine (generous)
        assert r['loss_s'] <= flush_period + 0.05, r
        if r['life'] > flush_period + 0.3:   # at least one flush happened: something kept
            assert r['counts'].get('/joint_states', 0) > 0, r


# Recorders killed before discovery finished leave empty bags on a loaded machine: `make faults`.
@LONG
def test_a_killed_recorder_leaves_a_recoverable_bag(tmp_path, ros_context):
    results = recorder_kills(tmp_path, ros_context, kills=3, seed=1, cli=False)
    _check_recorder_kills(results)


@LONG
def test_recorder_sigkilled_at_20_random_instants(tmp_path, ros_context):
    results = recorder_kills(tmp_path, ros_context, kills=20, seed=13)
    _check_recorder_kills(results)


# ------------------------------------------------------------------ lossy, late network

RELAYED = ('-p', 'softleg_controller:joint_state_topic:=/relay/joint_states',
           '-p', 'softleg_controller:command_topic:=/relay/commands')


def _leg_energy(run) -> np.ndarray:
    """The leg's own energy ``T + V(x, 0)`` [J] at the bag's joint states (ideal profile).

    The plant's energy at zero displacements, from the true joint rates and the noiseless angles:
    the controller's ``energy`` is ``E(X, X_dot)`` on the manifold, and NaN where it answered
    with the safe command.
    """
    from softleg_control.models.leg import LegModel

    body = LegModel().body
    (x1, x2), (v1, v2) = run.position.T, run.velocity.T
    return body.kinetic_energy(x1, x2, v1, v2, xp=np) + body.potential(x1, x2, xp=np)


def lossy_loop(work, drop: float, delay: float, duration: float) -> dict:
    """The loop through ``relay.py`` (``drop`` probability, ``delay`` [s] each way)."""
    bag = work / 'bag'
    with Processes(work) as p:
        p.start('controller', 'softleg-controller', *RELAYED, fifo=LOOP)
        assert wait_for_line(p, 'controller', CONTROLLING, 120), p.log('controller')
        p.start('relay', 'relay.py', '--drop', str(drop), '--delay', str(delay), fifo=LOOP)
        p.start('recorder', 'softleg-record', '-p', f'softleg_recorder:output:={bag}',
                fifo=RECORDER)
        p.start('simulator', 'softleg-simulator', *realtime_simulator(duration), *IDEAL,
                *IN_BAND, fifo=PLANT)
        code = p['simulator'].wait(timeout=10 * duration + 60)
        time.sleep(0.5)
        for name in ('relay', 'controller', 'recorder'):
            assert p.interrupt(name) == 0, p.log(name)
        relay = p.log('relay').strip().splitlines()[-1]
        simulator = p.log('simulator')
    run = load_run(bag)
    t = run.state_t_ns * 1e-9
    energy = run.state['energy']
    settled = t >= t[0] + 0.5    # the filter settled (8 ms time constant; generous)
    controlled = settled & np.isfinite(energy)
    leg = _leg_energy(run)[run.t_ns * 1e-9 >= t[0] + 0.5]
    return {'fell': code != 0, 'relay': relay, 'simulator': simulator, 'run': run,
            't_first': t[0],
            'energy': ((energy[controlled].min(), energy[controlled].max())
                       if controlled.any() else (np.nan, np.nan)),
            'safe_share': 1.0 - controlled.sum() / settled.sum(),
            'leg_energy': (leg.min(), leg.max()),
            'finite': bool(np.isfinite(run.command).all()),
            'max_command': float(np.abs(run.command).max()),
            'deadlines': next(x for x in simulator.splitlines() if 'deadlines:' in x)}


def _print_lossy(drop, delay, r) -> None:
    print(f'\ndrop {100 * drop:g} %, delay {1e3 * delay:g} ms each way: fell {r["fell"]}, '
          f'after 0.5 s: {100 * r["safe_share"]:.2f} % of the states answered with the safe '
          f'command, energy where controlled {r["energy"][0]:.3f} .. {r["energy"][1]:.3f} J, '
          f'the leg\'s {r["leg_energy"][0]:.3f} .. {r["leg_energy"][1]:.3f} J; commands finite '
          f'{r["finite"]}, max |d| {r["max_command"]:.3f} rad; {r["relay"]}; simulator '
          + r['deadlines'].split('deadlines: ')[1].split('; tick')[0])


def _check_no_fall(r) -> None:
    assert not r['fell'], r['simulator']
    assert r['finite'] and r['max_command'] <= MAX_DISPLACEMENT
    # the leg's energy in the band after the filter settled, to the end
    assert BAND[0] <= r['leg_energy'][0] and r['leg_energy'][1] <= BAND[1], r['leg_energy']


def _check_band_held(r) -> None:
    _check_no_fall(r)
    # controlled: the states older than max_state_age = 7 ms (a relay thread or a controller
    # late under load) answered with the safe command stay few (0.2 to 0.5 % at a load of 9 to
    # 15: 2 % is generous). The controller's own estimate E(X, X_dot) is printed, not bounded:
    # a 55 ms stall of the relay's thread (load 15) once put it at 20.73 J for a moment while
    # the leg's energy stayed at 21.49 J
    assert r['safe_share'] <= 0.02, r['safe_share']


def test_the_band_holds_through_5_percent_loss_and_2_ms_delay(tmp_path):
    r = lossy_loop(tmp_path, drop=0.05, delay=0.002, duration=6.0)
    _print_lossy(0.05, 0.002, r)
    _check_band_held(r)
    drops = [int(x) for x in r['relay'].split('in/out/dropped ')[1].split(',')[0].split('/')]
    assert 0.03 < drops[2] / drops[0] < 0.07   # the relay dropped what it was told (binomial)


def test_past_the_tolerated_delay_the_leg_is_left_passive_and_does_not_fall(tmp_path):
    # 10 ms each way drove the controlled leg singular; every state is now older than
    # max_state_age (7 ms): the safe command, and the passive leg keeps its energy (the ideal
    # profile has no dissipation)
    r = lossy_loop(tmp_path, drop=0.0, delay=0.01, duration=6.0)
    _print_lossy(0.0, 0.01, r)
    _check_no_fall(r)
    assert r['safe_share'] > 0.9, r['safe_share']


GRID = [(0.05, 0.002), (0.1, 0.002), (0.2, 0.002), (0.5, 0.002), (0.05, 0.005), (0.2, 0.005),
        (0.0, 0.007), (0.0, 0.008), (0.05, 0.01), (0.2, 0.01), (0.3, 0.02), (0.5, 0.05),
        (0.8, 0.05)]
"""(drop, delay [s]) of the long scenario: the issue's floor, then past it. Before
``max_state_age``, at a load of about 20: held up to 20 % at 2 ms and 5 % at 5 ms each way; from
10 % at 5 ms, and at 10 ms without loss, the leg went singular (a 10 to 20 ms round trip is too
late for the PD on r). With it (7 ms), at a load of 10 to 15: controlled up to 50 % at 2 ms and
20 % at 5 ms (0.2 to 1.1 % of the states answered with the safe command); at 7 ms 16 % safe
answers; from 8 ms (and up to 80 % / 50 ms) 99.5 to 99.95 %: the leg is left passive, never falls
and keeps its energy (21.49 .. 21.60 J; the ideal profile has no dissipation)."""
CONTROLLED = {(0.05, 0.002), (0.1, 0.002), (0.2, 0.002), (0.5, 0.002), (0.05, 0.005),
              (0.2, 0.005)}
"""The grid's points where the controller controls (few states older than ``max_state_age``)."""


@LONG
@pytest.mark.parametrize('drop, delay', GRID, ids=[f'{d:g}-{1e3 * s:g}ms' for d, s in GRID])
def test_loss_and_delay_grid(tmp_path, drop, delay):
    r = lossy_loop(tmp_path, drop=drop, delay=delay, duration=12.0)
    _print_lossy(drop, delay, r)
    # past the tolerated loss and delay the states come too late and get the safe command: the
    # leg never falls, keeps its energy, never a non-finite or unbounded command
    _check_no_fall(r)
    if (drop, delay) in CONTROLLED:
        _check_band_held(r)
