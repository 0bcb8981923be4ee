"""Adaptive regulator benchmarks: the law's cost per step and the amplitude conversion.

1. ``law(...)`` of each registered regulator on a swing (energies around the band), timed with
   ``timeit`` (best of 5 x 20 000 calls).
2. ``Controller.step`` (compiled where numba is) with each registered regulator on the same
   swing (best of 5 x 5 000).
3. ``normal_mode_energy`` for a new amplitude (shooting and continuation, the cost of a
   parameter change of ``amplitude_target``), and a cached one.

Usage: ``python bench/bench_adaptive.py``.
"""

from __future__ import annotations

import math
import sys
import timeit

import verdict

from softleg_control.control.controller import Controller, ControllerGains
from softleg_control.control.modal import normal_mode_energy
from softleg_control.control.regulators import REGULATORS
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.leg import LegModel


def main() -> None:
    model = LegModel()
    n = 20000
    inputs = [(21.5 + 0.4 * math.sin(7e-3 * i), 0.3 * math.sin(4.9e-3 * i),
               1.5 * math.cos(4.9e-3 * i)) for i in range(n)]
    for name in sorted(REGULATORS):
        gains = ControllerGains(regulator=name)
        law = REGULATORS[name](model=model)

        def run(law=law, gains=gains):
            for energy, theta, theta_dot in inputs:
                law(energy, theta, theta_dot, 1e-3, gains)

        best = min(timeit.repeat(run, number=1, repeat=5)) / n
        print(f'law {name:10s}: {best * 1e6:5.2f} us per call')
    embedding = fit_embedding(model, 4, 0.5)
    r_star = model.equilibrium_radius()
    samples = [model.polar_to_joint(0.3 * math.sin(4.9e-3 * i),
                                    r_star + 0.01 * math.cos(9.8e-3 * i)) for i in range(5001)]
    for name in sorted(REGULATORS):
        def run(name=name):
            controller = Controller(model, embedding, ControllerGains(regulator=name))
            for i, sample in enumerate(samples):
                controller.step(sample, i * 1_000_000)

        best = min(timeit.repeat(run, number=1, repeat=5)) / len(samples)
        print(f'Controller.step {name:10s}: {best * 1e6:5.1f} us per step')
    for amplitude in (0.35, 0.6):
        start = timeit.default_timer()
        normal_mode_energy(model, amplitude)
        cold = timeit.default_timer() - start
        start = timeit.default_timer()
        normal_mode_energy(model, amplitude)
        warm = timeit.default_timer() - start
        print(f'normal_mode_energy({amplitude} rad): {cold * 1e3:6.1f} ms new, '
              f'{warm * 1e6:5.2f} us cached')


if __name__ == '__main__':
    sys.exit(verdict.run(main))
