"""The figures of BENCHMARKS.md: latency distributions of the controller, core and node.

1. ``core_step.png``: the distribution of ``Controller.step`` times on a swing (the trajectory of
   ``bench/bench_controller.py``), compiled and Python (``compiled=False``), massless leg.
2. ``node_latency.png``: the distribution of the joint state -> command round trip across two
   processes (``bench/bench_controller.py``'s ping-pong against ``softleg-controller``), plain
   and with the controller under ``SCHED_FIFO`` 10 and the machine's CPU wake-up latency held
   at 0 (``softleg_control.ros.node_main.hold_cpu_latency``); the second needs root and is left
   out without it.

Each figure's title gives the load average at its start. Usage, from the repository root::

    python -m report.bench_figures [--pings N] [--figures docs/figures/bench]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _bench_controller():
    """``bench/bench_controller.py`` as a module (its trajectory, step timing and ping-pong peer).

    The bench scripts import their shared modules (``verdict``, ``timing``) from their folder,
    as a script run from there does: the folder goes on the path first.
    """
    if str(ROOT / 'bench') not in sys.path:
        sys.path.insert(0, str(ROOT / 'bench'))
    import bench_controller
    return bench_controller


def core_times(bench, n: int, compiled: bool) -> np.ndarray:
    """``Controller.step`` times [s] over ``n`` steps of the bench's swing, massless leg."""
    from softleg_control.control.controller import Controller
    from softleg_control.manifold.embedding import fit_embedding
    from softleg_control.models.leg import LegModel
    model = LegModel()
    controller = Controller(model, fit_embedding(model, 4, 0.35), compiled=compiled)
    return bench.step_times(controller, bench.swing_samples(model, n + 1))


def node_latencies(bench, n: int, fifo: bool) -> np.ndarray:
    """Round trips [s] of ``n`` pings against ``softleg-controller`` in its own process."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from softleg_control.config import config_file
    from softleg_control.ros.node_main import hold_cpu_latency
    script = Path(sys.executable).with_name('softleg-controller')
    command = [str(script), '--ros-args', '--params-file', str(config_file())]
    if fifo:
        command = ['chrt', '-f', '10', *command]
    latency_fd = hold_cpu_latency(0) if fifo else None
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(context=context)
    peer = bench.Peer(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(peer.node)
    try:
        samples = bench.swing_samples(bench.LegModel(), n + 201)
        deadline = time.monotonic() + 60.0
        while peer.ping(executor, samples[0], 10**9, timeout=0.5) is None:
            if time.monotonic() > deadline:
                raise RuntimeError('the controller never answered')
        latencies = [peer.ping(executor, positions, 10**9 + (i + 1) * 1_000_000)
                     for i, positions in enumerate(samples[1:])]
        return np.array([x for x in latencies[200:] if x is not None])
    finally:
        executor.shutdown()
        peer.node.destroy_node()
        rclpy.try_shutdown(context=context)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=30)
        if latency_fd is not None:
            os.close(latency_fd)


def _distribution(path: Path, series: dict[str, np.ndarray], title: str, unit: float,
                  unit_name: str, target: float | None = None) -> Path:
    from matplotlib.figure import Figure
    fig = Figure(figsize=(7.0, 3.6), layout='constrained')
    ax = fig.add_subplot()
    for label, values in series.items():
        scaled = np.sort(values) / unit
        tail = 1.0 - np.arange(scaled.size) / scaled.size
        p50, p99 = np.percentile(scaled, [50, 99])
        ax.step(scaled, tail, where='post',
                label=f'{label}: p50 {p50:.3g}, p99 {p99:.3g} {unit_name} (n = {scaled.size})')
    if target is not None:
        ax.axvline(target, color='grey', linestyle='--', label=f'target {target:g} {unit_name}')
    ax.set_xscale('log')
    ax.set_yscale('log')
    ax.set_xlabel(f'time [{unit_name}]')
    ax.set_ylabel('fraction of samples at least this long [-]')
    ax.set_title(title, fontsize=10)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Measure and draw the figures; prints each file written."""
    parser = argparse.ArgumentParser(prog='python -m report.bench_figures',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--steps', type=int, default=20_000, help='core steps per path')
    parser.add_argument('--pings', type=int, default=5_000, help='pings per node configuration')
    parser.add_argument('--figures', type=Path, default=ROOT / 'docs' / 'figures' / 'bench')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    args.figures.mkdir(parents=True, exist_ok=True)
    bench = _bench_controller()
    load = os.getloadavg()[0]
    core = {'compiled': core_times(bench, args.steps, True),
            'Python (compiled=False)': core_times(bench, args.steps, False)}
    print(_distribution(args.figures / 'core_step.png', core,
                        f'Controller.step, massless leg, swing of 0.28 rad (load {load:.1f}, '
                        f'{os.cpu_count()} cores)', 1e-6, 'us', target=30.0))
    load = os.getloadavg()[0]
    node = {'plain': node_latencies(bench, args.pings, fifo=False)}
    if os.geteuid() == 0:
        node['chrt -f 10, CPU latency 0'] = node_latencies(bench, args.pings, fifo=True)
    print(_distribution(args.figures / 'node_latency.png', node,
                        f'joint state -> command, two processes (load {load:.1f}, '
                        f'{os.cpu_count()} cores)', 1e-3, 'ms', target=1.0))
    return 0


if __name__ == '__main__':
    sys.exit(main())
