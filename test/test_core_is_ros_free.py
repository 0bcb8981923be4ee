"""The maths modules import numpy/scipy only: importing them must not pull in rclpy."""

import subprocess
import sys

import pytest

CORE_MODULES = [
    'softleg_control.model',
    'softleg_control.config',
    'softleg_control.validation',
    'softleg_control.eigenmanifold',
    'softleg_control.estimation',
    'softleg_control.regulators',
    'softleg_control.controller',
    'softleg_control.recording',
    'softleg_control.analysis',
    'softleg_control.analyze_cli',
    'softleg_sim.experiment_cli',
    'softleg_sim.plant',
    'softleg_sim.profiles',
    'softleg_sim.simulation',
    'softleg_sim.rollout_cli',
    'softleg_sim.studies',
]


@pytest.mark.parametrize('module', CORE_MODULES)
def test_core_module_does_not_import_rclpy(module):
    code = f'import sys, {module}; print("rclpy" in sys.modules)'
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == 'False', f'{module} imports rclpy'
