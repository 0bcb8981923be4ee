"""The realtime loop of the three processes at 1 kHz: deadlines, wall time, start and exit.

``python bench/bench_realtime.py [--duration 10] [--runs 1] [--fifo] [--env KEY=VALUE]
[--tree DIR] [--domain ID] [--recorder full|diagnostics|none] [--idle-latency US]
[--threads] [--alone]``. Starts
the README's three by-hand commands (simulator with ``mode: realtime``, controller, recorder;
``config/softleg.yaml``) as processes in a private DDS domain, waits for the run to complete,
ends the controller and the recorder with SIGINT and reads the bag.

``--idle-latency US`` holds the kernel's CPU latency request (``/dev/cpu_dma_latency``, PM QoS;
needs root) at ``US`` microseconds for the runs: with 0 an idle CPU polls instead of halting,
so a thread woken on it runs at once (on this virtual machine a halted CPU wakes through the
hypervisor); the request ends with the bench.

``--recorder`` weighs the recorder's share of the loop: ``full`` (default) records its default
topics, ``diagnostics`` only ``/diagnostics`` (``topics``), ``none`` starts no recorder; for
the last two the simulator waits for the controller alone (``wait_for_subscribers: 1``), and
the simulator's figures come from its end-of-run log line when the bag has none.

Reported per run, from the bag and the simulator's log, so that a tree without
``/diagnostics`` (``--tree``: the nodes' modules imported from another checkout, e.g. an
earlier commit from ``git archive``) is measured the same way:

- wall time of the simulated ``duration`` (simulator log: first state, or construction for a
  simulator that does not wait, to ``run complete``), and the ratio;
- joint states in the bag and the first stamp (0: nothing lost at the start);
- commands at the recorder within the millisecond of the state they answer: the i-th command
  against the i-th controller state (one of each per joint state), bag time (the recorder's
  ``/clock`` at arrival) <= that state's stamp;
- the simulator's and the controller's last ``/diagnostics`` status, when the bag has them
  (else the simulator's end-of-run ``deadlines:`` log line, when it logs one);
- the fresh share second by second, between consecutive ``/diagnostics`` of the simulator (a
  start-up or an episode shows there; an even spread is the loop's steady collisions);
- each process's CPU time (every thread, ``/proc/PID/stat``) from the simulator's first state
  to its end, per tick (NaN for a simulator that does not log its first state), and the
  controller's main-thread wake-ups per tick over the same time (its voluntary context
  switches: the executor's waits for an event, its blocking calls);
- seconds from SIGINT to exit for the controller and the recorder;
- with ``--threads``, each process's CPU per tick by thread (``/proc/PID/task``: the main
  thread, Fast DDS's event and receive threads, ...; threads of one name summed, digits
  dropped), from the first state to 1 s before the run's end (a process that has ended has no
  threads to read).

``--alone`` runs the realtime simulator by itself instead (no peers, ``wait_for_subscribers:
0``, 15 s) ``--runs`` times and reports its CPU per tick, wake-ups (voluntary context
switches) and preemptions (involuntary ones) per tick, every thread, over wall seconds 5 to 13
(after its start-up and compiled load): the tick's own cost, which the loop's share of a
loaded machine leaves noisy; with ``--tree``, alternated run by run with this tree.

``--fifo`` runs the simulator and the controller under ``SCHED_FIFO`` priority 10, the recorder
under 5 (as ``chrt -f 10``; needs the privilege; every thread, DDS's included), ``--env`` sets
environment variables for them (Fast DDS settings), ``--param PROCESS:NAME:=VALUE`` a parameter
of one (``controller:use_sim_time:=false``). Exit status 1
if a target is missed (>= 99 % fresh commands, command age p99 <= 1 ms, simulated time within
0.5 % of wall time), 0 otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import verdict

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from softleg_control.bags.codec import decode_float64_array, jazzy_typestore  # noqa: E402
from softleg_control.bags.reading import load_diagnostics  # noqa: E402
from softleg_control.ros.node_main import hold_cpu_latency  # noqa: E402

CONFIG = ROOT / 'config' / 'softleg.yaml'
FIRST_STATE = 'publishing the state at t = 0'
STAMP = re.compile(r'\[(\d+\.\d+)\] \[softleg_simulator\]: (.*)')
DEADLINES = re.compile(
    r'deadlines: (?P<ticks>\d+) ticks: (?P<fresh_commands>\d+) fresh \([^)]*\), '
    r'(?P<late_commands>\d+) late, (?P<missing_commands>\d+) missing commands; command age '
    r'p50 (?P<command_age_p50_ms>\S+) ms, p99 (?P<command_age_p99_ms>\S+) ms, max '
    r'(?P<command_age_max_ms>\S+) ms; tick lateness p99 (?P<tick_lateness_p99_ms>\S+) ms, '
    r'(?P<overruns>\d+) overruns; simulated (?P<sim_time_s>\S+) s in (?P<wall_time_s>\S+) s '
    r'of wall time \(lag (?P<wall_lag_ms>\S+) ms\); (?P<command_timeouts>\d+) command timeouts')
"""The simulator's end-of-run line (``DeadlineReport.summary``), its fields named as in its
``/diagnostics`` status."""
MAINS = {'simulator': 'softleg_sim.ros.simulator_node',
         'controller': 'softleg_control.ros.controller_node',
         'recorder': 'softleg_control.ros.recorder_node'}
RECORDERS = ('full', 'diagnostics', 'none')
"""``--recorder``: the default topics, ``/diagnostics`` alone, no recorder process."""


def _command(name: str, tree: Path | None, *ros_args: str) -> list[str]:
    if tree is None:
        script = Path(sys.executable).with_name(
            {'simulator': 'softleg-simulator', 'controller': 'softleg-controller',
             'recorder': 'softleg-record'}[name])
        head = [str(script)]
    else:
        head = [sys.executable, '-c', f'import sys; from {MAINS[name]} import main; '
                                      'sys.exit(main())']
    return head + ['--ros-args', '--params-file', str(CONFIG), *ros_args]


def _fifo(priority: int):
    """``SCHED_FIFO`` at ``priority`` for a child process: every thread inherits it."""
    return lambda: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))


@contextlib.contextmanager
def idle_latency(microseconds: int | None):
    """Hold the kernel's CPU latency request at ``microseconds`` [us] (None: no request)."""
    if microseconds is None:
        yield
        return
    fd = hold_cpu_latency(microseconds)
    try:
        yield
    finally:
        os.close(fd)   # the request ends with its file


