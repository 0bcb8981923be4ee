"""The identification excitation through the ROS nodes (``--excite S --backend ros``).

The simulator node runs against the excitation node, the recorder records them. The lockstep
run is deterministic (each state waits for its command; the sensor noise from the seed): its
bag holds the headless excitation's joint states and commands bit for bit, so
``softleg-identify`` finds the same leg in it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from softleg_control.bags.reading import load_run
from softleg_control.config import load_parameters
from softleg_control.identification.cli import main as identify_main
from softleg_control.identification.cli import recording_of_bag
from softleg_control.identification.fit import LegRegressor, identify
from softleg_control.models.leg import LegParameters
from softleg_sim.tools.experiment_cli import main as experiment

SECONDS = 12
"""Simulated excitation [s]: 11 s after the filter's edges, just above the fit's 10 s; the ROS
run takes about 30 s of wall time on a busy machine (450 steps/s at a load of 18)."""


@pytest.mark.ros
def test_excitation_through_the_nodes_is_the_headless_one(tmp_path):
    common = ['--excite', str(SECONDS), '--profile', 'hardware', '--seed', '3']
    assert experiment(common + ['--out', str(tmp_path / 'headless')]) == 0
    assert experiment(common + ['--backend', 'ros', '--out', str(tmp_path / 'ros')]) == 0
    headless = load_run(tmp_path / 'headless' / 'excite')
    ros = load_run(tmp_path / 'ros' / 'excite')
    # states t_0 .. t_N, N = 12000 at 1 kHz, each answered by one command stamped with it
    np.testing.assert_array_equal(ros.t_ns, np.arange(1000 * SECONDS + 1) * 1_000_000)
    np.testing.assert_array_equal(ros.command_t_ns, ros.t_ns)
    # the same plant, noise seed and command table: bit for bit, not to a tolerance
    np.testing.assert_array_equal(ros.t_ns, headless.t_ns)
    np.testing.assert_array_equal(ros.position, headless.position)
    np.testing.assert_array_equal(ros.velocity, headless.velocity)
    np.testing.assert_array_equal(ros.command, headless.command)
    assert np.abs(ros.command).max() > 0.05   # an excitation, not motors at rest
    # the run's parameters in both bags' metadata, the backend apart
    assert ros.parameters['simulator']['profile'] == headless.parameters['simulator'][
        'profile'] == 'hardware'
    assert json.dumps(ros.parameters['leg']) == json.dumps(headless.parameters['leg'])
    # softleg-identify of the ROS bag: the headless recording's fit, to the last digit
    leg_file = tmp_path / 'leg.yaml'
    assert identify_main([str(tmp_path / 'ros' / 'excite'), '--out', str(leg_file)]) == 0
    expected = identify([recording_of_bag(tmp_path / 'headless' / 'excite')],
                        LegRegressor(LegParameters()))
    leg = load_parameters(leg_file, 'softleg_controller')
    assert leg['leg.link_mass'] == expected.identified.link_mass
    assert leg['leg.stiffness'] == expected.identified.stiffness
    effects = yaml.safe_load(leg_file.read_text())['softleg_simulator']['ros__parameters'][
        'effects']
    assert effects['motor_time_constant'] == expected.lag
    # and 11 s of it already find the stiffness (25 N m/rad) within the 1 %
    assert expected.identified.stiffness == pytest.approx(25.0, rel=1e-2)


@pytest.mark.ros
def test_a_description_through_the_nodes_is_the_headless_one(tmp_path):
    # the nominal 3-link tentacle on MuJoCo, one multisine per spring: 1 s is enough to see
    # every state and command equal (1001 of each, three joints)
    from softleg_control.description.tentacle import tentacle_urdf

    urdf = tmp_path / 'tentacle.urdf'
    urdf.write_text(tentacle_urdf(3))
    common = ['--robot-description', str(urdf), '--excite', '1']
    assert experiment(common + ['--out', str(tmp_path / 'headless')]) == 0
    assert experiment(common + ['--backend', 'ros', '--out', str(tmp_path / 'ros')]) == 0
    headless = load_run(tmp_path / 'headless' / 'excite')
    ros = load_run(tmp_path / 'ros' / 'excite')
    assert ros.position.shape == (1001, 3)
    np.testing.assert_array_equal(ros.t_ns, headless.t_ns)
    np.testing.assert_array_equal(ros.position, headless.position)
    np.testing.assert_array_equal(ros.command, headless.command)
    assert np.abs(ros.command).max() > 0.01   # the multisines fade in over the first 1 s
