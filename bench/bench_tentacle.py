"""Very high dimension: the soft tentacle of n links, from its description, against n.

For each ``n`` (default 2, 5, 10, 20, 50) the tentacle of ``softleg-urdf --tentacle n``
(:func:`~softleg_control.description.tentacle.tentacle_urdf`), its first mode:

1. ``load_description``: the URDF compiled into a model (MuJoCo);
2. ``equilibrium()``: the upright rest pose (root of ``q_ddot(q, 0) = 0``);
3. ``linear_modes()``: the stiffness matrix by differences and the generalized eigenproblem;
4. ``fit_embedding(order 4)`` of mode 1 over the amplitude ``A`` of ``joint1`` (its modal
   coordinate) at which the linear mode bends the tip link by :data:`TIP_ANGLE`
   (``A = TIP_ANGLE |v_1| / |sum_j v_j|``: the same swing of the tip for every ``n``, where a
   fixed ``A`` would fold a long tentacle over);
5. ``Controller.step`` (the Python step: a description has no compiled kernel) along the
   linear mode at ``0.8 A``, three cycles over :data:`STEPS` samples stamped 1 ms apart; p50, p99;
6. with ``--family``: ``nnm_family`` of 10 orbits ``A/10 .. A`` (the issue's family; collocated
   from n = 5, :mod:`softleg_control.manifold.collocation`; a family that ends early is said in
   one line);
7. with ``--loop S``: the closed loop held from rest for ``S`` simulated seconds, as
   ``test/test_tentacle_loop.py``: :class:`~softleg_sim.description.DescriptionSimulation` (its
   step bound and integrator printed) in :func:`~softleg_sim.loop.lockstep` with
   config/description.yaml's controller on the band ``E - E* = dE (1 +- 2 %)`` of the linear
   mode of amplitude ``A``; the loop's CPU time against the simulated time (issue 20: >= 1x
   real time at n = 50), half the swing of ``joint1`` over the last three cycles against ``A``
   and their period against the exact normal mode's of amplitude ``A`` (the family's last
   orbit, with ``--family``) or else the linear one's.

Each part is timed in wall and in CPU time of the thread (the machine is shared: the CPU
time is what the load does not inflate). The growth of each part's CPU time with ``n`` is
fitted as ``t = c n^p`` (least squares on ``log t`` against ``log n``) and printed with the
exponent, and the local exponent between the two largest ``n`` (the growth once the fixed
costs no longer count). Targets (issue 20, wall) at ``n = 20``: fit <= 5 s, family <= 30 s,
step p50 <= 100 us; status 1 when one is missed.

BLAS runs on one thread (``OPENBLAS_NUM_THREADS=1`` unless set): on the shared two cores
OpenBLAS's second thread spins against the load (a 160 x 160 LU at load 14: 580 ms on two
threads, 1.9 ms on one), and the collocated family factors matrices of that size each step.

Usage: ``python bench/bench_tentacle.py [--links 2 5 10 20 50] [--family] [--loop 12]``.
"""

from __future__ import annotations

import os

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')   # before numpy loads OpenBLAS

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import verdict  # noqa: E402

from softleg_control.control.controller import Controller, ControllerGains, Status  # noqa: E402
from softleg_control.description.tentacle import tentacle_urdf  # noqa: E402
from softleg_control.errors import NormalModeError  # noqa: E402
from softleg_control.manifold.embedding import fit_embedding  # noqa: E402
from softleg_control.manifold.normal_modes import nnm_family  # noqa: E402
from softleg_control.models.description import load_description  # noqa: E402
from softleg_sim.description import DescriptionSimulation  # noqa: E402
from softleg_sim.engines.native import PlantEffects  # noqa: E402
from softleg_sim.loop import lockstep  # noqa: E402

TIP_ANGLE = 0.1
"""Tip link's angle [rad] from upright along the linear first mode at the fit amplitude."""
STEPS = 2000
"""Controller steps timed per ``n``."""
ORDER = 4
"""Polynomial order of the embedding (the paper's)."""
TARGET_LINKS = 20
TARGETS = {'fit': 5.0, 'family': 30.0, 'step p50': 100e-6}
"""Issue 20's targets at :data:`TARGET_LINKS` links [s]."""


