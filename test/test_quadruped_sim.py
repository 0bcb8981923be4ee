"""The quadruped on MuJoCo: the simulator core, the experiment (headless and ROS), the bags."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from softleg_control.bags.reading import load_body, load_run
from softleg_control.bags.replay import replay
from softleg_control.control.controller import controller_from_parameters
from softleg_control.errors import CommandError, ParameterError
from softleg_control.models.quadruped import QuadrupedModel
from softleg_sim.loop import lockstep
from softleg_sim.quadruped import body_odometry
from softleg_sim.simulation import settings_from_parameters
from softleg_sim.tools.experiment_cli import main

QUADRUPED = {'robot': 'quadruped', 'engine': 'mujoco', 'profile': 'ideal'}


def bag_counts(path):
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {e['topic_metadata']['name']: e['message_count']
            for e in info['topics_with_message_count']}


def test_settings_build_the_quadruped_on_mujoco_and_refuse_what_cannot_run():
    settings = settings_from_parameters(QUADRUPED)
    assert settings.joint_names == QuadrupedModel.joints
    sim = settings.simulation()
    model = QuadrupedModel()
    # At rest at the pinned model's equilibrium, the spring angles of section 9 measured.
    m = sim.measure()
    np.testing.assert_allclose(m.body, model.equilibrium(), atol=1e-12)
    y, _ = model.to_joints(model.equilibrium(), np.zeros(3))
    np.testing.assert_allclose(m.position, y, atol=1e-9)
    with pytest.raises(ParameterError, match='engine mujoco'):
        settings_from_parameters(dict(QUADRUPED, engine='native'))
    with pytest.raises(ParameterError, match='cannot stand'):   # the 0.15 kg hardware links
        settings_from_parameters(dict(QUADRUPED, profile='hardware'))
    with pytest.raises(ParameterError, match='8 distinct'):
        settings_from_parameters(dict(QUADRUPED, joint_names=['a', 'b']))
    # Bad commands are refused and the last good one holds, as for the leg.
    for bad in ([0.0] * 2, [math.nan] * 8, [2.0] * 8):
        with pytest.raises(CommandError):
            sim.set_command(bad)
    assert sim.command == (0.0,) * 8


def test_the_leg_runs_on_mujoco_as_on_the_native_engine():
    # Same leg, same state, ideal profile: the two engines agree (MuJoCo = native to 1.5e-10
    # rad over 5 s, test_mujoco_engine); 0.2 s here to 1e-9 rad.
    sims = {e: settings_from_parameters({'engine': e, 'profile': 'ideal'}).simulation()
            for e in ('native', 'mujoco')}
    assert type(sims['mujoco'].plant).__name__ == 'MujocoLeg'
    for _ in range(200):
        for sim in sims.values():
            sim.step((0.01, -0.02))
    np.testing.assert_allclose(sims['mujoco'].state, sims['native'].state, atol=1e-9)


def test_odometry_is_rep_103():
    # Nose-up pitch psi turns base_link's +x towards +z: a rotation about +y by -psi, and a
    # body moving along its own axis has twist (v, 0, 0) in base_link.
    psi, v = 0.3, 0.5
    (qx, qy, qz, qw), linear = body_odometry((0.0, 0.6, psi),
                                             (v * math.cos(psi), v * math.sin(psi), 0.0))
    assert (qx, qz) == (0.0, 0.0)
    assert qy == pytest.approx(-math.sin(psi / 2)) and qw == pytest.approx(math.cos(psi / 2))
    # The quaternion rotates base_link's x axis to (cos psi, 0, sin psi) in odom.
    x_axis = (1 - 2 * qy * qy, 0.0, -2 * qw * qy)
    assert x_axis == pytest.approx((math.cos(psi), 0.0, math.sin(psi)))
    assert linear == pytest.approx((v, 0.0, 0.0))


def test_closed_loop_headless_reaches_the_heave_target():
    # The heave mode on MuJoCo: the adaptive law on the energy of the exact normal mode of
    # z* + 0.01 m (79.1610 J). From rest the body rises to that turning point within a few
    # seconds (measured 3 s); the far turning point of that orbit is z* - 0.01110 m.
    params = {'robot': 'quadruped', 'mode': 'heave', 'regulator': 'adaptive',
              'amplitude_target': 0.01, 'adaptation_kp': 20.0, 'adaptation_ki': 0.5,
              'embedding_amplitude': 0.02, 'velocity_cutoff_hz': 50.0}
    controller = controller_from_parameters(params)
    sim = settings_from_parameters(QUADRUPED).simulation()
    z0 = sim.q0[1]
    rows = [(s.state[1], min(s.measurement.foot_force[1::2]))
            for s in lockstep(sim, controller, QuadrupedModel.joints, 5.0)]
    z, normal = np.array(rows).T
    assert sim.termination is None
    last = z[-1000:] - z0          # the last second: two periods of 0.4956 s
    assert last.max() == pytest.approx(0.01, rel=0.05)
    assert last.min() == pytest.approx(-0.01110, rel=0.05)
    assert normal.min() > 10.0    # 29.4 N per foot at rest; every foot stays loaded


def test_experiment_ros_lockstep_equals_headless_and_records_the_body(tmp_path):
    # The three nodes in lockstep, 0.3 s: the same joint states as the headless loop, and
    # /body/odometry and /feet/contacts with every joint state.
    common = ['--robot', 'quadruped', '--mode', 'pitch', '--duration', '0.3', '--no-figures']
    assert main(common + ['--backend', 'headless', '--out', str(tmp_path / 'headless')]) == 0
    assert main(common + ['--backend', 'ros', '--out', str(tmp_path / 'ros')]) == 0
    summary = json.loads((tmp_path / 'ros' / 'summary.json').read_text())
    assert summary['runs'][0]['lockstep_timeouts'] == 0
    counts = {}
    for backend in ('headless', 'ros'):
        counts[backend] = bag_counts(tmp_path / backend / 'pitch_0.02')
        for topic in ('/clock', '/joint_states', '/motor_displacement_controller/commands',
                      '/softleg_controller/state', '/body/odometry', '/feet/contacts'):
            assert counts[backend][topic] == 301, (backend, topic)
    ros, headless = (load_run(tmp_path / b / 'pitch_0.02') for b in ('ros', 'headless'))
    assert ros.joint_names == QuadrupedModel.joints and ros.command.shape == (301, 8)
    np.testing.assert_allclose(ros.position, headless.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ros.command, headless.command, rtol=0, atol=1e-12)
    assert np.abs(ros.command).max() > 0.0
    body = load_body(tmp_path / 'ros' / 'pitch_0.02')
    # The odometry decodes back to the pose the joint states measure (exact up to the
    # contacts' few-micrometre give, which the pinned-feet fit attributes to the body).
    q, _ = QuadrupedModel().from_joints(tuple(ros.position.T), tuple(ros.velocity.T))
    np.testing.assert_allclose(body.q, np.array(q), atol=2e-5)
    assert body.min_normal_force > 10.0 and body.slip < 1e-4
    assert replay(ros).reproduced


def test_rollout_on_mujoco_agrees_with_the_native_plant(tmp_path):
    # softleg-rollout --engine mujoco: the same 0.3 rad swing over 5 s as the native plant,
    # to 1e-8 rad (the engines agree to 1.5e-10 rad, test_mujoco_engine).
    from softleg_sim.tools.rollout_cli import main as rollout

    rows = {}
    for engine in ('native', 'mujoco'):
        out = tmp_path / f'{engine}.csv'
        assert rollout(['--engine', engine, '--theta', '0.3', '--duration', '5', '--rate',
                        '10', '--out', str(out)]) == 0
        rows[engine] = np.loadtxt(out, delimiter=',', skiprows=1)
    assert rows['native'].shape == (51, 8)
    np.testing.assert_allclose(rows['mujoco'][:, 1:3], rows['native'][:, 1:3], atol=1e-8)
    assert np.ptp(rows['native'][:, 1]) > 0.4   # it swings
