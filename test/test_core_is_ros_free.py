"""The maths modules import numpy/scipy only: importing them must not pull in rclpy."""

import subprocess
import sys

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
    'softleg_control.description.frames',
    'softleg_control.bags.visuals',
    'softleg_control.bags.animation',
    'softleg_control.tools.urdf_cli',
    'softleg_control.identification.fit',
    'softleg_control.identification.excite',
    'softleg_control.identification.cli',
    'softleg_sim.tools.experiment_cli',
    'softleg_sim.engines.native',
    'softleg_sim.profiles',
    'softleg_sim.simulation',
    'softleg_sim.description',
    'softleg_sim.engines.description',
    'softleg_control.bags.description_metrics',
    'softleg_sim.tools.rollout_cli',
    'softleg_sim.tools.studies',
]


# One interpreter imports the modules in turn and names the first after which rclpy is loaded:
# imports only add to sys.modules, so none pulls rclpy in if the last leaves it out.
CHECK = """
import importlib, sys
for module in sys.argv[1:]:
    importlib.import_module(module)
    if 'rclpy' in sys.modules:
        print(module)
        break
"""


def test_no_core_module_imports_rclpy():
    out = subprocess.run([sys.executable, '-c', CHECK, *CORE_MODULES], capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == '', f'{out.stdout.strip()} imports rclpy'
