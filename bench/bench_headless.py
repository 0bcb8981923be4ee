"""Where the time of ``softleg-experiment --backend headless`` goes (target: >= 50x real time).

1. The real-time factor of one run, :func:`softleg_sim.tools.experiment_cli.run_headless`
   (alpha 0.5, hardware profile, :data:`DURATION` s simulated / wall time, bag and visual
   topics included), median of :data:`REPEATS`.
2. Per 1 ms step, in this one process, CPU time of the process (``time.process_time``: on a
   shared machine less disturbed than the wall clock; ratios are what to compare): the
   lockstep loop (:func:`softleg_sim.loop.lockstep`) with the compiled plant and with the
   Python closure (``plant.jit = False``), the simulator's ``step`` and the controller's
   ``step_joint_state`` and ``state_values`` alone; the recording as ``run_headless`` does it
   (``_BlockRecorder``: keeping each step, then encoding and writing the blocks, visual topics
   included) and, for comparison, one message at a time (``MessageEncoder``, ``BagWriter``'s
   batches against rosbags' per-message ``Writer.write``, ``BagVisuals.joint_state``).

Exit status 1 when the real-time factor misses the target.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer

from softleg_control.bags.recording import (
    BAG_VERSION,
    KNOWN_TOPICS,
    BagWriter,
    MessageEncoder,
    jazzy_typestore,
    recording_qos,
)
from softleg_control.bags.visuals import run_visuals
from softleg_control.control.controller import controller_from_parameters
from softleg_sim.loop import lockstep
from softleg_sim.simulation import settings_from_parameters
from softleg_sim.tools.experiment_cli import (
    BLOCK_STEPS,
    _BlockRecorder,
    build_specs,
    run_headless,
)

DURATION = 15.0  # [s] simulated
REPEATS = 3
PART_STEPS = 5000
TARGET = 50.0
TOPICS = ('/clock', '/joint_states', '/motor_displacement_controller/commands',
          '/softleg_controller/state')


def _spec():
    args = argparse.Namespace(config='softleg.yaml', duration=DURATION, realtime=False,
                              profile='hardware', seed=None, set=[], alpha=[0.5],
                              backend='headless')
    (spec,) = build_specs(args)
    return spec


def _per_step(function, steps: int) -> float:
    """CPU time [us] per step of ``function()`` (which runs ``steps`` steps)."""
    start = time.process_time()
    function()
    return (time.process_time() - start) / steps * 1e6


def parts(directory: Path) -> dict[str, float]:
    spec = _spec()
    settings = settings_from_parameters(spec.simulator)
    names = list(settings.joint_names)
    duration = PART_STEPS / settings.rate
    result: dict[str, float] = {}

    def loop(jit: bool):
        sim = settings.simulation()
        sim.plant.jit = jit
        controller = controller_from_parameters(spec.controller)
        return sim, controller, list(lockstep(sim, controller, names, duration,
                                              answer_end=False))

    result['loop, compiled plant'] = _per_step(lambda: loop(True), PART_STEPS)
    result['loop, Python plant'] = _per_step(lambda: loop(False), PART_STEPS)
    sim = settings.simulation()
    result['Simulation.step alone'] = _per_step(
        lambda: [sim.step() for _ in range(PART_STEPS)], PART_STEPS)
    _, controller, steps = loop(True)
    fresh = controller_from_parameters(spec.controller)
    inputs = [(s.measurement.position, s.measurement.t_ns) for s in steps]
    result['Controller.step_joint_state alone'] = _per_step(
        lambda: [fresh.step_joint_state(names, p, t) for p, t in inputs], PART_STEPS)
    outputs = [s.output for s in steps]
    result['Controller.state_values alone'] = _per_step(
        lambda: [controller.state_values(out) for out in outputs], PART_STEPS)
    with BagWriter(directory / 'blocks') as bag:
        recorder = _BlockRecorder(bag, spec, names, controller, False)
        result['blocks: keep each step'] = _per_step(
            lambda: [recorder.add(s.measurement, s.output) for s in steps], PART_STEPS)

        def blocks():
            recorder._clear()
            for k, s in enumerate(steps, 1):
                recorder.add(s.measurement, s.output)
                if k % BLOCK_STEPS == 0:
                    recorder.write()
            recorder.write()

        recorder.add(steps[0].measurement, steps[0].output)
        recorder.write()   # the layouts are built once per run: not per step
        keep = result['blocks: keep each step']
        result['blocks: encode and write (4 topics + visuals)'] = _per_step(
            blocks, PART_STEPS) - keep
    encoder = MessageEncoder()
    fields, values = controller.state_fields, controller.state_values
    messages = []

    def encode():
        for s in steps:
            m, out = s.measurement, s.output
            t = m.t_ns
            messages.append((t, encoder.clock(t),
                             encoder.joint_state(t, names, m.position, m.velocity, m.effort),
                             encoder.float64_array(out.command),
                             encoder.joint_state(t, fields, values(out))))

    result['per message: encode 4 messages'] = _per_step(encode, PART_STEPS)

    def batched():
        with BagWriter(directory / 'batched') as bag:
            writers = [bag.add_topic(t, KNOWN_TOPICS[t]).write_at for t in TOPICS]
            for t, *datas in messages:
                for write, data in zip(writers, datas, strict=True):
                    write(data, t)

    def per_message():
        store = jazzy_typestore()
        writer = Writer(directory / 'rosbags', version=BAG_VERSION,
                        storage_plugin=StoragePlugin.MCAP)
        writer.open()
        connections = [writer.add_connection(t, KNOWN_TOPICS[t], typestore=store,
                                             offered_qos_profiles=[recording_qos()])
                       for t in TOPICS]
        for t, *datas in messages:
            for connection, data in zip(connections, datas, strict=True):
                writer.write(connection, t, data)
        writer.close()

    result['per message: write them, BagWriter batches'] = _per_step(batched, PART_STEPS)
    result['per message: write them, rosbags Writer.write'] = _per_step(per_message,
                                                                         PART_STEPS)

    def visuals():
        with BagWriter(directory / 'visuals') as bag:
            view = run_visuals(bag, spec.simulator, spec.controller)
            for s in steps:
                view.joint_state(s.measurement.t_ns, s.measurement.position,
                                 s.measurement.velocity)

    result['per message: visual topics'] = _per_step(visuals, PART_STEPS)
    return result


def real_time_factor(directory: Path) -> float:
    spec = _spec()
    factors = []
    for repeat in range(REPEATS):
        outcome = run_headless(spec, directory / f'run_{repeat}')
        factors.append(spec.duration / outcome.wall_time)
    return statistics.median(factors)


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        rtf = real_time_factor(Path(tmp))
        print(f'headless experiment, one {DURATION:g} s run with its bag: {rtf:.1f}x real time '
              f'(target >= {TARGET:g}; {1e3 / rtf:.1f} us per 1 ms step; load average '
              f'{os.getloadavg()[0]:.1f})')
        for name, us in parts(Path(tmp)).items():
            print(f'  {name}: {us:.1f} us per step')
    return 0 if rtf >= TARGET else 1


if __name__ == '__main__':
    sys.exit(main())