def run_once(duration: float, rate: float = 1000.0, tree: Path | None = None,
             fifo: bool = False, env_extra: dict[str, str] | None = None,
             order: tuple[str, ...] = ('simulator', 'controller', 'recorder'),
             domain: int | None = None, params: tuple[str, ...] = (),
             recorder: str = 'full', threads: bool = False) -> dict:
    """One run of the three processes; the figures listed in the module docstring."""
    if recorder not in RECORDERS:
        raise ValueError(f'recorder must be one of {RECORDERS}, got {recorder!r}')
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(domain if domain is not None else 201 + os.getpid() % 31),
               PYTHONUNBUFFERED='1', **(env_extra or {}))
    if tree is not None:
        env['PYTHONPATH'] = f'{tree}{os.pathsep}{env.get("PYTHONPATH", "")}'
    work = Path(tempfile.mkdtemp(prefix='bench_realtime_'))
    bag = work / 'bag'
    args = {
        'simulator': ['-p', 'softleg_simulator:mode:=realtime',
                      '-p', f'softleg_simulator:duration:={duration}',
                      '-p', f'softleg_simulator:rate:={rate}',
                      '-p', 'softleg_simulator:wait_for_subscribers:='
                            f'{2 if recorder == "full" else 1}'],
        'controller': [],
        'recorder': ['-p', f'softleg_recorder:output:={bag}']
        + (['-p', 'softleg_recorder:topics:=[/diagnostics]'] if recorder == 'diagnostics'
           else []),
    }
    if recorder == 'none':
        order = tuple(name for name in order if name != 'recorder')
    for item in params:
        process, _, assignment = item.partition(':')
        args[process] += ['-p', f'softleg_{process}:{assignment}']
    processes: dict[str, subprocess.Popen] = {}
    logs = {name: open(work / f'{name}.log', 'w+') for name in MAINS}   # noqa: SIM115
    try:
        for name in order:
            processes[name] = subprocess.Popen(
                _command(name, tree, *args[name]), env=env, stdout=logs[name],
                stderr=subprocess.STDOUT, text=True, cwd=tree or ROOT,   # '' in sys.path
                preexec_fn=(_fifo(5 if name == 'recorder' else 10) if fifo else None))
            time.sleep(0.3)
        deadline = time.monotonic() + 10 * duration + 60
        while not _started(work / 'simulator.log') and processes['simulator'].poll() is None:
            time.sleep(0.05)
        started = _started(work / 'simulator.log')   # else a simulator that does not wait
        cpu_start = {n: _cpu_s(p.pid) if started else math.nan for n, p in processes.items()}
        wakeups = _wakeups(processes['controller'].pid) if started else math.nan
        thread_cpu = {}
        if threads and started:
            first = {n: _thread_cpu_s(p.pid) for n, p in processes.items()}
            time.sleep(duration - 1.0)
            thread_cpu = {n: {name: 1e6 * (s - first[n].get(name, 0.0)) / (
                (duration - 1.0) * rate) for name, s in _thread_cpu_s(p.pid).items()}
                for n, p in processes.items()}
        cpu_end = {'simulator': _end_cpu_s(processes['simulator'], deadline)}
        ended = [n for n in ('controller', 'recorder') if n in processes]
        cpu_end.update((n, _cpu_s(processes[n].pid)) for n in ended)
        wakeups = _wakeups(processes['controller'].pid) - wakeups
        time.sleep(0.5)   # the last messages reach the recorder
        exits = {}
        for name in ended:
            start = time.monotonic()
            processes[name].send_signal(signal.SIGINT)
            try:
                processes[name].wait(timeout=20)
                exits[name] = time.monotonic() - start
            except subprocess.TimeoutExpired:
                exits[name] = float('inf')
    finally:
        for process in processes.values():
            if process.poll() is None:
                process.kill()
                process.wait()
    texts = {}
    for name, log in logs.items():
        log.seek(0)
        texts[name] = log.read()
        log.close()
    result = {'exit_s': exits, 'returncodes': {n: p.returncode for n, p in processes.items()},
              'cpu_per_tick_us': {n: 1e6 * (cpu_end[n] - cpu_start[n]) / (duration * rate)
                                  for n in processes},
              'controller_wakeups_per_tick': wakeups / (duration * rate),
              'thread_cpu_per_tick_us': thread_cpu}
    result.update(_wall_time(texts['simulator'], duration))
    result.update(_bag_figures(bag, rate) if bag.exists() else _NO_BAG)
    if not result['simulator']:
        match = DEADLINES.search(texts['simulator'])
        result['simulator'] = match.groupdict() if match else {}
    result['logs'] = work
    return result


