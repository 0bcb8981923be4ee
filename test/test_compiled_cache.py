"""The compiled cache is never stale: an edit to a helper a kernel inlines reaches the kernel.

numba's ``cache=True`` alone keys a cached kernel on the file of its own text; a kernel that
inlines a helper of another file (every model's control step, whose text is in
``control/kernels.py``, inlines the model's maps of ``models/leg_kernels.py``) kept the old
code after an edit of that helper (:mod:`softleg_control.compiled_cache` keys the cache folder
on every numba source instead). Here a copy of the packages gets a small real kernel in a file
of its own (:data:`PROBE`), which inlines ``leg_kernels.joint_torques`` as the leg's step does;
a subprocess runs it compiled and as its Python text (``python_calls``) on random states, before
and after a 1e-6 relative change of the first joint torque in the copy's ``joint_torques``. The
same two runs on one fixed cache folder (numba's keying alone) show the stale code the test
would catch. That the compiled step equals its Python twin bit for bit is test_leg_kernels.py's.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PROBE = '''"""A kernel inlining a map of another file (test/test_compiled_cache.py)."""

from softleg_control.jit import njit
from softleg_control.models import leg_kernels


@njit(cache=True)
def torques(c, q, tau_q, tau_joints):
    return leg_kernels.joint_torques(c, q, tau_q, tau_joints)
'''

SCRIPT = r'''
import json, os, sys
import numpy as np
import softleg_control
import softleg_control.compiled_cache
if sys.argv[1] != 'source-keyed':   # numba's own keying: one folder whatever the sources
    softleg_control.compiled_cache.use_source_keyed_cache = (
        lambda: os.environ.__setitem__('NUMBA_CACHE_DIR', sys.argv[1]))
from softleg_control.cache_probe import torques
from softleg_control.jit import python_calls
from softleg_control.models import leg_kernels
from softleg_control.models.leg import LegModel

model = LegModel()
c = leg_kernels.constants(model)
rng = np.random.default_rng(7)
r_star = model.equilibrium_radius()
out = {'compiled': [], 'python': [], 'file': softleg_control.__file__}
for _ in range(50):   # swings about the equilibrium, forces of a few N m and N
    q = np.array([rng.normal(0.0, 0.3), r_star + rng.normal(0.0, 0.01)])
    tau = rng.normal(0.0, 5.0, 2)
    for key in ('compiled', 'python'):
        tau_joints = np.empty(2)
        if key == 'python':
            with python_calls():
                assert torques(c, q, tau, tau_joints)
        else:
            assert torques(c, q, tau, tau_joints)
        out[key].append(tau_joints.tolist())
print(json.dumps(out))
'''

TORQUE = 'tau_joints[0] = 0.5 * tau_theta - s * tau_r'


def _run(tree: Path, cache: Path, keying: str = 'source-keyed') -> tuple[list, list]:
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(cache))
    # cwd: the tree's parent, for ``-c`` puts the working directory first on sys.path
    done = subprocess.run([sys.executable, '-c', SCRIPT, keying], env=env, cwd=tree.parent,
                          capture_output=True, text=True, timeout=900, check=False)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result['file'].startswith(str(tree))
    return result['compiled'], result['python']


def test_an_edit_of_an_inlined_helper_reaches_the_cached_kernel(tmp_path):
    tree = tmp_path / 'tree'
    for package in ('softleg_control', 'softleg_sim'):
        shutil.copytree(ROOT / package, tree / package,
                        ignore=shutil.ignore_patterns('__pycache__'))
    (tree / 'softleg_control' / 'cache_probe.py').write_text(PROBE)
    cache, fixed = tmp_path / 'cache', tmp_path / 'fixed'
    before, python = _run(tree, cache)
    assert before == python   # compiled - Python = 0, bit for bit
    assert _run(tree, cache, str(fixed)) == (before, python)   # fills the fixed folder
    path = tree / 'softleg_control' / 'models' / 'leg_kernels.py'
    text = path.read_text()
    assert text.count(TORQUE) == 1
    path.write_text(text.replace(TORQUE, TORQUE.replace('= ', '= (') + ') * (1.0 + 1e-6)'))
    after, python_after = _run(tree, cache)
    assert after == python_after   # the edited text, compiled afresh
    # The first joint torque times (1 + 1e-6) moves by 1e-6 of itself (and its rounding, 1e-16
    # of it), the second not at all: the new code ran, not the cached one.
    first = [abs(p[0] - q[0]) for p, q in zip(after, before, strict=True)]
    assert 0.0 < max(first) <= 1.01e-6 * max(abs(row[0]) for row in before)
    assert [row[1] for row in after] == [row[1] for row in before]
    # numba's keying alone: the probe's cache stamp is its own file's, unchanged, so it loads
    # the old code (the unedited torques) while its Python text is the edited one
    stale, python_stale = _run(tree, cache, str(fixed))
    assert python_stale == python_after and stale == before != python_stale
    # two folders under the source-keyed cache: one per source hash, the old one left as it was
    assert len([p for p in cache.iterdir() if p.name.startswith('softleg-')]) == 2