def timed(function, *args, **kwargs):
    """``(function(*args, **kwargs), (wall seconds, CPU seconds of this thread))``."""
    start, cpu = time.perf_counter(), time.thread_time()
    value = function(*args, **kwargs)
    return value, (time.perf_counter() - start, time.thread_time() - cpu)


def step_times(controller: Controller, model, amplitude: float) -> np.ndarray:
    """Wall and CPU seconds of :data:`STEPS` steps along mode 1 at ``0.8 A``, (2, STEPS)."""
    mode = model.mode(1)
    shape = mode.shape / mode.shape[mode.modal]
    rest = model.equilibrium()
    samples = [tuple((rest + 0.8 * amplitude * math.sin(6.0 * math.pi * i / STEPS) * shape
                      ).tolist()) for i in range(STEPS + 1)]
    controller.step(samples[0], 0)
    times = np.empty((2, STEPS))
    clock, cpu = time.perf_counter_ns, time.thread_time_ns
    for i in range(1, STEPS + 1):
        start, used = clock(), cpu()
        out = controller.step(samples[i], i * 1_000_000)
        times[:, i - 1] = clock() - start, cpu() - used
        if out.status is not Status.OK:
            raise RuntimeError(f'tentacle {len(rest)}: step {i}: {out.status.name}: '
                               f'{out.reason}')
    return times * 1e-9


def held_loop(model, embedding, amplitude: float, seconds: float, exact: float | None) -> dict:
    """The closed loop from rest over ``seconds`` (module docstring, part 7), printed."""
    modes = model.linear_modes()
    omega, shape = modes.frequencies[0], modes.shapes[:, 0]
    swing = 0.5 * (omega * amplitude / abs(shape[0])) ** 2   # the linear mode's E - E*
    gains = ControllerGains(
        kp=400.0, kd=40.0, velocity_cutoff_hz=50.0, max_displacement=0.5, regulator='adaptive',
        alpha_max=10.0, adaptation_kp=2.0, adaptation_ki=1.5, energy_reference='equilibrium',
        energy_lower=0.98 * swing, energy_upper=1.02 * swing, **model.controller_defaults())
    controller = Controller(model, embedding, gains)
    sim = DescriptionSimulation(model, PlantEffects(), 1000.0)
    rest = model.equilibrium()
    for t_ns in (0, 1_000_000):   # the first steps' one-off set-up (the law's band), untimed
        controller.step(sim.measure().position, t_ns)
    controller.reset()
    joint1, cpu = timed(lambda: np.array([s.state[0] - rest[0] for s in lockstep(
        sim, controller, model.joints, seconds)]))
    period = exact if exact is not None else 2.0 * math.pi / omega
    t = 1e-3 * np.arange(joint1.size)
    crossings: list[float] = []
    for i in np.flatnonzero((joint1[:-1] < 0.0) & (joint1[1:] >= 0.0)):
        at = t[i] + 1e-3 * -joint1[i] / (joint1[i + 1] - joint1[i])
        if not crossings or at - crossings[-1] > 0.5 * period:   # not the stiff modes' ripple
            crossings.append(at)
    last = np.array(crossings[-4:])
    held = joint1[t >= last[0]] if last.size == 4 else joint1[:0]
    row = {'loop': cpu, 'real time': seconds / cpu[1],
           'amplitude': 0.5 * float(np.ptp(held)) / amplitude - 1.0 if held.size else math.nan,
           'period': float(np.mean(np.diff(last))) / period - 1.0 if last.size == 4 else math.nan}
    print(f'        loop {seconds:g} s from rest ({sim.integrator}, {sim.substeps} steps per '
          f'period; ended: {sim.termination}): {_seconds(*cpu)}, {row["real time"]:.2f}x real '
          f'time by CPU; amplitude {100 * row["amplitude"]:+.2f} % of A, period '
          f'{100 * row["period"]:+.2f} % of the {"exact" if exact else "linear"} '
          f'{period:.5f} s', flush=True)
    return row


