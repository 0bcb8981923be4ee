"""The models' compiled control steps: the first call in a fresh process, the time per step.

1. First call: each model's step (:func:`~softleg_control.control.kernels.control_step_of`, the
   leg's and the quadruped's) called once in a fresh ``python`` process, after numba's import,
   and the energy laws' twins (numba's set-up for the process: not timed), by
   :meth:`Controller.load_kernel`, timed with ``perf_counter``: the load from numba's on-disk
   cache (numba's own count of the step's cache hits and misses printed beside it). The first
   process of a run, on an empty cache folder, compiles (its time printed too); the best of
   ``--runs`` more processes, each loading, is the figure.
2. Per step: the step on a stream of joint states (a leg swing of 0.28 rad, a quadruped heave
   of 1 cm; every step done, none declined), called ``N`` times from a compiled loop: the
   kernel alone, no Python in between (best of ``--repeat``) [ns].

Usage: ``python bench/bench_kernels.py [--runs 5] [--repeat 20]``. ``NUMBA_CACHE_DIR`` is set to
a fresh temporary folder for part 1 (the user's cache is left alone).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import verdict

from softleg_control.control.controller import Controller
from softleg_control.control.kernels import DONE
from softleg_control.jit import njit
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.leg import LegModel
from softleg_control.models.quadruped import QuadrupedModel

N = 2000
"""Steps per timed stream."""

FIRST_CALL = r'''
import time
import numpy as np
from softleg_control.jit import _numba
from softleg_control.control.controller import Controller
from softleg_control.control.regulators import REGULATORS
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.leg import LegModel
from softleg_control.models.quadruped import QuadrupedModel

_numba()
for law in REGULATORS.values():   # numba's set-up and the laws' twins, not timed
    law.kernel
for model, fit in ((LegModel(), (4, 0.35)), (QuadrupedModel(), (4, 0.02, 'heave'))):
    controller = Controller(model, fit_embedding(model, *fit), compiled=False)
    start = time.perf_counter()
    step, _ = controller.load_kernel()
    took = time.perf_counter() - start
    stats = step.dispatcher.stats
    print(took, sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))
'''

MODELS = ('leg', 'quadruped')


def first_calls(cache: str) -> list[tuple[float, int, int]]:
    """``(seconds, cache hits, misses)`` of each model's first call, in a fresh process."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    env.pop('PYTHONDONTWRITEBYTECODE', None)
    done = subprocess.run([sys.executable, '-c', FIRST_CALL], env=env, capture_output=True,
                          text=True, timeout=1800, check=True)
    rows = [line.split() for line in done.stdout.strip().splitlines()[-len(MODELS):]]
    return [(float(t), int(hits), int(misses)) for t, hits, misses in rows]


def driver(step):
    """A compiled loop of ``step`` over a stream ``ys`` (stamps 1 ms apart); the steps done."""

    @njit
    def drive(c, tables, gains, law, modal, modal_equilibrium, ys, clock, memory, out):
        done = 0
        for k in range(1, ys.shape[0]):
            if step(c, tables, gains, law, modal, modal_equilibrium, ys[k], k * 1_000_000,
                    clock, memory, out) == DONE:
                done += 1
        return done

    return drive


def stream(name: str, model) -> np.ndarray:
    """``N + 1`` joint configurations of a swing (leg) or a heave (quadruped), 1 ms apart."""
    if name == 'leg':
        theta, r = model.equilibrium()
        return np.array([model.polar_to_joint(theta + 0.28 * math.sin(4.9e-3 * i),
                                              r + 0.01 * math.cos(9.8e-3 * i))
                         for i in range(N + 1)])
    q = model.equilibrium()
    return np.array([model.to_joints(q + np.array([0.0, 0.01 * math.sin(12.6e-3 * i), 0.0]),
                                     np.zeros(3))[0] for i in range(N + 1)])


def per_step(name: str, repeat: int) -> float:
    """Best time [ns] of the model's step per call, from a compiled loop."""
    model = LegModel() if name == 'leg' else QuadrupedModel()
    fit = (4, 0.35) if name == 'leg' else (4, 0.02, 'heave')
    controller = Controller(model, fit_embedding(model, *fit))
    step, constants = model.control_kernel()
    drive = driver(step)
    ys = stream(name, model)
    m = ys.shape[1]
    best = math.inf
    for _ in range(repeat + 1):   # the first: compile the loop
        clock = np.array([0, 1], dtype=np.int64)   # seeded on ys[0] at rest
        memory = np.zeros_like(controller.memory)
        memory[:m] = ys[0]
        out = controller.out.copy()
        start = time.perf_counter_ns()
        done = drive(constants, controller.tables, controller.gains_array,
                     controller.law_kernel, controller.modal,
                     controller.embedding.modal_equilibrium, ys, clock, memory, out)
        best = min(best, (time.perf_counter_ns() - start) / N)
        if done != N:
            raise RuntimeError(f'{name}: {N - done} of {N} steps declined')
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=5, help='fresh processes loading (5)')
    parser.add_argument('--repeat', type=int, default=20, help='timed streams per model (20)')
    args = parser.parse_args()
    print(f'load {verdict.load():.1f}')
    with tempfile.TemporaryDirectory() as cache:
        cold = first_calls(cache)
        warm = [first_calls(cache) for _ in range(args.runs)]
    for i, name in enumerate(MODELS):
        seconds, hits, misses = cold[i]
        loads = [run[i] for run in warm]
        best = min(t for t, _, _ in loads)
        hit = sum(h for _, h, _ in loads)
        print(f'{name:9s} first call: compiled {seconds:6.2f} s (misses {misses}, hits {hits}); '
              f'loaded best {best * 1e3:5.1f} ms of {len(loads)} fresh processes '
              f'(cache hits {hit} of {len(loads)})')
        if hit != len(loads):
            raise RuntimeError(f'{name}: the step was compiled again in a fresh process')
    for name in MODELS:
        print(f'{name:9s} step, compiled loop: {per_step(name, args.repeat):7.1f} ns per step')
    print(f'load {verdict.load():.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(verdict.run(main))
