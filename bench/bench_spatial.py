"""The spatial soft quadruped from its description: equilibrium, modes, fits and an orbit, timed.

``robots/spatial_quadruped.urdf`` (``softleg-urdf --robot spatial_quadruped``: six base
coordinates of a URDF floating joint, twelve series-elastic leg joints found by inverse
kinematics), each part in wall and in CPU time of the process (the machine is shared: the CPU
time is what the load does not inflate):

1. ``load_description``; 2. ``equilibrium()``; 3. ``linear_modes()``;
4. ``acceleration`` of 300 states near the equilibrium (per sample);
4b. the model's part of one ``Controller.step`` (per step, over 300 steps of 1 ms along a
    3 mm heave): ``margin`` and ``from_joints`` of the spring angles, ``energy`` at a nearby
    reference, ``mass_matrix`` and ``joint_torques`` at the pose found;
5. ``fit_embedding(order 4)`` of surge (mode 1) at 0.1 m and of heave (mode 4) at 0.01 m;
6. ``nnm_family`` of one heave orbit of 0.01 m (Floquet multipliers included).

``--step FILE MODE AMPLITUDE`` instead: ``Controller.step`` of that description's run
(``softleg-experiment``'s controller and MuJoCo plant of ``config/description.yaml``, built as
``--backend headless`` builds them) in CPU time per call over 1 s of the lockstep loop from
rest, its p50 and p99 (the first 50 steps left out: numba's loading).

Usage: ``python bench/bench_spatial.py`` or, e.g., ``softleg-urdf --robot quadruped --out
/tmp/q.urdf && python bench/bench_spatial.py --step /tmp/q.urdf 2 0.01``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from softleg_control.manifold.embedding import fit_embedding
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models.description import load_description

ROBOT = Path(__file__).resolve().parents[1] / 'robots' / 'spatial_quadruped.urdf'


def timed(label: str, function, per: int = 1):
    """Run ``function``; print its wall and CPU time [s] (divided by ``per``) and the load."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = function()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    print(f'{label}: wall {wall / per:.4g} s, CPU {cpu / per:.4g} s, load '
          f'{os.getloadavg()[0]:.1f}', flush=True)
    return out


def _control_calls(model, joint_states) -> None:
    """The model's calls of ``Controller._control`` (and its margin check) at each state."""
    for y, y_dot in joint_states:
        model.margin(y)
        q, q_dot = model.from_joints(y, y_dot)
        reference = np.array(q) + 1e-6     # a manifold reference near the pose
        model.energy(reference, np.asarray(q_dot))
        mass = np.asarray(model.mass_matrix(q))
        model.joint_torques(q, mass @ np.ones(len(q)))


def controller_step(robot: str, mode: str, amplitude: str) -> None:
    """Print ``Controller.step``'s CPU time per call [us] over 1 s of the run (docstring)."""
    from softleg_control.control.controller import controller_from_parameters
    from softleg_sim.experiment.runs import build_specs
    from softleg_sim.loop import lockstep
    from softleg_sim.simulation import settings_from_parameters
    from softleg_sim.tools.experiment_cli import _parser

    argv = ['--robot-description', robot, '--mode', mode, '--amplitude', amplitude,
            '--backend', 'headless', '--duration', '1.0']
    (spec,) = build_specs(_parser().parse_args(argv))
    settings = settings_from_parameters(spec.simulator)
    sim = settings.simulation()
    controller = controller_from_parameters(spec.controller)
    step, times = controller.step, []

    def timed_step(*args, **kwargs):
        start = time.process_time_ns()
        out = step(*args, **kwargs)
        times.append(time.process_time_ns() - start)
        return out

    controller.step = timed_step
    for _ in lockstep(sim, controller, list(settings.joint_names), 1.0):
        pass
    cpu = np.array(times[50:]) * 1e-3
    print(f'Controller.step of {robot} mode {mode} at {amplitude}: CPU p50 '
          f'{np.median(cpu):.0f} us, p99 {np.percentile(cpu, 99):.0f} us over {cpu.size} '
          f'steps, load {os.getloadavg()[0]:.1f}', flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--step', nargs=3, metavar=('FILE', 'MODE', 'AMPLITUDE'),
                        help="only Controller.step of this description's run")
    args = parser.parse_args(argv)
    if args.step:
        controller_step(*args.step)
        return 0
    model = timed('load_description', lambda: load_description(ROBOT))
    q_star = timed('equilibrium', model.equilibrium)
    timed('linear_modes', model.linear_modes)
    states = q_star[:, None] + 1e-3 * np.random.default_rng(0).standard_normal((6, 300))
    timed('acceleration per sample', lambda: model.acceleration(states, 0.01 * states), 300)
    t = np.arange(300) * 1e-3
    shape = np.array([0.001, 0.0005, 1.0, 0.002, 0.003, 0.001])   # heave, a little of each
    q = q_star[:, None] + np.outer(shape, 0.003 * np.sin(30.8 * t))
    q_dot = np.outer(shape, 0.003 * 30.8 * np.cos(30.8 * t))
    y, y_dot = model.to_joints(q, q_dot)
    joint_states = [(tuple(map(float, a)), tuple(map(float, b)))
                    for a, b in zip(y.T, y_dot.T, strict=True)]
    timed('controller model calls per step', lambda: _control_calls(model, joint_states), 300)
    timed('fit_embedding surge (mode 1), order 4, 0.1 m',
          lambda: fit_embedding(model, order=4, amplitude=0.1, mode=1))
    timed('fit_embedding heave (mode 4), order 4, 0.01 m',
          lambda: fit_embedding(model, order=4, amplitude=0.01, mode=4))
    timed('nnm_family heave (mode 4), one orbit of 0.01 m',
          lambda: nnm_family(model, [0.01], mode=4))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
