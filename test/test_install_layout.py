"""The package is found the way users find it: config files, and the ROS executables."""

import os
from pathlib import Path

import pytest

from softleg_control.config import config_dir, config_file, leg_parameters, load_parameters
from softleg_control.models.leg import LegParameters
from softleg_control.ros.node_main import DISCOVERY_PROFILE, use_discovery_profile

EXECUTABLES = ('controller', 'simulator', 'recorder')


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


def test_the_nodes_load_their_fast_dds_profile_unless_one_is_set(monkeypatch):
    monkeypatch.delenv('FASTRTPS_DEFAULT_PROFILES_FILE', raising=False)
    use_discovery_profile()
    profile = Path(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'])
    assert profile == config_dir() / DISCOVERY_PROFILE and profile.is_file()
    assert '<nanosec>100000000</nanosec>' in profile.read_text()   # announce every 0.1 s
    monkeypatch.setenv('FASTRTPS_DEFAULT_PROFILES_FILE', '/users/own.xml')
    use_discovery_profile()
    assert os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/users/own.xml'
