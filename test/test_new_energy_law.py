"""A new energy law from outside softleg: one module and one entry point, no softleg file edited.

The law (:data:`LAW_MODULE`, written to ``tmp_path``) pushes along the swing inside the gate
with a gain proportional to a low-pass filtered energy error, ``e_f`` its state (one float):

    e_f'  = e_f + dt / (T + dt) (E* - E - e_f)        E* = (E- + E+) / 2
    tau_E = sign(theta_dot) in the window, 0 outside
    alpha = clip(k_E e_f, -u_max, u_max)

Its package declares it in the entry-point group ``softleg.laws`` of a ``.dist-info`` beside
it (what ``pip install`` writes), and a subprocess with that folder on ``sys.path`` (the
registry and the controller's gains are read at import) checks what a user of the law sees:
its settings as parameters of the controller node, with their ranges and live checks; the
compiled step with the law's compiled twin equal to the Python step to the last bit; the
energy of the simulated leg regulated into the band. A second run loads the twin from numba's
cache, and an edit of the law's module reaches the compiled step (no stale cache).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

LAW_MODULE = '''
"""The ``energy_p`` law: a push whose gain is proportional to the filtered energy error."""

import math
from dataclasses import dataclass

from softleg_control.control.energy_law import EnergyLaw
from softleg_control.control.laws import in_window, saturate
from softleg_control.validation import setting


@dataclass(frozen=True)
class Settings:
    energy_gain: float = setting(8.0, 'N m/J', 0.0, 100.0, 'energy_p: gain k_E on e_f')
    energy_filter: float = setting(0.2, 's', 0.0, 10.0, 'energy_p: filter time T of e_f')
    energy_limit: float = setting(5.0, 'N m', 0.0, 1e3, 'energy_p: bound u_max of the gain')


def law(params, state, new_state, energy, theta, theta_dot, dt):
    target, limit, gain, filter_time, lower, upper = (params[0], params[1], params[2],
                                                     params[3], params[4], params[5])
    error = state[0] + dt / (filter_time + dt) * ((target - energy) - state[0])
    new_state[0] = error
    push = (math.copysign(1.0, theta_dot)
            if theta_dot != 0.0 and in_window(theta, lower, upper) else 0.0)
    return push, saturate(gain * error, limit)


def parameters(gains, model=None, mode=None, modal_coordinate=None):
    return (0.5 * (gains.energy_lower + gains.energy_upper), gains.energy_limit,
            gains.energy_gain, gains.energy_filter, gains.window_lower, gains.window_upper)


LAW = EnergyLaw(law, parameters, Settings, memory=1, torques=('energy_limit',))
'''

DIST_INFO = {
    'METADATA': 'Metadata-Version: 2.1\nName: softleg-energy-p\nVersion: 0.1\n',
    'entry_points.txt': '[softleg.laws]\nenergy_p = softleg_energy_p.law:LAW\n',
}

SCRIPT = r'''
import json, math, sys
import numpy as np
import rclpy
from rclpy.parameter import Parameter

from softleg_control.control.controller import Controller, ControllerGains
from softleg_control.control.regulators import REGULATORS
from softleg_control.errors import ParameterError
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.leg import LegModel
from softleg_control.ros.controller_node import ControllerNode
from softleg_sim.tools.studies import closed_loop, swing_energy

out = {'registered': 'energy_p' in REGULATORS,
       'file': REGULATORS['energy_p'].function.__code__.co_filename}
# validation: the law's settings are ControllerGains fields with their ranges
gains = ControllerGains(regulator='energy_p')
out['defaults'] = [gains.energy_gain, gains.energy_filter, gains.energy_limit]
try:
    ControllerGains(regulator='energy_p', energy_gain=-1.0)
except ParameterError as err:
    out['refused'] = str(err)
# the node: declared parameters, a live switch to the law, a refused value
rclpy.init()
node = ControllerNode()
try:
    [descriptor] = node.describe_parameters(['energy_gain'])
    span = descriptor.floating_point_range[0]
    out['descriptor'] = [descriptor.description, span.from_value, span.to_value]
    out['switch'] = [r.successful for r in node.set_parameters(
        [Parameter('regulator', value='energy_p'), Parameter('energy_gain', value=6.0)])]
    [bad] = node.set_parameters([Parameter('energy_filter', value=-0.5)])
    out['bad'] = [bad.successful, bad.reason]
    out['node_gains'] = [node.controller.gains.regulator, node.controller.gains.energy_gain]
finally:
    node.destroy_node()
    rclpy.try_shutdown()
# compiled = Python, bit for bit, on a swing stream
model = LegModel()
embedding = fit_embedding(model, 4, 0.35)
compiled = Controller(model, embedding, gains)
python = Controller(model, embedding, gains, compiled=False)
out['compiled'] = compiled.compiled and compiled.law_kernel == REGULATORS['energy_p'].kernel
r_star = model.equilibrium_radius()
mismatch, commands = 0, []
for i in range(2000):
    x = model.polar_to_joint(0.08 * math.sin(4.9e-3 * i) + 0.01,
                             r_star - 0.002 * math.cos(9.8e-3 * i))
    a, b = compiled.step(x, 1_000_000 * (i + 1)), python.step(x, 1_000_000 * (i + 1))
    mismatch += repr(a) != repr(b)
    commands.append(list(a.command))
out['mismatch'] = mismatch
out['commands'] = commands
out['state'] = [compiled.memory.tolist(), python._regulator.state]
out['cache_hits'] = sum(REGULATORS['energy_p'].compiled.stats.cache_hits.values())
if 'loop' in sys.argv:
    trace = closed_loop({'regulator': 'energy_p'}, duration=20.0)
    ends, means = swing_energy(trace.t, trace.theta, trace.energy)
    late = ends > 10.0
    out['loop'] = [trace.status, float(np.min(means[late])), float(np.max(means[late])),
                   float(np.nanmax(np.abs(trace.alpha)))]
print(json.dumps(out))
'''


def _install(site: Path, module: str) -> None:
    """The law's package and its ``.dist-info`` in ``site`` (as an installer writes them)."""
    package = site / 'softleg_energy_p'
    package.mkdir(parents=True, exist_ok=True)
    (package / '__init__.py').write_text('')
    (package / 'law.py').write_text(module)
    info = site / 'softleg_energy_p-0.1.dist-info'
    info.mkdir(exist_ok=True)
    for name, text in DIST_INFO.items():
        (info / name).write_text(text)


