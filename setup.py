"""Build script of the softleg ROS 2 package (ament_python).

A plain ``pip install softleg`` is what a robot needs to run the controller node: numpy, scipy
and PyYAML (rclpy and the message packages come from the ROS install, or in a venv from
``requirements/ros-pypi.txt``). Everything else is an extra, imported only where it is used:

- ``fast``: numba, the compiled control step (without it the controller runs the same step in
  Python);
- ``sim``: the simulator and the headless runs: mujoco (the quadruped and the ``mujoco`` engine)
  and numba (the native engine, the compiled loops: without it they run as Python, far slower
  than real time);
- ``analysis``: bags, figures and animations: rosbags, mcap, matplotlib, pillow;
- ``sweep``: ``softleg-sweep``'s Dask scheduler: dask, distributed;
- ``live``: the Foxglove live view: foxglove-sdk;
- ``all``: every extra (``make venv`` installs the pinned set of ``requirements/base.txt``).

The ROS executables of CONVENTIONS section 7 (``ros2 run softleg controller|simulator|
recorder``) are the wrapper scripts of ``resource/lib``, installed as data files into
``lib/softleg`` of a colcon install; a venv gets only the ``softleg-*`` console scripts, so no
generic ``controller`` lands on its PATH.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'softleg'

EXTRAS = {
    'fast': ['numba'],
    'sim': ['mujoco', 'numba'],
    'analysis': ['rosbags', 'mcap', 'matplotlib', 'pillow'],
    'sweep': ['dask', 'distributed'],
    'live': ['foxglove-sdk'],
}
EXTRAS['all'] = sorted({name for names in EXTRAS.values() for name in names})
EXTRAS['test'] = ['pytest', 'pytest-xdist']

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
        (f'share/{PACKAGE}/robots', sorted(glob('robots/*.urdf'))),
        (f'lib/{PACKAGE}', sorted(glob('resource/lib/*'))),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'PyYAML'],
    extras_require=EXTRAS,
    zip_safe=True,
    maintainer='softleg developers',
    maintainer_email='softleg@example.com',
    description='Eigenmanifold control of a 2-DoF articulated soft leg (ROS 2 Jazzy).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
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
