"""Time the plant and the closed loop: RK4 steps per second, lockstep real-time factor at 1 kHz.

1. ``JointPlant.advance`` in RK4 steps per second (target >= 100 000), ``ideal`` and
   ``hardware`` profiles, median of 5 runs of 50 000 steps of 1 ms.
2. ``Simulation.step`` at 1 kHz (one substep, measurement with noise), steps per second.
3. The closed loop at 1 kHz, ``hardware`` profile, simulator + controller, as a real-time factor
   (simulated time / wall time, target >= 1.0):

   - headless: ``Simulation`` + ``Controller`` cores in the shared loop
     (:func:`softleg_sim.loop.lockstep`, the maths alone);
   - one process: ``SimulatorNode`` (lockstep) + ``ControllerNode`` in one
     ``SingleThreadedExecutor``, then in one ``EventsExecutor``; a cProfile run (single
     threaded) splits the time into the maths (plant,
     controller), message conversion in the node callbacks, and rclpy/DDS;
   - two processes: ``softleg-simulator`` (events executor) and ``softleg-controller``
     (``rclpy.spin``, single threaded) as subprocesses, then with the controller node spun
     by an events executor too (what its ``main`` would give with one); the
     wall time is read from the simulator's log stamps (first state published .. run
     complete).

Exit status 1 when a target is missed.
"""

from __future__ import annotations

import cProfile
import os
import pstats
import re
import signal
import statistics
import subprocess
import sys
import time

import verdict

from softleg_control.control.controller import Controller
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.leg import LegModel
from softleg_sim.engines.native import JointPlant
from softleg_sim.loop import lockstep
from softleg_sim.profiles import load_profile
from softleg_sim.simulation import Simulation, joint_state_from_polar

RK4_TARGET = 100_000     # [steps/s]
RTF_TARGET = 1.0         # simulated time / wall time
RATE = 1000.0            # [Hz]
RUN = 5.0                # simulated seconds per closed-loop run
MODEL = LegModel()
INITIAL = joint_state_from_polar(MODEL, 0.05, MODEL.equilibrium_radius())


def rk4_steps_per_second(profile: str, steps: int = 50_000, repeats: int = 5) -> float:
    plant = JointPlant(MODEL.params, load_profile(profile))
    state = INITIAL + (0.0, 0.0, 0.0)
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        plant.advance(0.0, state, (0.01, -0.01), 1e-3, steps)
        rates.append(steps / (time.perf_counter() - start))
    return statistics.median(rates)


def simulation_steps_per_second(profile: str, steps: int = 20_000) -> float:
    sim = Simulation(MODEL.params, load_profile(profile), RATE, 0, INITIAL)
    start = time.perf_counter()
    for _ in range(steps):
        sim.step((0.01, -0.01))
    return steps / (time.perf_counter() - start)


def headless_rtf() -> float:
    sim = Simulation(MODEL.params, load_profile('hardware'), RATE, 0, INITIAL)
    controller = Controller(MODEL, fit_embedding(MODEL))
    start = time.perf_counter()
    for _ in lockstep(sim, controller, controller.joint_names, RUN, answer_end=False):
        pass
    return RUN / (time.perf_counter() - start)


