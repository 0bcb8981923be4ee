"""An excitation run on the simulator, recorded like every run: headless, or through the nodes.

The simulated robot (``softleg_simulator`` parameters: profile, effects, seed, initial state;
the leg, or a description's robot on MuJoCo) gets the motor commands of a designed excitation
(:func:`~softleg_control.identification.excitation.design_excitation`, harmonics away from the
prior model's linear frequencies: the leg's along its swing and knee, a description's one
multisine per spring) in the lockstep order of every run: at ``t_k`` the joint state
is measured and recorded, the excitation's command for ``t_k`` is recorded and held over
``[t_k, t_{k+1})``. The bag holds ``/clock``, ``/joint_states`` and the commands, with the
run's parameters in its metadata, as ``softleg-experiment``'s bags do; ``softleg-identify``
reads it. ``softleg-experiment --excite SECONDS [--robot-description FILE]`` runs it without
ROS (:func:`run_excitation`); with ``--backend ros`` the simulator node, the excitation node
(:mod:`~softleg_control.identification.excitation_node`, the same command table) and the
recorder do (:func:`run_excitation_ros`), and the bag holds the same joint states.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from softleg_control.bags.codec import MessageEncoder
from softleg_control.bags.recording import KNOWN_TOPICS, BagWriter
from softleg_control.errors import StateError
from softleg_control.identification.excitation import (
    Excitation,
    ExcitationDesign,
    design_excitation,
    spring_directions,
)
from softleg_control.models.base import MechanicalModel
from softleg_control.models.leg import LegModel
from softleg_control.topics import CLOCK, COMMANDS, JOINT_STATES

__all__ = ['ExcitationOutcome', 'prior_excitation', 'spring_excitation', 'excitation_commands',
           'run_excitation', 'run_excitation_ros']


@dataclass(frozen=True)
class ExcitationOutcome:
    """How an excitation run ended: ``steps`` recorded, ``wall_time`` [s], ``status``."""

    steps: int
    wall_time: float
    status: str


def prior_excitation(prior: LegModel, design: ExcitationDesign | None = None) -> Excitation:
    """The excitation of ``design`` (the default one if None) away from the ``prior``'s modes.

    The leg's (its ``excitation`` companion): along its swing and knee, the harmonics near the
    prior leg's linear frequencies left out.
    """
    design = design if design is not None else ExcitationDesign()
    frequencies = prior.linear_frequencies()
    return design_excitation(design, tuple(w / (2.0 * np.pi) for w in frequencies))


def spring_excitation(prior: MechanicalModel, design: ExcitationDesign | None = None
                      ) -> Excitation:
    """One multisine per spring of ``prior`` (any model), away from all its linear frequencies.

    ``design`` None: the default one.
    """
    design = design if design is not None else ExcitationDesign()
    frequencies = prior.linear_modes().frequencies / (2.0 * np.pi)
    return design_excitation(design, tuple(float(f) for f in frequencies),
                             spring_directions(len(prior.joints)))


def excitation_commands(excitation: Excitation, period_ns: int, steps: int) -> list[list[float]]:
    """The commands [rad] of the steps ``0 .. steps`` at ``t_k = k period_ns`` [ns], one table.

    Shape (steps + 1, motors); the headless run and the excitation node
    (:class:`~softleg_control.identification.excitation_node.ExcitationNode`) send the same.
    """
    t = (np.arange(steps + 1, dtype=np.int64) * int(period_ns)) * 1e-9
    return excitation.command(t).T.tolist()


def run_excitation(simulator: Mapping[str, Any], excitation: Excitation, duration: float,
                   path: Path, custom_data: Mapping[str, str] | None = None
                   ) -> ExcitationOutcome:
    """Simulate ``duration`` [s] of ``excitation`` on the robot of ``simulator`` to ``path``.

    Parameters
    ----------
    simulator : mapping
        Flat ``softleg_simulator`` parameters
        (:func:`softleg_sim.simulation.settings_from_parameters`).
    excitation : Excitation
        The motor commands.
    duration : float
        Simulated time [s], > 0.
    path : Path
        The bag directory to write (must not exist).
    custom_data : mapping of str to str, optional
        The run's parameters for the bag's metadata.

    Raises
    ------
    ParameterError, ConfigError
        If the simulator parameters are invalid.
    RecordingError
        If the bag cannot be written.
    """
    from softleg_sim.simulation import settings_from_parameters

    settings = settings_from_parameters(simulator)
    sim = settings.simulation()
    names = list(settings.joint_names)
    steps = round(duration * settings.rate)
    commands = excitation_commands(excitation, sim.period_ns, steps)
    start = time.perf_counter()
    encoder = MessageEncoder()
    with BagWriter(path, custom_data=custom_data) as bag:
        topics = [bag.add_topic(name, KNOWN_TOPICS[name]) for name in (CLOCK, JOINT_STATES,
                                                                       COMMANDS)]
        clock, joints, command_topic = topics
        for k in range(steps + 1):
            m = sim.measure()
            clock.write_at(encoder.clock(m.t_ns), m.t_ns)
            joints.write_at(encoder.joint_state(m.t_ns, names, m.position, m.velocity,
                                                m.effort), m.t_ns)
            command_topic.write_at(encoder.float64_array(commands[k]), m.t_ns)
            if k == steps:
                break
            sim.set_command(commands[k])
            try:
                sim.step()
            except StateError:
                break
    status = 'complete' if sim.termination is None else str(sim.termination)
    return ExcitationOutcome(k + 1, time.perf_counter() - start, status)


def run_excitation_ros(spec, excitation: Excitation, path: Path, context=None
                       ) -> ExcitationOutcome:
    """The excitation of ``spec``'s robot through the ROS nodes, recorded to ``path``.

    The simulator node of ``spec.simulator`` (lockstep), the
    :class:`~softleg_control.identification.excitation_node.ExcitationNode` in place of the
    controller and the recorder, in one process (:func:`softleg_sim.experiment.ros_nodes.run_ros`);
    ``context`` an initialized rclpy context (the default one if None).

    Raises
    ------
    SoftlegError
        If the nodes do not match, the run stalls or the recorder misses messages.
    """
    from softleg_control.identification.excitation_node import ExcitationNode
    from softleg_sim.experiment.ros_nodes import run_ros
    from softleg_sim.simulation import settings_from_parameters

    settings = settings_from_parameters(spec.simulator)
    period_ns = round(1e9 / settings.rate)
    commands = excitation_commands(excitation, period_ns, round(spec.duration * settings.rate))
    outcome = run_ros(spec, path, context, driver=lambda context: ExcitationNode(
        commands, period_ns, context=context))
    status = outcome.status
    if outcome.lockstep_timeouts:   # steps under the last command, not the recorded one
        status = (f'{status}, {outcome.lockstep_timeouts} steps without their command '
                  '(lockstep_timeout): the bag does not hold what the motors got')
    return ExcitationOutcome(outcome.steps, outcome.wall_time, status)


def experiment_excite(args, build_specs, run_robot, ros_context) -> int:
    """``softleg-experiment --excite SECONDS``: one excitation run to the bag ``OUT/excite``.

    The simulator's parameters as the sweep's (``--config``, ``--profile``, ``--seed``,
    ``--set``, ``--robot-description``, ``--springs``); the excitation avoids the linear
    frequencies of the controller's model (the prior), made by the robot's ``excitation``
    companion: the leg's :func:`prior_excitation`, a description's :func:`spring_excitation`
    (``build_specs`` and ``run_robot`` are :mod:`softleg_sim.experiment.runs`'s). Headless
    (:func:`run_excitation`) unless ``--backend ros`` (:func:`run_excitation_ros`, in the rclpy
    context ``ros_context()`` makes). Returns the exit status: 0 when the run completes, 1 when
    the robot fell or reached a joint limit, 2 on bad input.
    """
    import shutil
    import sys

    from softleg_control.errors import SoftlegError
    from softleg_control.models import companion, model_from_parameters
    from softleg_control.tools.output import output_folder

    if not args.excite > 0.0:
        print(f'softleg-experiment: --excite must be > 0 s, got {args.excite:g}',
              file=sys.stderr)
        return 2
    described = args.robot_description is not None
    robot = run_robot(args)
    excitation_of = companion(robot, 'excitation')
    if excitation_of is None:
        print(f'softleg-experiment: --excite: the {robot.name} has no identification '
              "excitation (its model's 'excitation' companion)", file=sys.stderr)
        return 2
    args.duration, args.alpha = args.excite, None
    if robot.runs.by_mode and args.amplitude is None:
        args.amplitude = 1.0   # the controller's target, which an excitation run never uses
    try:
        spec = build_specs(args)[0]
        excitation = excitation_of(model_from_parameters(spec.controller))
        out = output_folder(args.out)
        path = out / 'excite'
        if path.exists() and args.overwrite and (path / 'metadata.yaml').exists():
            shutil.rmtree(path)
        if args.backend == 'ros':
            import rclpy

            context = ros_context()
            try:
                outcome = run_excitation_ros(spec, excitation, path, context)
            finally:
                rclpy.try_shutdown(context=context)
        else:
            outcome = run_excitation(spec.simulator, excitation, spec.duration, path,
                                     spec.custom_data())
    except SoftlegError as err:
        print(f'softleg-experiment: --excite: {err}', file=sys.stderr)
        return 2
    print(f'excite: {outcome.status}, {outcome.steps} steps in {outcome.wall_time:.1f} s wall; '
          f'wrote {path} (softleg-identify {path} --out '
          f'{"robot.urdf --robot-description PRIOR" if described else "leg.yaml"} --report)')
    return 0 if outcome.status == 'complete' else 1