def alone_once(tree: Path | None, domain: int) -> dict:
    """``--alone``: the realtime simulator by itself, its costs per tick (module docstring)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain))
    if tree is not None:
        env['PYTHONPATH'] = f'{tree}{os.pathsep}{env.get("PYTHONPATH", "")}'
    with tempfile.TemporaryFile('w+') as log:
        process = subprocess.Popen(
            _command('simulator', tree, '-p', 'softleg_simulator:mode:=realtime',
                     '-p', 'softleg_simulator:wait_for_subscribers:=0',
                     '-p', 'softleg_simulator:duration:=15.0'),
            env=env, stdout=log, stderr=subprocess.STDOUT, cwd=tree or ROOT)
        try:
            time.sleep(5.0)
            start = time.monotonic(), _cpu_s(process.pid), _switches(process.pid)
            time.sleep(8.0)
            end = time.monotonic(), _cpu_s(process.pid), _switches(process.pid)
            process.wait(timeout=60)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    ticks = 1000.0 * (end[0] - start[0])
    return {'cpu_us': 1e6 * (end[1] - start[1]) / ticks,
            'wakeups': (end[2][0] - start[2][0]) / ticks,
            'preemptions': (end[2][1] - start[2][1]) / ticks}


def _switches(pid: int) -> tuple[int, int]:
    """Voluntary and involuntary context switches of every thread of ``pid`` so far."""
    voluntary = involuntary = 0
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            status = (task / 'status').read_text()
        except FileNotFoundError:   # a thread that ended meanwhile
            continue
        voluntary += int(status.split('\nvoluntary_ctxt_switches:')[1].split()[0])
        involuntary += int(status.split('nonvoluntary_ctxt_switches:')[1].split()[0])
    return voluntary, involuntary


def _cpu_s(pid: int) -> float:
    """CPU time [s] of process ``pid`` so far, user and system, every thread."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _thread_cpu_s(pid: int) -> dict[str, float]:
    """CPU time [s] of process ``pid`` so far by thread name (digits dropped, names summed)."""
    out: dict[str, float] = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            name = re.sub(r'[.\d]+$', '', (task / 'comm').read_text().strip())
            fields = (task / 'stat').read_text().rsplit(')', 1)[1].split()
        except FileNotFoundError:   # a thread that ended meanwhile
            continue
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / os.sysconf(
            'SC_CLK_TCK')
    return out


