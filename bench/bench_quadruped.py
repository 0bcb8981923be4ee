"""Time the quadruped on MuJoCo: step rate, the headless closed loop, the ROS lockstep loop.

1. ``MujocoQuadruped.advance`` (four frictional contacts, RK4, 1 ms steps) in steps per
   second, and with :meth:`MujocoQuadruped.state` (contact forces and foot positions from the
   step's own forward dynamics) each step.
2. ``QuadrupedSimulation`` + ``Controller`` (heave mode, adaptive law) in the shared lockstep
   loop (:func:`softleg_sim.loop.lockstep`), the maths alone, as a real-time factor (simulated
   time / wall time, target >= 10), beside the leg's loop (native, ideal) in the same run; and
   ``Controller.step`` alone on the quadruped [us].
3. ``softleg-experiment --robot quadruped`` headless (the loop plus the bag) and ros (the three
   nodes in lockstep, one ``EventsExecutor``, target >= 1), the factor of the whole run and of
   the loop after start-up (wall time of the run minus that of a 0.1 s run).

Exit status 1 when a target is missed.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from softleg_control.control.controller import controller_from_parameters
from softleg_control.models.quadruped import QuadrupedModel, QuadrupedParameters
from softleg_sim.engines.mujoco import MujocoQuadruped
from softleg_sim.engines.native import PlantEffects
from softleg_sim.loop import lockstep
from softleg_sim.quadruped import QuadrupedSimulation, plant_effects

HEADLESS_TARGET = 10.0
ROS_TARGET = 1.0
RUN = 5.0
CONTROLLER = {'robot': 'quadruped', 'mode': 'heave', 'regulator': 'adaptive',
              'amplitude_target': 0.01, 'adaptation_kp': 20.0, 'adaptation_ki': 0.5,
              'embedding_amplitude': 0.02, 'velocity_cutoff_hz': 50.0}


def plant_rate(steps: int = 5_000, with_state: bool = False) -> float:
    """MuJoCo quadruped steps per second (median of 3)."""
    params = QuadrupedParameters()
    model = QuadrupedModel(params)
    q = model.equilibrium()
    y, _ = model.to_joints(q, np.zeros(3))
    rates = []
    for _ in range(3):
        sim = MujocoQuadruped(params, plant_effects(PlantEffects(), params))
        sim.reset(y, q)
        command = np.zeros(8)
        start = time.perf_counter()
        for _ in range(steps):
            sim.advance(command, 1e-3, 1)
            if with_state:
                sim.state()
        rates.append(steps / (time.perf_counter() - start))
    return statistics.median(rates)


def headless_factor() -> tuple[float, float]:
    """Real-time factor of the closed loop, and the controller step's median [us]."""
    controller = controller_from_parameters(CONTROLLER)
    sim = QuadrupedSimulation(QuadrupedParameters(), PlantEffects(), 1000.0)
    joints = QuadrupedModel.joints
    start = time.perf_counter()
    for _ in lockstep(sim, controller, joints, RUN):
        pass
    factor = RUN / (time.perf_counter() - start)
    m = sim.measure()
    times = []
    for k in range(2000):
        t0 = time.perf_counter()
        controller.step_joint_state(joints, m.position, m.t_ns + (k + 1) * 1_000_000)
        times.append(time.perf_counter() - t0)
    return factor, 1e6 * statistics.median(times)


def leg_factor() -> float:
    """Real-time factor of the leg's closed loop (native, ideal) in the same run.

    The yardstick on a shared, noisy machine.
    """
    from softleg_sim.simulation import settings_from_parameters

    controller = controller_from_parameters({})
    sim = settings_from_parameters({'profile': 'ideal'}).simulation()
    start = time.perf_counter()
    for _ in lockstep(sim, controller, ('joint1', 'joint2'), RUN):
        pass
    return RUN / (time.perf_counter() - start)


def experiment_factor(backend: str) -> tuple[float, float]:
    """``(whole run, loop after start-up)`` real-time factors of softleg-experiment."""
    from softleg_sim.tools.experiment_cli import main

    walls = {}
    with tempfile.TemporaryDirectory() as tmp:
        for duration in (0.1, RUN):
            out = Path(tmp) / f'{backend}_{duration:g}'
            start = time.perf_counter()
            status = main(['--robot', 'quadruped', '--mode', 'heave', '--duration',
                           str(duration), '--backend', backend, '--out', str(out),
                           '--no-figures'])
            walls[duration] = time.perf_counter() - start
            if status != 0:
                raise RuntimeError(f'softleg-experiment {backend} failed: {status}')
    return RUN / walls[RUN], (RUN - 0.1) / (walls[RUN] - walls[0.1])


def main() -> int:
    """Print the numbers; 1 when a target is missed."""
    bare, full = plant_rate(), plant_rate(with_state=True)
    factor, step_us = headless_factor()
    leg = leg_factor()
    headless = experiment_factor('headless')
    ros = experiment_factor('ros')
    print(f'MuJoCo quadruped: {bare:,.0f} RK4 steps/s; with state(): {full:,.0f} steps/s')
    print(f'controller step on the quadruped: {step_us:.0f} us (median)')
    print(f'closed loop, cores only: {factor:.2f}x real time (target {HEADLESS_TARGET:g}x); '
          f'the leg\'s in the same run: {leg:.2f}x (ratio {factor / leg:.2f})')
    print(f'softleg-experiment headless: {headless[0]:.2f}x whole run, {headless[1]:.2f}x loop')
    print(f'softleg-experiment ros lockstep: {ros[0]:.2f}x whole run, {ros[1]:.2f}x loop '
          f'(target {ROS_TARGET:g}x)')
    missed = [name for name, value, target in (('headless', factor, HEADLESS_TARGET),
                                               ('ros', ros[1], ROS_TARGET)) if value < target]
    if missed:
        print(f'missed: {missed}')
    return 1 if missed else 0


if __name__ == '__main__':
    sys.exit(main())
