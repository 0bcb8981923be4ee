"""Robots from their descriptions: the controller's step, the dynamics per call, the fit.

1. ``Controller.step`` on the leg's description (``load_description(leg_urdf())``, MuJoCo's
   dynamics behind the Python protocol) beside the closed-form leg's (its compiled step), on
   the swing trajectory of ``bench_controller.py``; p50 and p99.
2. ``M(q)`` plus the bias (one ``mass_matrix`` and one ``acceleration`` call on a float tuple)
   per call, for the leg, a 3-link robot (``softleg-urdf --tentacle 3``), an 8-link tentacle
   and the quadruped (floating base: inverse kinematics, ``A^T M A`` and the curvature term).
3. ``fit_embedding(order 4, amplitude 0.35)`` of the leg, from its description and in closed
   form.
4. With ``--pinocchio PYTHON`` (an interpreter with ``pin`` and ``mujoco``, kept out of the
   project's venv): ``M(q)`` + bias on the same URDFs by Pinocchio (``crba`` +
   ``nonLinearEffects``) and by MuJoCo's C API alone (``mj_fwdPosition`` + ``mj_fwdVelocity``
   + ``mj_fullM``), the engines' own cost without softleg's Python layer, and their largest
   difference in ``M``.

Usage: ``python bench/bench_description.py [N] [--pinocchio /work/pinvenv/bin/python]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import verdict
from timing import percentiles, step_times, swing_samples

from softleg_control.control.controller import Controller
from softleg_control.description.quadruped import quadruped_urdf
from softleg_control.description.tentacle import tentacle_urdf
from softleg_control.description.urdf import leg_urdf
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.description import load_description
from softleg_control.models.leg import LegModel


def bench_step(n: int) -> None:
    leg = LegModel()
    samples = swing_samples(leg, n + 1)
    for label, model in (('closed-form leg', leg),
                         ('leg description', load_description(leg_urdf()))):
        times = step_times(Controller(model, fit_embedding(model, 4, 0.35)), samples)
        print(f'Controller.step, {label:16s}: {percentiles(times)}')


def robots() -> dict[str, str]:
    return {'leg': leg_urdf(), 'tentacle 3': tentacle_urdf(3), 'tentacle 8': tentacle_urdf(8),
            'quadruped': quadruped_urdf()}


def bench_dynamics(n: int) -> None:
    rng = np.random.default_rng(1)
    for label, text in robots().items():
        model = load_description(text)
        q0 = model.equilibrium()
        states = [(tuple((q0 + rng.uniform(-0.01, 0.01, q0.size)).tolist()),
                   tuple(rng.uniform(-0.1, 0.1, q0.size).tolist())) for _ in range(n)]
        times = np.empty(n)
        clock = time.perf_counter_ns
        for i, (q, v) in enumerate(states):
            start = clock()
            model.mass_matrix(q)
            model.acceleration(q, v)
            times[i] = clock() - start
        print(f'M(q) + acceleration, {label:10s} (n = {q0.size:2d}): '
              f'{percentiles(times * 1e-9)}')


def bench_fit() -> None:
    for label, model in (('closed-form leg', LegModel()),
                         ('leg description', load_description(leg_urdf()))):
        start = time.perf_counter()
        fit_embedding(model, 4, 0.35)
        print(f'fit_embedding(order 4, 0.35), {label:16s}: '
              f'{time.perf_counter() - start:7.3f} s')


_ENGINES = r'''
import json, sys, time
import mujoco, numpy as np, pinocchio as pin
path, n = sys.argv[1], int(sys.argv[2])
model = pin.buildModelFromUrdf(path)
data = model.createData()
xml = open(path).read().replace('</robot>', '<mujoco><compiler fusestatic="false" '
    'discardvisual="true" inertiafromgeom="false" boundmass="1e-12" boundinertia="1e-12"/>'
    '</mujoco></robot>')
mj = mujoco.MjModel.from_xml_string(xml)
md = mujoco.MjData(mj)
rng = np.random.default_rng(0)
qs = rng.uniform(-0.3, 0.3, (n, model.nq)); vs = rng.uniform(-1, 1, (n, model.nv))
out = {}
start = time.perf_counter_ns()
for q, v in zip(qs, vs):
    pin.crba(model, data, q); pin.nonLinearEffects(model, data, q, v)
out['pinocchio_us'] = (time.perf_counter_ns() - start) / n / 1e3
dense = np.zeros((mj.nv, mj.nv))
start = time.perf_counter_ns()
for q, v in zip(qs, vs):
    md.qpos[:] = q; md.qvel[:] = v
    mujoco.mj_fwdPosition(mj, md); mujoco.mj_fwdVelocity(mj, md); mujoco.mj_fullM(mj, md, dense)
out['mujoco_us'] = (time.perf_counter_ns() - start) / n / 1e3
worst = 0.0
for q, v in zip(qs[:50], vs[:50]):
    m_pin = pin.crba(model, data, q); m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
    md.qpos[:] = q; mujoco.mj_fwdPosition(mj, md); mujoco.mj_fullM(mj, md, dense)
    worst = max(worst, float(np.max(np.abs(m_pin - dense))))
out['max_M_difference'] = worst
print(json.dumps(out))
'''


def bench_engines(python: str, n: int) -> None:
    """Pinocchio against MuJoCo on the same URDFs, in the interpreter that has both."""
    with tempfile.TemporaryDirectory() as folder:
        for label, text in robots().items():
            if label == 'quadruped':
                continue   # Pinocchio's continuous base_pitch has nq = 2 (cos, sin)
            path = Path(folder) / 'robot.urdf'
            path.write_text(text)
            done = subprocess.run([python, '-c', _ENGINES, str(path), str(n)],
                                  capture_output=True, text=True, check=True)
            result = json.loads(done.stdout)
            print(f'M(q) + bias, engine only, {label:10s}: Pinocchio '
                  f'{result["pinocchio_us"]:6.2f} us, MuJoCo {result["mujoco_us"]:6.2f} us, '
                  f'max |M_pin - M_mj| {result["max_M_difference"]:.1e}')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('n', type=int, nargs='?', default=5000)
    parser.add_argument('--pinocchio', metavar='PYTHON',
                        help='an interpreter with pin and mujoco (section 4)')
    args = parser.parse_args()
    bench_step(args.n)
    bench_dynamics(max(args.n // 5, 100))
    bench_fit()
    if args.pinocchio:
        bench_engines(args.pinocchio, args.n)


if __name__ == '__main__':
    sys.exit(verdict.run(main))
