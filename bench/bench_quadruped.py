"""Time the quadruped on MuJoCo: step rate, the headless closed loop, the ROS lockstep loop.

1. ``MujocoQuadruped.advance`` (four frictional contacts, RK4, 1 ms steps) in steps per
   second, and with :meth:`MujocoQuadruped.state` (contact forces and foot positions from the
   step's own forward dynamics) each step.
2. ``QuadrupedSimulation`` + ``Controller`` (heave mode, adaptive law) in the shared lockstep
   loop (:func:`softleg_sim.loop.lockstep`), the maths alone, as a real-time factor (simulated
   time / wall time, target >= 10; and per CPU time, steadier on a shared machine; best of 3),
   beside the leg's loop (native, ideal) in the same run; ``Controller.step`` alone on the
   quadruped [us], the compiled step (``softleg_control.models.quadruped_kernels``); the same
   loop on the Python step (``compiled=False``); and where a closed-loop step's time goes
   [us] (:func:`step_parts`).
3. ``softleg-experiment --robot quadruped`` headless (the loop plus the bag) and ros (the three
   nodes in lockstep, one ``EventsExecutor``, target >= 1), the factor of the whole run and of
   the loop after start-up (wall time of the run minus that of a 0.1 s run).

The load average is printed before and after (timings on a shared machine). Exit status 1 when
a target is missed.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import verdict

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


def plant_rate(steps: int = 5_000, with_state: bool = False) -> tuple[float, float]:
    """MuJoCo quadruped steps per second, of wall and of CPU time (best of 3)."""
    params = QuadrupedParameters()
    model = QuadrupedModel(params)
    q = model.equilibrium()
    y, _ = model.to_joints(q, np.zeros(3))
    walls, cpus = [], []
    for _ in range(3):
        sim = MujocoQuadruped(params, plant_effects(PlantEffects(), params))
        sim.reset(y, q)
        command = np.zeros(8)
        start, cpu = time.perf_counter(), time.process_time()
        for _ in range(steps):
            sim.advance(command, 1e-3, 1)
            if with_state:
                sim.state()
        walls.append(steps / (time.perf_counter() - start))
        cpus.append(steps / (time.process_time() - cpu))
    return max(walls), max(cpus)


def headless_factor(compiled: bool = True) -> tuple[float, float, float]:
    """Real-time factors of the closed loop in wall and CPU time, the controller step [us].

    Best of 3 runs of :data:`RUN`; the step's median of 2000 (wall clock) on the last run's
    last measurement. ``compiled``: the controller's compiled step, else its Python code alone.
    """
    joints = QuadrupedModel.joints
    walls, cpus = [], []
    for _ in range(3):
        controller = controller_from_parameters(CONTROLLER, compiled=compiled)
        sim = QuadrupedSimulation(QuadrupedParameters(), PlantEffects(), 1000.0)
        start, cpu = time.perf_counter(), time.process_time()
        for _ in lockstep(sim, controller, joints, RUN):
            pass
        walls.append(RUN / (time.perf_counter() - start))
        cpus.append(RUN / (time.process_time() - cpu))
    m = sim.measure()
    times = []
    for k in range(2000):
        t0 = time.perf_counter()
        controller.step_joint_state(joints, m.position, m.t_ns + (k + 1) * 1_000_000)
        times.append(time.perf_counter() - t0)
    return max(walls), max(cpus), 1e6 * statistics.median(times)


def step_parts(compiled: bool = True) -> dict[str, float]:
    """Where a closed-loop step's time goes [us per step], over one run of :data:`RUN`.

    ``advance`` (MuJoCo's RK4 and forwards), ``state`` (:meth:`MujocoQuadruped.state`), the
    controller step, and the rest of the loop (the measurement record, the command and state
    checks, the loop itself): each part timed by a wrapper on the instance (``perf_counter``,
    its own ~0.1 us included), the rest the run's time less the parts.
    """
    controller = controller_from_parameters(CONTROLLER, compiled=compiled)
    sim = QuadrupedSimulation(QuadrupedParameters(), PlantEffects(), 1000.0)
    spent = dict.fromkeys(('advance', 'state', 'controller'), 0.0)

    def timed(name, method):
        def call(*args):
            start = time.perf_counter()
            result = method(*args)
            spent[name] += time.perf_counter() - start
            return result
        return call

    sim.plant.advance = timed('advance', sim.plant.advance)
    sim.plant.state = timed('state', sim.plant.state)
    controller.step_joint_state = timed('controller', controller.step_joint_state)
    start = time.perf_counter()
    for _ in lockstep(sim, controller, QuadrupedModel.joints, RUN):
        pass
    total = time.perf_counter() - start
    steps = sim.step_index
    parts = {name: 1e6 * value / steps for name, value in spent.items()}
    parts['rest'] = 1e6 * total / steps - sum(parts.values())
    return parts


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


def load() -> str:
    """The 1-minute load average."""
    return f'load {os.getloadavg()[0]:.2f}'


def main() -> int:
    """Print the numbers; 1 when a target is missed."""
    print(load())
    bare, full = plant_rate(), plant_rate(with_state=True)
    factor, cpu_factor, step_us = headless_factor()
    python, cpu_python, python_us = headless_factor(compiled=False)
    parts = {'compiled': step_parts(), 'Python': step_parts(compiled=False)}
    leg = leg_factor()
    headless = experiment_factor('headless')
    ros = experiment_factor('ros')
    print(f'MuJoCo quadruped: {bare[0]:,.0f} RK4 steps/s; with state(): {full[0]:,.0f} steps/s '
          f'(CPU time: {bare[1]:,.0f}; {full[1]:,.0f})')
    print(f'controller step on the quadruped: {step_us:.1f} us (median, compiled); '
          f'{python_us:.0f} us (Python)')
    print(f'closed loop, cores only: {factor:.2f}x real time (target {HEADLESS_TARGET:g}x; CPU '
          f'time {cpu_factor:.2f}x) {verdict.verdict(factor >= HEADLESS_TARGET)}; the leg\'s in '
          f'the same run: {leg:.2f}x (ratio {factor / leg:.2f})')
    print(f'closed loop, cores only, the Python controller step: {python:.2f}x (CPU time '
          f'{cpu_python:.2f}x)')
    for name, part in parts.items():
        print(f'a closed-loop step, {name} controller [us]: {sum(part.values()):.0f} = '
              + ' + '.join(f'{key} {value:.1f}' for key, value in part.items()))
    print(f'softleg-experiment headless: {headless[0]:.2f}x whole run, {headless[1]:.2f}x loop')
    print(f'softleg-experiment ros lockstep: {ros[0]:.2f}x whole run, {ros[1]:.2f}x loop '
          f'(target {ROS_TARGET:g}x) {verdict.verdict(ros[1] >= ROS_TARGET)}')
    print(load())
    missed = [name for name, value, target in (('headless', factor, HEADLESS_TARGET),
                                               ('ros', ros[1], ROS_TARGET)) if value < target]
    if missed:
        print(f'missed: {missed}')
    return 1 if missed else 0


if __name__ == '__main__':
    sys.exit(verdict.run(main))