def _run(site: Path, cache: Path, *args: str) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(ROOT)]),
               NUMBA_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, '-c', SCRIPT, *args], env=env, cwd=site,
                          capture_output=True, text=True, timeout=1200, check=False)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.ros
def test_a_law_from_another_package_runs_everywhere_a_built_in_does(tmp_path):
    site, cache = tmp_path / 'site', tmp_path / 'cache'
    _install(site, LAW_MODULE)
    first = _run(site, cache, 'loop')
    assert first['registered'] and first['file'] == str(site / 'softleg_energy_p' / 'law.py')
    # validation and the node's parameters, from the law's own settings
    assert first['defaults'] == [8.0, 0.2, 5.0]
    assert first['refused'] == 'energy_gain must be in [0.0, 100.0] N m/J, got -1.0'
    assert first['descriptor'] == ['energy_p: gain k_E on e_f [N m/J]', 0.0, 100.0]
    assert first['switch'] == [True, True]
    assert first['bad'][0] is False and 'energy_filter' in first['bad'][1]
    assert first['node_gains'] == ['energy_p', 6.0]
    # the compiled step runs the law's twin, equal to the Python step to the last bit (repr of
    # every output field), and both keep the same state e_f (kernel: memory[4], after the
    # filter's 2 positions and 2 rates)
    assert first['compiled'] and first['mismatch'] == 0
    kernel_memory, python_state = first['state']
    assert len(kernel_memory) == 5 and kernel_memory[4] == python_state[0] != 0.0
    # hardware profile (damping, friction, noise), 20 s from the config's start: the mean
    # energy of every half swing after 10 s lies in the band [21, 22] J (21.29 to 21.45 J
    # measured). At the balance k_E e_f ~ 1.5 N m against the dissipation (test_adaptive.py)
    # e_f ~ 0.19 J: the swing settles below the target 21.5 J by that steady error of a P law.
    status, low, high, alpha = first['loop']
    assert status == 'complete'
    assert 21.0 <= low <= high <= 22.0
    assert alpha <= 5.0   # energy_limit
    # a second process loads the law's twin from numba's cache, the same code
    second = _run(site, cache)
    assert second['cache_hits'] >= 1 and second['commands'] == first['commands']
    # an edit of the law's module reaches the compiled step: a gain 1e-3 higher
    _install(site, LAW_MODULE.replace('saturate(gain * error', 'saturate(1.001 * gain * error'))
    edited = _run(site, cache)
    assert edited['mismatch'] == 0 and edited['cache_hits'] == 0
    changed = [abs(p - q) for row, old in zip(edited['commands'], first['commands'], strict=True)
               for p, q in zip(row, old, strict=True)]
    assert 0.0 < max(changed) < 1e-3


def test_a_broken_plug_in_is_left_out_with_one_line(tmp_path):
    # An entry point whose module fails to import, and one naming no EnergyLaw: each is named
    # in one line on stderr, the built-in laws stay, and the controller's gains still build.
    site = tmp_path / 'site'
    info = site / 'softleg_broken-0.1.dist-info'
    info.mkdir(parents=True)
    (info / 'METADATA').write_text('Metadata-Version: 2.1\nName: softleg-broken\nVersion: 0.1\n')
    (info / 'entry_points.txt').write_text(
        '[softleg.laws]\nmissing = softleg_no_such_module:LAW\nnot_a_law = json:dumps\n'
        'bang_bang = softleg_no_such_module:LAW\n')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(ROOT)]))
    script = ('from softleg_control.control.controller import ControllerGains\n'
              'from softleg_control.control.regulators import REGULATORS\n'
              'print(sorted(REGULATORS), ControllerGains().regulator)\n')
    done = subprocess.run([sys.executable, '-c', script], env=env, cwd=site,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split('\n')[0] == "['adaptive', 'bang_bang', 'continuous'] bang_bang"
    lines = [line for line in done.stderr.splitlines() if line.startswith('softleg: energy law')]
    assert len(lines) == 2   # a built-in name wins: its plug-in is not even loaded
    assert lines[0] == ("softleg: energy law 'missing': cannot load the plug-in "
                        "'softleg_no_such_module:LAW': ModuleNotFoundError: No module named "
                        "'softleg_no_such_module'")
    assert re.fullmatch(r"softleg: energy law 'not_a_law': the plug-in 'json:dumps' is "
                        r"<function dumps at 0x[0-9a-f]+>, not an EnergyLaw", lines[1])