def in_process(duration: float, profile: bool = False, events: bool = False):
    """Real-time factor of the two nodes in one executor (and the profile if asked)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from softleg_control.ros.controller_node import ControllerNode
    from softleg_sim.ros.simulator_node import SimulatorNode

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        sim = SimulatorNode(context=context, parameter_overrides=[
            Parameter('duration', value=duration), Parameter('rate', value=RATE),
            Parameter('profile', value='hardware')])
        controller = ControllerNode(context=context, parameter_overrides=[
            Parameter('use_sim_time', value=True)])
        executor = (EventsExecutor if events else SingleThreadedExecutor)(context=context)
        executor.add_node(sim)
        executor.add_node(controller)
        while not sim.started:
            executor.spin_once(timeout_sec=0.01)
        profiler = cProfile.Profile() if profile else None
        start = time.perf_counter()
        if profiler:
            profiler.enable()
        executor.spin_until_future_complete(sim.finished, timeout_sec=10 * duration + 30)
        if profiler:
            profiler.disable()
        wall = time.perf_counter() - start
        if not sim.finished.done() or sim.timeouts:
            raise RuntimeError(
                f'lockstep run of {duration:g} s did not complete within '
                f'{10 * duration + 30:g} s of wall time ({sim.timeouts} command timeouts)'
                if not sim.finished.done() else
                f'lockstep run of {duration:g} s had {sim.timeouts} command timeouts')
        executor.remove_node(sim)
        executor.remove_node(controller)
        sim.destroy_node()
        controller.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return duration / wall, profiler


def breakdown(profiler: cProfile.Profile) -> dict[str, float]:
    """Share of the profiled time (own time of each function) by where the function lives."""
    stats = pstats.Stats(profiler)
    groups = {'plant + simulation maths': 0.0, 'controller maths': 0.0,
              'node callbacks (messages <-> arrays)': 0.0, 'rclpy executor + DDS': 0.0}
    for (filename, _, _), (_, _, own, _, _) in stats.stats.items():
        if filename.endswith('_node.py'):
            groups['node callbacks (messages <-> arrays)'] += own
        elif 'softleg_sim' in filename:
            groups['plant + simulation maths'] += own
        elif 'softleg_control' in filename:
            groups['controller maths'] += own
        else:
            groups['rclpy executor + DDS'] += own
    total = sum(groups.values())
    return {name: value / total for name, value in groups.items()}


STAMP = re.compile(r'\[(\d+\.\d+)\] \[softleg_simulator\]: (.*)')


EVENTS_CONTROLLER = '''
import rclpy
from rclpy.experimental import EventsExecutor
from softleg_control.ros.controller_node import ControllerNode
rclpy.init()
executor = EventsExecutor()
executor.add_node(ControllerNode())
while rclpy.ok():
    executor.spin_once(timeout_sec=1.0)
'''
"""The controller node spun by an events executor instead of ``rclpy.spin``."""


def across_processes(duration: float, events_controller: bool = False) -> float:
    env = dict(os.environ, ROS_DOMAIN_ID=str(100 + os.getpid() % 100),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    bin_dir = os.path.dirname(sys.executable)
    command = ([sys.executable, '-c', EVENTS_CONTROLLER] if events_controller
               else [os.path.join(bin_dir, 'softleg-controller')])
    controller = subprocess.Popen(
        command + ['--ros-args', '-p', 'use_sim_time:=true'],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        sim = subprocess.run(
            [os.path.join(bin_dir, 'softleg-simulator'), '--ros-args', '-p',
             f'duration:={duration}', '-p', f'rate:={RATE}', '-p', 'profile:=hardware'],
            env=env, capture_output=True, text=True, timeout=10 * duration + 60)
    finally:
        controller.send_signal(signal.SIGINT)
        try:
            controller.wait(timeout=10)
        except subprocess.TimeoutExpired:
            controller.kill()
            controller.wait()
    times = {}
    for line in sim.stderr.splitlines():
        match = STAMP.search(line)
        if match and 'publishing the state at t = 0' in match.group(2):
            times['start'] = float(match.group(1))
        elif match and 'run complete' in match.group(2):
            times['end'] = float(match.group(1))
    if sim.returncode != 0 or len(times) != 2 or 'no command within' in sim.stderr:
        raise RuntimeError(f'two-process run failed:\n{sim.stderr[-2000:]}')
    return duration / (times['end'] - times['start'])


def main() -> int:
    ok = True

    def report(name, value, unit, target=None):
        nonlocal ok
        word = ''
        if target is not None:
            passed = value >= target
            ok &= passed
            word = f'target >= {target:g}  {verdict.verdict(passed)}'
        print(f'{name:58s} {value:12,.2f} {unit:8s} {word}', flush=True)

    for profile in ('ideal', 'hardware'):
        report(f'JointPlant.advance RK4, {profile}', rk4_steps_per_second(profile), 'steps/s',
               RK4_TARGET)
    for profile in ('ideal', 'hardware'):
        report(f'Simulation.step at 1 kHz (1 substep + measure), {profile}',
               simulation_steps_per_second(profile), 'steps/s')
    report('closed loop, headless cores (softleg_sim.loop.lockstep)', headless_rtf(), 'x RT')
    rtf, _ = in_process(RUN)
    report('closed loop, lockstep nodes, one process, SingleThreaded', rtf, 'x RT', RTF_TARGET)
    rtf, _ = in_process(RUN, events=True)
    report('closed loop, lockstep nodes, one process, EventsExecutor', rtf, 'x RT', RTF_TARGET)
    report('closed loop, lockstep nodes, two processes', across_processes(RUN), 'x RT',
           RTF_TARGET)
    report('  the same, controller spun by an EventsExecutor', across_processes(RUN, True),
           'x RT')
    _, profiler = in_process(2.0, profile=True)
    print('one process, where the time goes (cProfile, own time; profiling slows it ~2x):')
    for name, share in breakdown(profiler).items():
        print(f'  {name:40s} {100 * share:5.1f} %')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(verdict.run(main))
