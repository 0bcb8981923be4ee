"""Time the analysis: messages per second read and decoded from a bag (target >= 100 000).

A bag shaped like one experiment run, 15 s at 1 kHz: ``/clock``, ``/joint_states``, the
commands and the controller state (60 000 messages, written with ``BagWriter``). Timed, median
of 5: ``load_run`` (rosbags ``AnyReader``, every message deserialized, three of the four topics
kept, ``/clock`` skipped by connection) in messages per second of the bag's total; then
``analyze`` (metrics) alone.

Exit status 1 when the read rate misses the target.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import verdict

from softleg_control.bags.codec import MessageEncoder
from softleg_control.bags.leg_metrics import analyze
from softleg_control.bags.reading import load_run
from softleg_control.bags.recording import KNOWN_TOPICS, BagWriter
from softleg_control.models.leg import LegModel

TARGET = 100_000  # [messages/s]
STATE_NAMES = ('theta', 'r', 'theta_dot', 'r_dot', 'X', 'X_dot', 'energy', 'tau_E', 'alpha',
               'tau_theta', 'tau_r', 'd1', 'd2', 'status')


def write_run(path: Path, seconds: float = 15.0) -> int:
    model = LegModel()
    encoder = MessageEncoder()
    n = int(seconds * 1000)
    t = np.arange(n) * 1e-3
    theta = 0.3 * np.sin(2 * np.pi * t / 1.29)
    theta_dot = np.gradient(theta, t)
    x1, x2 = model.polar_to_joint(theta, np.full(n, model.equilibrium_radius()))
    with BagWriter(path) as bag:
        topics = {name: bag.add_topic(name, msgtype) for name, msgtype in KNOWN_TOPICS.items()}
        for k in range(n):
            t_ns = k * 1_000_000
            topics['/clock'].write(encoder.clock(t_ns), t_ns)
            topics['/joint_states'].write(encoder.joint_state(
                t_ns, ('joint1', 'joint2'), (x1[k], x2[k]), (theta_dot[k], theta_dot[k]),
                (0.0, 0.0)), t_ns)
            topics['/motor_displacement_controller/commands'].write(
                encoder.float64_array((0.01, -0.01)), t_ns)
            topics['/softleg_controller/state'].write(encoder.joint_state(
                t_ns, STATE_NAMES, np.linspace(0.0, 1.0, len(STATE_NAMES))), t_ns)
    return 4 * n


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'run'
        total = write_run(path)
        reads, analyses = [], []
        for _ in range(5):
            start = time.perf_counter()
            run = load_run(path)
            reads.append(time.perf_counter() - start)
            start = time.perf_counter()
            analyze(run)
            analyses.append(time.perf_counter() - start)
    read = statistics.median(reads)
    rate = total / read
    print(f'load_run: {total:,} messages in {read:.3f} s = {rate:,.0f} messages/s '
          f'(target >= {TARGET:,}) {verdict.verdict(rate >= TARGET)}')
    print(f'analyze: {statistics.median(analyses) * 1e3:.1f} ms per 15 s run')
    return 0 if rate >= TARGET else 1


if __name__ == '__main__':
    sys.exit(verdict.run(main))
