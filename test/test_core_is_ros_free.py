"""The maths modules import numpy/scipy only: importing them must not pull in rclpy."""

import subprocess
import sys

import pytest

CORE_MODULES = [
    'softleg_control.models.leg',
    'softleg_control.models.description',
    'softleg_control.config',
    'softleg_control.validation',
    'softleg_control.manifold.embedding',
    'softleg_control.control.estimation',
    'softleg_control.control.regulators',
    'softleg_control.control.controller',
    'softleg_control.bags.codec',
    'softleg_control.bags.recording',
    'softleg_control.bags.analysis',
    'softleg_control.bags.replay',
    'softleg_control.bags.figures',
    'softleg_control.tools.analyze_cli',
    'softleg_control.description.urdf',
    'softleg_control.description.quadruped',
    'softleg_control.description.tentacle',
    'softleg_control.tools.urdf_cli',
    'softleg_control.identification.fit',
    'softleg_control.identification.excite',
    'softleg_control.identification.cli',
    'softleg_sim.tools.experiment_cli',
    'softleg_sim.engines.native',
    'softleg_sim.profiles',
    'softleg_sim.simulation',
    'softleg_sim.tools.rollout_cli',
    'softleg_sim.tools.studies',
]


@pytest.mark.parametrize('module', CORE_MODULES)
def test_core_module_does_not_import_rclpy(module):
    code = f'import sys, {module}; print("rclpy" in sys.modules)'
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == 'False', f'{module} imports rclpy'
