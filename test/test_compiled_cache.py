"""The compiled cache is never stale: an edit to a helper a kernel inlines reaches the kernel.

numba's ``cache=True`` alone keys the leg's cached control step on the file of its text,
``control/kernels.py`` (:func:`~softleg_control.control.kernels.control_step_of`); the step
inlines the helpers of that file and the leg's maps of ``models/leg_kernels.py``, so an edit of
a map left the old code running (:mod:`softleg_control.compiled_cache` keys the cache folder on
every numba source instead). Here a copy of the packages runs the compiled and the Python
control step on one joint stream in a subprocess, before and after a 1e-6 relative change of
the high-pass pole in the copy's ``kernels.estimate`` (the Python twin, ``estimation.pole``,
left as it was), then after one of the first joint torque in the copy's
``leg_kernels.joint_torques`` (``LegModel.joint_torques`` left as it was).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SCRIPT = r'''
import json, math
import softleg_control
from softleg_control.control.controller import Controller
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.leg import LegModel

model = LegModel()
embedding = fit_embedding(model, 4, 0.35)
compiled, python = Controller(model, embedding), Controller(model, embedding, compiled=False)
r_star = model.equilibrium_radius()
out = {'compiled': [], 'python': [], 'file': softleg_control.__file__}
for i in range(400):   # a small swing about the equilibrium, one state per ms
    x = model.polar_to_joint(0.05 * math.sin(4.9e-3 * i) + 0.01,
                             r_star - 0.002 * math.cos(9.8e-3 * i))
    a, b = compiled.step(x, 1_000_000 * (i + 1)), python.step(x, 1_000_000 * (i + 1))
    out['compiled'].append(list(a.command))
    out['python'].append(list(b.command))
print(json.dumps(out))
'''

POLE = 'a = math.exp(-2.0 * math.pi * cutoff * dt)'
TORQUE = 'tau_joints[0] = 0.5 * tau_theta - s * tau_r'


def _run(tree: Path, cache: Path) -> tuple[list, list]:
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(cache))
    # cwd: the tree's parent, for ``-c`` puts the working directory first on sys.path
    done = subprocess.run([sys.executable, '-c', SCRIPT], env=env, cwd=tree.parent,
                          capture_output=True, text=True, timeout=900, check=False)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result['file'].startswith(str(tree))
    return result['compiled'], result['python']


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1
    path.write_text(text.replace(old, new))


def _moved(after: list, before: list) -> list[float]:
    return [abs(p - q) for row, old in zip(after, before, strict=True)
            for p, q in zip(row, old, strict=True)]


def test_an_edit_of_an_inlined_helper_reaches_the_compiled_step(tmp_path):
    tree = tmp_path / 'tree'
    for package in ('softleg_control', 'softleg_sim'):
        shutil.copytree(ROOT / package, tree / package,
                        ignore=shutil.ignore_patterns('__pycache__'))
    cache = tmp_path / 'cache'
    before, python = _run(tree, cache)
    assert before == python   # compiled - Python = 0, bit for bit
    _edit(tree / 'softleg_control' / 'control' / 'kernels.py', POLE,
          POLE[:-1] + ' * (1.0 + 1e-6))')
    after, python_after = _run(tree, cache)
    assert python_after == python   # the Python path did not change
    # The pole a = exp(-w dt) moves by -1e-6 w dt a; the rates by about that times v, so the
    # commands move by a little, not by nothing: the new code ran, not the cached one.
    changed = _moved(after, before)
    assert max(changed) > 0.0
    assert max(changed) < 1e-4
    assert after != python_after   # compiled - Python: the edit, against the unedited twin
    # The leg's map, inlined into the step whose cached file is stamped by kernels.py alone:
    # the first joint torque times (1 + 1e-6) moves the first command d1 = tau1 / k by 1e-6 of
    # itself (and its rounding, 1e-16 of it), the second not at all.
    _edit(tree / 'softleg_control' / 'models' / 'leg_kernels.py', TORQUE,
          TORQUE.replace('= ', '= (') + ') * (1.0 + 1e-6)')
    torqued, python_torqued = _run(tree, cache)
    assert python_torqued == python
    first = _moved([row[:1] for row in torqued], [row[:1] for row in after])
    assert 0.0 < max(first) <= 1.01e-6 * max(abs(row[0]) for row in after)
    assert [row[1] for row in torqued] == [row[1] for row in after]
    # three folders: one per source hash, the old ones left as numba wrote them
    assert len([p for p in cache.iterdir() if p.name.startswith('softleg-')]) == 3