def _wakeups(pid: int) -> int:
    """Voluntary context switches of the main thread of process ``pid`` so far."""
    status = Path(f'/proc/{pid}/task/{pid}/status').read_text()
    return int(status.split('voluntary_ctxt_switches:')[1].split()[0])


def _end_cpu_s(process: subprocess.Popen, deadline: float) -> float:
    """CPU time [s] of ``process`` at its end, waited for until ``deadline`` [s, monotonic].

    Read from its zombie: the process is not reaped here (``WNOWAIT``), its ``Popen`` does.
    """
    while os.waitid(os.P_PID, process.pid, os.WEXITED | os.WNOWAIT | os.WNOHANG) is None:
        if time.monotonic() > deadline:
            raise subprocess.TimeoutExpired(process.args, deadline)
        time.sleep(0.02)
    return _cpu_s(process.pid)


def _started(log: Path) -> bool:
    """Whether the simulator's log shows its first state (a simulator that waits for peers)."""
    return FIRST_STATE in log.read_text()


def _wall_time(log: str, duration: float) -> dict:
    start = end = None
    for line in log.splitlines():
        match = STAMP.search(line)
        if not match:
            continue
        if FIRST_STATE in match.group(2) or (start is None and 'realtime at' in match.group(2)):
            start = float(match.group(1))
        elif 'run complete' in match.group(2):
            end = float(match.group(1))
    if start is None or end is None:
        raise RuntimeError(f'the simulator did not complete its {duration:g} s run (no "run '
                           f'complete" in its log)\n{log[-3000:]}')
    wall = end - start
    return {'wall_s': wall, 'wall_per_sim': wall / duration}


_NO_BAG = {'joint_states': 0, 'first_stamp_ns': None, 'gaps': 0, 'commands': 0,
           'recorder_fresh': math.nan, 'recorder_lag_max_ms': math.nan, 'simulator': {},
           'controller': {}}
"""The bag figures of a run without a recorder."""


