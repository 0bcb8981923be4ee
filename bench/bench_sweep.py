"""Time ``softleg-sweep`` on one and on two Dask workers (target: two >= 1.7x faster).

A grid of :data:`RUNS` headless runs (``controller.alpha`` x ``simulator.effects.damping``,
``DURATION`` s each, bags and analysis included) on a local cluster of one worker process,
then of two; each time is the sweep's own (:func:`softleg_sim.tools.sweep.run_sweep`), from
the first task submitted to the last result, the cluster's start not included. Repeated
``REPEATS`` times, interleaved (1, 2, 1, 2, ...): the speedup of each pair, their median, and
the ratio of the best times (the machine is shared: the best of each is the least disturbed).

Exit status 1 when the best-time speedup misses the target.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import verdict

from softleg_sim.tools.sweep import dask_client, grid_points, parse_grid, point_spec, run_sweep

GRID = ['controller.alpha=0.3,0.5,0.7,0.9', 'simulator.effects.damping=0.01,0.02']
DURATION = 5.0  # [s] simulated per run
REPEATS = 5
TARGET = 1.7


def sweep_time(directory: Path, workers: int) -> float:
    points = grid_points(parse_grid(GRID))
    specs = [point_spec(point, duration=DURATION) for point in points]
    with dask_client(workers=workers) as client:
        client.run(lambda: None)  # every worker up
        start = time.perf_counter()
        rows = run_sweep(points, specs, directory, client, echo=lambda text: None)
        elapsed = time.perf_counter() - start
    assert all(row['status'] == 'complete' for row in rows), rows
    return elapsed


def main() -> int:
    n = len(grid_points(parse_grid(GRID)))
    ones, twos = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(REPEATS):
            ones.append(sweep_time(Path(tmp) / f'one_{repeat}', 1))
            twos.append(sweep_time(Path(tmp) / f'two_{repeat}', 2))
            print(f'{n} runs of {DURATION:g} s: 1 worker {ones[-1]:.2f} s, 2 workers '
                  f'{twos[-1]:.2f} s, speedup {ones[-1] / twos[-1]:.2f}x', flush=True)
    median = statistics.median(a / b for a, b in zip(ones, twos, strict=True))
    best = min(ones) / min(twos)
    print(f'sweep speedup, 2 workers over 1: {best:.2f}x of the best times '
          f'({min(ones):.2f} / {min(twos):.2f} s), median of the pairs {median:.2f}x '
          f'(target >= {TARGET}) {verdict.verdict(best >= TARGET)}')
    return 0 if best >= TARGET else 1


if __name__ == '__main__':
    sys.exit(verdict.run(main))
