"""Where the time of ``softleg-experiment --backend headless`` goes (target: >= 50x real time).

1. The real-time factor of one run, :func:`softleg_sim.experiment.headless.run_headless`
   (alpha 0.5, hardware profile, :data:`DURATION` s simulated / wall time, bag and visual
   topics included), median of :data:`REPEATS` in this process (the first run of a process also
   loads numba's compiled code: printed apart), and the same run as a fresh process
   (``softleg-experiment``: imports, the fit, the run and its summary).
2. Per 1 ms step, in this one process, CPU time of the process (``time.process_time``: on a
   shared machine less disturbed than the wall clock; ratios are what to compare): the loop in
   compiled blocks (:func:`softleg_sim.loop.lockstep_blocks`), the per-step loop
   (:func:`softleg_sim.loop.lockstep`) with the compiled control step and with the Python one
   (``Controller(..., compiled=False)``), the simulator's ``step`` and the controller's
   ``step_joint_state`` (compiled, Python) and ``state_values`` alone; the recording as
   ``run_headless`` does it (``BlockRecorder``: encoding and writing the blocks, visual topics
   included) and, for comparison, one message at a time (``MessageEncoder``, ``BagWriter``'s
   batches against rosbags' per-message ``Writer.write``, ``BagVisuals.joint_state``).

Exit status 1 when the real-time factor misses the target.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import verdict
from rosbags.rosbag2 import StoragePlugin, Writer

from softleg_control.bags.codec import MessageEncoder, jazzy_typestore
from softleg_control.bags.recording import BAG_VERSION, KNOWN_TOPICS, BagWriter, recording_qos
from softleg_control.bags.visuals import run_visuals
from softleg_control.control.controller import controller_from_parameters
from softleg_sim.experiment.headless import BLOCK_STEPS, run_headless
from softleg_sim.experiment.recorder import BlockRecorder
from softleg_sim.experiment.runs import build_specs
from softleg_sim.loop import lockstep, lockstep_blocks
from softleg_sim.simulation import settings_from_parameters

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

    def controller(compiled: bool = True):
        return controller_from_parameters(spec.controller, compiled=compiled)

    def blocks():
        sim, control = settings.simulation(), controller()
        return list(lockstep_blocks(sim, control, names, duration, BLOCK_STEPS,
                                    answer_end=False))

    def loop(compiled: bool):
        sim, control = settings.simulation(), controller(compiled)
        return control, list(lockstep(sim, control, names, duration, answer_end=False))

    blocks()   # numba's compiled code loaded before the timing
    result['loop in compiled blocks (lockstep_blocks)'] = _per_step(blocks, PART_STEPS)
    result['loop per step, compiled control step'] = _per_step(lambda: loop(True), PART_STEPS)
    result['loop per step, Python control step'] = _per_step(lambda: loop(False), PART_STEPS)
    sim = settings.simulation()
    result['Simulation.step alone'] = _per_step(
        lambda: [sim.step() for _ in range(PART_STEPS)], PART_STEPS)
    control, steps = loop(True)
    inputs = [(s.measurement.position, s.measurement.t_ns) for s in steps]
    for compiled in (True, False):
        step = controller(compiled).step_joint_state
        result[f'Controller.step_joint_state alone, {"compiled" if compiled else "Python"}'] = \
            _per_step(lambda step=step: [step(names, p, t) for p, t in inputs], PART_STEPS)
    outputs = [s.output for s in steps]
    result['Controller.state_values alone'] = _per_step(
        lambda: [control.state_values(out) for out in outputs], PART_STEPS)
    rows = blocks()
    with BagWriter(directory / 'blocks') as bag:
        recorder = BlockRecorder(bag, spec, names, control, None)
        recorder.add_block(rows[0])
        recorder.write()   # the layouts are built once per run: not per step

        def record():
            for block in rows:
                recorder.add_block(block)
                recorder.write()

        result['blocks: encode and write (4 topics + visuals)'] = _per_step(record,
                                                                            PART_STEPS)
    encoder = MessageEncoder()
    fields, values = control.state_fields, control.state_values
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


def real_time_factors(directory: Path) -> tuple[float, float]:
    """The first run's real-time factor in this process and the median of the next ones."""
    spec = _spec()
    factors = []
    for repeat in range(REPEATS + 1):
        outcome = run_headless(spec, directory / f'run_{repeat}')
        factors.append(spec.duration / outcome.wall_time)
    return factors[0], statistics.median(factors[1:])


def fresh_process(directory: Path) -> tuple[float, float]:
    """``softleg-experiment`` as a new process: (its run's factor, whole process wall time [s])."""
    out = directory / 'cli'
    start = time.perf_counter()
    subprocess.run([sys.executable, '-m', 'softleg_sim.tools.experiment_cli', '--backend',
                    'headless', '--profile', 'hardware', '--alpha', '0.5', '--duration',
                    f'{DURATION:g}', '--out', str(out)], check=True, capture_output=True)
    wall = time.perf_counter() - start
    (run,) = json.loads((out / 'summary.json').read_text())['runs']
    return DURATION / run['wall_time'], wall


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        first, rtf = real_time_factors(Path(tmp))
        print(f'headless experiment, one {DURATION:g} s run with its bag: {rtf:.1f}x real time '
              f'(target >= {TARGET:g}; {1e3 / rtf:.1f} us per 1 ms step; the first run of the '
              f'process {first:.1f}x) {verdict.verdict(rtf >= TARGET)}')
        cli, wall = fresh_process(Path(tmp))
        print(f'  softleg-experiment as a new process: its run {cli:.1f}x real time, the '
              f'process {wall:.1f} s wall (imports, the fit, the summary)')
        for name, us in parts(Path(tmp)).items():
            print(f'  {name}: {us:.1f} us per step')
    return 0 if rtf >= TARGET else 1


if __name__ == '__main__':
    sys.exit(verdict.run(main))