def _bag_figures(bag: Path, rate: float) -> dict:
    from rosbags.highlevel import AnyReader

    store = jazzy_typestore()
    stamps, command_times, state_stamps = [], [], []
    with AnyReader([bag], default_typestore=store) as reader:
        topics = ('/joint_states', '/motor_displacement_controller/commands',
                  '/softleg_controller/state')
        wanted = [c for c in reader.connections if c.topic in topics]
        for connection, timestamp, raw in reader.messages(connections=wanted):
            if connection.topic == '/motor_displacement_controller/commands':
                decode_float64_array(raw, store)
                command_times.append(timestamp)
            else:
                msg = store.deserialize_cdr(raw, connection.msgtype)
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                (stamps if connection.topic == '/joint_states' else state_stamps).append(stamp)
    n = min(len(command_times), len(state_stamps))
    lag = np.array(command_times[:n]) - np.array(state_stamps[:n])
    period = round(1e9 / rate)
    statuses = load_diagnostics(bag)
    return {
        'joint_states': len(stamps), 'first_stamp_ns': stamps[0] if stamps else None,
        'gaps': int(np.sum(np.diff(stamps) != period)) if len(stamps) > 1 else 0,
        'commands': len(command_times),
        'recorder_fresh': float(np.mean(lag <= 0)) if n else float('nan'),
        'recorder_lag_max_ms': float(lag.max() * 1e-6) if n else float('nan'),
        'simulator': statuses.get('softleg_simulator', [(0, {})])[-1][1],
        'fresh_by_second': _fresh_by_second(statuses.get('softleg_simulator', [])),
        'controller': statuses.get('softleg_controller', [(0, {})])[-1][1],
    }


def _fresh_by_second(entries: list) -> list[float]:
    """Fresh share [%] between consecutive ``/diagnostics`` of the simulator (about 1 s each)."""
    totals = [(int(kv['ticks']), int(kv['fresh_commands'])) for _, kv in entries
              if 'ticks' in kv and 'fresh_commands' in kv]
    pairs = zip(totals[:-1], totals[1:], strict=True)
    return [100.0 * (f1 - f0) / (t1 - t0) for (t0, f0), (t1, f1) in pairs if t1 > t0]


