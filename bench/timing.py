"""What the controller benches share: the leg's swing trajectory, step timing and percentiles.

The trajectory (:func:`swing_samples`) sweeps the leg's swing ``theta* +- 0.28 rad`` and its
length ``r* +- 0.01 m`` at two unrelated rates, so consecutive steps see new states and the
whole fit domain is visited; :func:`step_times` times ``Controller.step`` along such a list.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

__all__ = ['swing_samples', 'step_times', 'percentiles']


def swing_samples(model, n: int) -> list[tuple[float, float]]:
    """``n`` joint states ``(x1, x2)`` [rad] of the leg ``model`` along the bench's swing."""
    theta_star, r_star = model.equilibrium()
    return [model.polar_to_joint(theta_star + 0.28 * math.sin(4.9e-3 * i),
                                 r_star + 0.01 * math.cos(9.8e-3 * i)) for i in range(n)]


def step_times(controller, samples: Sequence[tuple[float, ...]]) -> np.ndarray:
    """Wall seconds of ``controller.step`` on ``samples[1:]``, 1 ms apart, after ``samples[0]``.

    Raises
    ------
    RuntimeError
        If a step is not ``Status.OK`` (the number would time another path).
    """
    from softleg_control.control.controller import Status
    controller.step(samples[0], 0)
    times = np.empty(len(samples) - 1)
    clock = time.perf_counter_ns
    for i in range(1, len(samples)):
        start = clock()
        out = controller.step(samples[i], i * 1_000_000)
        times[i - 1] = clock() - start
        if out.status is not Status.OK:
            raise RuntimeError(f'step {i}: {out.status.name}: {out.reason}')
    return times * 1e-9


def percentiles(samples_s: np.ndarray) -> str:
    """p50, p99 and the largest of ``samples_s`` [s], in microseconds, and their count."""
    us = np.asarray(samples_s) * 1e6
    return (f'p50 {np.percentile(us, 50):7.1f} us   p99 {np.percentile(us, 99):7.1f} us   '
            f'max {us.max():8.1f} us   (n = {us.size})')
