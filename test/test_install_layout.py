"""The package is found the way users find it: config files, and the ROS executables."""

import configparser
import os
import subprocess
import sys
from pathlib import Path

import pytest

from softleg_control.config import config_dir, config_file, leg_parameters, load_parameters
from softleg_control.models.leg import LegParameters
from softleg_control.ros.node_main import DISCOVERY_PROFILE, use_discovery_profile

EXECUTABLES = ('controller', 'simulator', 'recorder')

ROOT = Path(__file__).resolve().parent.parent


def _softleg_install_prefix():
    """The first prefix on AMENT_PREFIX_PATH where the ament index registers softleg."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        marker = Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'softleg'
        if prefix and marker.is_file():
            return Path(prefix)
    return None


def test_default_config_is_found_and_gives_the_default_leg():
    params = load_parameters(config_file(), 'softleg_controller')
    assert leg_parameters(params) == LegParameters()
    assert params['joint_names'] == ['joint1', 'joint2']


def test_installed_layout_when_built_with_colcon():
    # Under `colcon test` (make colcon-test) the install space is on AMENT_PREFIX_PATH: the
    # config must come from share/softleg/config, and `ros2 run softleg <exe>` needs
    # lib/softleg/<exe>.
    prefix = _softleg_install_prefix()
    if prefix is None:
        pytest.skip('softleg is not installed in an ament prefix (run by make colcon-test)')
    assert config_dir().resolve() == (prefix / 'share' / 'softleg' / 'config').resolve()
    assert (config_dir() / DISCOVERY_PROFILE).is_file()   # the nodes' Fast DDS profile
    assert (prefix / 'share' / 'softleg' / 'package.xml').is_file()
    for exe in EXECUTABLES:
        assert os.access(prefix / 'lib' / 'softleg' / exe, os.X_OK), exe
        assert not (prefix / 'bin' / exe).exists(), exe   # no generic name on PATH
    # the wrapper runs its node: its usage names the node and its parameters
    done = subprocess.run([str(prefix / 'lib' / 'softleg' / 'controller'), '--help'],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and 'softleg_controller' in done.stdout, done.stderr


def test_a_venv_gets_only_the_softleg_console_scripts(tmp_path):
    # The metadata pip installs from (setuptools' egg_info of setup.py): every console script
    # is a softleg-* name (issue 24 item 14), and the ROS executables are data files bound for
    # lib/softleg, where only a colcon install (its prefix on the ROS path) puts them.
    done = subprocess.run([sys.executable, 'setup.py', '-q', 'egg_info', '--egg-base',
                           str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    entry_points = configparser.ConfigParser()
    entry_points.read(tmp_path / 'softleg.egg-info' / 'entry_points.txt')
    scripts = set(entry_points['console_scripts'])
    assert scripts == {'softleg-controller', 'softleg-simulator', 'softleg-record',
                       'softleg-manifold', 'softleg-rollout', 'softleg-experiment',
                       'softleg-analyze', 'softleg-urdf', 'softleg-sweep', 'softleg-identify'}
    for exe in EXECUTABLES:
        wrapper = ROOT / 'resource' / 'lib' / exe
        assert os.access(wrapper, os.X_OK), exe
        assert wrapper.read_text().startswith('#!/usr/bin/env python3\n'), exe


def test_the_plain_install_requires_only_the_controller_libraries(tmp_path):
    # pip install softleg: numpy, scipy, PyYAML (rclpy from ROS); the rest are extras.
    done = subprocess.run([sys.executable, 'setup.py', '-q', 'egg_info', '--egg-base',
                           str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    requires = (tmp_path / 'softleg.egg-info' / 'requires.txt').read_text()
    plain, _, extras = requires.partition('\n[')
    assert set(plain.split()) == {'setuptools', 'numpy', 'scipy', 'PyYAML'}
    for extra in ('fast', 'sim', 'analysis', 'sweep', 'live', 'all'):
        assert f'{extra}]' in extras, extra
    # make venv installs every extra: the pinned set names each of their libraries
    pinned = {line.split('==')[0].lower() for line in
              (ROOT / 'requirements' / 'base.txt').read_text().splitlines()
              if '==' in line and not line.startswith('#')}
    section = extras.split('all]', 1)[1].split('\n[', 1)[0]
    assert set(section.lower().split()) <= pinned


def test_the_nodes_load_their_fast_dds_profile_unless_one_is_set(monkeypatch):
    monkeypatch.delenv('FASTRTPS_DEFAULT_PROFILES_FILE', raising=False)
    use_discovery_profile()
    profile = Path(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'])
    assert profile == config_dir() / DISCOVERY_PROFILE and profile.is_file()
    assert '<nanosec>100000000</nanosec>' in profile.read_text()   # announce every 0.1 s
    monkeypatch.setenv('FASTRTPS_DEFAULT_PROFILES_FILE', '/users/own.xml')
    use_discovery_profile()
    assert os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/users/own.xml'