def report(result: dict, duration: float) -> bool:
    """Print one run's figures; whether the targets are met (when the bag has diagnostics)."""
    sim, ctl = result['simulator'], result['controller']
    print(f'  wall time {result["wall_s"]:.3f} s for {duration:g} s simulated '
          f'({100 * (result["wall_per_sim"] - 1):+.2f} %); joint states in the bag '
          f'{result["joint_states"]}, first stamp {result["first_stamp_ns"]} ns, '
          f'{result["gaps"]} gaps; commands at the recorder within their state\'s millisecond '
          f'{100 * result["recorder_fresh"]:.1f} % (latest {result["recorder_lag_max_ms"]:.0f} '
          f'ms)')
    print('  exit after SIGINT: ' + ', '.join(f'{n} {s:.2f} s' for n, s in
                                             result['exit_s'].items())
          + f'; return codes {result["returncodes"]}; CPU per '
          'tick ' + ', '.join(f'{n} {us:.0f} us' for n, us in result['cpu_per_tick_us'].items())
          + f'; controller main-thread wake-ups per tick '
            f'{result["controller_wakeups_per_tick"]:.2f}')
    for name, by_thread in result['thread_cpu_per_tick_us'].items():
        print(f'  {name} CPU per tick by thread: ' + ', '.join(
            f'{thread} {us:.0f} us' for thread, us in sorted(by_thread.items(),
                                                            key=lambda item: -item[1])))
    if not sim:
        print('  (no /diagnostics in this bag, no deadlines in the simulator\'s log)')
        return True
    closed = int(sim['ticks']) - 1
    fresh = int(sim['fresh_commands']) / closed
    print(f'  /diagnostics softleg_simulator: ticks {sim["ticks"]}, fresh {sim["fresh_commands"]}'
          f' ({100 * fresh:.2f} %), late {sim["late_commands"]}, missing '
          f'{sim["missing_commands"]}; command age p50 {sim["command_age_p50_ms"]} ms, p99 '
          f'{sim["command_age_p99_ms"]} ms, max {sim["command_age_max_ms"]} ms; tick lateness '
          f'p99 {sim["tick_lateness_p99_ms"]} ms, overruns {sim["overruns"]}; simulated '
          f'{sim["sim_time_s"]} s in {sim["wall_time_s"]} s, wall lag {sim["wall_lag_ms"]} ms; '
          f'command timeouts {sim["command_timeouts"]}')
    if result.get('fresh_by_second'):
        print('  fresh by second [%]: ' + ' '.join(f'{share:.0f}'
                                                  for share in result['fresh_by_second']))
    if ctl:
        print(f'  /diagnostics softleg_controller: states {ctl["states"]}, dropped '
              f'{ctl["dropped_states"]}, callback p50 {ctl["latency_p50_ms"]} ms, p99 '
              f'{ctl["latency_p99_ms"]} ms, max {ctl["latency_max_ms"]} ms, state age p99 '
              f'{ctl["state_age_p99_ms"]} ms')
    sim_wall = float(sim['sim_time_s']) / float(sim['wall_time_s'])
    met = {'fresh >= 99 %': fresh >= 0.99,
           'command age p99 <= 1 ms': float(sim['command_age_p99_ms']) <= 1.0,
           'simulated time within 0.5 % of wall time': abs(sim_wall - 1) <= 0.005}
    print('  targets: ' + ', '.join(f'{k} {verdict.verdict(v)}' for k, v in met.items()))
    return all(met.values())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--runs', type=int, default=1)
    parser.add_argument('--tree', type=Path, help='import the nodes from this source tree')
    parser.add_argument('--fifo', action='store_true', help='SCHED_FIFO 10 for the processes')
    parser.add_argument('--env', action='append', default=[], metavar='KEY=VALUE')
    parser.add_argument('--param', action='append', default=[],
                        metavar='PROCESS:NAME:=VALUE')
    parser.add_argument('--domain', type=int, help='ROS_DOMAIN_ID (default: from the pid)')
    parser.add_argument('--order', default='simulator,controller,recorder',
                        help='start order of the three processes')
    parser.add_argument('--recorder', choices=RECORDERS, default='full',
                        help='what the recorder records (none: no recorder)')
    parser.add_argument('--threads', action='store_true',
                        help='report each process\'s CPU per tick by thread')
    parser.add_argument('--idle-latency', type=int, metavar='US',
                        help='hold /dev/cpu_dma_latency at US microseconds (0: idle CPUs poll)')
    parser.add_argument('--alone', action='store_true',
                        help='the realtime simulator by itself: its CPU and wake-ups per tick')
    args = parser.parse_args(argv)
    if args.alone:
        domain = args.domain if args.domain is not None else 201 + os.getpid() % 31
        trees = [args.tree, None] if args.tree is not None else [None]
        for i in range(args.runs):
            for tree in trees:
                result = alone_once(tree, domain)
                print(f'run {i + 1}, tree {tree or "this one"}: simulator alone, CPU per tick '
                      f'{result["cpu_us"]:.0f} us, wake-ups {result["wakeups"]:.2f}, '
                      f'preemptions {result["preemptions"]:.2f} per tick; load average '
                      f'{os.getloadavg()[0]:.1f}', flush=True)
        return 0
    env = dict(item.split('=', 1) for item in args.env)
    ok = True
    print(f'three processes, realtime at 1 kHz, {args.duration:g} s simulated; '
          f'tree {args.tree or "this one"}, fifo {args.fifo}, env {env or "-"}, params '
          f'{args.param or "-"}, order '
          f'{args.order}, recorder {args.recorder}, idle latency '
          f'{"-" if args.idle_latency is None else f"{args.idle_latency} us"}; load average '
          f'{os.getloadavg()[0]:.1f}', flush=True)
    with idle_latency(args.idle_latency):
        for i in range(args.runs):
            print(f'run {i + 1}:')
            result = run_once(args.duration, tree=args.tree, fifo=args.fifo, env_extra=env,
                              order=tuple(args.order.split(',')), domain=args.domain,
                              params=tuple(args.param), recorder=args.recorder,
                              threads=args.threads)
            ok &= report(result, args.duration)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(verdict.run(main))
