"""Time the Eigenmanifold: the order-4 Galerkin fit, 20-orbit exact families, the embedding call.

Targets on the project machine: fit <= 20 ms, family <= 1 s (each orbit with its Floquet
multipliers; the default leg on its quarter-orbit shortcut; the same leg forced onto the general
half-orbit path and the link-mass leg, which has no reflection symmetry, are reported against the
same target). The controller's embedding call has no target here beyond "a few microseconds".
Wall-clock medians with ``time.perf_counter``; exit status 1 when a target is missed.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np
import verdict

from softleg_control.manifold.embedding import fit_embedding
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models.leg import LegModel, LegParameters

FIT_TARGET = 0.020      # [s]
FAMILY_TARGET = 1.0     # [s]


def median_time(function, repeats: int) -> float:
    """Median wall-clock time [s] of ``function()`` over ``repeats`` calls, after one warm-up."""
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> int:
    model = LegModel()
    model.linear_frequencies()          # the equilibrium is cached by the model, as in use
    amplitudes = np.linspace(0.02, 0.4, 20)

    fit = median_time(lambda: fit_embedding(model, order=4, amplitude=0.5), repeats=50)
    family = median_time(lambda: nnm_family(model, amplitudes), repeats=5)
    general = median_time(lambda: nnm_family(model, amplitudes, use_symmetry=False), repeats=5)
    links = LegModel(LegParameters(link_mass=0.15, link_inertia=0.0015))
    links.linear_frequencies()
    linked = median_time(lambda: nnm_family(links, amplitudes), repeats=5)
    embedding = fit_embedding(model, order=4, amplitude=0.5)
    calls = 100_000
    call = median_time(lambda: [embedding(0.2, 0.5) for _ in range(calls)], repeats=5) / calls
    theta = np.linspace(-0.5, 0.5, 1000)
    array_call = median_time(lambda: embedding(theta, 2.0 * theta), repeats=200)

    ok = True
    for name, value, target in (
            ('fit_embedding(order=4, amplitude=0.5)', fit, FIT_TARGET),
            ('nnm_family(20 amplitudes 0.02..0.4 rad)', family, FAMILY_TARGET),
            ('  same, general path (use_symmetry=False)', general, FAMILY_TARGET),
            ('  link-mass leg (general path)', linked, FAMILY_TARGET)):
        passed = value <= target
        ok &= passed
        print(f'{name:42s} {1e3 * value:9.2f} ms   target <= {1e3 * target:g} ms  '
              f'{verdict.verdict(passed)}')
    print(f'{"embedding(theta, theta_dot), floats":42s} {1e6 * call:9.2f} us')
    print(f'{"embedding(theta, theta_dot), 1000 points":42s} {1e6 * array_call:9.2f} us')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(verdict.run(main))