def measure(links: int, family: bool, loop: float = 0.0) -> dict[str, tuple[float, float]]:
    """The parts' ``(wall, CPU)`` times [s] for ``links`` (module docstring), printed."""
    text = tentacle_urdf(links)
    model, load = timed(load_description, text)
    _, equilibrium = timed(model.equilibrium)
    modes, linear = timed(model.linear_modes)
    shape = modes.shapes[:, 0]
    amplitude = TIP_ANGLE * abs(shape[model.mode(1).modal]) / abs(shape.sum())
    embedding, fit = timed(fit_embedding, model, ORDER, amplitude, 1)
    steps = step_times(Controller(model, embedding), model, amplitude)
    row = {'load': load, 'equilibrium': equilibrium, 'linear modes': linear, 'fit': fit,
           'step p50': tuple(np.percentile(steps, 50, axis=1)),
           'step p99': tuple(np.percentile(steps, 99, axis=1))}
    print(f'n = {links:2d}: omega_1 {modes.frequencies[0]:6.3f} rad/s, A {amplitude:.4f} rad, '
          f'fit residual {embedding.residual:.1e}; wall (CPU):', flush=True)
    print('        ' + ', '.join(f'{part} {_seconds(*row[part])}' for part in row), flush=True)
    exact = None
    if family:
        try:
            amplitudes = list(np.linspace(0.1, 1.0, 10) * amplitude)
            orbits, row['family'] = timed(nnm_family, model, amplitudes, samples=5, mode=1)
            print(f'        family of 10 orbits {_seconds(*row["family"])}', flush=True)
            exact = orbits[-1].period if len(orbits) == len(amplitudes) else None
        except NormalModeError as err:
            print(f'        family of 10 orbits: failed: {err}'.split('; ')[0], flush=True)
    if loop > 0.0:
        held = held_loop(model, embedding, amplitude, loop, exact)
        row['loop'] = held['loop']
    return row


def _seconds(wall: float, cpu: float) -> str:
    if wall < 1e-3:
        return f'{1e6 * wall:.1f} us ({1e6 * cpu:.1f})'
    return f'{wall:.3g} s ({cpu:.3g})'


def growth(links: list[int], seconds: list[float]) -> tuple[float, float]:
    """``(c, p)`` of ``t = c n^p`` by least squares on ``log t = log c + p log n``."""
    p, log_c = np.polyfit(np.log(links), np.log(seconds), 1)
    return float(math.exp(log_c)), float(p)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--links', type=int, nargs='+', default=[2, 5, 10, 20, 50])
    parser.add_argument('--family', action='store_true', help='time nnm_family too (part 6)')
    parser.add_argument('--loop', type=float, default=0.0, metavar='S',
                        help='run the closed loop held from rest for S simulated s (part 7)')
    args = parser.parse_args()
    load_description(tentacle_urdf(1))   # MuJoCo's import and first compile, not timed
    rows = {n: measure(n, args.family, args.loop) for n in args.links}
    missed = False
    print('\ngrowth of the CPU time, t = c n^p (least squares over the n measured):')
    for part in ('load', 'equilibrium', 'linear modes', 'fit', 'family', 'step p50', 'step p99',
                 'loop'):
        measured = [n for n in args.links if part in rows[n]]
        if len(measured) < 2:
            continue
        cpu = [rows[n][part][1] for n in measured]
        c, p = growth(measured, cpu)
        a, b = measured[-2:]
        local = math.log(cpu[-1] / cpu[-2]) / math.log(b / a)
        line = f'  {part:12s}: c {c:.3g} s, p {p:.2f} (from n = {a} to {b}: p {local:.2f})'
        if part in TARGETS and TARGET_LINKS in measured:
            (wall, used), target = rows[TARGET_LINKS][part], TARGETS[part]
            passed = wall <= target
            missed |= not passed
            line += (f'; at n = {TARGET_LINKS}: {_seconds(wall, used)} (target <= '
                     f'{_seconds(target, target).split(" (")[0]}) {verdict.verdict(passed)}')
        print(line)
    return verdict.MISSED if missed else 0


if __name__ == '__main__':
    sys.exit(verdict.run(main))
