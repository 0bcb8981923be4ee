"""One run without ROS: the nodes' cores in one Python loop, recorded to the same kind of bag.

The cores (:class:`~softleg_sim.simulation.Simulation`,
:class:`~softleg_control.control.controller.Controller`) run in the order the lockstep nodes run
them (:func:`softleg_sim.loop.lockstep`, shared with the studies), writing the same topics with
the same stamps to the same kind of bag (:class:`~softleg_sim.experiment.recorder.BlockRecorder`;
messages serialized as the nodes serialize them). For fast sweeps; for the same seed its joint
states equal the ROS lockstep run's.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from softleg_control.bags.recording import BagWriter
from softleg_control.control.controller import controller_from_parameters
from softleg_control.models import model_class
from softleg_sim.experiment.recorder import BlockRecorder
from softleg_sim.experiment.runs import STOP, Interrupted, RunOutcome, RunSpec
from softleg_sim.loop import lockstep, lockstep_blocks
from softleg_sim.simulation import Simulation, settings_from_parameters

__all__ = ['BLOCK_STEPS', 'LIVE_BLOCK_STEPS', 'run_headless']

BLOCK_STEPS = 1000
"""Steps :func:`run_headless` collects before it encodes and writes them (1 s simulated)."""


LIVE_BLOCK_STEPS = 10
"""The block with ``--live``: the viewer gets each message at most 10 ms of wall time late."""


def run_headless(spec: RunSpec, path: Path,
                 progress: Callable[[float], None] = lambda t: None,
                 live=None) -> RunOutcome:
    """Simulate and record one run without ROS (see the module docstring).

    The loop is :func:`softleg_sim.loop.lockstep`, in the lockstep nodes' order: ``/clock`` and
    the joint state at ``t_k``, the controller's command and state (bag time ``t_k``, the time
    the recorder's sim clock shows), the command held while the simulator steps to
    ``t_{k+1}``. The state at the end time is published and answered, as by the nodes. The
    visual topics (:func:`softleg_control.bags.visuals.run_visuals`) follow each joint state.
    The steps are recorded a block at a time
    (:class:`~softleg_sim.experiment.recorder.BlockRecorder`; the bag's bytes equal those of
    writing each message as it comes, ``test/test_experiment.py``); the leg's loop runs a block
    at a time too (:func:`softleg_sim.loop.lockstep_blocks`: compiled, the same steps).
    ``live`` (a :class:`softleg_control.bags.live.LiveView`) streams every message and paces the
    loop by the wall clock, a block at a time.
    """
    start = time.perf_counter()
    settings = settings_from_parameters(spec.simulator)
    sim = settings.simulation()
    controller = controller_from_parameters(spec.controller)
    names = list(settings.joint_names)
    block = BLOCK_STEPS if live is None else LIVE_BLOCK_STEPS
    steps = 0
    # the bag directory is this run's once open() made it (os.mkdir): a bag another process
    # made is refused there and never removed here
    bag = BagWriter(path, custom_data=spec.custom_data(), tap=live).open()
    try:
        with bag:
            # a robot with a free body measures its pose too (/body/odometry, /feet/contacts)
            free = (settings.model or model_class(settings.robot)).free_body
            recorder = BlockRecorder(bag, spec, names, controller,
                                     sim.foot_fields if free else None)
            try:
                if isinstance(sim, Simulation):   # the block loop's rows are the leg's
                    for rows in lockstep_blocks(sim, controller, names, settings.duration,
                                                block):
                        t_ns = int(rows.t_ns[-1])
                        if live is not None:
                            live.pace(t_ns)
                        recorder.add_block(rows)
                        recorder.write()
                        if steps // 1000 != (steps + len(rows.t_ns)) // 1000:
                            progress(t_ns * 1e-9)
                        steps += len(rows.t_ns)
                        if STOP.is_set():   # at the first step not run
                            raise Interrupted(spec.name, sim.time)
                else:
                    for step in lockstep(sim, controller, names, settings.duration):
                        m = step.measurement
                        t_ns = m.t_ns
                        if STOP.is_set():
                            raise Interrupted(spec.name, t_ns * 1e-9)
                        if live is not None:
                            live.pace(t_ns)
                        recorder.add(m, step.output)
                        steps += 1
                        if steps % block == 0:
                            recorder.write()
                            if steps % 1000 == 0:
                                progress(t_ns * 1e-9)
            finally:
                if bag.is_open:   # not after a failed write: the bag is closed then
                    recorder.write()   # the steps so far, also of a run stopped or failed
    except BaseException:
        if not steps:
            bag.remove()   # a run stopped at once leaves no empty bag
        raise
    status = 'complete' if sim.termination is None else str(sim.termination)
    return RunOutcome(steps, time.perf_counter() - start, status)
