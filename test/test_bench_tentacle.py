"""bench/bench_tentacle.py: the growth law it fits, and one measured tentacle."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

BENCH = Path(__file__).resolve().parents[1] / 'bench'


@pytest.fixture(scope='module')
def bench(monkeypatch_module):
    monkeypatch_module.syspath_prepend(str(BENCH))   # the bench imports verdict beside it
    spec = importlib.util.spec_from_file_location('bench_tentacle', BENCH / 'bench_tentacle.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope='module')
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as patch:
        yield patch


def test_growth_recovers_a_power_law(bench):
    # t = 3e-4 n^2.5 exactly: log t is linear in log n, the least squares exact to rounding
    links = [2, 5, 10, 20, 50]
    c, p = bench.growth(links, [3e-4 * n ** 2.5 for n in links])
    assert p == pytest.approx(2.5, abs=1e-9)
    assert c == pytest.approx(3e-4, rel=1e-9)


def test_a_two_link_tentacle_is_measured_part_by_part(bench, capsys):
    row = bench.measure(2, family=False)
    assert set(row) == {'load', 'equilibrium', 'linear modes', 'fit', 'step p50', 'step p99'}
    assert all(wall > 0.0 and cpu > 0.0 for wall, cpu in row.values())   # (wall, CPU) [s]
    assert all(a <= b for a, b in zip(row['step p50'], row['step p99'], strict=True))
    # Independently: two uniform rods (m 0.05 kg, L 0.1 m) upright, absolute angles
    # theta = T q of the joint angles, T = [[1, 0], [1, 1]]; M = m L^2 [[4/3, 1/2], [1/2, 1/3]]
    # and gravity -m g L diag(3/2, 1/2) in theta; springs k = g m L 2 3 5 / 6 on q.
    m, length, g = 0.05, 0.1, 9.81
    t = np.array([[1.0, 0.0], [1.0, 1.0]])
    mass = t.T @ (m * length ** 2 * np.array([[4 / 3, 1 / 2], [1 / 2, 1 / 3]])) @ t
    stiffness = g * m * length * 5.0 * np.eye(2) - t.T @ np.diag([1.5, 0.5]) @ t * m * g * length
    omega_sq, shapes = scipy.linalg.eigh(stiffness, mass)
    v = shapes[:, 0]
    # the fit amplitude on joint1: the tip link (theta_2 = q1 + q2) at 0.1 rad
    amplitude = 0.1 * abs(v[0]) / abs(v.sum())
    line = capsys.readouterr().out
    assert line.startswith(f'n =  2: omega_1 {np.sqrt(omega_sq[0]):6.3f} rad/s, '
                           f'A {amplitude:.4f} rad,'), line
