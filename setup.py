"""Build script of the softleg ROS 2 package (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'softleg'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['softleg_control', 'softleg_control.*',
                                    'softleg_sim', 'softleg_sim.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml') + glob('config/*.xml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.xml')),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'PyYAML', 'rosbags', 'mcap', 'matplotlib',
                      'dask', 'distributed', 'numba', 'foxglove-sdk', 'pillow'],
    zip_safe=True,
    maintainer='softleg developers',
    maintainer_email='softleg@example.com',
    description='Eigenmanifold control of a 2-DoF articulated soft leg (ROS 2 Jazzy).',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            # ROS executables (`ros2 run softleg <name>`)
            'controller = softleg_control.ros.controller_node:main',
            'simulator = softleg_sim.ros.simulator_node:main',
            'recorder = softleg_control.ros.recorder_node:main',
            # the same entry points under venv-friendly names
            'softleg-controller = softleg_control.ros.controller_node:main',
            'softleg-simulator = softleg_sim.ros.simulator_node:main',
            'softleg-record = softleg_control.ros.recorder_node:main',
            # tools without a node
            'softleg-manifold = softleg_control.tools.manifold_cli:main',
            'softleg-rollout = softleg_sim.tools.rollout_cli:main',
            'softleg-experiment = softleg_sim.tools.experiment_cli:main',
            'softleg-analyze = softleg_control.tools.analyze_cli:main',
            'softleg-urdf = softleg_control.tools.urdf_cli:main',
            'softleg-sweep = softleg_sim.tools.sweep:main',
            'softleg-identify = softleg_control.identification.cli:main',
        ],
    },
)
