"""Soak test tool, not part of the product: the three processes in realtime for a long run.

``python test/soak.py [--duration 600] [--warm-up 30] [--no-fifo] [--out DIR]`` starts the
README's three console scripts (simulator ``mode: realtime`` at 1 kHz for ``duration`` s of
simulated time, on the ``ideal`` profile with the swing in the band; controller; recorder) with
``config/softleg.yaml``, samples each process's resident set size every second, ends the
controller and the recorder with SIGINT once the run is complete, reads the bag and prints:

- RSS per node [MB] after ``warm-up`` s and at the end, and the growth (medians of the first
  and last ten samples after the warm-up): target < 5 MB per node;
- messages lost in the bag after the start: joint states and ``/clock`` (one per millisecond
  from t = 0, no gap), commands and controller states (as many as the controller's closing
  ``deadlines:`` line says it handled): target 0;
- ``/diagnostics``: statuses per node (one a second), their levels, and whether the counters
  stayed steady (the simulator's ``command_timeouts`` and the controller's
  ``watchdog_timeouts`` at 0, never an ERROR): target steady;
- simulated time against wall time (the simulator's last status): target within 0.5 %.

The processes run under ``SCHED_FIFO`` where allowed (``fault_tools``; ``--no-fifo``: not),
as a deployed realtime loop does. Exit status 0 when every target is met, 1 otherwise.
:func:`soak` returns the figures (``test_soak.py``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fault_tools import (  # noqa: E402
    LOOP,
    PLANT,
    RECORDER,
    STARTED,
    Processes,
    realtime_simulator,
    rss_bytes,
    stamps_contiguous,
    wait_for_line,
)

NODES = ('simulator', 'controller', 'recorder')
MB = 1e6
RSS_TARGET = 5.0        # [MB] growth per node after the warm-up
CLOCK_TARGET = 0.005    # relative difference of simulated and wall time


def soak(duration: float, warm_up: float = 30.0, fifo: bool = True,
         work: Path | None = None) -> dict:
    """One soak run; the figures of the module docstring (``targets``: met or not)."""
    work = Path(work or tempfile.mkdtemp(prefix='soak_'))
    work.mkdir(parents=True, exist_ok=True)
    bag = work / 'bag'
    samples: dict[str, list[tuple[float, int]]] = {name: [] for name in NODES}
    with Processes(work) as p:
        p.start('recorder', 'softleg-record', '-p', f'softleg_recorder:output:={bag}',
                fifo=RECORDER if fifo else None)
        p.start('controller', 'softleg-controller', fifo=LOOP if fifo else None)
        p.start('simulator', 'softleg-simulator', *realtime_simulator(duration),
                '-p', 'softleg_simulator:profile:=ideal',
                '-p', 'softleg_simulator:initial.theta:=0.335', fifo=PLANT if fifo else None)
        assert wait_for_line(p, 'simulator', STARTED, 120), \
            p.log('simulator')
        t0 = time.monotonic()
        while p['simulator'].poll() is None and time.monotonic() - t0 < 10 * duration + 60:
            now = time.monotonic() - t0
            for name in NODES:
                try:
                    samples[name].append((now, rss_bytes(p[name].pid)))
                except (OSError, RuntimeError):
                    pass
            time.sleep(1.0)
        simulator_code = p['simulator'].wait(timeout=60)
        time.sleep(0.5)
        codes = {name: p.interrupt(name, 20.0) for name in ('controller', 'recorder')}
        codes['simulator'] = simulator_code
        logs = {name: p.log(name) for name in NODES}
    figures = {'work': work, 'codes': codes, 'rss': _rss(samples, warm_up)}
    figures.update(_bag(bag, logs['controller']))
    figures['targets'] = {
        'RSS growth < 5 MB per node': all(r['growth_mb'] < RSS_TARGET
                                          for r in figures['rss'].values()),
        'no message lost': figures['lost'] == 0,
        '/diagnostics steady': figures['steady'],
        'simulated time within 0.5 % of wall time': abs(figures['sim_per_wall'] - 1)
        <= CLOCK_TARGET,
        'clean exits': all(code == 0 for code in codes.values()),
    }
    return figures


def _rss(samples: dict, warm_up: float) -> dict:
    out = {}
    for name, series in samples.items():
        after = [rss for t, rss in series if t >= warm_up] or [rss for _, rss in series]
        head, tail = after[:10], after[-10:]
        out[name] = {'warm_mb': statistics.median(head) / MB,
                     'end_mb': statistics.median(tail) / MB,
                     'growth_mb': (statistics.median(tail) - statistics.median(head)) / MB,
                     'samples': len(series)}
    return out


def _bag(bag: Path, controller_log: str) -> dict:
    from rosbags.highlevel import AnyReader

    from softleg_control.bags.codec import jazzy_typestore
    from softleg_control.bags.reading import load_run

    run = load_run(bag)
    store = jazzy_typestore()
    clock = 0
    levels: dict[str, dict[int, int]] = {}
    last: dict[str, dict[str, str]] = {}
    steady = True
    with AnyReader([bag], default_typestore=store) as reader:
        for connection, _, raw in reader.messages(
                connections=[c for c in reader.connections
                             if c.topic in ('/clock', '/diagnostics')]):
            if connection.topic == '/clock':
                clock += 1
                continue
            for status in store.deserialize_cdr(raw, connection.msgtype).status:
                counts = levels.setdefault(status.name, {})
                counts[int(status.level)] = counts.get(int(status.level), 0) + 1
                values = {kv.key: kv.value for kv in status.values}
                last[status.name] = values
                steady &= int(status.level) < 2
                steady &= values.get('command_timeouts', '0') == '0'
                steady &= values.get('watchdog_timeouts', '0') == '0'
    steps = int(run.t_ns[-1] // 1_000_000)
    handled = int(next(x for x in controller_log.splitlines() if 'deadlines:' in x)
                  .split('deadlines: ')[1].split(' states')[0])
    lost = {'joint_states': steps + 1 - len(run.t_ns) + stamps_contiguous(run.t_ns),
            'clock': steps + 1 - clock,
            'commands': handled - len(run.command_t_ns),
            'controller_states': handled - len(run.state_t_ns)}
    sim = last.get('softleg_simulator', {})
    return {'steps': steps, 'first_stamp_ns': int(run.t_ns[0]), 'lost_per_topic': lost,
            'lost': sum(abs(v) for v in lost.values()) + int(run.t_ns[0] != 0),
            'levels': levels, 'statuses': {k: sum(v.values()) for k, v in levels.items()},
            'steady': steady, 'simulator': sim, 'controller': last.get('softleg_controller', {}),
            'sim_per_wall': float(sim.get('sim_time_s', 'nan'))
            / float(sim.get('wall_time_s', 'nan'))}


def report(figures: dict) -> None:
    """Print the figures and the targets."""
    print(f'soak: {figures["steps"] / 1000:g} s simulated at 1 kHz, logs and bag in '
          f'{figures["work"]}; exit codes {figures["codes"]}')
    for name, r in figures['rss'].items():
        print(f'  RSS {name}: {r["warm_mb"]:.1f} MB after the warm-up, {r["end_mb"]:.1f} MB at '
              f'the end, growth {r["growth_mb"]:+.2f} MB ({r["samples"]} samples)')
    print(f'  lost in the bag: {figures["lost_per_topic"]} (first joint state at '
          f'{figures["first_stamp_ns"]} ns)')
    print(f'  /diagnostics: statuses {figures["statuses"]}, levels {figures["levels"]} '
          f'(0 OK, 1 WARN, 2 ERROR), steady {figures["steady"]}')
    sim, ctl = figures['simulator'], figures['controller']
    print(f'  simulator: {sim.get("sim_time_s")} s simulated in {sim.get("wall_time_s")} s of '
          f'wall time ({100 * (figures["sim_per_wall"] - 1):+.3f} %), fresh '
          f'{sim.get("fresh_commands")}, late {sim.get("late_commands")}, missing '
          f'{sim.get("missing_commands")}, command timeouts {sim.get("command_timeouts")}')
    print(f'  controller: states {ctl.get("states")}, dropped {ctl.get("dropped_states")}, '
          f'latency p99 {ctl.get("latency_p99_ms")} ms, watchdog timeouts '
          f'{ctl.get("watchdog_timeouts")}')
    print('  targets: ' + ', '.join(f'{k} {"ok" if v else "MISSED"}'
                                   for k, v in figures['targets'].items()))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=600.0, help='simulated time [s]')
    parser.add_argument('--warm-up', type=float, default=30.0, help='[s] before RSS counts')
    parser.add_argument('--no-fifo', action='store_true', help='normal scheduling')
    parser.add_argument('--out', type=Path, help='folder of the logs and the bag')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_DOMAIN_ID', str(201 + os.getpid() % 31))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    figures = soak(args.duration, args.warm_up, not args.no_fifo, args.out)
    report(figures)
    return 0 if all(figures['targets'].values()) else 1


if __name__ == '__main__':
    sys.exit(main())
